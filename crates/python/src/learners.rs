//! `Rfwr`, `Lwpr` and `Issgpr` for Python: the Rust learners of
//! `autoreach-learn` with numpy arrays in and out (docs/python.md, section
//! Learners).
//!
//! Every argument is checked here before the model is touched, so a call
//! that raises leaves the model as it was; a batch is checked whole before
//! its first row is learned. Value and shape errors raise
//! `autoreach.LearnError` (a `ValueError`), wrong types `TypeError`; each
//! message names the argument, what was expected and what was got. The
//! batch calls copy their input, then learn or predict with the GIL
//! released.

use std::path::PathBuf;

use autoreach_learn::{
    Issgpr as RustIssgpr, IssgprParams, Kernel, LearnError as RustError, Lwpr as RustLwpr,
    MetricKind, OnlineRegressor, Params, Persist, Rfwr as RustRfwr,
};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyNotImplementedError, PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyList, PyString};

pyo3::create_exception!(
    autoreach,
    LearnError,
    PyValueError,
    "A value the learners cannot take: an out-of-range parameter, a sample of the wrong shape \
     or with a non-finite element, a malformed model file. A ValueError; the message names \
     the item, the allowed range or shape, and the value got."
);

/// Registers `Rfwr`, `Lwpr`, `Issgpr` and `LearnError` in `m`, with the
/// classes' docstrings listing each keyword's default as the Rust learners
/// have it.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("LearnError", py.get_type::<LearnError>())?;
    m.add_class::<PyRfwr>()?;
    m.add_class::<PyLwpr>()?;
    m.add_class::<PyIssgpr>()?;
    for (class, method) in [("Rfwr", Method::Rfwr), ("Lwpr", Method::Lwpr)] {
        m.getattr(class)?
            .setattr("__doc__", class_doc(py, method)?)?;
    }
    m.getattr("Issgpr")?
        .setattr("__doc__", issgpr_class_doc(py)?)?;
    Ok(())
}

/// Which learner a class wraps: its name, its Rust defaults and the
/// parameters it does not use.
#[derive(Clone, Copy)]
enum Method {
    Rfwr,
    Lwpr,
}

impl Method {
    fn class(self) -> &'static str {
        match self {
            Method::Rfwr => "Rfwr",
            Method::Lwpr => "Lwpr",
        }
    }

    fn defaults(self, n_in: usize, n_out: usize) -> Params {
        match self {
            Method::Rfwr => Params::rfwr(n_in, n_out),
            Method::Lwpr => Params::lwpr(n_in, n_out),
        }
    }

    /// `Params::validate_for` rejects these when changed: they are no
    /// keywords of the class.
    fn unused(self) -> &'static [&'static str] {
        match self {
            Method::Rfwr => &["init_s2", "add_threshold"],
            Method::Lwpr => &["init_p", "regress_on"],
        }
    }

    fn other(self) -> Method {
        match self {
            Method::Rfwr => Method::Lwpr,
            Method::Lwpr => Method::Rfwr,
        }
    }
}

/// One keyword of the constructors: name, Python type, meaning, range
/// (the ranges `Params::validate` checks).
struct Keyword {
    name: &'static str,
    ty: &'static str,
    meaning: &'static str,
    range: &'static str,
}

const KEYWORDS: &[Keyword] = &[
    Keyword {
        name: "norm_in",
        ty: "float or n_in floats",
        meaning: "per-input scale: the learner sees x / norm_in",
        range: "each in (0, inf)",
    },
    Keyword {
        name: "norm_out",
        ty: "float or n_out floats",
        meaning: "per-output scale: the learner fits y / norm_out",
        range: "each in (0, inf)",
    },
    Keyword {
        name: "kernel",
        ty: "str",
        meaning: "receptive-field kernel of the distance q = (x - c)^T D (x - c)",
        range: "'gaussian' or 'bi_square'",
    },
    Keyword {
        name: "metric",
        ty: "str",
        meaning: "shape of the distance metric D = M^T M",
        range: "'diagonal' or 'full'",
    },
    Keyword {
        name: "init_d",
        ty: "float or n_in floats",
        meaning: "diagonal of the initial distance metric D of a new receptive field, \
                  in normalised input units",
        range: "each in (0, inf)",
    },
    Keyword {
        name: "init_alpha",
        ty: "float",
        meaning: "initial learning rate of the distance metric",
        range: "(0, inf)",
    },
    Keyword {
        name: "w_gen",
        ty: "float",
        meaning: "a new receptive field is created where no activation exceeds w_gen",
        range: "(0, 1)",
    },
    Keyword {
        name: "w_prune",
        ty: "float",
        meaning: "of two fields both active above w_prune one is removed; 1 disables pruning",
        range: "(0, 1]",
    },
    Keyword {
        name: "init_lambda",
        ty: "float",
        meaning: "initial forgetting factor",
        range: "(0, 1]",
    },
    Keyword {
        name: "final_lambda",
        ty: "float",
        meaning: "final forgetting factor",
        range: "[init_lambda, 1]",
    },
    Keyword {
        name: "tau_lambda",
        ty: "float",
        meaning: "annealing rate: lambda <- tau lambda + (1 - tau) final_lambda per update",
        range: "[0, 1)",
    },
    Keyword {
        name: "penalty",
        ty: "float",
        meaning: "penalty on a large D in the cost (smoothness)",
        range: "[0, inf)",
    },
    Keyword {
        name: "update_d",
        ty: "bool",
        meaning: "adapt the distance metric by gradient descent",
        range: "True or False",
    },
    Keyword {
        name: "meta",
        ty: "bool",
        meaning: "meta learning (IDBD) of the metric learning rate",
        range: "True or False",
    },
    Keyword {
        name: "meta_rate",
        ty: "float",
        meaning: "meta learning rate",
        range: "(0, inf)",
    },
    Keyword {
        name: "init_p",
        ty: "float",
        meaning: "initial diagonal of the recursive-least-squares inverse covariance P",
        range: "(0, inf)",
    },
    Keyword {
        name: "init_s2",
        ty: "float",
        meaning: "initial sum of squared projections SSs2",
        range: "(0, inf)",
    },
    Keyword {
        name: "add_threshold",
        ty: "float",
        meaning: "a PLS projection is added when the residual error falls below \
                  add_threshold times the previous one",
        range: "(0, 1]",
    },
    Keyword {
        name: "cutoff",
        ty: "float",
        meaning: "activation below which a receptive field is ignored by predictions",
        range: "(0, 1)",
    },
    Keyword {
        name: "max_rfs",
        ty: "int or None",
        meaning: "upper bound on the receptive fields (per output for Lwpr); at the \
                  bound Rfwr replaces the field updated longest ago, Lwpr adds none; \
                  None: unbounded",
        range: ">= 1 or None",
    },
    Keyword {
        name: "regress_on",
        ty: "list of int or None",
        meaning: "the inputs (by index) the fields' linear models regress on; the others \
                  only place the fields; None: all",
        range: "ascending indices below n_in, at least one, or None",
    },
];

