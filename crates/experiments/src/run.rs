//! The lifelong run behind `autoreach run` (paper section 6, the 1200-trial
//! experiment without its perturbations): the experiment layer owns the loop
//! `Body::sense -> Agent::step -> Body::act` (DESIGN.md section 1), draws the
//! targets, places them, and records one row per trial.
//!
//! Targets: uniform in the paper's head-space reaching box, rejected until
//! the fixated point is reachable (ground truth) for the *current* body; or
//! uniform in the reachable-space box with no rejection. The target ball is
//! put at the fixation point of the drawn head configuration.
//!
//! Resumable: [`run_resumable`] carries the loop's own state in a
//! [`RunProgress`] and, with a [`Checkpointer`], writes the whole run
//! ([`RunCheckpoint`]: agent, simulator, progress) every N trials; resuming
//! from it gives the same rows and the same deterministic summary fields as
//! the uninterrupted run.

use std::path::Path;
use std::time::Instant;

use autoreach_behavior::agent::Ending;
use autoreach_behavior::{Agent, TrialOutcome};
use autoreach_robot::ground_truth::{ReachOptions, Reacher};
use autoreach_robot::{Body, Perturbation, SimHumanoid};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{CheckpointError, Checkpointer};

/// Where targets are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Targets {
    /// The reaching box, reachable targets only (section 6).
    #[default]
    Reaching,
    /// The reachable-space box, reachable or not (section 6.3).
    ReachableSpace,
}

/// A perturbation applied to the body just before a trial starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScheduledPerturbation {
    /// Index of the first trial that sees it.
    pub before_trial: u64,
    /// What changes.
    pub perturbation: Perturbation,
}

/// Settings of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
    /// Number of trials.
    pub trials: u64,
    /// Seed of the target draw (the agent and body have their own).
    pub seed: u64,
    /// Target distribution.
    pub targets: Targets,
    /// Trials per block of the summary (50 in the issue).
    pub block: usize,
    /// A trial longer than this (body clock, s) aborts the run: the agent's
    /// own timeouts should end every trial far sooner.
    pub max_trial_s: f64,
    /// Perturbation schedule (DESIGN.md 3.6), applied in order.
    #[serde(default)]
    pub perturbations: Vec<ScheduledPerturbation>,
}

impl Default for RunSettings {
    fn default() -> Self {
        Self {
            trials: 300,
            seed: 1,
            targets: Targets::Reaching,
            block: 50,
            max_trial_s: 60.0,
            perturbations: Vec::new(),
        }
    }
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// No reachable target found in the box after many draws.
    #[error("no reachable target found in {draws} draws")]
    NoTarget {
        /// Draws tried.
        draws: usize,
    },
    /// A trial ran past `max_trial_s`.
    #[error("trial {trial} did not end within {max_s} s of body time")]
    Stuck {
        /// Trial index.
        trial: u64,
        /// The limit.
        max_s: f64,
    },
    /// A scheduled perturbation was refused by the body.
    #[error("perturbation before trial {trial}: {reason}")]
    Perturbation {
        /// Trial index.
        trial: u64,
        /// The body's reason.
        reason: String,
    },
    /// Writing or reading a checkpoint failed.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Writing the records failed.
    #[error("writing {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        reason: String,
    },
}

