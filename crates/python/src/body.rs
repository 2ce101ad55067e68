//! `PyBody`: a Python object with the Body protocol of docs/python.md, seen
//! by the Rust runtime as an [`autoreach_robot::Body`] (and, when it has the
//! simulator-only methods, as a [`World`]).
//!
//! The runtime's trait methods cannot fail (`sense`, `time`, the world's
//! queries), so a Python exception inside one is kept and reported through
//! [`Body::fault`]: the runtime stops at the end of that tick and `run`
//! raises the original exception. `act` raising `ValueError` refuses that
//! command only (the body holds still), any other exception ends the run.
//! A `KeyboardInterrupt` asks for a clean stop after the current trial (a
//! checkpoint, then the interrupt).

use std::cell::{Cell, RefCell};

use autoreach_robot::{
    Body, BodyError, BodyInfo, Command, Observation, Perturbation, PerturbationError, Range,
    StereoPoint, Synergy, TargetRegion, VisionFrame, World,
};
use nalgebra::{Vector2, Vector3, Vector4};
use numpy::PyArray1;
use pyo3::exceptions::{PyKeyboardInterrupt, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

pyo3::create_exception!(
    _autoreach,
    BodyProtocolError,
    PyValueError,
    "A body's method returned something the Body protocol does not allow (docs/python.md)."
);

/// The simulator-only methods a body needs to be a world.
const WORLD_METHODS: [&str; 4] = [
    "target_region",
    "reachable",
    "place_target",
    "visual_error_at",
];

/// Commands refused in a row (`act` raising `ValueError`) that end the
/// run: 5 s of control ticks at 200 Hz.
const MAX_REFUSALS: u32 = 1000;

/// A protocol violation: `what` (e.g. `info()['arm_ranges'][2]`) and why.
fn protocol(what: &str, why: impl std::fmt::Display) -> PyErr {
    BodyProtocolError::new_err(format!(
        "body.{what} {why} (docs/python.md, The Body protocol)"
    ))
}

fn get_item<'py>(d: &Bound<'py, PyAny>, what: &str, key: &str) -> PyResult<Bound<'py, PyAny>> {
    let d = d
        .cast::<PyDict>()
        .map_err(|_| protocol(what, format!("must return a dict, got {}", type_name(d))))?;
    d.get_item(key)?
        .ok_or_else(|| protocol(what, format!("has no key '{key}'")))
}

fn type_name(o: &Bound<'_, PyAny>) -> String {
    o.get_type()
        .name()
        .map_or_else(|_| "?".into(), |n| n.to_string())
}

/// A finite float.
fn float(o: &Bound<'_, PyAny>, what: &str) -> PyResult<f64> {
    let v: f64 = o
        .extract()
        .map_err(|_| protocol(what, format!("must be a number, got {}", type_name(o))))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(protocol(what, format!("must be finite, got {v}")))
    }
}

/// `n` finite floats from any sequence or 1-D array.
fn floats(o: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = o.extract().map_err(|_| {
        protocol(
            what,
            format!("must be a sequence of {n} numbers, got {}", type_name(o)),
        )
    })?;
    if v.len() != n {
        return Err(protocol(
            what,
            format!("must have {n} elements, got {}", v.len()),
        ));
    }
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(protocol(
            &format!("{what}[{i}]"),
            format!("must be finite, got {x}"),
        ));
    }
    Ok(v)
}

fn vec3(o: &Bound<'_, PyAny>, what: &str) -> PyResult<Vector3<f64>> {
    Ok(Vector3::from_column_slice(&floats(o, 3, what)?))
}

fn vec4(o: &Bound<'_, PyAny>, what: &str) -> PyResult<Vector4<f64>> {
    Ok(Vector4::from_column_slice(&floats(o, 4, what)?))
}