fn class_doc(py: Python<'_>, method: Method) -> PyResult<String> {
    let (title, reference) = match method {
        Method::Rfwr => (
            "Receptive Field Weighted Regression (Schaal & Atkeson 1998), the learner \
             of Jamone et al. 2012; receptive fields shared across outputs.",
            "Defaults: Schaal's rfwr.m.",
        ),
        Method::Lwpr => (
            "Locally Weighted Projection Regression (Vijayakumar, D'Souza & Schaal 2005): \
             incremental PLS in each receptive field, one field set per output, \
             confidence bounds.",
            "Defaults: the LWPR library's lwpr_init_model.",
        ),
    };
    let defaults = params_dict(py, &method.defaults(1, 1), method)?;
    write_class_doc(
        method.class(),
        title,
        reference,
        KEYWORDS,
        &defaults,
        "An unknown keyword is a TypeError",
        "no receptive field is trusted",
    )
}

/// The docstring of a class: its title, then each keyword of `keywords`
/// that `defaults` holds, with type, default, range and meaning, then the
/// calls (`null` says where predict gives None).
fn write_class_doc(
    class: &str,
    title: &str,
    reference: &str,
    keywords: &[Keyword],
    defaults: &Bound<'_, PyDict>,
    unknown: &str,
    null: &str,
) -> PyResult<String> {
    let mut doc = format!(
        "{class}(n_in, n_out, **params)\n\n{title}\n\n\
         n_in, n_out: input and output dimension, each >= 1. {reference} \
         Keyword arguments:\n\n"
    );
    for k in keywords {
        let Some(value) = defaults.get_item(k.name)? else {
            continue;
        };
        let default = match value.cast::<PyList>() {
            // a vector's default is one value repeated
            Ok(list) => format!("{} each", list.get_item(0)?.repr()?),
            Err(_) => value.repr()?.to_string(),
        };
        doc.push_str(&format!(
            "  {} : {}, default {default}; {}\n      {}.\n",
            k.name, k.ty, k.range, k.meaning
        ));
    }
    doc.push_str(&format!(
        "\n{unknown}, a value out of range an autoreach.LearnError \
         (a ValueError) naming the field, the range and the value.\n\n\
         update(x, y) learns one sample and returns the prediction made before it; \
         predict(x) is None where {null} (the null output). \
         The batch calls take 2-D arrays (one sample per row), release the GIL, and \
         put NaN rows where a prediction is None. A second thread calling the same \
         model during a batch call gets a RuntimeError (already borrowed). \
         save(path) writes JSON if path ends in .json, postcard otherwise: the files of \
         the Rust Persist trait. Models pickle."
    ));
    Ok(doc)
}