/// One row of `trials.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRow {
    /// Trial index, from 0.
    pub index: u64,
    /// Target head configuration drawn (encoder deg): vergence.
    pub target_vergence_deg: f64,
    /// Target yaw (encoder deg).
    pub target_yaw_deg: f64,
    /// Target pitch (encoder deg).
    pub target_pitch_deg: f64,
    /// Whether the target was reachable (ground truth) for the body.
    pub target_reachable: bool,
    /// Reached.
    pub success: bool,
    /// How the trial ended.
    pub outcome: String,
    /// Body-clock duration (s).
    pub duration_s: f64,
    /// Ground-truth visual error (px) of the hand at the ballistic target
    /// posture with the head at the target fixation (open loop only).
    pub ballistic_error_px: Option<f64>,
    /// |x| the agent saw when its open loop handed over (px).
    pub handover_error_px: Option<f64>,
    /// Forward-map prediction error before its update (deg, Fig. 6).
    pub fwd_error_before_update_deg: Option<f64>,
    /// alpha(N) of the ballistic motion.
    pub alpha: f64,
    /// Forward-map samples after the trial.
    pub fwd_samples: u64,
    /// Inverse-map samples.
    pub inv_samples: u64,
    /// Initialization-map samples.
    pub init_samples: u64,
    /// Reachable-map samples.
    pub reach_samples: u64,
    /// Forward-map receptive fields.
    pub fwd_rfs: usize,
    /// Inverse-map receptive fields.
    pub inv_rfs: usize,
    /// Initialization-map receptive fields.
    pub init_rfs: usize,
    /// Reachable-map receptive fields.
    pub reach_rfs: usize,
    /// Closed-loop ticks on the inverse map.
    pub cl_ticks_inverse: u64,
    /// Closed-loop ticks on the initialization map.
    pub cl_ticks_init: u64,
    /// Closed-loop ticks on the all-ones matrix.
    pub cl_ticks_ones: u64,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Trials run.
    pub trials: u64,
    /// Target seed.
    pub seed: u64,
    /// Target distribution.
    pub targets: Targets,
    /// Trials per block.
    pub block: usize,
    /// Success rate over all trials.
    pub success_rate: f64,
    /// Success rate per block of `block` trials.
    pub success_rate_by_block: Vec<f64>,
    /// Mean ground-truth ballistic error (px) per block (trials with one).
    pub ballistic_error_px_by_block: Vec<Option<f64>>,
    /// Mean forward-map error before update (deg) per block.
    pub fwd_error_deg_by_block: Vec<Option<f64>>,
    /// Wall-clock time of the loop (s), summed over resumed segments
    /// (not deterministic).
    pub wall_s: f64,
    /// Control ticks stepped.
    pub control_ticks: u64,
    /// Median wall time of one tick, agent.step + body.act (us); of the
    /// last segment only in a resumed run (not deterministic).
    pub tick_us_p50: f64,
    /// 99th percentile of the tick wall time (us); like `tick_us_p50`.
    pub tick_us_p99: f64,
    /// Body time simulated (s).
    pub body_time_s: f64,
}

/// Draws target head configurations.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TargetSampler {
    rng: ChaCha8Rng,
    targets: Targets,
}

/// A target is reachable when the marker can get this close (m): 3 mm, the
/// depth that 3 px of disparity (the agent's success tolerance) spans at the
/// reaching distance. The ground truth's 1 cm default admits targets up to
/// a centimetre beyond the folded arm, which no reach can zero in the image.
pub const REACH_TOLERANCE_M: f64 = 0.003;

/// Draws tried before giving up on a reachable target.
const MAX_DRAWS: usize = 10_000;

impl TargetSampler {
    /// A sampler of `targets` seeded with `seed`.
    pub fn new(targets: Targets, seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            targets,
        }
    }

    /// Next target head configuration and whether it is reachable for the
    /// body's current state.
    pub fn draw(&mut self, body: &SimHumanoid) -> Result<(Vector3<f64>, bool), RunError> {
        let desc = body.description();
        let reacher = Reacher::new(
            desc,
            ReachOptions {
                tolerance: REACH_TOLERANCE_M,
                ..ReachOptions::default()
            },
        );
        let (lo, hi) = match self.targets {
            Targets::Reaching => (desc.task.reaching_box.min, desc.task.reaching_box.max),
            Targets::ReachableSpace => (
                desc.task.reachable_space_box.min,
                desc.task.reachable_space_box.max,
            ),
        };
        for _ in 0..MAX_DRAWS {
            let q = Vector3::from_fn(|i, _| lo[i] + (hi[i] - lo[i]) * self.rng.random::<f64>());
            let reachable = reacher.reach_head(&q).reachable;
            if reachable || self.targets == Targets::ReachableSpace {
                return Ok((q, reachable));
            }
        }
        Err(RunError::NoTarget { draws: MAX_DRAWS })
    }
}

