//! `autoreach bench learners`: accuracy, speed and memory of the online
//! learners on the exact workloads of docs/learners.md, section Benchmark
//! workloads (`cross2d_m`, `cross2d_c`, and the prequential 10-input robot
//! stream `robot10x4`), or on a user's CSV data (custom mode).
//!
//! The measurement, its scoring and timing, the CSV reading and the merge
//! of a parameter file are `autoreach_learn::bench`'s; this module parses
//! the arguments and prints a table or JSON lines. In custom mode
//! `--prequential` scores a user's file prequentially, only the last
//! `--window` samples.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use autoreach_learn::bench::{self, median, BenchError, Measured, Stream, MAX_UPDATES};
use autoreach_learn::csv_data::{CsvData, CsvError};
use autoreach_learn::workloads::{self, Workload};
use autoreach_learn::{LearnerKind, Params};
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
    /// robot10x4's samples with a full metric and meta learning.
    #[value(name = "robot10x4_full")]
    Robot10x4Full,
    /// 15,000-sample 20-input/4-output robot-like stream, full metric, prequential.
    #[value(name = "robot20x4")]
    Robot20x4,
    /// The first three (cross2d_m, cross2d_c, robot10x4).
    All,
}

impl WorkloadChoice {
    /// The workload generators selected, in report order.
    fn generators(self) -> Vec<fn(u64) -> Workload> {
        match self {
            Self::Cross2dM => vec![workloads::cross2d_m],
            Self::Cross2dC => vec![workloads::cross2d_c],
            Self::Robot10x4 => vec![workloads::robot_stream],
            Self::Robot10x4Full => vec![workloads::robot_stream_full],
            Self::Robot20x4 => vec![workloads::robot_stream_20],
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
    /// columns' spread, [`bench::data_norm_in`]) or `params` (the --params
    /// file).
    #[serde(skip_serializing_if = "Option::is_none")]
    norm_in_from: Option<&'static str>,
    #[serde(flatten)]
    measured: Measured,
}

/// The JSON record of a run.
fn record(measured: Measured, workload: String, kind: LearnerKind, seed: Option<u64>) -> Record {
    Record {
        workload,
        learner: kind.name(),
        seed,
        nmse: measured.nmse(),
        norm_in: None,
        norm_in_from: None,
        measured,
    }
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
                        let m =
                            bench::measure_workload(&wl, kind, args.features as usize, args.repeat)
                                .with_context(|| {
                                    format!("{} {} seed {seed}", wl.name, kind.name())
                                })?;
                        report.add(record(m, wl.name.to_string(), kind, Some(seed)))?;
                    }
                }
            }
        }
    }
    report.finish()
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
            read_csv(test_path, n_in, Some((train_path, train.n_cols())))?.samples,
            None,
        ),
        (None, true) => {
            let w = args.window.unwrap_or(1000);
            (
                Vec::new(),
                Some(bench::prequential_window(w, train.samples.len())),
            )
        }
        _ => bail!("--train needs either --test FILE or --prequential"),
    };
    let n_out = train.n_cols() - n_in;
    let stream = match Stream::new(&train.samples, epochs, args.shuffle_seed) {
        Err(BenchError::TooManyUpdates {
            epochs,
            rows,
            max_epochs,
        }) => bail!(
            "--epochs {epochs} x {rows} rows is more than {MAX_UPDATES} updates (2^53, the most \
             whose count and per-call time stay exact); use at most {max_epochs} epochs"
        ),
        s => s?,
    };

    let name = train_path.file_name().map_or_else(
        || train_path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let norm_in = bench::data_norm_in(&train.samples, n_in);
    for &kind in kinds {
        let defaults = Params {
            norm_in: norm_in.clone(),
            ..kind.default_params(n_in, n_out)
        };
        let params = match &args.params {
            Some(path) => bench::load_params(path, defaults)?,
            None => defaults,
        };
        let m = bench::measure_fastest(
            args.repeat,
            kind,
            args.features as usize,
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
                        ", or give ISSGPR a longer length scale (a smaller init_d), so that its \
                         variance stays below the null threshold farther from the data"
                    }
                }
            );
        }
        let mut r = record(m, name.clone(), kind, args.shuffle_seed);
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

/// [`bench::read_csv_file`], its too-few-columns error in terms of `--inputs`.
fn read_csv(path: &Path, n_in: usize, same_as: Option<(&Path, usize)>) -> Result<CsvData> {
    match bench::read_csv_file(path, n_in, same_as) {
        Err(BenchError::Csv {
            path,
            error: CsvError::TooFewColumns { n_cols, n_in },
        }) => bail!(
            "{}: has {n_cols} column(s), but --inputs {n_in} needs at least {} \
             ({n_in} input(s), then at least one output)",
            path.display(),
            n_in + 1
        ),
        r => Ok(r?),
    }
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
}