/// A parameter set as a dict of keywords (plus n_in, n_out), so that
/// `Class(**model.params)` builds a model with the same parameters.
fn params_dict<'py>(py: Python<'py>, p: &Params, method: Method) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("n_in", p.n_in)?;
    d.set_item("n_out", p.n_out)?;
    for k in KEYWORDS {
        if method.unused().contains(&k.name) {
            continue;
        }
        match k.name {
            "norm_in" => d.set_item(k.name, &p.norm_in)?,
            "norm_out" => d.set_item(k.name, &p.norm_out)?,
            "kernel" => d.set_item(k.name, kernel_name(p.kernel))?,
            "metric" => d.set_item(k.name, metric_name(p.metric))?,
            "init_d" => d.set_item(k.name, &p.init_d)?,
            "init_alpha" => d.set_item(k.name, p.init_alpha)?,
            "w_gen" => d.set_item(k.name, p.w_gen)?,
            "w_prune" => d.set_item(k.name, p.w_prune)?,
            "init_lambda" => d.set_item(k.name, p.init_lambda)?,
            "final_lambda" => d.set_item(k.name, p.final_lambda)?,
            "tau_lambda" => d.set_item(k.name, p.tau_lambda)?,
            "penalty" => d.set_item(k.name, p.penalty)?,
            "update_d" => d.set_item(k.name, p.update_d)?,
            "meta" => d.set_item(k.name, p.meta)?,
            "meta_rate" => d.set_item(k.name, p.meta_rate)?,
            "init_p" => d.set_item(k.name, p.init_p)?,
            "init_s2" => d.set_item(k.name, p.init_s2)?,
            "add_threshold" => d.set_item(k.name, p.add_threshold)?,
            "cutoff" => d.set_item(k.name, p.cutoff)?,
            "max_rfs" => d.set_item(k.name, p.max_rfs)?,
            "regress_on" => d.set_item(k.name, p.regress_on.clone())?,
            other => return Err(PyValueError::new_err(format!("no parameter {other}"))),
        }
    }
    Ok(d)
}

/// The kernel's name as a keyword value (as in the Rust model files).
fn kernel_name(k: Kernel) -> &'static str {
    match k {
        Kernel::Gaussian => "gaussian",
        Kernel::BiSquare => "bi_square",
    }
}

/// The metric's name as a keyword value (as in the Rust model files).
fn metric_name(m: MetricKind) -> &'static str {
    match m {
        MetricKind::Diagonal => "diagonal",
        MetricKind::Full => "full",
    }
}

/// Builds the validated parameters of `method` from the constructor's
/// arguments.
fn build_params(
    method: Method,
    n_in: &Bound<'_, PyAny>,
    n_out: &Bound<'_, PyAny>,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<Params> {
    let n_in = dimension("n_in", n_in)?;
    let n_out = dimension("n_out", n_out)?;
    let mut p = method.defaults(n_in, n_out);
    if let Some(kwargs) = kwargs {
        for (key, value) in kwargs.iter() {
            let key: String = key.extract()?;
            set_param(method, &mut p, &key, &value)?;
        }
    }
    p.validate_for(match method {
        Method::Rfwr => "rfwr",
        Method::Lwpr => "lwpr",
    })
    .map_err(rust_err)?;
    Ok(p)
}

fn dimension(name: &str, v: &Bound<'_, PyAny>) -> PyResult<usize> {
    let n = int_arg(name, v)?;
    usize::try_from(n)
        .ok()
        .filter(|&n| n >= 1)
        .ok_or_else(|| LearnError::new_err(format!("{name} must be in >= 1, got {n}")))
}

fn int_arg(name: &str, v: &Bound<'_, PyAny>) -> PyResult<i64> {
    if v.is_instance_of::<PyBool>() || !v.is_instance_of::<PyInt>() {
        return Err(type_got(name, "an int", v));
    }
    v.extract::<i64>()
        .map_err(|_| LearnError::new_err(format!("{name} must fit in 64 bits, got {v}")))
}

fn float_arg(name: &str, v: &Bound<'_, PyAny>) -> PyResult<f64> {
    // bool is an int in Python; as a float parameter it is a mistake
    if v.is_instance_of::<PyBool>() || v.is_instance_of::<PyString>() {
        return Err(type_got(name, "a float", v));
    }
    v.extract::<f64>().map_err(|_| type_got(name, "a float", v))
}

fn type_got(name: &str, expected: &str, v: &Bound<'_, PyAny>) -> PyErr {
    let ty = v
        .get_type()
        .name()
        .map_or_else(|_| "?".to_string(), |n| n.to_string());
    PyTypeError::new_err(format!("{name} must be {expected}, got {ty}"))
}

/// A per-dimension parameter: one number for every element, or a 1-D
/// sequence (its length is checked by `Params::validate`).
fn vector_param(name: &str, v: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    if v.is_instance_of::<PyFloat>() || v.is_instance_of::<PyInt>() {
        return Ok(vec![float_arg(name, v)?; n]);
    }
    let a = numeric_array(v, name)?;
    if a.ndim() == 0 {
        let v = a.readonly().as_array().iter().copied().next();
        return Ok(vec![v.unwrap_or(f64::NAN); n]);
    }
    if a.ndim() != 1 {
        return Err(LearnError::new_err(format!(
            "{name} must be a number or a 1-D sequence of {n}, got shape {}",
            shape_str(a.shape())
        )));
    }
    Ok(a.readonly().as_array().iter().copied().collect())
}

