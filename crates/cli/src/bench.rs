//! `autoreach bench learners`: accuracy, speed and memory of the online
//! learners on the exact workloads of docs/learners.md, section Benchmark
//! workloads (`cross2d_m`, `cross2d_c`, and the prequential 10-input robot
//! stream `robot10x4`), or on a user's CSV data (custom mode).
//!
//! Scoring: nMSE = MSE / population variance of the scored targets, per
//! output, averaged over outputs; a null prediction (`None`) counts as 0, as
//! the reference LWPR library returns 0 there. A workload with a test set is
//! trained on its whole stream, then scored on the test set; a prequential
//! workload (empty test set) is scored on its own stream, each sample
//! predicted before it is learned; in custom mode `--prequential` does that
//! for a user's file, scoring only the last `--window` samples.
//!
//! Timings are thread CPU time (`CLOCK_THREAD_CPUTIME_ID`, so other processes
//! on the machine do not count) per call: read around the whole update loop
//! and the whole predict loop, divided by the number of calls. In a
//! prequential run predict and update alternate, so each call is timed alone
//! and the measured cost of one clock read is subtracted per call.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use autoreach_learn::csv_data;
use autoreach_learn::workloads::{self, Sample, SplitMix64, Workload};
use autoreach_learn::{Issgpr, IssgprParams, Learner, LearnerKind, OnlineRegressor, Params};
use clap::{Args, Subcommand, ValueEnum};
use serde::Serialize;

/// What `autoreach bench` measures.
#[derive(Debug, Subcommand)]
pub enum BenchTarget {
    /// Online learners (RFWR, LWPR, ISSGPR): nMSE, receptive fields, CPU time per
    /// update and per predict, bytes per receptive field.
    Learners(LearnersArgs),
}

/// Arguments of `autoreach bench learners`.
#[derive(Debug, Args)]
pub struct LearnersArgs {
    /// Built-in workload (docs/learners.md, section Benchmark workloads).
    #[arg(long, value_enum, default_value_t = WorkloadChoice::All, conflicts_with = "train")]
    workload: WorkloadChoice,
    /// Learner to run.
    #[arg(long, value_enum, default_value_t = LearnerChoice::All)]
    learner: LearnerChoice,
    /// Workload seeds: `a..b` (inclusive) or a single number.
    #[arg(long, default_value = "1..5", value_parser = parse_seeds, conflicts_with = "train")]
    seeds: Seeds,
    /// One JSON object per line per (workload, learner, seed) instead of a table.
    #[arg(long)]
    json: bool,
    /// Run each (workload, learner, seed) this many times and report the
    /// fastest update and predict times (the runs learn identically; a busy
    /// machine only slows some of them), 1 to 100.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=100))]
    repeat: u32,
    /// Custom mode: training data, CSV with a header row; the first
    /// `--inputs` columns are inputs, the rest outputs. Needs `--test` or
    /// `--prequential`.
    #[arg(long, value_name = "FILE.csv", requires = "inputs")]
    train: Option<PathBuf>,
    /// Custom mode: test data, same columns as `--train`.
    #[arg(long, value_name = "FILE.csv", requires = "train")]
    test: Option<PathBuf>,
    /// Custom mode: one pass over `--train`, each sample predicted before it
    /// is learned; the score is the online nMSE over the last `--window`
    /// samples (the measure of the LWPR papers for robot data).
    #[arg(long, requires = "train", conflicts_with_all = ["test", "epochs", "shuffle_seed"])]
    prequential: bool,
    /// Prequential mode: the number of last samples scored, >= 1 (the whole
    /// stream if it is shorter) [default: 1000].
    #[arg(long, value_name = "N", requires = "prequential",
          value_parser = clap::value_parser!(u64).range(1..))]
    window: Option<u64>,
    /// Custom mode: number of input columns.
    #[arg(long, value_name = "N", requires = "train")]
    inputs: Option<usize>,
    /// Custom mode: passes over the training data, 1 to 2^53 / rows (the
    /// total number of updates stays exact in a double) [default: 1].
    #[arg(long, value_name = "E", requires = "train")]
    epochs: Option<u64>,
    /// Custom mode: shuffle the training data afresh every epoch with this
    /// seed (splitmix64, Fisher-Yates); default: file order.
    #[arg(long, value_name = "S", requires = "train")]
    shuffle_seed: Option<u64>,
    /// Custom mode: TOML file whose keys override the learner's default
    /// parameters (`n_in`, `n_out` come from the data). Without a
    /// `norm_in` key, norm_in comes from the training data: each input
    /// column's standard deviation times sqrt(3 n_in / 2), so that the
    /// default init_d (25) spans the data as it spans the references' 2-D
    /// examples on [-1, 1] in any dimension and unit (docs/learners.md,
    /// section Scoring; the JSON output gives `norm_in` and
    /// `norm_in_from`).
    #[arg(long, value_name = "FILE.toml", requires = "train")]
    params: Option<PathBuf>,
    /// ISSGPR's number of random frequencies D (its update costs O(D^2)),
    /// 1 to 4096.
    #[arg(long, value_name = "D", default_value_t = 200,
          value_parser = clap::value_parser!(u32).range(1..=4096))]
    features: u32,
}

