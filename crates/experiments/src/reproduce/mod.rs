//! `autoreach reproduce` and `autoreach experiment NAME`: the
//! registry of the paper's experiments (section 6), run for one or more
//! seeds in parallel (rayon), written as `DIR/data/*.csv`,
//! `DIR/figures/*.png|svg`, `DIR/metrics.json` and `DIR/report.html`.
//!
//! Each experiment is declared once in the registry (`registry.rs`: its
//! name, help, units, job and outputs); a job is a function from settings
//! and a seed to a records struct ([`Records`]); figures, metrics and
//! report sections are drawn from the records of all seeds afterwards.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::babbling::{BabblingError, BabblingRecords};
use crate::figures::FigureError;
use crate::probes_init_map::InitMapRecords;
use crate::probes_rotation::RotationRecords;
use crate::reachable_space::{ReachableSpaceError, ReachableSpaceRecords};
use crate::reaching::ReachingRecords;
use crate::report;
use crate::rotation_sweep::RotationSweepRecords;
use crate::stats::mean_sd;
use autoreach_runtime::checkpoint::{self, CheckpointError, Checkpointer};
use autoreach_runtime::RunError;

use crate::setup::Setup;

mod other_out;
mod probes_out;
mod reaching_out;
mod registry;

use registry::{JobRun, Outputs};

/// Why an experiment or its outputs failed.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The run itself failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// A figure failed.
    #[error(transparent)]
    Figure(#[from] FigureError),
    /// Writing an output failed.
    #[error("writing {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        reason: String,
    },
    /// The reachable-space experiment failed.
    #[error(transparent)]
    ReachableSpace(#[from] ReachableSpaceError),
    /// The babbling comparison failed.
    #[error(transparent)]
    Babbling(#[from] BabblingError),
    /// A checkpoint could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// No experiment of that name.
    #[error("unknown experiment {0:?}; known: {known}", known = ExperimentName::ALL.map(|e| e.name()).join(", "))]
    Unknown(String),
}

/// The experiments of the registry; `reaching-lwpr` and `analytic` rerun
/// the reaching protocol with another learner or no learning, for the
/// comparisons the paper lacked. A headline metric ([`metric_keys`]) whose
/// experiment did not run is listed in the report as not yet measured,
/// never given a value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ExperimentName {
    /// The lifelong reaching experiment with its ballistic (Fig. 5) and closed-loop (Fig. 7) probes.
    Reaching,
    /// The 45 deg visual rotation (Fig. 8).
    Rotation,
    /// The initialization map (Fig. 3).
    InitMap,
    /// The reachable-space map (Figs. 9-10), [`crate::reachable_space`].
    ReachableSpace,
    /// Motor babbling against goal-directed learning, [`crate::babbling`].
    Babbling,
    /// `reaching` with LWPR for every map instead of RFWR (the learner
    /// comparison the paper lacked).
    ReachingLwpr,
    /// `reaching` with ISSGPR for every map (the third learner); not part
    /// of `reproduce` (its maps cost some 5 times RFWR's CPU).
    ReachingIssgpr,
    /// `reaching` with the nominal kinematic model and no learning (the
    /// analytic baseline the paper lacked).
    Analytic,
    /// Visual rotations from -90 to 90 deg under eq. 1 and the learned
    /// gaze law, [`crate::rotation_sweep`].
    RotationSweep,
}

impl ExperimentName {
    /// Every registered experiment, in report order.
    pub const ALL: [ExperimentName; 9] = [
        ExperimentName::InitMap,
        ExperimentName::Reaching,
        ExperimentName::Rotation,
        ExperimentName::RotationSweep,
        ExperimentName::ReachableSpace,
        ExperimentName::Babbling,
        ExperimentName::ReachingLwpr,
        ExperimentName::ReachingIssgpr,
        ExperimentName::Analytic,
    ];

    /// What `reproduce` runs: every experiment but `reaching-issgpr` (its
    /// maps cost some 5 times RFWR's CPU; `experiment reaching-issgpr`).
    pub fn reproduced() -> Vec<ExperimentName> {
        Self::ALL
            .into_iter()
            .filter(|e| e.experiment().reproduced())
            .collect()
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        self.experiment().name()
    }

    /// What it reproduces, in a few words (for `experiment --help`).
    pub fn help(self) -> &'static str {
        self.experiment().help()
    }

    /// The work units of one seed's job (for progress bars).
    pub fn total_units(self, quick: bool) -> u64 {
        self.experiment().units(quick)
    }

    /// Parses a command-line name.
    pub fn parse(s: &str) -> Result<Self, ExperimentError> {
        Self::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| ExperimentError::Unknown(s.to_string()))
    }
}