fn set_param(method: Method, p: &mut Params, key: &str, v: &Bound<'_, PyAny>) -> PyResult<()> {
    let class = method.class();
    if method.unused().contains(&key) {
        return Err(PyTypeError::new_err(format!(
            "{class}() got an unexpected keyword argument '{key}' (it is a parameter of {} only)",
            method.other().class()
        )));
    }
    match key {
        "norm_in" => p.norm_in = vector_param(key, v, p.n_in)?,
        "norm_out" => p.norm_out = vector_param(key, v, p.n_out)?,
        "init_d" => p.init_d = vector_param(key, v, p.n_in)?,
        "kernel" => {
            p.kernel = enum_param(key, v, [Kernel::Gaussian, Kernel::BiSquare], kernel_name)?
        }
        "metric" => {
            p.metric = enum_param(
                key,
                v,
                [MetricKind::Diagonal, MetricKind::Full],
                metric_name,
            )?
        }
        "init_alpha" => p.init_alpha = float_arg(key, v)?,
        "w_gen" => p.w_gen = float_arg(key, v)?,
        "w_prune" => p.w_prune = float_arg(key, v)?,
        "init_lambda" => p.init_lambda = float_arg(key, v)?,
        "final_lambda" => p.final_lambda = float_arg(key, v)?,
        "tau_lambda" => p.tau_lambda = float_arg(key, v)?,
        "penalty" => p.penalty = float_arg(key, v)?,
        "update_d" => p.update_d = bool_arg(key, v)?,
        "meta" => p.meta = bool_arg(key, v)?,
        "meta_rate" => p.meta_rate = float_arg(key, v)?,
        "init_p" => p.init_p = float_arg(key, v)?,
        "init_s2" => p.init_s2 = float_arg(key, v)?,
        "add_threshold" => p.add_threshold = float_arg(key, v)?,
        "cutoff" => p.cutoff = float_arg(key, v)?,
        "max_rfs" => {
            p.max_rfs = if v.is_none() {
                None
            } else {
                let n =
                    int_arg(key, v).map_err(|e| match e.is_instance_of::<PyTypeError>(v.py()) {
                        true => type_got(key, "an int or None", v),
                        false => e,
                    })?;
                Some(usize::try_from(n).map_err(|_| {
                    LearnError::new_err(format!("max_rfs must be in >= 1 or none, got {n}"))
                })?)
            }
        }
        "regress_on" => {
            p.regress_on = if v.is_none() {
                None
            } else {
                let not_a_list = || type_got(key, "a list of int or None", v);
                if v.is_instance_of::<PyString>() {
                    return Err(not_a_list());
                }
                let mut r = Vec::new();
                for item in v.try_iter().map_err(|_| not_a_list())? {
                    let n = int_arg(key, &item?).map_err(|_| not_a_list())?;
                    r.push(usize::try_from(n).map_err(|_| {
                        LearnError::new_err(format!(
                            "regress_on must hold input indices below n_in, got {n}"
                        ))
                    })?);
                }
                Some(r)
            }
        }
        _ => {
            let names: Vec<&str> = KEYWORDS
                .iter()
                .map(|k| k.name)
                .filter(|n| !method.unused().contains(n))
                .collect();
            return Err(PyTypeError::new_err(format!(
                "{class}() got an unexpected keyword argument '{key}'; its keywords are {}",
                names.join(", ")
            )));
        }
    }
    Ok(())
}

fn bool_arg(name: &str, v: &Bound<'_, PyAny>) -> PyResult<bool> {
    if !v.is_instance_of::<PyBool>() {
        return Err(type_got(name, "a bool", v));
    }
    v.extract()
}

/// One of `values`, given by its name.
fn enum_param<T: Copy, const N: usize>(
    name: &str,
    v: &Bound<'_, PyAny>,
    values: [T; N],
    value_name: fn(T) -> &'static str,
) -> PyResult<T> {
    if !v.is_instance_of::<PyString>() {
        return Err(type_got(name, "a str", v));
    }
    let s: String = v.extract()?;
    values
        .into_iter()
        .find(|&t| value_name(t) == s)
        .ok_or_else(|| {
            let names: Vec<String> = values
                .iter()
                .map(|&t| format!("'{}'", value_name(t)))
                .collect();
            LearnError::new_err(format!(
                "{name} must be one of {}, got '{s}'",
                names.join(", ")
            ))
        })
}

/// The keywords of `Issgpr`: the fields of `IssgprParams` (the ranges
/// `IssgprParams::validate` checks).
const ISSGPR_KEYWORDS: &[Keyword] = &[
    Keyword {
        name: "norm_in",
        ty: "float or n_in floats",
        meaning: "per-input scale: the model sees x / norm_in",
        range: "each in (0, inf)",
    },
    Keyword {
        name: "norm_out",
        ty: "float or n_out floats",
        meaning: "per-output scale: the model fits y / norm_out",
        range: "each in (0, inf)",
    },
    Keyword {
        name: "length_scale",
        ty: "float or n_in floats",
        meaning: "length scale l of the squared-exponential kernel per input, \
                  in normalised input units",
        range: "each in (0, inf)",
    },
    Keyword {
        name: "n_features",
        ty: "int",
        meaning: "number D of random frequencies (2 D features); an update costs O(D^2)",
        range: "[1, 4096]",
    },
    Keyword {
        name: "signal_var",
        ty: "float",
        meaning: "signal variance sf2, the prior variance of the normalised outputs",
        range: "(0, inf)",
    },
    Keyword {
        name: "noise_var",
        ty: "float",
        meaning: "noise variance sn2 of the normalised outputs",
        range: "(0, inf)",
    },
    Keyword {
        name: "forgetting",
        ty: "float",
        meaning: "forgetting factor per update; 1 forgets nothing, 0.999 remembers \
                  about 1000 samples",
        range: "(0, 1]",
    },
    Keyword {
        name: "null_variance",
        ty: "float",
        meaning: "the null output where the latent variance exceeds null_variance \
                  times signal_var",
        range: "(0, 1]",
    },
    Keyword {
        name: "seed",
        ty: "int",
        meaning: "seed of the random frequencies: the same seed, the same model",
        range: "[0, 2^64)",
    },
];

