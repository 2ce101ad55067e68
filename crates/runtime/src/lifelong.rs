//! The lifelong run (paper section 5.4 and the 1200-trial experiment of
//! section 6): trial after trial on any [`Body`], one row per trial, a
//! summary, checkpoints.
//!
//! A trial: the perturbations scheduled before it are applied, a target is
//! presented, the agent runs the trial to its outcome (attend, fixate, open
//! loop, closed loop, fixate the hand), and its [`TrialRow`] is recorded.
//!
//! With a [`World`] (a simulator): targets are drawn uniformly in the
//! body's reaching box, rejected until the fixated point is reachable for
//! the *current* body (or in the reachable-space box with no rejection),
//! and put at the fixation point of the drawn head configuration; the row
//! carries the ground truth (reachability, ballistic error on a copy).
//! Without one (a real robot): the lab shows the objects, the attention
//! system finds them, and the ground-truth columns stay empty.
//!
//! Resumable: [`run_resumable`] carries the loop's own state in a
//! [`RunProgress`] and, with a [`Checkpointer`], writes the whole run
//! ([`RunCheckpoint`]: agent, body state if the body can save one,
//! progress) every N trials; resuming from it gives the same rows and the
//! same deterministic summary fields as the uninterrupted run.

use std::time::Instant;

use autoreach_behavior::{Agent, BehaviorError, TrialOutcome};
use autoreach_robot::{Body, TargetRegion, World};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{self, CheckpointError, Checkpointer};
use crate::schedule::ScheduledPerturbation;

/// Where targets are drawn (bodies with a [`World`] only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Targets {
    /// The reaching box, reachable targets only (section 6).
    #[default]
    Reaching,
    /// The reachable-space box, reachable or not (section 6.3).
    ReachableSpace,
}

impl Targets {
    fn region(self) -> TargetRegion {
        match self {
            Targets::Reaching => TargetRegion::Reaching,
            Targets::ReachableSpace => TargetRegion::ReachableSpace,
        }
    }
}

/// Settings of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
    /// Number of trials.
    pub trials: u64,
    /// The run's seed as the user gave it (also the body's and the
    /// agent's); targets come from a stream of their own,
    /// [`target_stream`] of it.
    pub seed: u64,
    /// Target distribution.
    pub targets: Targets,
    /// Trials per block of the summary. Default 50: 24 blocks in the
    /// paper's 1200 trials, fine enough to show the first 25 trials'
    /// failures and the recovery after a perturbation.
    pub block: usize,
    /// A trial longer than this (body clock, s) aborts the run: the agent
    /// is stuck. None (the default): [`trial_limit_s`], derived from the
    /// agent's own timeouts, so that every valid configuration fits.
    #[serde(default)]
    pub max_trial_s: Option<f64>,
    /// Perturbation schedule, applied in order before their trials.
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
            max_trial_s: None,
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
    /// A trial ran past its time limit.
    #[error("trial {trial} did not end within {max_s} s of body time (the agent is stuck)")]
    Stuck {
        /// Trial index.
        trial: u64,
        /// The limit.
        max_s: f64,
    },
    /// A scheduled perturbation was refused by the body, or the body has
    /// no [`World`] to apply it.
    #[error("perturbation before trial {trial}: {reason}")]
    Perturbation {
        /// Trial index.
        trial: u64,
        /// The body's reason.
        reason: String,
    },
    /// A perturbation schedule that cannot be used here.
    #[error("perturbation schedule: {0}")]
    Schedule(String),
    /// Writing or reading a checkpoint failed.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The agent could not be built from its configuration.
    #[error("building the agent")]
    Agent(#[source] BehaviorError),
    /// The body reported a failure ([`Body::fault`]).
    #[error("trial {trial}: the body failed: {reason}")]
    Body {
        /// Trial index.
        trial: u64,
        /// The body's report.
        reason: String,
    },
    /// The body could not save or restore its state.
    #[error("body state: {0}")]
    BodyState(String),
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
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrialRow {
    /// Trial index, from 0.
    pub index: u64,
    /// Target head configuration (encoder deg): vergence. The drawn one
    /// with a [`World`], else the one the agent fixated (empty if none).
    pub target_vergence_deg: Option<f64>,
    /// Target yaw (encoder deg).
    pub target_yaw_deg: Option<f64>,
    /// Target pitch (encoder deg).
    pub target_pitch_deg: Option<f64>,
    /// Whether the target was reachable for the body (ground truth; empty
    /// without a [`World`]).
    pub target_reachable: Option<bool>,
    /// Reached.
    pub success: bool,
    /// How the trial ended.
    pub outcome: String,
    /// Body-clock duration (s).
    pub duration_s: f64,
    /// Ground-truth visual error (px) of the hand at the ballistic target
    /// posture with the head at the target fixation (open loop only, on a
    /// copy of the body; empty without a [`World`]).
    pub ballistic_error_px: Option<f64>,
    /// |x| the agent saw when its open loop handed over (px): the
    /// ballistic error by real execution.
    pub handover_error_px: Option<f64>,
    /// Forward-map prediction error before its update (deg, Fig. 6).
    pub fwd_error_before_update_deg: Option<f64>,
    /// alpha(N) of the ballistic motion (eq. 6).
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
    /// The reachable-space map learned `(target, S = 0)` from this trial.
    pub zero_label: bool,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Trials run.
    pub trials: u64,
    /// The run's seed.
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
    /// Median wall time of one tick, agent.step + body.act (us, to within
    /// 9%: a histogram bucket); of the last segment only in a resumed run
    /// (not deterministic).
    pub tick_us_p50: f64,
    /// 99th percentile of the tick wall time (us); like `tick_us_p50`.
    pub tick_us_p99: f64,
    /// 99th percentile of agent.step alone (us); like `tick_us_p50`.
    pub agent_us_p99: f64,
    /// 99th percentile of body.act alone (us: for the simulator, its
    /// dynamics, rendering and segmentation); like `tick_us_p50`.
    pub body_us_p99: f64,
    /// Body time simulated (s).
    pub body_time_s: f64,
    /// Change-aware forgetting (only when on): alarms of the forward map's
    /// change detector over the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fwd_alarms: Option<u64>,
    /// Alarms of the inverse map's change detector (when on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inv_alarms: Option<u64>,
}

/// The fields of [`RunSummary`] that report wall-clock time: the only ones
/// that differ between two runs of the same seed.
pub const WALL_CLOCK_FIELDS: [&str; 5] = [
    "wall_s",
    "tick_us_p50",
    "tick_us_p99",
    "agent_us_p99",
    "body_us_p99",
];

/// Draws target head configurations in a [`World`]'s target regions.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TargetSampler {
    rng: ChaCha8Rng,
    targets: Targets,
}

