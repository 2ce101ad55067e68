//! The evaluation harness of `autoreach bench learners`: a learner trained
//! on a stream of samples (one pass in order, or epochs shuffled afresh),
//! scored by nMSE on a test set or prequentially on the stream itself, with
//! the CPU time per update and per predict; the input scales of a user's
//! data and the merge of a user's parameter file over a learner's defaults.
//!
//! Scoring: nMSE = MSE / population variance of the scored targets, per
//! output; a null prediction (`None`) counts as 0, as the reference LWPR
//! library returns 0 there. A run with a test set is trained on its whole
//! stream, then scored on the test set; a prequential run (empty test set)
//! is scored on its own stream, each sample predicted before it is learned,
//! all of it or only the last `window` samples.
//!
//! Timings are thread CPU time (`CLOCK_THREAD_CPUTIME_ID`, so other processes
//! on the machine do not count) per call: read around the whole update loop
//! and the whole predict loop, divided by the number of calls. In a
//! prequential run predict and update alternate, so each call is timed alone
//! and the measured cost of one clock read is subtracted per call.

use std::path::{Path, PathBuf};

use serde::Serialize;
use thiserror::Error;

use crate::csv_data::{self, CsvData, CsvError};
use crate::workloads::{Sample, SplitMix64, Workload};
use crate::{Issgpr, IssgprParams, LearnError, Learner, LearnerKind, OnlineRegressor, Params};

/// The largest number of updates a run may make: 2^53, so that counts and
/// per-call times stay exact in a double (and in JSON).
pub const MAX_UPDATES: u64 = 1 << 53;

/// Why a benchmark run cannot be made.
#[derive(Debug, Error)]
pub enum BenchError {
    /// The training stream is empty.
    #[error("no training samples")]
    NoSamples,
    /// Zero passes over the training data.
    #[error("the number of epochs must be at least 1")]
    ZeroEpochs,
    /// More than [`MAX_UPDATES`] updates.
    #[error(
        "{epochs} epochs x {rows} rows is more than {MAX_UPDATES} updates (2^53, the most \
         whose count and per-call time stay exact); use at most {max_epochs} epochs"
    )]
    TooManyUpdates {
        /// Passes asked for.
        epochs: u64,
        /// Rows of the training data.
        rows: u64,
        /// The most passes over these rows within [`MAX_UPDATES`].
        max_epochs: u64,
    },
    /// The parameters do not build the learner.
    #[error("invalid {learner} parameters")]
    InvalidParams {
        /// The learner, upper case (`RFWR`).
        learner: String,
        /// What is wrong with them.
        source: LearnError,
    },
    /// A predict on the training stream failed.
    #[error("predict on training sample {sample}")]
    PredictTraining {
        /// 1-based position in the stream.
        sample: u64,
        /// The learner's error.
        source: LearnError,
    },
    /// An update failed.
    #[error("update on training sample {sample}")]
    Update {
        /// 1-based position in the stream.
        sample: u64,
        /// The learner's error.
        source: LearnError,
    },
    /// A predict on the test set failed.
    #[error("predict on test sample {sample}")]
    PredictTest {
        /// 1-based position in the test set.
        sample: usize,
        /// The learner's error.
        source: LearnError,
    },
    /// Repeated runs of the same setup learned different models.
    #[error("a repeated run learned a different model: the learner is not deterministic")]
    NotDeterministic,
    /// A data file cannot be opened.
    #[error("cannot open {}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// A data file is not usable CSV data.
    #[error("{}: {error}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        error: CsvError,
    },
    /// A test file's columns differ from the training file's.
    #[error("{}: has {n_cols} columns, but {} has {other_cols}", path.display(), other.display())]
    ColumnMismatch {
        /// The test file.
        path: PathBuf,
        /// Its column count.
        n_cols: usize,
        /// The training file.
        other: PathBuf,
        /// Its column count.
        other_cols: usize,
    },
    /// A parameter file cannot be read.
    #[error("cannot read params file {}", path.display())]
    ReadParams {
        /// The file.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// A parameter file is not TOML.
    #[error("params file {}: not valid TOML", path.display())]
    ParamsToml {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        source: Box<toml::de::Error>,
    },
    /// A parameter file's keys do not merge onto the defaults.
    #[error("params file {}", path.display())]
    Params {
        /// The file.
        path: PathBuf,
        /// Which key and why.
        source: ParamsError,
    },
}