/// `--workload` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum WorkloadChoice {
    /// 500 noisy points, 20 shuffled epochs, full metric, meta learning.
    #[value(name = "cross2d_m")]
    Cross2dM,
    /// 20,000 fresh noisy samples, diagonal metric.
    #[value(name = "cross2d_c")]
    Cross2dC,
    /// 15,000-sample 10-input/4-output robot-like stream, prequential.
    #[value(name = "robot10x4")]
    Robot10x4,
    /// All three.
    All,
}

impl WorkloadChoice {
    /// The workload generators selected, in report order.
    fn generators(self) -> Vec<fn(u64) -> Workload> {
        match self {
            Self::Cross2dM => vec![workloads::cross2d_m],
            Self::Cross2dC => vec![workloads::cross2d_c],
            Self::Robot10x4 => vec![workloads::robot_stream],
            Self::All => vec![
                workloads::cross2d_m,
                workloads::cross2d_c,
                workloads::robot_stream,
            ],
        }
    }
}

/// `--learner` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LearnerChoice {
    /// Receptive Field Weighted Regression.
    Rfwr,
    /// Locally Weighted Projection Regression.
    Lwpr,
    /// Incremental Sparse Spectrum Gaussian Process Regression.
    Issgpr,
    /// Every learner.
    All,
}

impl LearnerChoice {
    fn kinds(self) -> Vec<LearnerKind> {
        match self {
            Self::Rfwr => vec![LearnerKind::Rfwr],
            Self::Lwpr => vec![LearnerKind::Lwpr],
            Self::Issgpr => vec![LearnerKind::Issgpr],
            Self::All => LearnerKind::ALL.to_vec(),
        }
    }
}

/// An inclusive range of seeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Seeds {
    first: u64,
    last: u64,
}

fn parse_seeds(s: &str) -> std::result::Result<Seeds, String> {
    let num = |t: &str| {
        t.trim()
            .parse::<u64>()
            .map_err(|_| format!("`{t}` is not a seed (a non-negative integer)"))
    };
    let seeds = match s.split_once("..") {
        Some((a, b)) => Seeds {
            first: num(a)?,
            // Accept Rust's `a..=b` spelling too.
            last: num(b.strip_prefix('=').unwrap_or(b))?,
        },
        None => {
            let n = num(s)?;
            Seeds { first: n, last: n }
        }
    };
    if seeds.first > seeds.last {
        return Err(format!("empty seed range {s} (use a..b with a <= b)"));
    }
    Ok(seeds)
}

/// One JSON line: a (workload, learner, seed) run.
#[derive(Debug, Clone, Serialize)]
struct Record {
    workload: String,
    learner: &'static str,
    /// Workload seed; in custom mode the shuffle seed, null without one.
    seed: Option<u64>,
    /// Mean over outputs of the per-output nMSE.
    nmse: f64,
    /// Custom mode: the input scales used.
    #[serde(skip_serializing_if = "Option::is_none")]
    norm_in: Option<Vec<f64>>,
    /// Custom mode: where `norm_in` came from, `data` (the training
    /// columns' spread, [`data_norm_in`]) or `params` (the --params file).
    #[serde(skip_serializing_if = "Option::is_none")]
    norm_in_from: Option<&'static str>,
    #[serde(flatten)]
    measured: Measured,
}

/// Runs `autoreach bench <target>`.
pub fn run(target: BenchTarget) -> Result<()> {
    match target {
        BenchTarget::Learners(args) => run_learners(&args),
    }
}