/// The seed of the target stream of a run seeded `seed`: apart from the
/// body's and the agent's streams, which take `seed` itself (the xor is
/// the bytes of "target").
pub fn target_stream(seed: u64) -> u64 {
    seed ^ 0x7461_7267_6574
}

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

    /// Next target head configuration in clear view of the robot
    /// ([`World::in_clear_view`]) and whether it is reachable for the
    /// world's current body.
    pub fn draw(&mut self, world: &dyn World) -> Result<(Vector3<f64>, bool), RunError> {
        let (lo, hi) = world.target_region(self.targets.region());
        for _ in 0..MAX_DRAWS {
            let q = Vector3::from_fn(|i, _| lo[i] + (hi[i] - lo[i]) * self.rng.random::<f64>());
            if !world.in_clear_view(&q) {
                continue;
            }
            let reachable = world.reachable(&q);
            if reachable || self.targets == Targets::ReachableSpace {
                return Ok((q, reachable));
            }
        }
        Err(RunError::NoTarget { draws: MAX_DRAWS })
    }
}

/// Runs one trial to its outcome, timing each tick into `ticks`.
pub fn run_trial<B: Body + ?Sized>(
    body: &mut B,
    agent: &mut Agent,
    max_s: f64,
    ticks: &mut TickHistogram,
) -> Result<TrialOutcome, RunError> {
    let start = body.time();
    loop {
        let obs = body.sense();
        let t0 = Instant::now();
        let cmd = agent.step(&obs);
        let t1 = Instant::now();
        // a refused command holds the body still; the agent goes on
        let _ = body.act(&cmd);
        let ns = |d: std::time::Duration| u32::try_from(d.as_nanos()).unwrap_or(u32::MAX);
        ticks.add_parts(ns(t1 - t0), ns(t1.elapsed()));
        if let Some(reason) = body.fault() {
            return Err(RunError::Body {
                trial: agent.trials_done(),
                reason,
            });
        }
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

/// Body time (s) added to [`AgentConfig::max_trial_s`] for what it
/// leaves out: the wait for a fresh frame before a trial and a frame's
/// latency at each phase change (a few tenths of a second in all on the
/// simulated body; 10 s leaves room for slow cameras).
///
/// [`AgentConfig::max_trial_s`]: autoreach_behavior::AgentConfig::max_trial_s
pub const TRIAL_MARGIN_S: f64 = 10.0;

/// The time limit of one trial of `agent` on `body` (body clock, s): the
/// longest trial its configuration allows plus [`TRIAL_MARGIN_S`]. Only a
/// stuck agent reaches it.
pub fn trial_limit_s<B: Body + ?Sized>(body: &B, agent: &Agent) -> f64 {
    let span = body
        .info()
        .arm_ranges
        .iter()
        .map(|r| r.span())
        .fold(0.0, f64::max);
    agent.config().max_trial_s(span) + TRIAL_MARGIN_S
}

/// The row of one trial. `target` is the drawn target and its ground-truth
/// reachability, when a [`World`] drew one.
pub fn row<B: Body + ?Sized>(
    body: &B,
    o: &TrialOutcome,
    target: Option<(Vector3<f64>, bool)>,
) -> TrialRow {
    let ballistic = match (body.world(), o.ballistic_target, o.target_q_head) {
        (Some(w), Some(q), Some(h)) => w.visual_error_at(&h, &q),
        _ => None,
    };
    let shown = target.map(|t| t.0).or(o.target_q_head);
    let deg = |i: usize| shown.map(|q| q[i].to_degrees());
    TrialRow {
        index: o.index,
        target_vergence_deg: deg(0),
        target_yaw_deg: deg(1),
        target_pitch_deg: deg(2),
        target_reachable: target.map(|t| t.1),
        success: o.success,
        outcome: o.ending.name().to_string(),
        // a whole number of control ticks: rounded to the microsecond so
        // the CSV reads 10.135, not the clock's 10.134999999999991
        duration_s: (o.duration * 1e6).round() / 1e6,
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
        zero_label: o.zero_label,
    }
}

/// Running sums of one block of trials.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
struct BlockSums {
    trials: u64,
    successes: u64,
    ballistic: (f64, u64),
    fwd: (f64, u64),
}

/// What the summary needs of the trials so far, in memory bounded by the
/// number of blocks (not of trials): counts and per-block sums, added in
/// trial order so the means are those of the rows themselves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Totals {
    block: usize,
    trials: u64,
    successes: u64,
    blocks: Vec<BlockSums>,
    /// The detectors' alarms after the latest trial (change-aware
    /// forgetting on; [`Totals::set_alarms`]).
    alarms: (Option<u64>, Option<u64>),
}

impl Totals {
    /// No trials yet, blocks of `block` trials (at least 1).
    pub fn new(block: usize) -> Self {
        Self {
            block: block.max(1),
            trials: 0,
            successes: 0,
            blocks: Vec::new(),
            alarms: (None, None),
        }
    }

    /// Adds one trial's row.
    pub fn add(&mut self, r: &TrialRow) {
        if self.trials.is_multiple_of(self.block as u64) {
            self.blocks.push(BlockSums::default());
        }
        self.trials += 1;
        self.successes += u64::from(r.success);
        if let Some(b) = self.blocks.last_mut() {
            b.trials += 1;
            b.successes += u64::from(r.success);
            if let Some(x) = r.ballistic_error_px {
                b.ballistic.0 += x;
                b.ballistic.1 += 1;
            }
            if let Some(x) = r.fwd_error_before_update_deg {
                b.fwd.0 += x;
                b.fwd.1 += 1;
            }
        }
    }

    /// Records the change detectors' alarm counts (forward, inverse map)
    /// after the latest trial, `TrialOutcome::alarms`.
    pub fn set_alarms(&mut self, alarms: Option<[u64; 2]>) {
        self.alarms = (alarms.map(|a| a[0]), alarms.map(|a| a[1]));
    }

    /// Trials counted.
    pub fn trials(&self) -> u64 {
        self.trials
    }

    /// Success rate so far (0 before any trial).
    pub fn success_rate(&self) -> f64 {
        if self.trials == 0 {
            0.0
        } else {
            self.successes as f64 / self.trials as f64
        }
    }

    fn per_block(&self, f: impl Fn(&BlockSums) -> (f64, u64)) -> Vec<Option<f64>> {
        self.blocks
            .iter()
            .map(|b| {
                let (sum, n) = f(b);
                (n > 0).then(|| sum / n as f64)
            })
            .collect()
    }
}

/// Wall time per control tick as fixed-size histograms, of the whole tick
/// (agent.step + body.act) and of each part: 8 log-spaced buckets per
/// octave from 1 ns to 4 s, so a run of any length costs 6 KB and a
/// percentile is known to within 9% (one bucket).
#[derive(Debug, Clone)]
pub struct TickHistogram {
    tick: Vec<u64>,
    agent: Vec<u64>,
    body: Vec<u64>,
    total: u64,
}

const BUCKETS_PER_OCTAVE: f64 = 8.0;

/// Which time of a tick a percentile is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickPart {
    /// agent.step + body.act.
    Whole,
    /// agent.step.
    Agent,
    /// body.act (the simulator: dynamics, rendering, segmentation).
    Body,
}