fn issgpr_class_doc(py: Python<'_>) -> PyResult<String> {
    let defaults = issgpr_params_dict(py, &IssgprParams::new(1, 1))?;
    write_class_doc(
        "Issgpr",
        "Incremental Sparse Spectrum Gaussian Process Regression (Gijsberts & Metta \
         2013): a Gaussian process with the squared-exponential kernel on n_features \
         random Fourier features, global, at a fixed cost per update, with confidence \
         bounds. n_receptive_fields is the feature count 2 n_features.",
        "Defaults: IssgprParams::new of autoreach-learn (docs/learners.md, section ISSGPR).",
        ISSGPR_KEYWORDS,
        &defaults,
        "An unknown keyword is a TypeError (so is a keyword of the locally weighted \
         Rfwr and Lwpr: w_gen, init_d, ...)",
        "the latent variance exceeds null_variance times signal_var",
    )
}

/// ISSGPR's parameters as a dict of keywords (plus n_in, n_out), so that
/// `Issgpr(**model.params)` builds a model with the same parameters.
fn issgpr_params_dict<'py>(py: Python<'py>, p: &IssgprParams) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("n_in", p.n_in)?;
    d.set_item("n_out", p.n_out)?;
    for k in ISSGPR_KEYWORDS {
        match k.name {
            "norm_in" => d.set_item(k.name, &p.norm_in)?,
            "norm_out" => d.set_item(k.name, &p.norm_out)?,
            "length_scale" => d.set_item(k.name, &p.length_scale)?,
            "n_features" => d.set_item(k.name, p.n_features)?,
            "signal_var" => d.set_item(k.name, p.signal_var)?,
            "noise_var" => d.set_item(k.name, p.noise_var)?,
            "forgetting" => d.set_item(k.name, p.forgetting)?,
            "null_variance" => d.set_item(k.name, p.null_variance)?,
            "seed" => d.set_item(k.name, p.seed)?,
            other => return Err(PyValueError::new_err(format!("no parameter {other}"))),
        }
    }
    Ok(d)
}

/// ISSGPR's parameters from the constructor's arguments (validated by
/// `Issgpr::new`).
fn build_issgpr_params(
    n_in: &Bound<'_, PyAny>,
    n_out: &Bound<'_, PyAny>,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<IssgprParams> {
    let n_in = dimension("n_in", n_in)?;
    let n_out = dimension("n_out", n_out)?;
    let mut p = IssgprParams::new(n_in, n_out);
    if let Some(kwargs) = kwargs {
        for (key, value) in kwargs.iter() {
            let key: String = key.extract()?;
            set_issgpr_param(&mut p, &key, &value)?;
        }
    }
    Ok(p)
}

fn set_issgpr_param(p: &mut IssgprParams, key: &str, v: &Bound<'_, PyAny>) -> PyResult<()> {
    match key {
        "norm_in" => p.norm_in = vector_param(key, v, p.n_in)?,
        "norm_out" => p.norm_out = vector_param(key, v, p.n_out)?,
        "length_scale" => p.length_scale = vector_param(key, v, p.n_in)?,
        "n_features" => {
            let n = int_arg(key, v)?;
            // a negative count gets the range message `validate` gives above 4096
            p.n_features = usize::try_from(n).map_err(|_| {
                LearnError::new_err(format!("n_features must be in [1, 4096], got {n}"))
            })?;
        }
        "signal_var" => p.signal_var = float_arg(key, v)?,
        "noise_var" => p.noise_var = float_arg(key, v)?,
        "forgetting" => p.forgetting = float_arg(key, v)?,
        "null_variance" => p.null_variance = float_arg(key, v)?,
        "seed" => {
            if v.is_instance_of::<PyBool>() || !v.is_instance_of::<PyInt>() {
                return Err(type_got(key, "an int", v));
            }
            p.seed = v
                .extract::<u64>()
                .map_err(|_| LearnError::new_err(format!("seed must be in [0, 2^64), got {v}")))?;
        }
        _ => {
            let users: Vec<&str> = [Method::Rfwr, Method::Lwpr]
                .into_iter()
                .filter(|m| KEYWORDS.iter().any(|k| k.name == key) && !m.unused().contains(&key))
                .map(Method::class)
                .collect();
            if !users.is_empty() {
                return Err(PyTypeError::new_err(format!(
                    "Issgpr() got an unexpected keyword argument '{key}' (it is a parameter \
                     of {}; Issgpr does not use it)",
                    match users.as_slice() {
                        [one] => format!("{one} only"),
                        _ => users.join(" and "),
                    }
                )));
            }
            let names: Vec<&str> = ISSGPR_KEYWORDS.iter().map(|k| k.name).collect();
            return Err(PyTypeError::new_err(format!(
                "Issgpr() got an unexpected keyword argument '{key}'; its keywords are {}",
                names.join(", ")
            )));
        }
    }
    Ok(())
}