fn ranges<const N: usize>(o: &Bound<'_, PyAny>, what: &str) -> PyResult<[Range; N]> {
    let items: Vec<Bound<'_, PyAny>> = o.extract().map_err(|_| {
        protocol(
            what,
            format!("must be {N} pairs [lo, hi], got {}", type_name(o)),
        )
    })?;
    if items.len() != N {
        return Err(protocol(
            what,
            format!("must have {N} pairs [lo, hi], got {}", items.len()),
        ));
    }
    let v = items
        .iter()
        .enumerate()
        .map(|(i, it)| {
            let w = format!("{what}[{i}]");
            let lh = floats(it, 2, &w)?;
            Range::try_new(lh[0], lh[1]).map_err(|e| protocol(&w, e))
        })
        .collect::<PyResult<Vec<_>>>()?;
    v.try_into()
        .map_err(|_| protocol(what, format!("must have {N} pairs [lo, hi]")))
}

/// Reads `info()`.
pub fn parse_info(d: &Bound<'_, PyAny>) -> PyResult<BodyInfo> {
    let w = "info()";
    let item = |k: &str| get_item(d, w, k);
    let at = |k: &str| format!("{w}['{k}']");
    let name: String = item("name")?
        .extract()
        .map_err(|_| protocol(&at("name"), "must be a str"))?;
    let control_dt = float(&item("control_dt")?, &at("control_dt"))?;
    if !(control_dt > 0.0 && control_dt <= 1.0) {
        return Err(protocol(
            &at("control_dt"),
            format!("must be in (0, 1] s, got {control_dt}"),
        ));
    }
    let names: Vec<String> = item("arm_names")?
        .extract()
        .map_err(|_| protocol(&at("arm_names"), "must be 4 str"))?;
    let arm_names: [String; 4] = names.try_into().map_err(|v: Vec<String>| {
        protocol(&at("arm_names"), format!("must be 4 str, got {}", v.len()))
    })?;
    let positive = |v: Vec<f64>, k: &str| -> PyResult<Vec<f64>> {
        match v.iter().position(|x| *x <= 0.0) {
            Some(i) => Err(protocol(
                &format!("{}[{i}]", at(k)),
                format!("must be > 0 rad/s, got {}", v[i]),
            )),
            None => Ok(v),
        }
    };
    let arm_max_velocity = Vector4::from_column_slice(&positive(
        floats(&item("arm_max_velocity")?, 4, &at("arm_max_velocity"))?,
        "arm_max_velocity",
    )?);
    let head_max_velocity = Vector3::from_column_slice(&positive(
        floats(&item("head_max_velocity")?, 3, &at("head_max_velocity"))?,
        "head_max_velocity",
    )?);
    let size: (u32, u32) = item("image_size")?
        .extract()
        .map_err(|_| protocol(&at("image_size"), "must be (width, height) in px"))?;
    if size.0 == 0 || size.1 == 0 {
        return Err(protocol(
            &at("image_size"),
            format!("must be positive, got {size:?}"),
        ));
    }
    let gaze_sign = vec3(&item("gaze_sign")?, &at("gaze_sign"))?;
    if let Some(i) = gaze_sign.iter().position(|s| s.abs() != 1.0) {
        return Err(protocol(
            &format!("{}[{i}]", at("gaze_sign")),
            format!("must be 1 or -1, got {}", gaze_sign[i]),
        ));
    }
    let syn: Vec<Bound<'_, PyAny>> = item("synergies")?
        .extract()
        .map_err(|_| protocol(&at("synergies"), "must be a list of dicts"))?;
    if syn.is_empty() {
        return Err(protocol(&at("synergies"), "must hold at least one posture"));
    }
    let synergies = syn
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let w = format!("{}[{i}]", at("synergies"));
            Ok(Synergy {
                q_head: vec3(&get_item(s, &w, "q_head")?, &format!("{w}['q_head']"))?,
                q_arm: vec4(&get_item(s, &w, "q_arm")?, &format!("{w}['q_arm']"))?,
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    let pts: Vec<Bound<'_, PyAny>> = item("search_points")?
        .extract()
        .map_err(|_| protocol(&at("search_points"), "must be a list of [yaw, pitch]"))?;
    let search_points = pts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let v = floats(p, 2, &format!("{}[{i}]", at("search_points")))?;
            Ok(Vector2::new(v[0], v[1]))
        })
        .collect::<PyResult<Vec<_>>>()?;
    if search_points.is_empty() {
        return Err(protocol(
            &at("search_points"),
            "must hold at least one point",
        ));
    }
    Ok(BodyInfo {
        name,
        control_dt,
        arm_names,
        arm_ranges: ranges::<4>(&item("arm_ranges")?, &at("arm_ranges"))?,
        arm_max_velocity,
        head_ranges: ranges::<3>(&item("head_ranges")?, &at("head_ranges"))?,
        head_max_velocity,
        image_size: size,
        gaze_sign,
        synergies,
        search_points,
    })
}