/// Places the target ball at the point fixated by head encoders `q_head`.
pub fn place_target(body: &mut SimHumanoid, q_head: &Vector3<f64>) {
    let desc = body.description();
    let p = desc.head.fixation_point(&desc.decode_head(q_head)).ok();
    body.set_target(p);
}

/// Ground truth: |x| of the hand at arm posture `q_arm` with the head at
/// `q_head` (px), on a copy of the body.
pub fn visual_error_at(
    body: &SimHumanoid,
    q_head: &Vector3<f64>,
    q_arm: &nalgebra::Vector4<f64>,
) -> Option<f64> {
    let mut b = body.clone();
    b.set_head(q_head);
    b.set_arm(q_arm);
    b.hand_visual_state().map(|x| x.norm())
}

/// Runs one trial to its outcome, timing each tick into `ticks_ns`.
pub fn run_trial(
    body: &mut SimHumanoid,
    agent: &mut Agent,
    max_s: f64,
    ticks_ns: &mut Vec<u32>,
) -> Result<TrialOutcome, RunError> {
    let start = body.time();
    loop {
        let obs = body.sense();
        let t0 = Instant::now();
        let cmd = agent.step(&obs);
        // a refused command holds the body still; the agent goes on
        let _ = body.act(&cmd);
        ticks_ns.push(u32::try_from(t0.elapsed().as_nanos()).unwrap_or(u32::MAX));
        if let Some(o) = agent.take_outcome() {
            return Ok(o);
        }
        if body.time() - start > max_s {
            return Err(RunError::Stuck {
                trial: agent.trials_done(),
                max_s,
            });
        }
    }
}

/// The row of one trial.
pub fn row(
    body: &SimHumanoid,
    o: &TrialOutcome,
    target: &Vector3<f64>,
    reachable: bool,
) -> TrialRow {
    let ballistic = match (o.ballistic_target, o.target_q_head) {
        (Some(q), Some(h)) => visual_error_at(body, &h, &q),
        _ => None,
    };
    TrialRow {
        index: o.index,
        target_vergence_deg: target[0].to_degrees(),
        target_yaw_deg: target[1].to_degrees(),
        target_pitch_deg: target[2].to_degrees(),
        target_reachable: reachable,
        success: o.success,
        outcome: o.ending.name().to_string(),
        duration_s: o.duration,
        ballistic_error_px: ballistic,
        handover_error_px: o.ballistic_error_px,
        fwd_error_before_update_deg: o.fwd_error_before_update_deg,
        alpha: o.alpha,
        fwd_samples: o.maps.forward.samples,
        inv_samples: o.maps.inverse.samples,
        init_samples: o.maps.init.samples,
        reach_samples: o.maps.reachable.samples,
        fwd_rfs: o.maps.forward.receptive_fields,
        inv_rfs: o.maps.inverse.receptive_fields,
        init_rfs: o.maps.init.receptive_fields,
        reach_rfs: o.maps.reachable.receptive_fields,
        cl_ticks_inverse: o.closed_loop_ticks[0],
        cl_ticks_init: o.closed_loop_ticks[1],
        cl_ticks_ones: o.closed_loop_ticks[2],
    }
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// Percentile `p` in [0, 1] of tick times (us).
fn percentile_us(ns: &mut [u32], p: f64) -> f64 {
    if ns.is_empty() {
        return 0.0;
    }
    let k = ((ns.len() - 1) as f64 * p).round() as usize;
    let (_, v, _) = ns.select_nth_unstable(k);
    f64::from(*v) / 1000.0
}

/// Per-block means of `f` over `rows`.
pub fn by_block<T>(
    rows: &[TrialRow],
    block: usize,
    f: impl Fn(&TrialRow) -> Option<f64>,
) -> Vec<Option<T>>
where
    T: From<f64>,
{
    rows.chunks(block.max(1))
        .map(|c| mean(c.iter().filter_map(&f)).map(T::from))
        .collect()
}

/// The lifelong run: `settings.trials` trials, `on_trial` called after each
/// with the row and all rows so far. Returns the rows and the summary.
pub fn run(
    body: &mut SimHumanoid,
    agent: &mut Agent,
    settings: &RunSettings,
    on_trial: impl FnMut(&TrialRow, &[TrialRow]),
) -> Result<(Vec<TrialRow>, RunSummary), RunError> {
    let mut progress = RunProgress::new(settings.clone(), body);
    let summary = run_resumable(body, agent, &mut progress, None, on_trial)?;
    Ok((progress.rows, summary))
}

/// The run loop's own state: everything besides the agent and the body
/// that a resumed run needs to continue exactly where it stopped.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunProgress {
    /// The settings (trial count, target seed, perturbation schedule).
    pub settings: RunSettings,
    /// The target sampler, RNG state included.
    sampler: TargetSampler,
    /// Rows of the trials done; their count is the next trial's position.
    pub rows: Vec<TrialRow>,
    /// Control ticks stepped so far.
    pub control_ticks: u64,
    /// Body clock when the run started (s).
    pub body_time_start: f64,
    /// Wall time of the segments before the current one (s).
    pub wall_s_before: f64,
    /// Free text the caller keeps with the run (the CLI stores its
    /// arguments as JSON), unread by the loop.
    pub meta: String,
}

