//! Experiment `reaching` (paper section 6 and 6.1-6.2): 1200 lifelong
//! reaching trials into the reaching box, the hand marker shifted 6 cm
//! sideways from the wrist at trial 500, encoder recalibrations at trials 800 and
//! 1000; per-trial records ([`TrialRow`]), the hand's visual trajectories
//! of representative early trials (Fig. 4), ballistic probes at learning
//! stages (Fig. 5, Table 1) and closed-loop probes (Fig. 7).
//!
//! The loop is the runtime's ([`autoreach_runtime::lifelong`]) (the same target sampler, placement, trial
//! records) plus the perturbation schedule, the probes (on clones, between
//! trials) and an optional per-tick trajectory capture.

use autoreach_behavior::agent::Phase;
use autoreach_behavior::{Agent, TrialOutcome};
use autoreach_learn::LearnerKind;
use autoreach_robot::{Body, SimHumanoid};
use serde::{Deserialize, Serialize};

use crate::job::Job;
use crate::probes::{ballistic_probe, closed_loop_stage, BallisticProbe, ClosedLoopStage};
use autoreach_robot::World;
use autoreach_runtime::lifelong::{self as run, RunError, TargetSampler, Targets, TrialRow};
use autoreach_runtime::{schedule, ScheduledPerturbation};

use crate::setup::Setup;
use crate::stats;

/// Settings of the `reaching` experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReachingSettings {
    /// Reaching trials (paper: 1200).
    pub trials: u64,
    /// The marker shift happens before this trial (paper: 500).
    pub shift_at: u64,
    /// The shift in the forearm frame (m). The paper gives only its size
    /// (6 cm, "like a modification of the links length or the use of a
    /// tool"); we shift along the forearm frame's z, perpendicular to the
    /// forearm, because that is the direction consistent with what the
    /// paper reports: the error jumps to about 62 px (here 49-69 px over
    /// seeds 1-10) and every Table 1 point stays reachable, so the RMSE can
    /// come down again (Fig. 5). Along the forearm (`[0, -0.06, 0]`, a 44%
    /// longer forearm) puts 4 of the 8 Table 1 points out of reach; the
    /// other sideways directions put 1 (x) or 6 (-z) out of reach.
    pub shift_m: [f64; 3],
    /// Encoder recalibrations before these trials (paper: about 800, 1000).
    pub recalibrations: Vec<u64>,
    /// Standard deviation of each recalibration's encoder offsets (deg).
    /// The paper gives no value ("small changes"): 1 deg is our choice.
    pub recalibration_sigma_deg: f64,
    /// Stages (trials done) of the ballistic probes (Fig. 5).
    pub ballistic_stages: Vec<u64>,
    /// Stages of the closed-loop probes (Fig. 7; paper: 25, 100, 500, 1200).
    pub closed_loop_stages: Vec<u64>,
    /// Trials whose hand trajectory is captured (Fig. 4).
    pub capture_trials: Vec<u64>,
    /// A trial longer than this (body s) aborts the run; none (the
    /// default): the agent's own limit, [`run::trial_limit_s`].
    pub max_trial_s: Option<f64>,
    /// The learner of all four maps, replacing the agent config's choices
    /// (LWPR for the learner comparison); none: as `agent` says per map
    /// (by default RFWR, the paper's).
    #[serde(default)]
    pub learner: Option<LearnerKind>,
    /// The analytic baseline instead of learned maps: the agent uses the
    /// body file's nominal model and learns nothing (experiment `analytic`).
    #[serde(default)]
    pub analytic: bool,
    /// Body, agent and, optionally, a schedule of the user's that replaces
    /// the one above (then `shift_at` is the first scheduled trial, so the
    /// pre- and post-perturbation metrics refer to that perturbation).
    #[serde(default)]
    pub setup: Setup,
}