fn pixel(o: &Bound<'_, PyAny>, what: &str) -> PyResult<Option<Vector2<f64>>> {
    if o.is_none() {
        return Ok(None);
    }
    let v = floats(o, 2, what)?;
    Ok(Some(Vector2::new(v[0], v[1])))
}

fn stereo(d: &Bound<'_, PyAny>, what: &str) -> PyResult<StereoPoint> {
    let eye = |k: &str| -> PyResult<Option<Vector2<f64>>> {
        let d = d
            .cast::<PyDict>()
            .map_err(|_| protocol(what, format!("must be a dict, got {}", type_name(d))))?;
        match d.get_item(k)? {
            None => Ok(None),
            Some(p) => pixel(&p, &format!("{what}['{k}']")),
        }
    };
    Ok(StereoPoint {
        left: eye("left")?,
        right: eye("right")?,
    })
}

/// Reads `sense()`.
pub fn parse_observation(d: &Bound<'_, PyAny>) -> PyResult<Observation> {
    let w = "sense()";
    let at = |k: &str| format!("{w}['{k}']");
    let time = float(&get_item(d, w, "time")?, &at("time"))?;
    let dict = d.cast::<PyDict>()?;
    let encoder_time = match dict.get_item("encoder_time")? {
        Some(t) if !t.is_none() => float(&t, &at("encoder_time"))?,
        _ => time,
    };
    let vision = match dict.get_item("vision")? {
        Some(v) if !v.is_none() => {
            let vw = at("vision");
            let seq: u64 = get_item(&v, &vw, "seq")?
                .extract()
                .map_err(|_| protocol(&format!("{vw}['seq']"), "must be an int >= 0"))?;
            Some(VisionFrame {
                time: float(&get_item(&v, &vw, "time")?, &format!("{vw}['time']"))?,
                seq,
                hand: stereo(&get_item(&v, &vw, "hand")?, &format!("{vw}['hand']"))?,
                target: stereo(&get_item(&v, &vw, "target")?, &format!("{vw}['target']"))?,
            })
        }
        _ => None,
    };
    Ok(Observation {
        time,
        encoder_time,
        q_arm: vec4(&get_item(d, w, "q_arm")?, &at("q_arm"))?,
        q_head: vec3(&get_item(d, w, "q_head")?, &at("q_head"))?,
        vision,
    })
}

/// The dict a body's `perturb` receives (docs/python.md).
fn perturbation_dict<'py>(py: Python<'py>, p: &Perturbation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("kind", p.kind())?;
    match p {
        Perturbation::MarkerShift(v) => d.set_item("shift_m", [v[0], v[1], v[2]])?,
        Perturbation::VisualRotation(a) => d.set_item("angle_rad", a)?,
        Perturbation::Recalibration { seed, sigma } => {
            d.set_item("seed", seed)?;
            d.set_item("sigma_rad", sigma)?;
        }
        Perturbation::LinkLength { link, length } => {
            let name = match link {
                autoreach_robot::Link::UpperArm => "upper_arm",
                autoreach_robot::Link::Forearm => "forearm",
            };
            d.set_item("link", name)?;
            d.set_item("length_m", length)?;
        }
        Perturbation::CameraOffset { left, right } => {
            d.set_item("left_px", [left[0], left[1]])?;
            d.set_item("right_px", [right[0], right[1]])?;
        }
    }
    Ok(d)
}