/// Why a table of parameter overrides cannot be merged onto the defaults
/// ([`merge_params`]).
#[derive(Debug, Error)]
pub enum ParamsError {
    /// The defaults do not serialize (a non-finite default).
    #[error("cannot serialize the default parameters")]
    Serialize(#[source] toml::ser::Error),
    /// `n_in` or `n_out`, which come from the data.
    #[error("`{key}` cannot be set: it comes from the data (--inputs and the CSV columns)")]
    FromData {
        /// The key.
        key: String,
    },
    /// A key that is no field of [`Params`].
    #[error("unknown parameter `{key}` (known: {known})")]
    Unknown {
        /// The key.
        key: String,
        /// The keys that may be set, comma separated.
        known: String,
    },
    /// A value of the wrong type or shape for its key.
    #[error("parameter `{key}` = {value}: {reason}")]
    BadValue {
        /// The key.
        key: String,
        /// The value, as TOML.
        value: String,
        /// The deserializer's message.
        reason: String,
    },
    /// The merged table does not deserialize.
    #[error("cannot build the parameters")]
    Build(#[source] Box<toml::de::Error>),
}

/// Result of the harness.
pub type Result<T> = std::result::Result<T, BenchError>;

/// What one run measured.
#[derive(Debug, Clone, Serialize)]
pub struct Measured {
    /// Per-output nMSE.
    pub nmse_outputs: Vec<f64>,
    /// Receptive fields (ISSGPR: its features) at the end of training.
    pub n_rfs: usize,
    /// Thread CPU microseconds per update call.
    pub update_us: f64,
    /// Thread CPU microseconds per predict call.
    pub predict_us: f64,
    /// rf_bytes() / n_rfs.
    pub bytes_per_rf: usize,
    /// Updates made.
    pub n_updates: u64,
    /// Predictions scored.
    pub n_predictions: usize,
    /// Scored predictions that were null (no field active enough; scored as 0).
    pub null_predictions: usize,
    /// Scored on the training stream, each sample predicted before it is
    /// learned.
    pub prequential: bool,
    /// Prequential custom mode: the number of last samples scored.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub window: Option<usize>,
}

impl Measured {
    /// Mean over outputs of the per-output nMSE.
    pub fn nmse(&self) -> f64 {
        let n = self.nmse_outputs.len().max(1) as f64;
        self.nmse_outputs.iter().sum::<f64>() / n
    }
}

/// The training samples in order, or shuffled afresh every epoch, produced
/// one at a time (never materialised: any number of epochs takes the memory
/// of one permutation).
#[derive(Debug, Clone, Copy)]
pub struct Stream<'a> {
    samples: &'a [Sample],
    epochs: u64,
    shuffle_seed: Option<u64>,
}

impl<'a> Stream<'a> {
    /// One pass over `samples` in order.
    pub fn in_order(samples: &'a [Sample]) -> Self {
        Self {
            samples,
            epochs: 1,
            shuffle_seed: None,
        }
    }

    /// `epochs` passes over `samples`, each shuffled afresh with
    /// `shuffle_seed` (splitmix64, Fisher-Yates) or in order without one.
    /// At least one epoch, at most [`MAX_UPDATES`] samples in all.
    pub fn new(samples: &'a [Sample], epochs: u64, shuffle_seed: Option<u64>) -> Result<Self> {
        if epochs == 0 {
            return Err(BenchError::ZeroEpochs);
        }
        let rows = samples.len() as u64;
        if epochs.checked_mul(rows).is_none_or(|n| n > MAX_UPDATES) {
            return Err(BenchError::TooManyUpdates {
                epochs,
                rows,
                max_epochs: MAX_UPDATES.checked_div(rows).unwrap_or(MAX_UPDATES),
            });
        }
        Ok(Self {
            samples,
            epochs,
            shuffle_seed,
        })
    }