fn run_learners(args: &LearnersArgs) -> Result<()> {
    let kinds = args.learner.kinds();
    let mut report = Report::new(args.json);
    match &args.train {
        Some(train) => run_custom(args, train, &kinds, &mut report)?,
        None => {
            for generator in args.workload.generators() {
                for &kind in &kinds {
                    for seed in args.seeds.first..=args.seeds.last {
                        let wl = generator(seed);
                        let params = (wl.tune)(
                            kind,
                            kind.default_params(wl.train[0].0.len(), wl.train[0].1.len()),
                        );
                        let stream = Stream::in_order(&wl.train);
                        let m = measure_fastest(
                            args.repeat,
                            kind,
                            args.features,
                            &params,
                            &stream,
                            &wl.test,
                            None,
                        )
                        .with_context(|| format!("{} {} seed {seed}", wl.name, kind.name()))?;
                        report.add(m.into_record(wl.name.to_string(), kind, Some(seed)))?;
                    }
                }
            }
        }
    }
    report.finish()
}

// ---------------------------------------------------------------------------
// Measurement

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

/// What one run measured.
#[derive(Debug, Clone, Serialize)]
struct Measured {
    /// Per-output nMSE.
    nmse_outputs: Vec<f64>,
    n_rfs: usize,
    /// Thread CPU microseconds per update call.
    update_us: f64,
    /// Thread CPU microseconds per predict call.
    predict_us: f64,
    /// rf_bytes() / n_rfs.
    bytes_per_rf: usize,
    n_updates: u64,
    n_predictions: usize,
    /// Scored predictions that were null (no field active enough; scored as 0).
    null_predictions: usize,
    prequential: bool,
    /// Prequential custom mode: the number of last samples scored.
    #[serde(skip_serializing_if = "Option::is_none")]
    window: Option<usize>,
}

impl Measured {
    fn into_record(self, workload: String, kind: LearnerKind, seed: Option<u64>) -> Record {
        let n = self.nmse_outputs.len().max(1) as f64;
        Record {
            workload,
            learner: kind.name(),
            seed,
            nmse: self.nmse_outputs.iter().sum::<f64>() / n,
            norm_in: None,
            norm_in_from: None,
            measured: self,
        }
    }
}

/// [`measure`] `repeat` times: the fastest update and predict times, and a
/// check that every run learned the same model (same nMSE and field count).
fn measure_fastest(
    repeat: u32,
    kind: LearnerKind,
    features: u32,
    params: &Params,
    stream: &Stream<'_>,
    test: &[Sample],
    window: Option<usize>,
) -> Result<Measured> {
    let mut best = measure(kind, features, params, stream, test, window)?;
    for _ in 1..repeat {
        let m = measure(kind, features, params, stream, test, window)?;
        if m.nmse_outputs != best.nmse_outputs || m.n_rfs != best.n_rfs {
            bail!("a repeated run learned a different model: the learner is not deterministic");
        }
        best.update_us = best.update_us.min(m.update_us);
        best.predict_us = best.predict_us.min(m.predict_us);
    }
    Ok(best)
}

/// The training samples in order, or shuffled afresh every epoch, produced
/// one at a time (never materialised: any number of epochs takes the memory
/// of one permutation).
struct Stream<'a> {
    samples: &'a [Sample],
    epochs: u64,
    shuffle_seed: Option<u64>,
}

/// The largest number of updates a run may make: 2^53, so that counts and
/// per-call times stay exact in a double (and in JSON).
const MAX_UPDATES: u64 = 1 << 53;

impl<'a> Stream<'a> {
    /// One pass over `samples` in order.
    fn in_order(samples: &'a [Sample]) -> Self {
        Self {
            samples,
            epochs: 1,
            shuffle_seed: None,
        }
    }