impl ReachingSettings {
    /// The paper's protocol: 1200 trials, shift at 500, recalibrations at
    /// 800 and 1000; ballistic probes at 0, 25, 50, 100, 200, ..., 1200 and
    /// densely after the shift (510, 525, 550, 575).
    pub fn paper() -> Self {
        let mut ballistic = vec![0, 25, 50];
        ballistic.extend((1..=12).map(|k| 100 * k));
        ballistic.extend([510, 525, 550, 575, 650, 750, 810, 850, 1010, 1050]);
        ballistic.sort_unstable();
        Self {
            trials: 1200,
            shift_at: 500,
            shift_m: [0.0, 0.0, 0.06],
            recalibrations: vec![800, 1000],
            recalibration_sigma_deg: 1.0,
            ballistic_stages: ballistic,
            closed_loop_stages: vec![25, 100, 500, 1200],
            capture_trials: vec![0, 2, 5, 10, 25, 50, 200, 499],
            max_trial_s: None,
            learner: None,
            analytic: false,
            setup: Setup::default(),
        }
    }

    /// `--quick`: every trial number of [`Self::paper`] scaled by `f` (0 <
    /// f <= 1), duplicates removed; the same code runs.
    pub fn scaled(f: f64) -> Self {
        let p = Self::paper();
        let s = |t: u64| ((t as f64) * f).round() as u64;
        let v = |xs: &[u64]| {
            let mut o: Vec<u64> = xs.iter().map(|&t| s(t)).collect();
            o.dedup();
            o
        };
        Self {
            trials: s(p.trials),
            shift_at: s(p.shift_at),
            recalibrations: v(&p.recalibrations),
            ballistic_stages: v(&p.ballistic_stages),
            closed_loop_stages: v(&p.closed_loop_stages),
            capture_trials: v(&p.capture_trials),
            ..p
        }
    }

    /// The quick protocol: [`Self::scaled`] by 1/4 (300 trials).
    pub fn quick() -> Self {
        Self::scaled(0.25)
    }

    /// Metric key of the ballistic RMSE at the shift, named by its trial
    /// (`ballistic.rmse_px_at_500`; quick: `_at_125`).
    pub fn rmse_at_shift_key(&self) -> String {
        format!("ballistic.rmse_px_at_{}", self.shift_at)
    }

    /// Metric key of the ballistic RMSE at the end (`..._at_1200`).
    pub fn rmse_at_end_key(&self) -> String {
        format!("ballistic.rmse_px_at_{}", self.trials)
    }

    /// Metric key of the closed-loop straightness at the end
    /// (`closed_loop.straightness_at_1200`).
    pub fn straightness_at_end_key(&self) -> String {
        format!("closed_loop.straightness_at_{}", self.trials)
    }
}

/// One point of a captured hand trajectory (Fig. 4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    /// Trial index.
    pub trial: u64,
    /// Body time since the trial began (s).
    pub t_s: f64,
    /// x1 of the hand (mean horizontal px, ground truth, no noise).
    pub x1: f64,
    /// x2 of the hand (mean vertical px).
    pub x2: f64,
    /// In the closed-loop phase (else the open loop).
    pub closed_loop: bool,
}

/// What one perturbation did and when.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerturbationEvent {
    /// Applied before this trial.
    pub trial: u64,
    /// The perturbation's kind (`marker_shift`, `recalibration`, ...).
    pub kind: String,
}

/// The records of one `reaching` run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReachingRecords {
    /// The seed (body, agent; the targets use a stream derived from it).
    pub seed: u64,
    /// The settings.
    pub settings: ReachingSettings,
    /// One row per trial.
    pub trials: Vec<TrialRow>,
    /// Perturbations applied.
    pub events: Vec<PerturbationEvent>,
    /// Ballistic probes (Fig. 5).
    pub ballistic: Vec<BallisticProbe>,
    /// Closed-loop probes (Fig. 7).
    pub closed_loop: Vec<ClosedLoopStage>,
    /// Captured trajectories (Fig. 4).
    pub trajectories: Vec<TrajectoryPoint>,
    /// Change-aware forgetting (when on): the alarms of the forward and
    /// the inverse map's detectors after each trial; empty when off.
    #[serde(default)]
    pub alarms: Vec<[u64; 2]>,
}