/// The records of one experiment for one seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Records {
    /// `reaching`.
    Reaching(ReachingRecords),
    /// `rotation`.
    Rotation(RotationRecords),
    /// `init-map`.
    InitMap(InitMapRecords),
    /// `reachable-space`.
    ReachableSpace(Box<ReachableSpaceRecords>),
    /// `babbling`.
    Babbling(Box<BabblingRecords>),
    /// `reaching-lwpr`.
    ReachingLwpr(ReachingRecords),
    /// `reaching-issgpr`.
    ReachingIssgpr(ReachingRecords),
    /// `analytic`.
    Analytic(ReachingRecords),
    /// `rotation-sweep`.
    RotationSweep(Box<RotationSweepRecords>),
}

/// A progress report: `done` of `total` units of `experiment` for `seed`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// The experiment.
    pub experiment: ExperimentName,
    /// The seed.
    pub seed: u64,
    /// Units done (trials).
    pub done: u64,
    /// Units in all.
    pub total: u64,
}

/// Options of a reproduce or experiment run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Options {
    /// Output folder.
    pub out: PathBuf,
    /// Experiments to run.
    pub experiments: Vec<ExperimentName>,
    /// Seeds (one run per seed and experiment, in parallel).
    pub seeds: Vec<u64>,
    /// The shrunken protocols (CI).
    pub quick: bool,
    /// Checkpoint every job after this many units (trials, iterations)
    /// into `out/checkpoints/` (0: never). A finished job's records are
    /// kept there too, so [`resume_with`] reruns nothing that was done; the
    /// folder is removed once every output is written.
    #[serde(default)]
    pub checkpoint_every: u64,
    /// Body, agent and perturbation schedule of every experiment.
    #[serde(default)]
    pub setup: Setup,
}

/// Where the checkpoints of one (experiment, seed) job live and how often
/// they are written; `resume`: continue from what is there. `quick` and
/// `learner` (the setup's maps) go into each job's label, so a file of
/// another job (copied, or left by another run) is refused, not continued.
#[derive(Debug, Clone)]
struct JobCheckpoints {
    dir: PathBuf,
    every: u64,
    resume: bool,
    quick: bool,
    learner: String,
}

impl JobCheckpoints {
    /// The label of job (e, seed): `experiment reaching-lwpr seed 1, learner lwpr`.
    fn label(&self, e: ExperimentName, seed: u64) -> String {
        let learner = e.experiment().learner().unwrap_or(&self.learner);
        let quick = if self.quick { ", quick" } else { "" };
        format!(
            "experiment {} seed {seed}{quick}, learner {learner}",
            e.name()
        )
    }

    fn state(&self, e: ExperimentName, seed: u64) -> Checkpointer {
        Checkpointer::new(
            self.dir.join(format!("{}-seed{seed}.bin", e.name())),
            self.every,
        )
        .for_job(self.label(e, seed))
    }

    fn done(&self, e: ExperimentName, seed: u64) -> PathBuf {
        self.dir.join(format!("{}-seed{seed}.done.bin", e.name()))
    }
}

/// Kind tag of a finished job's records.
const RECORDS_KIND: &str = "records";
/// Kind tag of the options of a checkpointed reproduce run.
const OPTIONS_KIND: &str = "reproduce-options";
/// Folder of the checkpoints under the output folder.
pub const CHECKPOINT_DIR: &str = "checkpoints";