/// A Python body inside the Rust runtime. Lives while the GIL is held.
pub struct PyBody<'py> {
    obj: Bound<'py, PyAny>,
    info: BodyInfo,
    is_world: bool,
    has_time: bool,
    /// The observation read by `time()` on a body without `time`, handed
    /// to the next `sense()` (valid until the next `act`).
    cached: RefCell<Option<Observation>>,
    /// The last good observation (what `sense` returns after a failure).
    last: RefCell<Option<Observation>>,
    /// The first Python exception that must end the run.
    error: RefCell<Option<PyErr>>,
    /// Ctrl-C seen: stop after the current trial.
    interrupted: Cell<bool>,
    /// Commands refused in a row.
    refused: Cell<u32>,
}

impl<'py> PyBody<'py> {
    /// Wraps `obj`, reading its `info()` once.
    pub fn new(obj: Bound<'py, PyAny>) -> PyResult<Self> {
        let mut missing = Vec::new();
        for m in ["info", "sense", "act"] {
            if !obj.hasattr(m)? {
                missing.push(format!("{m}()"));
            }
        }
        if !missing.is_empty() {
            return Err(PyTypeError::new_err(format!(
                "body must have the methods info(), sense() and act(command) (docs/python.md, The Body protocol); {} has no {}",
                type_name(&obj),
                missing.join(", ")
            )));
        }
        let info = parse_info(&obj.call_method0("info")?)?;
        let present: Vec<bool> = WORLD_METHODS
            .iter()
            .map(|m| obj.hasattr(*m))
            .collect::<PyResult<_>>()?;
        let is_world = present.iter().all(|p| *p);
        if !is_world && present.iter().any(|p| *p) {
            let missing: Vec<_> = WORLD_METHODS
                .iter()
                .zip(&present)
                .filter(|(_, p)| !**p)
                .map(|(m, _)| *m)
                .collect();
            return Err(PyTypeError::new_err(format!(
                "body has some of the simulator-only methods but not {}: a world needs all of {} (docs/python.md)",
                missing.join(", "),
                WORLD_METHODS.join(", ")
            )));
        }
        let has_time = obj.hasattr("time")?;
        Ok(Self {
            obj,
            info,
            is_world,
            has_time,
            cached: RefCell::new(None),
            last: RefCell::new(None),
            error: RefCell::new(None),
            interrupted: Cell::new(false),
            refused: Cell::new(0),
        })
    }