/// A Rust learner error as the Python exception a user catches: an
/// unsupported feature is NotImplementedError, a file that cannot be read
/// or written OSError, everything else LearnError (a ValueError).
fn rust_err(e: RustError) -> PyErr {
    match e {
        RustError::Unsupported { .. } => PyNotImplementedError::new_err(e.to_string()),
        RustError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => LearnError::new_err(e.to_string()),
    }
}

fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", dims.join(", "))
        }
    }
}

/// `obj` as a float64 numpy array: a numpy array of ints or floats, or
/// anything `numpy.asarray` reads as one (lists, tuples).
fn numeric_array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(a.clone());
    }
    let py = obj.py();
    let arr = match obj.cast::<PyUntypedArray>() {
        Ok(a) => a.clone(),
        Err(_) => {
            static ASARRAY: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
            let asarray = ASARRAY.import(py, "numpy", "asarray")?;
            let a = asarray.call1((obj,)).map_err(|e| {
                LearnError::new_err(format!(
                    "{name} must be an array of numbers, numpy cannot read it: {e}"
                ))
            })?;
            a.cast_into::<PyUntypedArray>()?
        }
    };
    let dtype = arr.dtype();
    // ints and floats convert exactly enough; bool, complex, str, object do not
    if !matches!(dtype.kind(), b'i' | b'u' | b'f') {
        return Err(PyTypeError::new_err(format!(
            "{name} must be an array of real numbers (int or float), got dtype {dtype}"
        )));
    }
    Ok(arr
        .call_method1("astype", ("float64",))?
        .cast_into::<PyArrayDyn<f64>>()?)
}

/// A finiteness check with the Rust learners' message
/// (`x[1] must be finite, got NaN`).
fn check_finite(name: &str, values: &[f64], cols: usize, two_d: bool) -> PyResult<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => {
            let at = if two_d {
                format!("{}, {}", i / cols, i % cols)
            } else {
                i.to_string()
            };
            Err(LearnError::new_err(format!(
                "{name}[{at}] must be finite, got {}",
                values[i]
            )))
        }
    }
}

/// One sample: a 1-D array of `len` finite numbers (`what` says which
/// dimension that is, for the message).
fn sample(obj: &Bound<'_, PyAny>, name: &str, len: usize, what: &str) -> PyResult<Vec<f64>> {
    let a = numeric_array(obj, name)?;
    if a.shape() != [len] {
        return Err(LearnError::new_err(format!(
            "{name} must be a 1-D array of length {len} ({what}), got shape {}",
            shape_str(a.shape())
        )));
    }
    let v: Vec<f64> = a.readonly().as_array().iter().copied().collect();
    check_finite(name, &v, len, false)?;
    Ok(v)
}

/// A batch: a 2-D array of finite numbers with `cols` columns (and `rows`
/// rows if given), row-major.
fn batch(
    obj: &Bound<'_, PyAny>,
    name: &str,
    rows: Option<usize>,
    cols: usize,
    what: &str,
) -> PyResult<(usize, Vec<f64>)> {
    let a = numeric_array(obj, name)?;
    let shape = a.shape();
    let ok = shape.len() == 2 && shape[1] == cols && rows.is_none_or(|r| shape[0] == r);
    if !ok {
        let rows = rows.map_or("n".to_string(), |r| r.to_string());
        return Err(LearnError::new_err(format!(
            "{name} must be a 2-D array of shape ({rows}, {cols}) ({what}), got shape {}",
            shape_str(shape)
        )));
    }
    let n = shape[0];
    let v: Vec<f64> = a.readonly().as_array().iter().copied().collect();
    check_finite(name, &v, cols, true)?;
    Ok((n, v))
}

fn rows_array<'py>(
    py: Python<'py>,
    n: usize,
    cols: usize,
    v: Vec<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Array2::from_shape_vec((n, cols), v)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The learner behind a class: how the constructor's arguments build it
/// and how its parameters read back as keywords.
trait Model: OnlineRegressor + Persist + Clone {
    /// A new model from `Class(n_in, n_out, **kwargs)`, its parameters validated.
    fn build(
        n_in: &Bound<'_, PyAny>,
        n_out: &Bound<'_, PyAny>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self>;

    /// Its parameters as the constructor's keywords.
    fn params_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>>;
}

impl Model for RustRfwr {
    fn build(
        n_in: &Bound<'_, PyAny>,
        n_out: &Bound<'_, PyAny>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        RustRfwr::new(build_params(Method::Rfwr, n_in, n_out, kwargs)?).map_err(rust_err)
    }

    fn params_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, self.params(), Method::Rfwr)
    }
}

impl Model for RustLwpr {
    fn build(
        n_in: &Bound<'_, PyAny>,
        n_out: &Bound<'_, PyAny>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        RustLwpr::new(build_params(Method::Lwpr, n_in, n_out, kwargs)?).map_err(rust_err)
    }

    fn params_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, self.params(), Method::Lwpr)
    }
}

impl Model for RustIssgpr {
    fn build(
        n_in: &Bound<'_, PyAny>,
        n_out: &Bound<'_, PyAny>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        RustIssgpr::new(build_issgpr_params(n_in, n_out, kwargs)?).map_err(rust_err)
    }

    fn params_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        issgpr_params_dict(py, self.params())
    }
}