impl Default for TickHistogram {
    fn default() -> Self {
        let n = 32 * BUCKETS_PER_OCTAVE as usize;
        Self {
            tick: vec![0; n],
            agent: vec![0; n],
            body: vec![0; n],
            total: 0,
        }
    }
}

fn bucket(ns: u32, len: usize) -> usize {
    ((f64::from(ns.max(1)).log2() * BUCKETS_PER_OCTAVE) as usize).min(len - 1)
}

impl TickHistogram {
    /// Counts one tick of `ns` nanoseconds, not split into its parts.
    pub fn add(&mut self, ns: u32) {
        let k = bucket(ns, self.tick.len());
        self.tick[k] += 1;
        self.total += 1;
    }

    /// Counts one tick whose agent step took `agent_ns` and whose body
    /// step took `body_ns`.
    pub fn add_parts(&mut self, agent_ns: u32, body_ns: u32) {
        self.add(agent_ns.saturating_add(body_ns));
        let (a, b) = (
            bucket(agent_ns, self.agent.len()),
            bucket(body_ns, self.body.len()),
        );
        self.agent[a] += 1;
        self.body[b] += 1;
    }

    /// Ticks counted.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// Percentile `p` in [0, 1] of the whole tick (us).
    pub fn percentile_us(&self, p: f64) -> f64 {
        self.part_percentile_us(TickPart::Whole, p)
    }