    /// The Python object.
    pub fn object(&self) -> &Bound<'py, PyAny> {
        &self.obj
    }

    /// Whether the body has the simulator-only methods.
    pub fn is_world(&self) -> bool {
        self.is_world
    }

    /// Whether the body has method `name`.
    pub fn has(&self, name: &str) -> bool {
        self.obj.hasattr(name).unwrap_or(false)
    }

    /// Whether Ctrl-C was pressed during the run.
    pub fn interrupted(&self) -> bool {
        self.interrupted.get()
    }

    /// The exception that ended the run, if any.
    pub fn take_error(&self) -> Option<PyErr> {
        self.error.borrow_mut().take()
    }

    /// Keeps a failure: an interrupt asks for a stop (the second one ends
    /// the run at once), anything else ends the run.
    fn fail(&self, e: PyErr) {
        let py = self.obj.py();
        if e.is_instance_of::<PyKeyboardInterrupt>(py) && !self.interrupted.get() {
            self.interrupted.set(true);
            return;
        }
        let mut slot = self.error.borrow_mut();
        if slot.is_none() {
            *slot = Some(e);
        }
    }

    /// Calls method `name`, keeping a failure; `None` then.
    fn call(
        &self,
        name: &str,
        args: impl pyo3::call::PyCallArgs<'py>,
    ) -> Option<Bound<'py, PyAny>> {
        match self.obj.call_method1(name, args) {
            Ok(v) => Some(v),
            Err(e) => {
                self.fail(e);
                None
            }
        }
    }

    /// Runs `f` on a result, keeping a protocol failure.
    fn read<T>(&self, r: PyResult<T>) -> Option<T> {
        r.map_err(|e| self.fail(e)).ok()
    }

    fn array<const N: usize>(&self, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
        debug_assert_eq!(v.len(), N);
        PyArray1::from_slice(self.obj.py(), v)
    }

    fn observe(&self) -> Observation {
        let fresh = self
            .call("sense", ())
            .and_then(|d| self.read(parse_observation(&d)));
        match fresh {
            Some(o) => {
                *self.last.borrow_mut() = Some(o);
                o
            }
            None => self.fallback(),
        }
    }

    /// What `sense` returns once the body has failed: its last reading.
    fn fallback(&self) -> Observation {
        self.last.borrow().unwrap_or(Observation {
            time: 0.0,
            encoder_time: 0.0,
            q_arm: Vector4::from_fn(|i, _| self.info.arm_ranges[i].mid()),
            q_head: Vector3::from_fn(|i, _| self.info.head_ranges[i].mid()),
            vision: None,
        })
    }
}

impl Body for PyBody<'_> {
    fn info(&self) -> BodyInfo {
        self.info.clone()
    }

    fn sense(&self) -> Observation {
        if let Some(o) = self.cached.borrow_mut().take() {
            return o;
        }
        self.observe()
    }

    fn act(&mut self, command: &Command) -> Result<(), BodyError> {
        self.cached.borrow_mut().take();
        // Ctrl-C while Rust runs is only seen when asked for
        if let Err(e) = self.obj.py().check_signals() {
            self.fail(e);
        }
        let py = self.obj.py();
        let d = PyDict::new(py);
        let sent = d
            .set_item("qdot_arm", self.array::<4>(command.qdot_arm.as_slice()))
            .and_then(|_| d.set_item("qdot_head", self.array::<3>(command.qdot_head.as_slice())));
        if let Err(e) = sent {
            self.fail(e);
            return Err(BodyError::Driver("building the command".into()));
        }
        match self.obj.call_method1("act", (d,)) {
            Ok(_) => {
                self.refused.set(0);
                Ok(())
            }
            // a refused command holds the body and the run goes on, as for
            // the simulator's refusals; but a body that refuses everything
            // would never advance its clock
            Err(e) if e.is_instance_of::<PyValueError>(py) => {
                let n = self.refused.get() + 1;
                self.refused.set(n);
                let msg = e.to_string();
                if n >= MAX_REFUSALS {
                    self.fail(e);
                }
                Err(BodyError::Driver(msg))
            }
            Err(e) => {
                let msg = e.to_string();
                self.fail(e);
                Err(BodyError::Driver(msg))
            }
        }
    }

    fn time(&self) -> f64 {
        if self.has_time {
            if let Some(t) = self
                .call("time", ())
                .and_then(|t| self.read(float(&t, "time()")))
            {
                return t;
            }
            return self.fallback().time;
        }
        let o = self.observe();
        *self.cached.borrow_mut() = Some(o);
        o.time
    }

    fn world(&self) -> Option<&dyn World> {
        self.is_world.then_some(self as &dyn World)
    }

    fn world_mut(&mut self) -> Option<&mut dyn World> {
        if self.is_world {
            Some(self as &mut dyn World)
        } else {
            None
        }
    }

    fn fault(&self) -> Option<String> {
        self.error.borrow().as_ref().map(|e| e.to_string())
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        if !self.has("save_state") {
            return None;
        }
        let b = self.call("save_state", ())?;
        match b.cast::<PyBytes>() {
            Ok(b) => Some(b.as_bytes().to_vec()),
            Err(_) => {
                self.fail(protocol(
                    "save_state()",
                    format!("must return bytes, got {}", type_name(&b)),
                ));
                None
            }
        }
    }

    fn load_state(&mut self, state: &[u8]) -> Result<(), BodyError> {
        if !self.has("load_state") {
            return Err(BodyError::State(
                "the checkpoint holds a body state but the body has no load_state()".into(),
            ));
        }
        let py = self.obj.py();
        self.obj
            .call_method1("load_state", (PyBytes::new(py, state),))
            .map(|_| ())
            .map_err(|e| BodyError::State(e.to_string()))
    }
}