type Prediction<'py> = Option<Bound<'py, PyArray1<f64>>>;
type WithSigma<'py> = Option<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)>;
type WithMatrix<'py> = Option<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>)>;

fn update<'py, M: Model>(
    py: Python<'py>,
    m: &mut M,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
) -> PyResult<Prediction<'py>> {
    let x = sample(x, "x", m.n_in(), "n_in")?;
    let y = sample(y, "y", m.n_out(), "n_out")?;
    let before = m.update(&x, &y).map_err(rust_err)?;
    Ok(before.map(|v| PyArray1::from_vec(py, v)))
}

fn update_batch<'py, M: Model>(
    py: Python<'py>,
    m: &mut M,
    xs: &Bound<'py, PyAny>,
    ys: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (n_in, n_out) = (m.n_in(), m.n_out());
    let (n, xs) = batch(xs, "X", None, n_in, "one sample per row, n_in columns")?;
    let (_, ys) = batch(
        ys,
        "Y",
        Some(n),
        n_out,
        "one row per row of X, n_out columns",
    )?;
    // Every row is checked: the learner cannot fail on one, so the batch is
    // learned whole or not at all.
    let out = py.detach(|| -> Result<Vec<f64>, RustError> {
        let mut out = vec![f64::NAN; n * n_out];
        for i in 0..n {
            let x = &xs[i * n_in..(i + 1) * n_in];
            let y = &ys[i * n_out..(i + 1) * n_out];
            if let Some(p) = m.update(x, y)? {
                out[i * n_out..(i + 1) * n_out].copy_from_slice(&p);
            }
        }
        Ok(out)
    });
    rows_array(py, n, n_out, out.map_err(rust_err)?)
}

fn predict<'py, M: Model>(
    py: Python<'py>,
    m: &M,
    x: &Bound<'py, PyAny>,
) -> PyResult<Prediction<'py>> {
    let x = sample(x, "x", m.n_in(), "n_in")?;
    let y = m.predict(&x).map_err(rust_err)?;
    Ok(y.map(|v| PyArray1::from_vec(py, v)))
}

fn predict_batch<'py, M: Model>(
    py: Python<'py>,
    m: &M,
    xs: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (n_in, n_out) = (m.n_in(), m.n_out());
    let (n, xs) = batch(xs, "X", None, n_in, "one sample per row, n_in columns")?;
    let out = py.detach(|| -> Result<Vec<f64>, RustError> {
        let mut out = vec![f64::NAN; n * n_out];
        for (x, y) in xs.chunks_exact(n_in).zip(out.chunks_exact_mut(n_out)) {
            if !m.predict_into_slice(x, y)? {
                y.fill(f64::NAN);
            }
        }
        Ok(out)
    });
    rows_array(py, n, n_out, out.map_err(rust_err)?)
}

fn predict_with_jacobian<'py, M: Model>(
    py: Python<'py>,
    m: &M,
    x: &Bound<'py, PyAny>,
) -> PyResult<WithMatrix<'py>> {
    let x = sample(x, "x", m.n_in(), "n_in")?;
    let Some((y, j)) = m.predict_with_jacobian(&x).map_err(rust_err)? else {
        return Ok(None);
    };
    let (rows, cols) = j.shape();
    let mut flat = Vec::with_capacity(rows * cols);
    for r in 0..rows {
        flat.extend((0..cols).map(|c| j[(r, c)]));
    }
    Ok(Some((
        PyArray1::from_vec(py, y),
        rows_array(py, rows, cols, flat)?,
    )))
}

fn predict_with_confidence<'py, M: Model>(
    py: Python<'py>,
    m: &M,
    x: &Bound<'py, PyAny>,
) -> PyResult<WithSigma<'py>> {
    let x = sample(x, "x", m.n_in(), "n_in")?;
    let yc = m.predict_with_confidence(&x).map_err(rust_err)?;
    Ok(yc.map(|(y, c)| (PyArray1::from_vec(py, y), PyArray1::from_vec(py, c))))
}