/// One trial, like [`run::run_trial`], capturing the hand's (x1, x2) each
/// tick of the open and closed loops into `out` when `capture`.
pub fn trial_capturing(
    body: &mut SimHumanoid,
    agent: &mut Agent,
    max_s: f64,
    capture: bool,
    out: &mut Vec<TrajectoryPoint>,
) -> Result<TrialOutcome, RunError> {
    if !capture {
        return run::run_trial(body, agent, max_s, &mut Default::default());
    }
    let start = body.time();
    let trial = agent.trials_done();
    loop {
        let obs = body.sense();
        let cmd = agent.step(&obs);
        let _ = body.act(&cmd);
        let closed = match agent.phase() {
            Phase::OpenLoop { .. } => Some(false),
            Phase::ClosedLoop { .. } => Some(true),
            _ => None,
        };
        if let (Some(closed_loop), Some(x)) = (closed, body.hand_visual_state()) {
            out.push(TrajectoryPoint {
                trial,
                t_s: body.time() - start,
                x1: x[1],
                x2: x[2],
                closed_loop,
            });
        }
        if let Some(o) = agent.take_outcome() {
            return Ok(o);
        }
        if body.time() - start > max_s {
            return Err(RunError::Stuck { trial, max_s });
        }
    }
}

/// The `reaching` experiment as a resumable [`Job`]: one unit per trial,
/// with the perturbations due before it and the probes due after it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReachingJob {
    sim: SimHumanoid,
    agent: Agent,
    sampler: TargetSampler,
    schedule: Vec<ScheduledPerturbation>,
    rec: ReachingRecords,
}

impl ReachingJob {
    /// A fresh body and agent for `seed`, probed at stage 0.
    pub fn new(settings: &ReachingSettings, seed: u64) -> Result<Self, RunError> {
        let mut settings = settings.clone();
        let (sim, agent) = settings
            .setup
            .fresh(settings.learner, settings.analytic, seed)?;
        let schedule = match settings.setup.schedule(seed)? {
            Some(s) => {
                settings.shift_at = s.first().map_or(settings.trials, |p| p.before_trial);
                s
            }
            None => schedule::paper(
                settings.shift_at,
                settings.shift_m,
                &settings.recalibrations,
                settings.recalibration_sigma_deg,
                seed,
            ),
        };
        let mut job = Self {
            sim,
            agent,
            sampler: TargetSampler::new(Targets::Reaching, run::target_stream(seed)),
            schedule,
            rec: ReachingRecords {
                seed,
                trials: Vec::with_capacity(settings.trials as usize),
                settings,
                events: Vec::new(),
                ballistic: Vec::new(),
                closed_loop: Vec::new(),
                trajectories: Vec::new(),
                alarms: Vec::new(),
            },
        };
        job.probe(0);
        Ok(job)
    }

    /// The records so far (all of them once the job is done).
    pub fn records(self) -> ReachingRecords {
        self.rec
    }

    /// The probes due at stage `t` (trials done), on clones.
    fn probe(&mut self, t: u64) {
        let s = &self.rec.settings;
        if s.ballistic_stages.contains(&t) {
            let p = ballistic_probe(&self.sim, &self.agent, t, false);
            self.rec.ballistic.push(p);
        }
        if s.closed_loop_stages.contains(&t) {
            let p = closed_loop_stage(&self.sim, &self.agent, t);
            self.rec.closed_loop.push(p);
        }
    }
}

impl Job for ReachingJob {
    type Error = RunError;
    const KIND: &'static str = "reaching";

    fn done(&self) -> u64 {
        self.rec.trials.len() as u64
    }

    fn total(&self) -> u64 {
        self.rec.settings.trials
    }

    fn check(&self) -> Result<(), String> {
        self.agent.check().map_err(|e| format!("its agent: {e}"))
    }