    /// Total number of samples: epochs x rows, checked against MAX_UPDATES
    /// where the stream is built.
    fn len(&self) -> u64 {
        self.epochs * self.samples.len() as u64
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

/// Trains a fresh `kind` model on `stream` and scores it on `test`, or
/// prequentially on `stream` itself when `test` is empty: all of it, or
/// only the last `window` samples.
fn measure(
    kind: LearnerKind,
    features: u32,
    params: &Params,
    stream: &Stream<'_>,
    test: &[Sample],
    window: Option<usize>,
) -> Result<Measured> {
    if stream.len() == 0 {
        bail!("no training samples");
    }
    let invalid = || format!("invalid {} parameters", kind.name().to_uppercase());
    let mut model = match kind {
        LearnerKind::Issgpr => Learner::Issgpr(
            Issgpr::new(IssgprParams {
                n_features: features as usize,
                ..IssgprParams::from_params(params).with_context(invalid)?
            })
            .with_context(invalid)?,
        ),
        _ => Learner::new(kind, params.clone()).with_context(invalid)?,
    };
    let (preds, targets, update_total, predict_total): (Vec<_>, Vec<&[f64]>, f64, f64) =
        if test.is_empty() {
            // Predict, then update. The calls alternate, so each one is
            // timed on its own and the cost of a clock read (a system call,
            // about 0.3 us here) is subtracted from every interval.
            let read_cost = clock_read_cost_us();
            let mut preds = Vec::with_capacity(stream.samples.len());
            let mut targets = Vec::with_capacity(stream.samples.len());
            let (mut update_total, mut predict_total) = (0.0, 0.0);
            stream.for_each(|i, (x, y)| {
                let t0 = thread_cpu_us();
                let p = model
                    .predict(x)
                    .with_context(|| format!("predict on training sample {}", i + 1))?;
                let t1 = thread_cpu_us();
                model
                    .update(x, y)
                    .with_context(|| format!("update on training sample {}", i + 1))?;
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
            stream.for_each(|i, (x, y)| {
                model
                    .update(x, y)
                    .with_context(|| format!("update on training sample {}", i + 1))?;
                Ok(())
            })?;
            let update_total = thread_cpu_us() - t0;
            let mut preds = Vec::with_capacity(test.len());
            let t1 = thread_cpu_us();
            for (i, (x, _)) in test.iter().enumerate() {
                preds.push(
                    model
                        .predict(x)
                        .with_context(|| format!("predict on test sample {}", i + 1))?,
                );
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
/// A constant target gives NaN (JSON null).
fn nmse(preds: &[Option<Vec<f64>>], targets: &[&[f64]], n_out: usize) -> Vec<f64> {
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

// ---------------------------------------------------------------------------
// Custom mode

fn run_custom(
    args: &LearnersArgs,
    train_path: &Path,
    kinds: &[LearnerKind],
    report: &mut Report,
) -> Result<()> {
    let Some(n_in) = args.inputs else {
        // clap's `requires` already enforces it.
        bail!("--train needs --inputs");
    };
    if n_in == 0 {
        bail!("--inputs must be at least 1");
    }
    let epochs = args.epochs.unwrap_or(1);
    if epochs == 0 {
        bail!("--epochs must be at least 1");
    }
    let train = read_csv(train_path, n_in, None)?;
    let (test, window) = match (&args.test, args.prequential) {
        (Some(test_path), false) => (
            read_csv(test_path, n_in, Some((train_path, train.n_cols)))?.samples,
            None,
        ),
        (None, true) => {
            let w = args.window.unwrap_or(1000);
            // Beyond the stream's length the whole stream is scored.
            let w = usize::try_from(w).unwrap_or(usize::MAX);
            (Vec::new(), Some(w.min(train.samples.len())))
        }
        _ => bail!("--train needs either --test FILE or --prequential"),
    };
    let n_out = train.n_cols - n_in;
    let rows = train.samples.len() as u64;
    if epochs.checked_mul(rows).is_none_or(|n| n > MAX_UPDATES) {
        bail!(
            "--epochs {epochs} x {rows} rows is more than {MAX_UPDATES} updates (2^53, the most \
             whose count and per-call time stay exact); use at most {} epochs",
            MAX_UPDATES / rows
        );
    }
    let stream = Stream {
        samples: &train.samples,
        epochs,
        shuffle_seed: args.shuffle_seed,
    };

    let name = train_path.file_name().map_or_else(
        || train_path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let norm_in = data_norm_in(&train.samples, n_in);
    for &kind in kinds {
        let defaults = Params {
            norm_in: norm_in.clone(),
            ..kind.default_params(n_in, n_out)
        };
        let params = match &args.params {
            Some(path) => load_params(path, defaults)?,
            None => defaults,
        };
        let m = measure_fastest(
            args.repeat,
            kind,
            args.features,
            &params,
            &stream,
            &test,
            window,
        )
        .with_context(|| format!("{name} {}", kind.name()))?;
        if m.n_predictions > 0 && m.null_predictions == m.n_predictions {
            // a silent nMSE of the zero predictor would read as a bad learner
            eprintln!(
                "warning: {name} {}: every one of the {} scored predictions was null (no \
                 trusted receptive field near the inputs; scored as 0). Widen the fields \
                 (--params: a smaller init_d or a larger norm_in){}",
                kind.name(),
                m.n_predictions,
                match kind {
                    LearnerKind::Rfwr => {
                        ", or let RFWR trust its fields sooner (init_p = 1e3, as the \
                         robot10x4 workload does)"
                    }
                    LearnerKind::Lwpr => "",
                    LearnerKind::Issgpr => {
                        ", or lower null_variance's threshold by a longer length scale                          (a smaller init_d)"
                    }
                }
            );
        }
        let mut r = m.into_record(name.clone(), kind, args.shuffle_seed);
        r.norm_in_from = Some(if params.norm_in == norm_in {
            "data"
        } else {
            "params"
        });
        r.norm_in = Some(params.norm_in);
        report.add(r)?;
    }
    Ok(())
}

/// The default input scales of custom mode: each input column's
/// population standard deviation times sqrt(3 n_in / 2) (1 for a constant
/// column). The references' default init_d (25) is set for 2-D inputs
/// uniform on [-1, 1] with norm_in 1 (s.d. 1 / sqrt(3)), where the expected
/// kernel distance q between two samples is 2 n_in d s.d.^2 / norm_in^2 =
/// 4 d / 3; this scale gives that same q for any dimension and unit, so a
/// field covers as much of the data in 10-D as in 2-D.
fn data_norm_in(samples: &[Sample], n_in: usize) -> Vec<f64> {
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

/// A parsed CSV data file.
struct CsvData {
    n_cols: usize,
    samples: Vec<Sample>,
}

/// Reads a CSV file with a header row ([`csv_data::read_csv`]); the first
/// `n_in` columns are inputs, the rest outputs. `same_as` = (other file,
/// its column count) that this file must match.
fn read_csv(path: &Path, n_in: usize, same_as: Option<(&Path, usize)>) -> Result<CsvData> {
    let shown = path.display();
    let file = std::fs::File::open(path).with_context(|| format!("cannot open {shown}"))?;
    let data = csv_data::read_csv(std::io::BufReader::new(file), n_in).map_err(|e| match e {
        csv_data::CsvError::TooFewColumns { n_cols, n_in } => anyhow::anyhow!(
            "{shown}: has {n_cols} column(s), but --inputs {n_in} needs at least {} \
             ({n_in} input(s), then at least one output)",
            n_in + 1
        ),
        e => anyhow::anyhow!("{shown}: {e}"),
    })?;
    let n_cols = data.n_cols();
    if let Some((other, cols)) = same_as {
        if cols != n_cols {
            bail!(
                "{shown}: has {n_cols} columns, but {} has {cols}",
                other.display()
            );
        }
    }
    Ok(CsvData {
        n_cols,
        samples: data.samples,
    })
}

/// Reads a TOML parameter file and merges its keys onto `defaults`.
fn load_params(path: &Path, defaults: Params) -> Result<Params> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read params file {}", path.display()))?;
    let overrides: toml::Table = text
        .parse()
        .with_context(|| format!("params file {}: not valid TOML", path.display()))?;
    merge_params(defaults, overrides).with_context(|| format!("params file {}", path.display()))
}

/// Overrides fields of `defaults` with the keys of `overrides`. Unknown keys,
/// `n_in`/`n_out` (they come from the data) and values of the wrong type are
/// errors naming the key. A number given for `init_d`, `norm_in` or
/// `norm_out` fills the whole vector.
fn merge_params(defaults: Params, overrides: toml::Table) -> Result<Params> {
    let (n_in, n_out) = (defaults.n_in, defaults.n_out);
    let base =
        toml::Table::try_from(&defaults).context("cannot serialize the default parameters")?;
    // An unset Option (max_rfs = None) is absent from the serialized table.
    let mut known: Vec<String> = base.keys().cloned().collect();
    if !known.iter().any(|k| k == "max_rfs") {
        known.push("max_rfs".into());
    }
    let mut merged = base.clone();
    for (key, value) in overrides {
        if key == "n_in" || key == "n_out" {
            bail!("`{key}` cannot be set: it comes from the data (--inputs and the CSV columns)");
        }
        if !known.contains(&key) {
            bail!(
                "unknown parameter `{key}` (known: {})",
                known
                    .iter()
                    .filter(|k| *k != "n_in" && *k != "n_out")
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", ")
            );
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
            bail!("parameter `{key}` = {value}: {e}");
        }
        merged.insert(key, value);
    }
    merged
        .try_into::<Params>()
        .context("cannot build the parameters")
}

// ---------------------------------------------------------------------------
// Output

/// Prints records as they come (a JSON line or a table row) and the medians
/// over seeds at the end.
struct Report {
    json: bool,
    records: Vec<Record>,
    header_done: bool,
}

const COLS: [&str; 8] = [
    "workload",
    "learner",
    "seed",
    "nmse",
    "n_rfs",
    "update_us",
    "predict_us",
    "bytes/rf",
];

impl Report {
    fn new(json: bool) -> Self {
        Self {
            json,
            records: Vec::new(),
            header_done: false,
        }
    }

    fn add(&mut self, r: Record) -> Result<()> {
        let mut out = std::io::stdout().lock();
        if self.json {
            writeln!(out, "{}", serde_json::to_string(&r)?)?;
        } else {
            if !self.header_done {
                writeln!(out, "{}", row(&COLS.map(String::from)))?;
                self.header_done = true;
            }
            let seed = r.seed.map_or_else(|| "-".into(), |s| s.to_string());
            writeln!(
                out,
                "{}",
                row(&[
                    r.workload.clone(),
                    r.learner.into(),
                    seed,
                    format!("{:.4}", r.nmse),
                    r.measured.n_rfs.to_string(),
                    format!("{:.3}", r.measured.update_us),
                    format!("{:.3}", r.measured.predict_us),
                    r.measured.bytes_per_rf.to_string(),
                ])
            )?;
        }
        self.records.push(r);
        Ok(())
    }

    fn finish(self) -> Result<()> {
        if self.json || self.records.len() < 2 {
            return Ok(());
        }
        let mut out = std::io::stdout().lock();
        writeln!(out, "\nmedians over seeds")?;
        let mut cols = COLS.map(String::from);
        cols[2] = "seeds".into();
        writeln!(out, "{}", row(&cols))?;
        // Groups are contiguous: records come workload by workload, learner
        // by learner.
        for group in self
            .records
            .chunk_by(|a, b| a.workload == b.workload && a.learner == b.learner)
        {
            let med = |f: fn(&Record) -> f64| median(group.iter().map(f).collect());
            writeln!(
                out,
                "{}",
                row(&[
                    group[0].workload.clone(),
                    group[0].learner.into(),
                    group.len().to_string(),
                    format!("{:.4}", med(|r| r.nmse)),
                    med(|r| r.measured.n_rfs as f64).to_string(),
                    format!("{:.3}", med(|r| r.measured.update_us)),
                    format!("{:.3}", med(|r| r.measured.predict_us)),
                    med(|r| r.measured.bytes_per_rf as f64).to_string(),
                ])
            )?;
        }
        Ok(())
    }
}

/// One table row: text columns left-aligned, numbers right-aligned.
fn row(cells: &[String; 8]) -> String {
    format!(
        "{:<12} {:<7} {:>5} {:>8} {:>6} {:>10} {:>10} {:>8}",
        cells[0], cells[1], cells[2], cells[3], cells[4], cells[5], cells[6], cells[7]
    )
}

fn median(mut v: Vec<f64>) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse() {
        assert_eq!(parse_seeds("1..5"), Ok(Seeds { first: 1, last: 5 }));
        assert_eq!(parse_seeds("2..=3"), Ok(Seeds { first: 2, last: 3 }));
        assert_eq!(parse_seeds("7"), Ok(Seeds { first: 7, last: 7 }));
        assert!(parse_seeds("5..1").is_err());
        assert!(parse_seeds("x").is_err());
    }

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
        let e = format!("{:#}", merge_params(d.clone(), t).expect_err("unknown key"));
        assert!(e.contains("w_gne"), "{e}");
        let t: toml::Table = "w_gen = \"big\"".parse().expect("toml");
        let e = format!("{:#}", merge_params(d.clone(), t).expect_err("bad type"));
        assert!(e.contains("w_gen"), "{e}");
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
}