/// Runs (or, resuming, continues or reloads) experiment `e` for `seed`.
fn run_job(
    e: ExperimentName,
    quick: bool,
    setup: &Setup,
    seed: u64,
    ckpt: Option<&JobCheckpoints>,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<Records, ExperimentError> {
    if let Some(c) = ckpt {
        let done = c.done(e, seed);
        if c.resume && done.exists() {
            let r: Records = checkpoint::load_for(&done, RECORDS_KIND, &c.label(e, seed))?;
            let total = e.total_units(quick);
            progress(Progress {
                experiment: e,
                seed,
                done: total,
                total,
            });
            return Ok(r);
        }
    }
    let report = |done, total| {
        progress(Progress {
            experiment: e,
            seed,
            done,
            total,
        })
    };
    let records = e.experiment().run(JobRun {
        quick,
        setup,
        seed,
        state: ckpt.map(|c| (c, c.state(e, seed))),
        report: &report,
    })?;
    if let Some(c) = ckpt {
        checkpoint::save_for(&c.done(e, seed), RECORDS_KIND, &c.label(e, seed), &records)?;
        let state = c.state(e, seed);
        if state.path().exists() {
            std::fs::remove_file(state.path()).map_err(|err| io(state.path(), err))?;
        }
    }
    Ok(records)
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// The metrics that were measured (`metrics.json`).
    pub metrics: BTreeMap<String, f64>,
    /// Headline keys ([`metric_keys`]) not measured by this run.
    pub not_measured: Vec<String>,
    /// Wall time (s).
    pub wall_s: f64,
}

/// The headline metrics, each with the experiment that measures it: one per
/// quantitative claim of the paper's section 6, the worst success of the
/// learned gaze over the rotation sweep and the babbling ratio
/// (docs/design.md, section Experiments). Keys that name a trial carry the
/// protocol's own trial number: `ballistic.rmse_px_at_500` in the full
/// protocol is `ballistic.rmse_px_at_125` with `quick` (the shift at trial
/// 125 of 300). The wall time is not a result: it is printed and shown in
/// the report, never written to `metrics.json` (whose bytes depend only on
/// the options).
pub fn metric_keys(quick: bool) -> [(String, &'static str); 10] {
    let s = registry::reaching_settings(quick);
    [
        ("reaching.success_rate_after_25".into(), "reaching"),
        (s.rmse_at_shift_key(), "reaching"),
        ("ballistic.rmse_px_after_shift".into(), "reaching"),
        (s.rmse_at_end_key(), "reaching"),
        (s.straightness_at_end_key(), "reaching"),
        ("rotation.iterations_to_recover".into(), "rotation"),
        (
            "rotation_sweep.learned.success_min".into(),
            "rotation-sweep",
        ),
        ("reachable.accuracy".into(), "reachable-space"),
        ("reachable.auc".into(), "reachable-space"),
        ("babbling.movements_ratio".into(), "babbling"),
    ]
}

/// The contents of `metrics.json`: what was run, then the numbers (with
/// several seeds, each the mean over seeds, and `KEY.sd` beside it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsFile {
    /// Version of autoreach that wrote it.
    pub autoreach_version: String,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// The shrunken protocols: every trial number scaled by `trial_scale`;
    /// keys that name a trial carry the scaled number (see [`metric_keys`]).
    pub quick: bool,
    /// 1 for the full protocols, 0.25 with `quick`.
    pub trial_scale: f64,
    /// The experiments run.
    pub experiments: Vec<String>,
    /// The body's name and vision mode (`render` or `oracle`).
    pub body: String,
    /// See [`MetricsFile::body`].
    pub vision: String,
    /// What the agent's configuration (`--config`) changes from the
    /// default ([`Setup::agent_changes`]); empty for the paper's agent.
    #[serde(default)]
    pub agent_changes: BTreeMap<String, serde_json::Value>,
    /// The metrics.
    pub metrics: BTreeMap<String, f64>,
}

/// A metric value as text: counts (integral values) without decimals,
/// the rest with four.
pub fn fmt_value(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.0}")
    } else {
        format!("{v:.4}")
    }
}

pub(crate) fn io(p: &Path, e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Io {
        path: p.display().to_string(),
        reason: e.to_string(),
    }
}

pub(crate) fn write_csv<T: Serialize>(
    path: &Path,
    rows: impl IntoIterator<Item = T>,
) -> Result<(), ExperimentError> {
    let mut w = csv::Writer::from_path(path).map_err(|e| io(path, e))?;
    for r in rows {
        w.serialize(r).map_err(|e| io(path, e))?;
    }
    w.flush().map_err(|e| io(path, e))
}