    fn step(&mut self) -> Result<(), RunError> {
        let t = self.done();
        // what this trial's schedule asks for (copied: self is mutated below)
        let s = &self.rec.settings;
        let probe_after = s.ballistic_stages.contains(&t);
        let capture = s.capture_trials.contains(&t);
        let max_trial_s = s
            .max_trial_s
            .unwrap_or_else(|| run::trial_limit_s(&self.sim, &self.agent));
        run::apply_scheduled(&mut self.sim, &self.schedule, t)?;
        let due = self.schedule.iter().filter(|p| p.before_trial == t);
        let mut perturbed = false;
        for p in due {
            self.rec.events.push(PerturbationEvent {
                trial: t,
                kind: p.perturbation.kind().into(),
            });
            perturbed = true;
        }
        if perturbed && probe_after {
            let p = ballistic_probe(&self.sim, &self.agent, t, true);
            self.rec.ballistic.push(p);
        }
        let (target, reachable) = self.sampler.draw(&self.sim)?;
        self.sim.place_target(&target);
        let o = trial_capturing(
            &mut self.sim,
            &mut self.agent,
            max_trial_s,
            capture,
            &mut self.rec.trajectories,
        )?;
        self.rec
            .trials
            .push(run::row(&self.sim, &o, Some((target, reachable))));
        self.rec.alarms.extend(o.alarms);
        self.probe(t + 1);
        Ok(())
    }
}

impl ReachingRecords {
    /// Success rate over trials from index `from` on (`reaching.success_rate_after_25`).
    pub fn success_rate_from(&self, from: usize) -> Option<f64> {
        stats::fraction(self.trials.get(from..)?, |r| r.success)
    }

    /// The ballistic probe at `stage` (after the perturbation when `after`).
    pub fn probe(&self, stage: u64, after: bool) -> Option<&BallisticProbe> {
        self.ballistic
            .iter()
            .find(|p| p.stage == stage && p.after_perturbation == after)
    }

    /// RMSE (px) of the probe before the marker shift.
    pub fn rmse_at_shift(&self) -> Option<f64> {
        self.probe(self.settings.shift_at, false)?.rmse()
    }

    /// RMSE (px) right after the marker shift (paper: 62 px).
    pub fn rmse_after_shift(&self) -> Option<f64> {
        self.probe(self.settings.shift_at, true)?.rmse()
    }

    /// RMSE (px) at the end.
    pub fn rmse_at_end(&self) -> Option<f64> {
        self.probe(self.settings.trials, false)?.rmse()
    }

    /// Trials after the shift until the first probe whose RMSE is back to
    /// at most `factor` times the pre-shift RMSE (`None`: never).
    pub fn trials_to_recover_from_shift(&self, factor: f64) -> Option<u64> {
        self.trials_to_recover_from(self.settings.shift_at, factor)
    }

    /// Trials after the perturbation before trial `at` until the first
    /// later probe whose RMSE is at most `factor` times the probe's just
    /// before it (`None`: never, or no probe before it).
    pub fn trials_to_recover_from(&self, at: u64, factor: f64) -> Option<u64> {
        let pre = self.probe(at, false)?.rmse()?;
        self.ballistic
            .iter()
            .filter(|p| p.stage > at)
            .find(|p| p.rmse().is_some_and(|r| r <= factor * pre))
            .map(|p| p.stage - at)
    }

    /// Change-aware forgetting's detector alarms (forward, inverse map)
    /// raised before trial `t` (`None`: the option was off).
    pub fn alarms_before(&self, t: u64) -> Option<[u64; 2]> {
        if self.alarms.is_empty() {
            return None;
        }
        let n = (t as usize).min(self.alarms.len());
        Some(n.checked_sub(1).map_or([0, 0], |i| self.alarms[i]))
    }

    /// Mean forward-map error before update (deg, Fig. 6) over the last `n`
    /// trials that fixated the hand with a prediction.
    pub fn forward_error_last(&self, n: usize) -> Option<f64> {
        let v: Vec<f64> = self
            .trials
            .iter()
            .rev()
            .filter_map(|t| t.fwd_error_before_update_deg)
            .take(n)
            .collect();
        stats::mean(&v)
    }

    /// Median closed-loop straightness at the last probe stage.
    pub fn straightness_at_end(&self) -> Option<f64> {
        self.closed_loop
            .iter()
            .find(|s| s.stage == self.settings.trials)?
            .median_straightness()
    }
}