impl RunProgress {
    /// A run that has not started, on `body` as it is now.
    pub fn new(settings: RunSettings, body: &SimHumanoid) -> Self {
        Self {
            sampler: TargetSampler::new(settings.targets, settings.seed),
            settings,
            rows: Vec::new(),
            control_ticks: 0,
            body_time_start: body.time(),
            wall_s_before: 0.0,
            meta: String::new(),
        }
    }

    /// Trials done.
    pub fn trials_done(&self) -> u64 {
        self.rows.len() as u64
    }

    /// Whether every trial is done.
    pub fn finished(&self) -> bool {
        self.trials_done() >= self.settings.trials
    }
}

/// The whole state of a run, as checkpointed (kind [`RunCheckpoint::KIND`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunCheckpoint {
    /// The agent: maps, controller state, trial counter, RNG.
    pub agent: Agent,
    /// The simulated body: true state, clock, RNG, applied perturbations.
    pub sim: SimHumanoid,
    /// The loop's own state.
    pub progress: RunProgress,
}

/// Borrowed form of [`RunCheckpoint`] (same encoding), to save without cloning.
#[derive(Serialize)]
struct RunCheckpointRef<'a> {
    agent: &'a Agent,
    sim: &'a SimHumanoid,
    progress: &'a RunProgress,
}

impl RunCheckpoint {
    /// Kind tag of run checkpoints.
    pub const KIND: &'static str = "run";

    /// Reads a run checkpoint.
    pub fn load(ckpt: &Checkpointer) -> Result<Self, CheckpointError> {
        ckpt.load(Self::KIND)
    }
}

/// Writes the run's state as a [`RunCheckpoint`].
pub fn save_checkpoint(
    ckpt: &Checkpointer,
    body: &SimHumanoid,
    agent: &Agent,
    progress: &RunProgress,
) -> Result<(), CheckpointError> {
    ckpt.save(
        RunCheckpoint::KIND,
        &RunCheckpointRef {
            agent,
            sim: body,
            progress,
        },
    )
}