impl World for PyBody<'_> {
    fn target_region(&self, region: TargetRegion) -> (Vector3<f64>, Vector3<f64>) {
        let name = match region {
            TargetRegion::Reaching => "reaching",
            TargetRegion::ReachableSpace => "reachable_space",
        };
        let w = format!("target_region('{name}')");
        let parsed = self.call("target_region", (name,)).and_then(|r| {
            self.read((|| {
                let (lo, hi): (Bound<'_, PyAny>, Bound<'_, PyAny>) = r
                    .extract()
                    .map_err(|_| protocol(&w, "must return (lo, hi)"))?;
                let (lo, hi) = (
                    vec3(&lo, &format!("{w}[0]"))?,
                    vec3(&hi, &format!("{w}[1]"))?,
                );
                if let Some(i) = (0..3).find(|&i| lo[i] > hi[i]) {
                    return Err(protocol(
                        &w,
                        format!("must have lo <= hi, got {} > {} at {i}", lo[i], hi[i]),
                    ));
                }
                Ok((lo, hi))
            })())
        });
        // after a failure the run stops at this tick; any box will do
        parsed.unwrap_or_else(|| (Vector3::zeros(), Vector3::zeros()))
    }

    fn reachable(&self, q_head: &Vector3<f64>) -> bool {
        self.call("reachable", (self.array::<3>(q_head.as_slice()),))
            .and_then(|r| self.read(r.is_truthy()))
            .unwrap_or(false)
    }

    fn in_clear_view(&self, q_head: &Vector3<f64>) -> bool {
        if !self.has("in_clear_view") {
            return true;
        }
        self.call("in_clear_view", (self.array::<3>(q_head.as_slice()),))
            .and_then(|r| self.read(r.is_truthy()))
            .unwrap_or(false)
    }

    fn place_target(&mut self, q_head: &Vector3<f64>) -> bool {
        self.call("place_target", (self.array::<3>(q_head.as_slice()),))
            .and_then(|r| self.read(r.is_truthy()))
            .unwrap_or(false)
    }

    fn visual_error_at(&self, q_head: &Vector3<f64>, q_arm: &Vector4<f64>) -> Option<f64> {
        let r = self.call(
            "visual_error_at",
            (
                self.array::<3>(q_head.as_slice()),
                self.array::<4>(q_arm.as_slice()),
            ),
        )?;
        if r.is_none() {
            return None;
        }
        self.read(float(&r, "visual_error_at()"))
    }

    fn perturb(&mut self, p: &Perturbation) -> Result<(), PerturbationError> {
        let refuse = |value: String| PerturbationError {
            field: p.kind(),
            requirement: "accepted by the body",
            value,
        };
        if !self.has("perturb") {
            return Err(refuse("a body without a perturb() method".into()));
        }
        let py = self.obj.py();
        let d = perturbation_dict(py, p).map_err(|e| refuse(e.to_string()))?;
        self.obj
            .call_method1("perturb", (d,))
            .map(|_| ())
            .map_err(|e| refuse(e.to_string()))
    }
}