    /// Total number of samples: epochs x rows, at most [`MAX_UPDATES`] (the
    /// constructors ensure it).
    pub fn len(&self) -> u64 {
        self.epochs * self.samples.len() as u64
    }

    /// True when the stream has no sample.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Calls `f` with each sample's index in the stream and the sample.
    fn for_each(&self, mut f: impl FnMut(u64, &'a Sample) -> Result<()>) -> Result<()> {
        let mut rng = self.shuffle_seed.map(SplitMix64::new);
        let mut idx: Vec<usize> = (0..self.samples.len()).collect();
        let mut i = 0;
        for _ in 0..self.epochs {
            if let Some(rng) = rng.as_mut() {
                // Each epoch shuffles the file order afresh.
                idx.iter_mut().enumerate().for_each(|(k, v)| *v = k);
                rng.shuffle(&mut idx);
            }
            for &k in &idx {
                f(i, &self.samples[k])?;
                i += 1;
            }
        }
        Ok(())
    }
}

/// The number of samples a prequential run scores for a requested `window`
/// over a stream of `len` samples: the whole stream if it is shorter.
pub fn prequential_window(window: u64, len: usize) -> usize {
    usize::try_from(window).unwrap_or(usize::MAX).min(len)
}

/// Thread CPU time in microseconds.
fn thread_cpu_us() -> f64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    t.tv_sec as f64 * 1e6 + t.tv_nsec as f64 * 1e-3
}

/// CPU time one [`thread_cpu_us`] call adds to an interval it bounds: the
/// median over batches of back-to-back reads.
fn clock_read_cost_us() -> f64 {
    const READS: usize = 2000;
    let batches = (0..7)
        .map(|_| {
            let t0 = thread_cpu_us();
            let mut t = t0;
            for _ in 0..READS {
                t = std::hint::black_box(thread_cpu_us());
            }
            (t - t0) / READS as f64
        })
        .collect();
    median(batches)
}

/// The median (NaN for no values; the mean of the middle two for an even
/// count).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// A built-in workload, `kind` with the workload's parameters: [`measure_fastest`]
/// over one pass of its stream, scored on its test set (prequentially
/// without one). `issgpr_features` is ISSGPR's number of random frequencies.
pub fn measure_workload(
    wl: &Workload,
    kind: LearnerKind,
    issgpr_features: usize,
    repeat: u32,
) -> Result<Measured> {
    let first = wl.train.first().ok_or(BenchError::NoSamples)?;
    let params = (wl.tune)(kind, kind.default_params(first.0.len(), first.1.len()));
    let stream = Stream::in_order(&wl.train);
    measure_fastest(
        repeat,
        kind,
        issgpr_features,
        &params,
        &stream,
        &wl.test,
        None,
    )
}

/// One timed update of training sample `i` (0-based); the prediction it
/// returns goes to `before`, a buffer of the bench's own.
fn learn(model: &mut Learner, i: u64, (x, y): &Sample, before: &mut [f64]) -> Result<()> {
    model
        .update_into_slice(x, y, before)
        .map(|_| ())
        .map_err(|source| BenchError::Update {
            sample: i + 1,
            source,
        })
}

/// [`measure`] `repeat` times: the fastest update and predict times, and a
/// check that every run learned the same model (same nMSE and field count).
pub fn measure_fastest(
    repeat: u32,
    kind: LearnerKind,
    issgpr_features: usize,
    params: &Params,
    stream: &Stream<'_>,
    test: &[Sample],
    window: Option<usize>,
) -> Result<Measured> {
    let mut best = measure(kind, issgpr_features, params, stream, test, window)?;
    for _ in 1..repeat {
        let m = measure(kind, issgpr_features, params, stream, test, window)?;
        if m.nmse_outputs != best.nmse_outputs || m.n_rfs != best.n_rfs {
            return Err(BenchError::NotDeterministic);
        }
        best.update_us = best.update_us.min(m.update_us);
        best.predict_us = best.predict_us.min(m.predict_us);
    }
    Ok(best)
}

/// Trains a fresh `kind` model on `stream` and scores it on `test`, or
/// prequentially on `stream` itself when `test` is empty: all of it, or
/// only the last `window` samples. ISSGPR gets `issgpr_features` random
/// frequencies.
pub fn measure(
    kind: LearnerKind,
    issgpr_features: usize,
    params: &Params,
    stream: &Stream<'_>,
    test: &[Sample],
    window: Option<usize>,
) -> Result<Measured> {
    if stream.is_empty() {
        return Err(BenchError::NoSamples);
    }
    let invalid = |source| BenchError::InvalidParams {
        learner: kind.name().to_uppercase(),
        source,
    };
    let mut model = match kind {
        LearnerKind::Issgpr => Learner::Issgpr(
            Issgpr::new(IssgprParams {
                n_features: issgpr_features,
                ..IssgprParams::from_params(params).map_err(invalid)?
            })
            .map_err(invalid)?,
        ),
        _ => Learner::new(kind, params.clone()).map_err(invalid)?,
    };
    // The prediction an update returns is not used; a buffer of its own
    // keeps the allocation of a returned vector out of the timing (the
    // reference writes it into the caller's array too).
    let mut before = vec![0.0; model.n_out()];
    let (preds, targets, update_total, predict_total): (Vec<_>, Vec<&[f64]>, f64, f64) =
        if test.is_empty() {
            // Predict, then update. The calls alternate, so each one is
            // timed on its own and the cost of a clock read (a system call,
            // about 0.3 us here) is subtracted from every interval.
            let read_cost = clock_read_cost_us();
            let mut preds = Vec::with_capacity(stream.samples.len());
            let mut targets = Vec::with_capacity(stream.samples.len());
            let (mut update_total, mut predict_total) = (0.0, 0.0);
            stream.for_each(|i, sample| {
                let (x, y) = sample;
                let t0 = thread_cpu_us();
                let p = model
                    .predict(x)
                    .map_err(|source| BenchError::PredictTraining {
                        sample: i + 1,
                        source,
                    })?;
                let t1 = thread_cpu_us();
                learn(&mut model, i, sample, &mut before)?;
                let t2 = thread_cpu_us();
                predict_total += t1 - t0 - read_cost;
                update_total += t2 - t1 - read_cost;
                preds.push(p);
                targets.push(y.as_slice());
                Ok(())
            })?;
            if let Some(w) = window {
                let start = preds.len().saturating_sub(w);
                preds.drain(..start);
                targets.drain(..start);
            }
            (
                preds,
                targets,
                update_total.max(0.0),
                predict_total.max(0.0),
            )
        } else {
            let t0 = thread_cpu_us();
            stream.for_each(|i, sample| learn(&mut model, i, sample, &mut before))?;
            let update_total = thread_cpu_us() - t0;
            let mut preds = Vec::with_capacity(test.len());
            let t1 = thread_cpu_us();
            for (i, (x, _)) in test.iter().enumerate() {
                preds.push(model.predict(x).map_err(|source| BenchError::PredictTest {
                    sample: i + 1,
                    source,
                })?);
            }
            let predict_total = thread_cpu_us() - t1;
            let targets = test.iter().map(|s| s.1.as_slice()).collect();
            (preds, targets, update_total, predict_total)
        };
    let n_rfs = model.n_receptive_fields();
    let null_predictions = preds.iter().filter(|p| p.is_none()).count();
    Ok(Measured {
        nmse_outputs: nmse(&preds, &targets, model.n_out()),
        n_rfs,
        update_us: update_total / stream.len() as f64,
        predict_us: predict_total / preds.len().max(1) as f64,
        bytes_per_rf: model.rf_bytes().checked_div(n_rfs).unwrap_or(0),
        n_updates: stream.len(),
        n_predictions: preds.len(),
        null_predictions,
        prequential: test.is_empty(),
        window,
    })
}

/// Per-output MSE / population variance of the targets; `None` predicts 0.
/// A constant target gives NaN (JSON null); so does an empty target set.
pub fn nmse(preds: &[Option<Vec<f64>>], targets: &[&[f64]], n_out: usize) -> Vec<f64> {
    let n = targets.len() as f64;
    (0..n_out)
        .map(|k| {
            let mean = targets.iter().map(|t| t[k]).sum::<f64>() / n;
            let var = targets.iter().map(|t| (t[k] - mean).powi(2)).sum::<f64>() / n;
            let mse = preds
                .iter()
                .zip(targets)
                .map(|(p, t)| (p.as_ref().map_or(0.0, |p| p[k]) - t[k]).powi(2))
                .sum::<f64>()
                / n;
            if var > 0.0 {
                mse / var
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// The default input scales of a user's data: each input column's
/// population standard deviation times sqrt(3 n_in / 2) (1 for a constant
/// column). The references' default init_d (25) is set for 2-D inputs
/// uniform on [-1, 1] with norm_in 1 (s.d. 1 / sqrt(3)), where the expected
/// kernel distance q between two samples is 2 n_in d s.d.^2 / norm_in^2 =
/// 4 d / 3; this scale gives that same q for any dimension and unit, so a
/// field covers as much of the data in 10-D as in 2-D.
pub fn data_norm_in(samples: &[Sample], n_in: usize) -> Vec<f64> {
    let n = samples.len().max(1) as f64;
    let scale = (1.5 * n_in as f64).sqrt();
    (0..n_in)
        .map(|i| {
            let mean = samples.iter().map(|s| s.0[i]).sum::<f64>() / n;
            let var = samples.iter().map(|s| (s.0[i] - mean).powi(2)).sum::<f64>() / n;
            let sd = var.sqrt();
            if sd > 0.0 && sd.is_finite() {
                sd * scale
            } else {
                1.0
            }
        })
        .collect()
}

/// Reads a CSV data file with a header row ([`csv_data::read_csv`]); the
/// first `n_in` columns are inputs, the rest outputs. `same_as` = (other
/// file, its column count) that this file must match.
pub fn read_csv_file(path: &Path, n_in: usize, same_as: Option<(&Path, usize)>) -> Result<CsvData> {
    let file = std::fs::File::open(path).map_err(|source| BenchError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    let data = csv_data::read_csv(std::io::BufReader::new(file), n_in).map_err(|error| {
        BenchError::Csv {
            path: path.to_path_buf(),
            error,
        }
    })?;
    if let Some((other, other_cols)) = same_as {
        if other_cols != data.n_cols() {
            return Err(BenchError::ColumnMismatch {
                path: path.to_path_buf(),
                n_cols: data.n_cols(),
                other: other.to_path_buf(),
                other_cols,
            });
        }
    }
    Ok(data)
}

/// Reads a TOML parameter file and merges its keys onto `defaults`
/// ([`merge_params`]).
pub fn load_params(path: &Path, defaults: Params) -> Result<Params> {
    let text = std::fs::read_to_string(path).map_err(|source| BenchError::ReadParams {
        path: path.to_path_buf(),
        source,
    })?;
    let overrides: toml::Table = text.parse().map_err(|e| BenchError::ParamsToml {
        path: path.to_path_buf(),
        source: Box::new(e),
    })?;
    merge_params(defaults, overrides).map_err(|source| BenchError::Params {
        path: path.to_path_buf(),
        source,
    })
}

/// Overrides fields of `defaults` with the keys of `overrides`. Unknown keys,
/// `n_in`/`n_out` (they come from the data) and values of the wrong type are
/// errors naming the key. A number given for `init_d`, `norm_in` or
/// `norm_out` fills the whole vector.
pub fn merge_params(
    defaults: Params,
    overrides: toml::Table,
) -> std::result::Result<Params, ParamsError> {
    let (n_in, n_out) = (defaults.n_in, defaults.n_out);
    let base = toml::Table::try_from(&defaults).map_err(ParamsError::Serialize)?;
    // An unset Option (max_rfs = None) is absent from the serialized table.
    let mut known: Vec<String> = base.keys().cloned().collect();
    if !known.iter().any(|k| k == "max_rfs") {
        known.push("max_rfs".into());
    }
    let mut merged = base.clone();
    for (key, value) in overrides {
        if key == "n_in" || key == "n_out" {
            return Err(ParamsError::FromData { key });
        }
        if !known.contains(&key) {
            let known = known
                .iter()
                .filter(|k| *k != "n_in" && *k != "n_out")
                .cloned()
                .collect::<Vec<_>>()
                .join(", ");
            return Err(ParamsError::Unknown { key, known });
        }
        let len = match key.as_str() {
            "init_d" | "norm_in" => Some(n_in),
            "norm_out" => Some(n_out),
            _ => None,
        };
        let value = match (len, &value) {
            (Some(n), toml::Value::Integer(_) | toml::Value::Float(_)) => {
                toml::Value::Array(vec![value; n])
            }
            _ => value,
        };
        // Deserialize with this key alone changed, so a type error names it.
        let mut single = base.clone();
        single.insert(key.clone(), value.clone());
        if let Err(e) = single.try_into::<Params>() {
            return Err(ParamsError::BadValue {
                key,
                value: value.to_string(),
                reason: e.to_string(),
            });
        }
        merged.insert(key, value);
    }
    merged
        .try_into::<Params>()
        .map_err(|e| ParamsError::Build(Box::new(e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_merge_overrides_and_names_bad_keys() {
        let d = Params::rfwr(3, 2);
        let t: toml::Table = "w_gen = 0.3\ninit_d = 10\nmetric = \"full\"\nmax_rfs = 50"
            .parse()
            .expect("toml");
        let p = merge_params(d.clone(), t).expect("merge");
        assert_eq!(p.w_gen, 0.3);
        assert_eq!(p.init_d, vec![10.0; 3]);
        assert_eq!(p.max_rfs, Some(50));
        assert_eq!(p.n_in, 3);
        let t: toml::Table = "w_gne = 0.3".parse().expect("toml");
        let e = merge_params(d.clone(), t).expect_err("unknown key");
        assert!(e.to_string().contains("w_gne"), "{e}");
        let t: toml::Table = "w_gen = \"big\"".parse().expect("toml");
        let e = merge_params(d.clone(), t).expect_err("bad type");
        assert!(e.to_string().contains("w_gen"), "{e}");
        let t: toml::Table = "n_in = 4".parse().expect("toml");
        assert!(merge_params(d, t).is_err());
    }

    #[test]
    fn nmse_counts_null_as_zero() {
        let t1 = [1.0];
        let t2 = [3.0];
        let targets: Vec<&[f64]> = vec![&t1, &t2];
        // var = 1; predictions 0 and 3 -> mse = 0.5.
        let preds = vec![None, Some(vec![3.0])];
        assert_eq!(nmse(&preds, &targets, 1), vec![0.5]);
    }

    #[test]
    fn a_stream_too_long_to_count_is_refused_without_allocating_it() {
        let samples = vec![(vec![0.0], vec![1.0]); 3];
        let e = Stream::new(&samples, u64::MAX / 2, None).expect_err("overflows");
        assert!(
            matches!(e, BenchError::TooManyUpdates { max_epochs, .. } if max_epochs == MAX_UPDATES / 3),
            "{e}"
        );
        assert!(matches!(
            Stream::new(&samples, 0, None),
            Err(BenchError::ZeroEpochs)
        ));
        let s = Stream::new(&samples, 4, Some(1)).expect("fits");
        assert_eq!(s.len(), 12);
        assert!(matches!(
            measure(
                LearnerKind::Rfwr,
                1,
                &Params::rfwr(1, 1),
                &Stream::in_order(&[]),
                &[],
                None
            ),
            Err(BenchError::NoSamples)
        ));
    }

    #[test]
    fn shuffled_epochs_visit_every_sample_once_per_epoch() {
        let samples: Vec<Sample> = (0..5).map(|i| (vec![i as f64], vec![0.0])).collect();
        let s = Stream::new(&samples, 3, Some(7)).expect("fits");
        let mut seen = Vec::new();
        s.for_each(|i, x| {
            assert_eq!(i as usize, seen.len());
            seen.push(x.0[0]);
            Ok(())
        })
        .expect("no error");
        for epoch in seen.chunks(5) {
            let mut e = epoch.to_vec();
            e.sort_by(f64::total_cmp);
            assert_eq!(e, vec![0.0, 1.0, 2.0, 3.0, 4.0]);
        }
        assert_ne!(seen[..5], seen[5..10], "each epoch is shuffled afresh");
    }
}