/// Runs `opts`, writing every output under `opts.out`; `progress` is called
/// from the worker threads.
pub fn reproduce(
    opts: &Options,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<Outcome, ExperimentError> {
    run_all(opts, false, progress)
}

/// The options of the checkpointed run in `dir` (written by [`reproduce`]
/// with `checkpoint_every > 0`), its output folder set to `dir`.
pub fn checkpointed_options(dir: &Path) -> Result<Options, ExperimentError> {
    let path = dir.join(CHECKPOINT_DIR).join("options.bin");
    let mut o: Options = checkpoint::load(&path, OPTIONS_KIND)?;
    o.out = dir.to_path_buf();
    Ok(o)
}

/// Continues the checkpointed run in `dir` to the same outputs as an
/// uninterrupted run (wall time aside): finished jobs are reloaded, the
/// others continue from their last checkpoint or start again. `every`: a
/// new checkpoint period (None: the checkpointed run's), kept for later
/// resumes.
pub fn resume_with(
    dir: &Path,
    every: Option<u64>,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<Outcome, ExperimentError> {
    let mut opts = checkpointed_options(dir)?;
    if let Some(n) = every.filter(|&n| n != opts.checkpoint_every) {
        opts.checkpoint_every = n;
        let path = dir.join(CHECKPOINT_DIR).join("options.bin");
        checkpoint::save(&path, OPTIONS_KIND, &opts)?;
    }
    run_all(&opts, true, progress)
}

fn run_all(
    opts: &Options,
    resuming: bool,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<Outcome, ExperimentError> {
    let wall = Instant::now();
    let data = opts.out.join("data");
    let figs = opts.out.join("figures");
    for d in [&opts.out, &data, &figs] {
        std::fs::create_dir_all(d).map_err(|e| io(d, e))?;
    }
    let jobs: Vec<(ExperimentName, u64)> = opts
        .experiments
        .iter()
        .flat_map(|&e| opts.seeds.iter().map(move |&s| (e, s)))
        .collect();
    let ckpt = (opts.checkpoint_every > 0 || resuming).then(|| JobCheckpoints {
        dir: opts.out.join(CHECKPOINT_DIR),
        every: opts.checkpoint_every,
        resume: resuming,
        quick: opts.quick,
        learner: opts.setup.agent.learner_label(),
    });
    if let Some(c) = &ckpt {
        std::fs::create_dir_all(&c.dir).map_err(|e| io(&c.dir, e))?;
        if !resuming {
            checkpoint::save(&c.dir.join("options.bin"), OPTIONS_KIND, opts)?;
        }
    }
    let results: Vec<(ExperimentName, Records)> = jobs
        .par_iter()
        .map(|&(e, s)| {
            let r = run_job(e, opts.quick, &opts.setup, s, ckpt.as_ref(), progress)?;
            Ok((e, r))
        })
        .collect::<Result<_, ExperimentError>>()?;
    let mut metrics = BTreeMap::new();
    let mut sections = Vec::new();
    let outputs = Outputs {
        out: &opts.out,
        data: &data,
        figs: &figs,
        results: &results,
    };
    // in report order, each experiment that ran
    for e in ExperimentName::ALL {
        if results.iter().any(|(n, _)| *n == e) {
            sections.extend(e.experiment().outputs(&outputs, &mut metrics)?);
        }
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let headline = metric_keys(opts.quick);
    let not_measured: Vec<String> = headline
        .iter()
        .filter(|(k, _)| !metrics.contains_key(k))
        .map(|(k, e)| format!("{k} (experiment `{e}`)"))
        .collect();
    let outcome = Outcome {
        metrics,
        not_measured,
        wall_s,
    };
    let mpath = opts.out.join("metrics.json");
    let file = MetricsFile {
        autoreach_version: env!("CARGO_PKG_VERSION").to_string(),
        seeds: opts.seeds.clone(),
        quick: opts.quick,
        trial_scale: if opts.quick { 0.25 } else { 1.0 },
        experiments: opts
            .experiments
            .iter()
            .map(|e| e.name().to_string())
            .collect(),
        body: opts.setup.body.name.clone(),
        vision: match opts.setup.body.vision_mode {
            autoreach_robot::VisionMode::Render => "render",
            autoreach_robot::VisionMode::Oracle => "oracle",
        }
        .to_string(),
        agent_changes: opts.setup.agent_changes(),
        metrics: outcome.metrics.clone(),
    };
    let text = serde_json::to_string_pretty(&file).map_err(|e| io(&mpath, e))?;
    std::fs::write(&mpath, text + "\n").map_err(|e| io(&mpath, e))?;
    let html = report::html(&report::Page {
        version: env!("CARGO_PKG_VERSION"),
        seeds: &opts.seeds,
        quick: opts.quick,
        experiments: &opts
            .experiments
            .iter()
            .map(|e| e.name())
            .collect::<Vec<_>>(),
        wall_s,
        agent_changes: &file.agent_changes,
        sections: &sections,
        metrics: &outcome.metrics,
        not_measured: &outcome.not_measured,
        headline: &headline.each_ref().map(|(k, _)| k.as_str()),
    });
    let rpath = opts.out.join("report.html");
    std::fs::write(&rpath, html).map_err(|e| io(&rpath, e))?;
    if let Some(c) = &ckpt {
        std::fs::remove_dir_all(&c.dir).map_err(|e| io(&c.dir, e))?;
    }
    Ok(outcome)
}

/// Mean over seeds of the values that exist, inserted as `key` (and
/// `key.sd` with several seeds).
pub(crate) fn put(
    metrics: &mut BTreeMap<String, f64>,
    key: &str,
    v: Vec<Option<f64>>,
) -> Option<(f64, f64)> {
    let v: Vec<f64> = v.into_iter().flatten().collect();
    let (m, sd) = mean_sd(&v)?;
    metrics.insert(key.to_string(), m);
    if v.len() > 1 {
        metrics.insert(format!("{key}.sd"), sd);
    }
    Some((m, sd))
}

pub(crate) fn fmt_ms(v: Option<(f64, f64)>, unit: &str, seeds: usize) -> String {
    match v {
        Some((m, sd)) if seeds > 1 => format!("{m:.2} {unit} (s.d. {sd:.2} over {seeds} seeds)"),
        Some((m, _)) => format!("{m:.2} {unit}"),
        None => "not measured".into(),
    }
}