    /// Percentile `p` in [0, 1] (us) of one part of the ticks: the
    /// geometric centre of its bucket; 0 when none was counted.
    pub fn part_percentile_us(&self, part: TickPart, p: f64) -> f64 {
        let counts = match part {
            TickPart::Whole => &self.tick,
            TickPart::Agent => &self.agent,
            TickPart::Body => &self.body,
        };
        let total: u64 = counts.iter().sum();
        if total == 0 {
            return 0.0;
        }
        let rank = ((total - 1) as f64 * p).round() as u64;
        let mut seen = 0;
        for (k, &c) in counts.iter().enumerate() {
            seen += c;
            if seen > rank {
                return 2f64.powf((k as f64 + 0.5) / BUCKETS_PER_OCTAVE) / 1000.0;
            }
        }
        0.0
    }
}

/// The lifelong run: `settings.trials` trials, `on_trial` called after each
/// with the row and the totals so far. Returns the rows and the summary.
pub fn run<B: Body + ?Sized>(
    body: &mut B,
    agent: &mut Agent,
    settings: &RunSettings,
    on_trial: impl FnMut(&TrialRow, &Totals),
) -> Result<(Vec<TrialRow>, RunSummary), RunError> {
    let mut progress = RunProgress::new(settings.clone(), body.time());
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
    /// Counts and per-block sums of the trials done.
    pub totals: Totals,
    /// Rows of the trials done, when kept ([`RunProgress::new`]); empty
    /// when the rows stream to a file instead ([`RunProgress::streaming`]).
    pub rows: Vec<TrialRow>,
    keep_rows: bool,
    /// Control ticks stepped so far.
    pub control_ticks: u64,
    /// Body clock when the run started (s).
    pub body_time_start: f64,
    /// Wall time of the segments before the current one (s).
    pub wall_s_before: f64,
    /// Bytes of `trials.csv` that hold the rows done (a run written to a
    /// folder; 0 otherwise).
    pub csv_len: u64,
    /// Free text the caller keeps with the run (the CLI stores its
    /// arguments as JSON), unread by the loop.
    pub meta: String,
}