/// The lifelong run from wherever `progress` stands to its last trial,
/// checkpointing with `ckpt` when one is due (after every `every` trials).
/// Scheduled perturbations are applied just before their trial. Returns
/// the summary of all rows (`progress.rows`).
pub fn run_resumable(
    body: &mut SimHumanoid,
    agent: &mut Agent,
    progress: &mut RunProgress,
    ckpt: Option<&Checkpointer>,
    mut on_trial: impl FnMut(&TrialRow, &[TrialRow]),
) -> Result<RunSummary, RunError> {
    let mut ticks_ns = Vec::new();
    let wall = Instant::now();
    while !progress.finished() {
        next_trial(body, agent, progress, &mut ticks_ns)?;
        if let Some(r) = progress.rows.last() {
            on_trial(r, &progress.rows);
        }
        if let Some(c) = ckpt {
            if c.due(progress.trials_done()) {
                let mut p = progress.clone();
                p.wall_s_before += wall.elapsed().as_secs_f64();
                save_checkpoint(c, body, agent, &p)?;
            }
        }
    }
    let wall_s = progress.wall_s_before + wall.elapsed().as_secs_f64();
    let mut summary = summarise(
        &progress.rows,
        &progress.settings,
        wall_s,
        &mut ticks_ns,
        body.time() - progress.body_time_start,
    );
    summary.control_ticks = progress.control_ticks;
    Ok(summary)
}

/// One trial of the run loop: the perturbations scheduled before it, a
/// target from the sampler, the trial, its row appended to
/// `progress.rows`; each control tick's wall time (ns) goes to `ticks_ns`.
pub fn next_trial(
    body: &mut SimHumanoid,
    agent: &mut Agent,
    progress: &mut RunProgress,
    ticks_ns: &mut Vec<u32>,
) -> Result<(), RunError> {
    let index = progress.trials_done();
    for p in progress
        .settings
        .perturbations
        .iter()
        .filter(|p| p.before_trial == index)
    {
        body.apply(p.perturbation)
            .map_err(|e| RunError::Perturbation {
                trial: index,
                reason: e.to_string(),
            })?;
    }
    let (target, reachable) = progress.sampler.draw(body)?;
    place_target(body, &target);
    let before = ticks_ns.len();
    let o = run_trial(body, agent, progress.settings.max_trial_s, ticks_ns)?;
    progress.control_ticks += (ticks_ns.len() - before) as u64;
    progress.rows.push(row(body, &o, &target, reachable));
    Ok(())
}

/// The summary of a run's rows and tick times.
pub fn summarise(
    rows: &[TrialRow],
    settings: &RunSettings,
    wall_s: f64,
    ticks_ns: &mut [u32],
    body_time_s: f64,
) -> RunSummary {
    let b = settings.block.max(1);
    let ok = |r: &TrialRow| Some(if r.success { 1.0 } else { 0.0 });
    RunSummary {
        trials: rows.len() as u64,
        seed: settings.seed,
        targets: settings.targets,
        block: b,
        success_rate: mean(rows.iter().filter_map(ok)).unwrap_or(0.0),
        success_rate_by_block: by_block::<f64>(rows, b, ok)
            .into_iter()
            .map(|v| v.unwrap_or(0.0))
            .collect(),
        ballistic_error_px_by_block: by_block(rows, b, |r| r.ballistic_error_px),
        fwd_error_deg_by_block: by_block(rows, b, |r| r.fwd_error_before_update_deg),
        wall_s,
        control_ticks: ticks_ns.len() as u64,
        tick_us_p50: percentile_us(ticks_ns, 0.5),
        tick_us_p99: percentile_us(ticks_ns, 0.99),
        body_time_s,
    }
}

/// Writes `dir/trials.csv` and `dir/summary.json` (creating `dir`).
pub fn write_outputs(dir: &Path, rows: &[TrialRow], summary: &RunSummary) -> Result<(), RunError> {
    let io = |p: &Path, e: &dyn std::fmt::Display| RunError::Io {
        path: p.display().to_string(),
        reason: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, &e))?;
    let csv_path = dir.join("trials.csv");
    let mut w = csv::Writer::from_path(&csv_path).map_err(|e| io(&csv_path, &e))?;
    for r in rows {
        w.serialize(r).map_err(|e| io(&csv_path, &e))?;
    }
    w.flush().map_err(|e| io(&csv_path, &e))?;
    let json_path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| io(&json_path, &e))?;
    std::fs::write(&json_path, text + "\n").map_err(|e| io(&json_path, &e))?;
    Ok(())
}