/// The Python methods of a learner class wrapping the `Model` `$rust`;
/// `$extra` are methods of that class only.
macro_rules! learner_class {
    ($py_name:ident, $class:literal, $rust:ty $(, { $($extra:tt)* })?) => {
        #[pymethods]
        impl $py_name {
            #[new]
            #[pyo3(signature = (n_in, n_out, **params))]
            fn new(
                n_in: &Bound<'_, PyAny>,
                n_out: &Bound<'_, PyAny>,
                params: Option<&Bound<'_, PyDict>>,
            ) -> PyResult<Self> {
                Ok(Self {
                    inner: <$rust as Model>::build(n_in, n_out, params)?,
                })
            }

            $($($extra)*)?

            /// Learns the sample (x, y) (1-D, lengths n_in and n_out) and
            /// returns the prediction made at x before learning it, or None.
            fn update<'py>(
                &mut self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                y: &Bound<'py, PyAny>,
            ) -> PyResult<Prediction<'py>> {
                update(py, &mut self.inner, x, y)
            }

            /// Learns the rows of X (n, n_in) and Y (n, n_out) in order, with
            /// the GIL released; returns the (n, n_out) predictions made
            /// before each row was learned, NaN rows where there was none.
            /// The whole batch is checked first: on an error nothing is learned.
            #[pyo3(name = "update_batch", signature = (X, Y))]
            #[allow(non_snake_case)]
            fn update_batch<'py>(
                &mut self,
                py: Python<'py>,
                X: &Bound<'py, PyAny>,
                Y: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray2<f64>>> {
                update_batch(py, &mut self.inner, X, Y)
            }

            /// The prediction at x (1-D, length n_in), or None (null output).
            fn predict<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
            ) -> PyResult<Prediction<'py>> {
                predict(py, &self.inner, x)
            }

            /// The predictions at the rows of X (n, n_in) as an (n, n_out)
            /// array, NaN rows for null outputs; the GIL is released.
            #[pyo3(signature = (X))]
            #[allow(non_snake_case)]
            fn predict_batch<'py>(
                &self,
                py: Python<'py>,
                X: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray2<f64>>> {
                predict_batch(py, &self.inner, X)
            }

            /// (y, J) at x: the prediction and its analytic Jacobian
            /// d y / d x (n_out x n_in), or None.
            fn predict_with_jacobian<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
            ) -> PyResult<WithMatrix<'py>> {
                predict_with_jacobian(py, &self.inner, x)
            }

            /// The Jacobian d y / d x (n_out x n_in) at x, or None.
            fn jacobian<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
            ) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
                Ok(predict_with_jacobian(py, &self.inner, x)?.map(|(_, j)| j))
            }

            /// (y, sigma) at x: the prediction and one standard deviation
            /// per output, or None. NotImplementedError where the method has
            /// no confidence bounds (Rfwr).
            fn predict_with_confidence<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
            ) -> PyResult<WithSigma<'py>> {
                predict_with_confidence(py, &self.inner, x)
            }

            /// Input dimension.
            #[getter]
            fn n_in(&self) -> usize {
                self.inner.n_in()
            }

            /// Output dimension.
            #[getter]
            fn n_out(&self) -> usize {
                self.inner.n_out()
            }

            /// Number of receptive fields (summed over outputs for Lwpr; the
            /// feature count 2 n_features for Issgpr).
            #[getter]
            fn n_receptive_fields(&self) -> usize {
                self.inner.n_receptive_fields()
            }

            /// Number of samples learned.
            #[getter]
            fn n_updates(&self) -> u64 {
                self.inner.n_updates()
            }

            /// The parameters as a dict of the constructor's arguments.
            #[getter]
            fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                Model::params_dict(&self.inner, py)
            }

            /// Writes the model to path: JSON if it ends in .json, postcard
            /// otherwise (the files of the Rust learners).
            fn save(&self, path: PathBuf) -> PyResult<()> {
                self.inner.save(&path).map_err(rust_err)
            }

            /// Reads a model saved by `save` (or by Rust), JSON or postcard.
            #[staticmethod]
            fn load(path: PathBuf) -> PyResult<Self> {
                Ok(Self {
                    inner: <$rust>::load(&path).map_err(rust_err)?,
                })
            }

            /// The model as postcard bytes (the content of a saved .bin file).
            fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
                let b = self.inner.to_postcard().map_err(rust_err)?;
                Ok(PyBytes::new(py, &b))
            }

            /// A model from bytes written by `to_bytes`.
            #[staticmethod]
            fn from_bytes(data: &[u8]) -> PyResult<Self> {
                Ok(Self {
                    inner: <$rust>::from_postcard(data).map_err(rust_err)?,
                })
            }

            /// Pickling: `Class(n_in, n_out)`, then `__setstate__` with the
            /// postcard bytes.
            fn __getnewargs__(&self) -> (usize, usize) {
                (self.inner.n_in(), self.inner.n_out())
            }

            fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
                self.to_bytes(py)
            }

            fn __setstate__(&mut self, state: &[u8]) -> PyResult<()> {
                self.inner = <$rust>::from_postcard(state).map_err(rust_err)?;
                Ok(())
            }

            fn __repr__(&self) -> String {
                format!(
                    "{}(n_in={}, n_out={}, n_receptive_fields={}, n_updates={})",
                    $class,
                    self.inner.n_in(),
                    self.inner.n_out(),
                    self.inner.n_receptive_fields(),
                    self.inner.n_updates()
                )
            }
        }
    };
}

/// Receptive Field Weighted Regression (the full docstring is set at
/// import, with the Rust defaults).
#[pyclass(module = "autoreach", name = "Rfwr")]
pub struct PyRfwr {
    inner: RustRfwr,
}

/// Locally Weighted Projection Regression (the full docstring is set at
/// import, with the Rust defaults).
#[pyclass(module = "autoreach", name = "Lwpr")]
pub struct PyLwpr {
    inner: RustLwpr,
}

/// Incremental Sparse Spectrum Gaussian Process Regression (the full
/// docstring is set at import, with the Rust defaults).
#[pyclass(module = "autoreach", name = "Issgpr")]
pub struct PyIssgpr {
    inner: RustIssgpr,
}

learner_class!(PyRfwr, "Rfwr", RustRfwr);
learner_class!(PyLwpr, "Lwpr", RustLwpr);
learner_class!(PyIssgpr, "Issgpr", RustIssgpr, {
    /// Number of random frequencies D (n_receptive_fields is 2 D).
    #[getter]
    fn n_features(&self) -> usize {
        self.inner.n_features()
    }
});