impl RunProgress {
    /// A run that has not started, on a body whose clock reads
    /// `body_time`, keeping every row in memory.
    pub fn new(settings: RunSettings, body_time: f64) -> Self {
        Self {
            sampler: TargetSampler::new(settings.targets, target_stream(settings.seed)),
            totals: Totals::new(settings.block),
            settings,
            rows: Vec::new(),
            keep_rows: true,
            control_ticks: 0,
            body_time_start: body_time,
            wall_s_before: 0.0,
            csv_len: 0,
            meta: String::new(),
        }
    }

    /// Like [`RunProgress::new`], but keeping no rows: for runs whose rows
    /// go to a file as they come (memory and checkpoints stay small
    /// however long the run).
    pub fn streaming(settings: RunSettings, body_time: f64) -> Self {
        Self {
            keep_rows: false,
            ..Self::new(settings, body_time)
        }
    }

    /// Trials done.
    pub fn trials_done(&self) -> u64 {
        self.totals.trials()
    }

    /// Whether every trial is done.
    pub fn finished(&self) -> bool {
        self.trials_done() >= self.settings.trials
    }

    /// Records a finished trial.
    fn record(&mut self, r: TrialRow) {
        self.totals.add(&r);
        if self.keep_rows {
            self.rows.push(r);
        }
    }
}

/// The whole state of a run, as checkpointed (kind [`RunCheckpoint::KIND`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunCheckpoint {
    /// The agent: maps, controller state, trial counter, RNG.
    pub agent: Agent,
    /// The body's own state ([`Body::save_state`]), if it could save one.
    pub body_state: Option<Vec<u8>>,
    /// The loop's own state.
    pub progress: RunProgress,
}

/// Borrowed form of [`RunCheckpoint`] (same encoding), to save without cloning.
#[derive(Serialize)]
struct RunCheckpointRef<'a> {
    agent: &'a Agent,
    body_state: Option<Vec<u8>>,
    progress: &'a RunProgress,
}

impl RunCheckpoint {
    /// Kind tag of run checkpoints.
    pub const KIND: &'static str = "run";

    /// Reads a run checkpoint, its agent checked ([`Agent::check`]).
    pub fn load(ckpt: &Checkpointer) -> Result<Self, CheckpointError> {
        let c: Self = ckpt.load(Self::KIND)?;
        c.agent.check().map_err(|detail| CheckpointError::Corrupt {
            path: ckpt.path().to_path_buf(),
            detail: format!("its agent: {detail}"),
        })?;
        Ok(c)
    }

    /// Restores the body's saved state into `body` (when the checkpoint
    /// holds one) and returns the agent and the progress to resume with.
    pub fn restore<B: Body + ?Sized>(self, body: &mut B) -> Result<(Agent, RunProgress), RunError> {
        if let Some(s) = &self.body_state {
            body.load_state(s)
                .map_err(|e| RunError::BodyState(e.to_string()))?;
        }
        Ok((self.agent, self.progress))
    }
}

/// Writes the run's state as a [`RunCheckpoint`].
pub fn save_checkpoint<B: Body + ?Sized>(
    ckpt: &Checkpointer,
    body: &B,
    agent: &Agent,
    progress: &RunProgress,
) -> Result<(), CheckpointError> {
    let (job, payload) = encode_run_state(ckpt, body, agent, progress)?;
    checkpoint::write_atomic(
        ckpt.path(),
        &checkpoint::frame(ckpt.path(), RunCheckpoint::KIND, &job, &payload)?,
    )
}

/// The run's state encoded (the payload of a [`RunCheckpoint`] file, to
/// frame with [`checkpoint::frame`]) and the job label it belongs to:
/// `ckpt`'s, else the run's own seed and learner.
pub fn encode_run_state<B: Body + ?Sized>(
    ckpt: &Checkpointer,
    body: &B,
    agent: &Agent,
    progress: &RunProgress,
) -> Result<(String, Vec<u8>), CheckpointError> {
    let state = RunCheckpointRef {
        agent,
        body_state: body.save_state(),
        progress,
    };
    let job = match ckpt.job() {
        Some(j) => j.to_string(),
        None => run_label(progress.settings.seed, agent),
    };
    Ok((job, checkpoint::payload(ckpt.path(), &state)?))
}

/// The job label of a run checkpoint: `run seed S, learner L`.
pub fn run_label(seed: u64, agent: &Agent) -> String {
    format!(
        "run seed {seed}, learner {}",
        agent.config().learner_label()
    )
}