/// Whether an ending counts as a failed reach of a reachable target.
pub fn is_failure(e: Ending) -> bool {
    e != Ending::Reached && e != Ending::Skipped
}

/// One closed-loop probe movement (paper section 6.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeMovement {
    /// Visual goal (px).
    pub goal: Vector3<f64>,
    /// Hand's visual state at the start (px).
    pub start: Vector3<f64>,
    /// The (x1, x2) path, one point per frame (px).
    pub path: Vec<[f64; 2]>,
    /// [`straightness`] of the path: 1 is straight.
    pub straightness: f64,
    /// |x - goal| fell below the tolerance.
    pub reached: bool,
}

/// Straightness index of an (x1, x2) path: its length over the straight
/// distance between its first and last points, so at least 1 (the
/// movement stops within the tolerance of the goal, so measuring to the
/// goal itself would let a straight path score below 1). 1 for a path that
/// did not move.
pub fn straightness(path: &[[f64; 2]]) -> f64 {
    let d = |a: &[f64; 2], b: &[f64; 2]| ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let len: f64 = path.windows(2).map(|w| d(&w[0], &w[1])).sum();
    match (path.first(), path.last()) {
        (Some(a), Some(b)) if d(a, b) > 0.0 => len / d(a, b),
        _ => 1.0,
    }
}

/// The paper's closed-loop probe goals: (x1, x2) in {-50, 0, 50}^2 without
/// the origin, x0 = 0 (Fig. 7).
pub fn probe_goals() -> Vec<Vector3<f64>> {
    let mut g = Vec::new();
    for a in [-50.0, 0.0, 50.0] {
        for b in [-50.0, 0.0, 50.0] {
            if a != 0.0 || b != 0.0 {
                g.push(Vector3::new(0.0, a, b));
            }
        }
    }
    g
}

/// Drives the hand to `goal` with the agent's closed loop (gaze still)
/// until |x - goal| < `tol` px on a frame or `max_s` seconds pass.
pub fn servo_to(
    body: &mut SimHumanoid,
    agent: &mut Agent,
    goal: &Vector3<f64>,
    tol: f64,
    max_s: f64,
    learn: bool,
) -> Option<ProbeMovement> {
    let t0 = body.time();
    let mut path: Vec<[f64; 2]> = Vec::new();
    let mut start = None;
    let mut last_seq = None;
    let mut reached = false;
    while body.time() - t0 < max_s {
        let obs = body.sense();
        let (cmd, x) = agent.servo_step(&obs, goal, learn);
        let seq = obs.vision.map(|f| f.seq);
        if seq != last_seq {
            last_seq = seq;
            // hand lost: the movement ends there (unreached)
            let Some(x) = x else { break };
            start.get_or_insert(x);
            path.push([x[1], x[2]]);
            if (x - goal).norm() < tol {
                reached = true;
                break;
            }
        }
        let _ = body.act(&cmd);
    }
    let start = start?;
    Some(ProbeMovement {
        goal: *goal,
        start,
        straightness: straightness(&path),
        path,
        reached,
    })
}

/// One iteration of the closed-loop test movement: to each probe goal and
/// back to the fixation point (16 movements; one that starts with the hand
/// out of sight is left out). `None` if the hand was lost for good.
pub fn closed_loop_probe(
    body: &mut SimHumanoid,
    agent: &mut Agent,
    learn: bool,
) -> Option<Vec<ProbeMovement>> {
    let mut out = Vec::new();
    for g in probe_goals() {
        out.extend(servo_to(body, agent, &g, 3.0, 4.0, learn));
        out.extend(servo_to(body, agent, &Vector3::zeros(), 3.0, 4.0, learn));
    }
    (!out.is_empty()).then_some(out)
}