/// The lifelong run from wherever `progress` stands to its last trial,
/// checkpointing with `ckpt` when one is due (after every `every` trials).
/// Scheduled perturbations are applied just before their trial. Returns
/// the summary of all trials.
pub fn run_resumable<B: Body + ?Sized>(
    body: &mut B,
    agent: &mut Agent,
    progress: &mut RunProgress,
    ckpt: Option<&Checkpointer>,
    mut on_trial: impl FnMut(&TrialRow, &Totals),
) -> Result<RunSummary, RunError> {
    let mut ticks = TickHistogram::default();
    let wall = Instant::now();
    while !progress.finished() {
        let row = next_trial(body, agent, progress, &mut ticks)?;
        on_trial(&row, &progress.totals);
        if let Some(c) = ckpt {
            if c.due(progress.trials_done()) {
                let mut p = progress.clone();
                p.wall_s_before += wall.elapsed().as_secs_f64();
                save_checkpoint(c, body, agent, &p)?;
            }
        }
    }
    let wall_s = progress.wall_s_before + wall.elapsed().as_secs_f64();
    Ok(summarise(progress, wall_s, &ticks, body.time()))
}

/// Applies the perturbations scheduled before trial `index` (a body
/// without a [`World`] refuses them).
pub fn apply_scheduled<B: Body + ?Sized>(
    body: &mut B,
    schedule: &[ScheduledPerturbation],
    index: u64,
) -> Result<(), RunError> {
    for p in schedule.iter().filter(|p| p.before_trial == index) {
        let err = |reason: String| RunError::Perturbation {
            trial: index,
            reason,
        };
        let world = body
            .world_mut()
            .ok_or_else(|| err("this body cannot be perturbed by software".into()))?;
        world
            .perturb(&p.perturbation)
            .map_err(|e| err(e.to_string()))?;
    }
    Ok(())
}

/// One trial of the run loop: the perturbations scheduled before it, a
/// target from the sampler (with a [`World`]), the trial, its row recorded
/// in `progress` and returned; each control tick's wall time goes to `ticks`.
pub fn next_trial<B: Body + ?Sized>(
    body: &mut B,
    agent: &mut Agent,
    progress: &mut RunProgress,
    ticks: &mut TickHistogram,
) -> Result<TrialRow, RunError> {
    let index = progress.trials_done();
    apply_scheduled(body, &progress.settings.perturbations, index)?;
    let target = match body.world_mut() {
        Some(w) => {
            let (q, reachable) = progress.sampler.draw(w)?;
            w.place_target(&q);
            Some((q, reachable))
        }
        None => None,
    };
    let before = ticks.total();
    let max_s = progress
        .settings
        .max_trial_s
        .unwrap_or_else(|| trial_limit_s(body, agent));
    let o = run_trial(body, agent, max_s, ticks)?;
    progress.control_ticks += ticks.total() - before;
    let r = row(body, &o, target);
    progress.totals.set_alarms(o.alarms);
    progress.record(r.clone());
    Ok(r)
}

/// The summary of a run from its totals, tick times and the body clock now.
pub fn summarise(
    progress: &RunProgress,
    wall_s: f64,
    ticks: &TickHistogram,
    body_time_now: f64,
) -> RunSummary {
    let t = &progress.totals;
    RunSummary {
        trials: t.trials,
        seed: progress.settings.seed,
        targets: progress.settings.targets,
        block: t.block,
        success_rate: t.success_rate(),
        success_rate_by_block: t
            .per_block(|b| (b.successes as f64, b.trials))
            .into_iter()
            .map(|v| v.unwrap_or(0.0))
            .collect(),
        ballistic_error_px_by_block: t.per_block(|b| b.ballistic),
        fwd_error_deg_by_block: t.per_block(|b| b.fwd),
        wall_s,
        control_ticks: progress.control_ticks,
        tick_us_p50: ticks.percentile_us(0.5),
        tick_us_p99: ticks.percentile_us(0.99),
        agent_us_p99: ticks.part_percentile_us(TickPart::Agent, 0.99),
        body_us_p99: ticks.part_percentile_us(TickPart::Body, 0.99),
        body_time_s: body_time_now - progress.body_time_start,
        fwd_alarms: t.alarms.0,
        inv_alarms: t.alarms.1,
    }
}
