//! The [`Agent`]: goal-directed exploration (paper section 5.4) as an
//! explicit state machine over the controllers of 5.1-5.3, owning the four
//! learned maps, stepping once per control tick from an [`Observation`] to a
//! [`Command`], and reporting each trial's [`TrialOutcome`].
//!
//! A trial: attend (wait for a fresh frame) -> fixate the target (gaze
//! controller, search pattern if unseen) -> open loop (eq. 3 posture,
//! minimum-jerk) -> closed loop (eqs. 9-10) once the hand is in the central
//! square of both images or the ballistic motion ends with the hand
//! visible -> success (|x| < tol), or failure (error grew too much, timeout,
//! hand not visible after the ballistic motion) -> fixate the hand -> done.
//! With `adapt.ballistic_sample_px` a ballistic motion that misses is
//! followed by a fixation of the hand (a second forward-map sample) and the
//! head's return to the target before the closed loop.
//! Training, with no separate babbling phase: the inverse and initialization
//! maps on every pair of consecutive frames with the hand visible during
//! the open and closed loops; whenever the hand is fixated the forward map
//! `fwd(q_arm) -> q_head` and the reachable map `(q_head, 1)`; after a
//! failed reach also `(target q_head, 0)` (optionally only when the reach
//! showed the target out of reach: [`crate::reachable::shows_unreachable`]).
//!
//! Sensing latency: a frame's detections arrive after its exposure, and the
//! encoders may lag the body clock too. Every use of a frame together with
//! joint angles (training pairs, the forward-map and reachable-map samples,
//! the fixated target's head configuration) pairs it with the encoders at
//! the frame's exposure time, interpolated from a short history of
//! readings ([`EncoderHistory`]). With current frames and encoders this is
//! exactly the current reading.

use autoreach_learn::{Learner, OnlineRegressor, Persist};
use autoreach_robot::{BodyInfo, Command, Observation, StereoPoint};
use nalgebra::{Vector3, Vector4};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

use crate::adapt::MapAdapter;
use crate::analytic::NominalModel;
use crate::closed_loop::{
    respect_limits, stopped_at_wall, ClosedLoopController, InitMap, InverseMap, Source,
};
use crate::config::{AgentConfig, ZeroLabels};
use crate::error::{BehaviorError, Result};
use crate::gaze::{GazeController, Sight};
use crate::map::Map;
use crate::models::Models;
use crate::open_loop::{alpha, InversionStatus, Inverter, MinJerk, Synergies};
use crate::reachable::{shows_unreachable, ReachableMap};
use crate::residual::Residual;
use crate::trial::Trial;
pub use crate::trial::{AllMapStats, Ending, MapStats, Phase, TrialOutcome};

/// Tracking gain of the ballistic motion around its minimum-jerk reference
/// (1/s). With a first-order actuator lag tau the tracking loop has damping
/// 1 / (2 sqrt(gain tau)): 0.65 for the slowest joint of a realistic arm
/// (60 ms), so 10/s stands.
const TRACK_GAIN: f64 = 10.0;

/// Encoder readings kept for pairing frames with (s of body clock): the
/// longest a detection can be late (a frame period plus processing, about
/// 0.15 s) with a wide margin.
const HISTORY_S: f64 = 0.5;

/// A forward-map sample needs the arm still: its encoders moved less than
/// this (deg) over [`STILL_S`] before the frame (1 deg/s; the slowest
/// joint's 60 ms lag has decayed a 40 deg/s motion below it in 0.2 s).
const STILL_DEG: f64 = 0.1;

/// The span of the stillness test (s).
const STILL_S: f64 = 0.1;

/// The head's return to a remembered fixation: proportional gain (1/s; a
/// 0.1 s time constant, four times the neck's 25 ms lag) and the tolerance
/// at the frame's exposure (deg; 0.05 deg is a fifth of a pixel's
/// worth of gaze error, so the target is where the first fixation left it).
const RETURN_GAIN: f64 = 10.0;
const RETURN_TOL_DEG: f64 = 0.05;

/// One encoder reading with the phase it was taken in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Reading {
    /// When the encoders were sampled (s).
    t: f64,
    q_arm: Vector4<f64>,
    q_head: Vector3<f64>,
    /// The arm was under the open or closed loop.
    moving: bool,
}

/// A short history of encoder readings, oldest first, to find the joint
/// angles at a vision frame's exposure time.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EncoderHistory {
    readings: VecDeque<Reading>,
}

impl EncoderHistory {
    fn push(&mut self, r: Reading) {
        // a reading no newer than the last (a repeated sample) replaces it
        while self.readings.back().is_some_and(|b| b.t >= r.t) {
            self.readings.pop_back();
        }
        self.readings.push_back(r);
        while self.readings.front().is_some_and(|f| f.t < r.t - HISTORY_S) {
            self.readings.pop_front();
        }
    }

    /// The encoders at time `t`: the reading taken at `t` exactly, else
    /// linear interpolation between the readings around it (the nearest
    /// one outside the history's span); `moving` of the reading at or
    /// before `t`. None when empty.
    fn at(&self, t: f64) -> Option<Reading> {
        let r = &self.readings;
        let k = r.partition_point(|x| x.t < t);
        match (k.checked_sub(1).and_then(|i| r.get(i)), r.get(k)) {
            (_, Some(b)) if b.t == t => Some(*b),
            (Some(a), Some(b)) => {
                let w = (t - a.t) / (b.t - a.t);
                Some(Reading {
                    t,
                    q_arm: a.q_arm + (b.q_arm - a.q_arm) * w,
                    q_head: a.q_head + (b.q_head - a.q_head) * w,
                    moving: a.moving,
                })
            }
            (Some(a), None) => Some(*a),
            (None, b) => b.copied(),
        }
    }
}

/// Bounds of the body in the agent's own serialisable form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Limits {
    dt: f64,
    arm_lo: Vector4<f64>,
    arm_hi: Vector4<f64>,
    arm_vmax: Vector4<f64>,
    head_vmax: Vector3<f64>,
}

/// The state at the exposure of the frame before the current one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct FrameMemo {
    seq: u64,
    q_arm: Vector4<f64>,
    q_head: Vector3<f64>,
    hand: Option<Vector3<f64>>,
    moving: bool,
}

/// The reaching agent of section 5: controllers, the four maps, the
/// exploration state machine. Deterministic: the same seed and the same
/// observations give the same commands. `Clone` and serde-serialisable
/// whole (checkpoints).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Agent {
    config: AgentConfig,
    limits: Limits,
    gaze: GazeController,
    synergies: Synergies,
    inverter: Inverter,
    closed: ClosedLoopController,
    /// The four maps, learned or (the analytic baseline) replaced by the
    /// nominal model.
    models: Models,
    /// Change-aware forgetting of the forward and inverse maps (option).
    adapt: Option<Box<[MapAdapter; 2]>>,
    rng: ChaCha8Rng,
    phase: Phase,
    trial: Trial,
    trials_done: u64,
    last_frame: Option<FrameMemo>,
    last_seq: Option<u64>,
    /// Encoder readings of the last `HISTORY_S`.
    history: EncoderHistory,
    /// The encoders at the exposure of the latest frame.
    frame_q: Option<(Vector4<f64>, Vector3<f64>)>,
    hand: Sight,
    target: Sight,
    outcome: Option<TrialOutcome>,
    ticks: u64,
    /// The visuo-arm inverse map learns nothing from frame pairs
    /// ([`Self::freeze_inverse_map`]); not part of a checkpoint.
    #[serde(skip)]
    inverse_frozen: bool,
}

impl Agent {
    /// A newborn agent: empty maps, the synergies as its only knowledge,
    /// exploration noise from `ChaCha8Rng::seed_from_u64(seed)`.
    pub fn new(config: AgentConfig, body: &BodyInfo, seed: u64) -> Result<Self> {
        config.validate()?;
        if !(body.control_dt > 0.0 && body.control_dt.is_finite()) {
            return Err(BehaviorError::Body(format!(
                "control_dt must be in (0, inf), got {}",
                body.control_dt
            )));
        }
        let limits = Limits {
            dt: body.control_dt,
            arm_lo: Vector4::from_fn(|i, _| body.arm_ranges[i].min()),
            arm_hi: Vector4::from_fn(|i, _| body.arm_ranges[i].max()),
            arm_vmax: body.arm_max_velocity,
            head_vmax: body.head_max_velocity,
        };
        Ok(Self {
            gaze: GazeController::for_body(&config.gaze, body)
                .with_learned_map(&config.maps.gaze)?,
            synergies: Synergies::new(&config.open_loop, body),
            inverter: Inverter::new(&config.open_loop),
            closed: ClosedLoopController::new(&config.closed_loop),
            models: Models::new(
                &config.maps,
                config.closed_loop.fallback_rad_per_px,
                config.adapt.residual_forgetting.map(|l| {
                    let centre = (limits.arm_lo + limits.arm_hi) * 0.5;
                    let r = Residual::polynomial(l, config.adapt.residual_degree, centre);
                    if config.adapt.residual_keep {
                        r.keeping()
                    } else {
                        r
                    }
                }),
            )?,
            adapt: match config.adapt.enabled {
                true => Some(Box::new([
                    MapAdapter::new(&config.adapt.forward, "forward")?,
                    MapAdapter::new(&config.adapt.inverse, "inverse")?,
                ])),
                false => None,
            },
            rng: ChaCha8Rng::seed_from_u64(seed),
            phase: Phase::Attend {
                after_seq: None,
                after_time: None,
            },
            trial: Trial::new(0.0),
            trials_done: 0,
            last_frame: None,
            last_seq: None,
            history: EncoderHistory::default(),
            frame_q: None,
            hand: Sight::Lost,
            target: Sight::Lost,
            outcome: None,
            ticks: 0,
            inverse_frozen: false,
            limits,
            config,
        })
    }

    /// The analytic baseline: the same behaviour (gaze, eqs. 4-5 open loop,
    /// eq. 9 closed loop, exploration) with `model` in place of the learned
    /// forward and inverse maps, and no learning at all: alpha(N) = 0 (no
    /// synergies), nothing is trained. The comparison the paper's
    /// introduction argues from: exact for the body as described, blind to
    /// its changes.
    pub fn analytic(
        config: AgentConfig,
        body: &BodyInfo,
        model: NominalModel,
        seed: u64,
    ) -> Result<Self> {
        let mut a = Self::new(config, body, seed)?;
        a.models.use_nominal(model);
        Ok(a)
    }

    /// The nominal model when this is the analytic baseline.
    pub fn nominal_model(&self) -> Option<&NominalModel> {
        self.models.nominal()
    }

    /// The configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// Checks an agent decoded from bytes (a checkpoint's) before it is
    /// used: its configuration in range, and each map's learner
    /// consistent ([`Persist::check`]: lengths, finite values) with the
    /// dimensions the controllers index it by. A file that passed its
    /// checksum can still have been edited; this turns what would be a
    /// panic deep in a prediction into an error naming the map.
    pub fn check(&self) -> std::result::Result<(), String> {
        self.config
            .validate()
            .map_err(|e| format!("configuration: {e}"))?;
        let m = &self.models;
        let mut maps: Vec<(&str, &Learner, usize, usize)> = vec![
            ("forward", m.forward.learner(), 4, 3),
            ("inverse", m.inverse.model.learner(), 10, 4),
            ("init", m.init.model.learner(), 4, 12),
            ("reachable", m.reachable.model.learner(), 3, 1),
        ];
        if let Some(g) = self.gaze.learned_map() {
            maps.push(("gaze", g.learner(), 3, 9));
        }
        if m.residual.as_ref().is_some_and(Residual::is_malformed) {
            return Err("forward map's correction: not finite or out of range".into());
        }
        for (name, m, n_in, n_out) in maps {
            m.check().map_err(|e| format!("{name} map: {e}"))?;
            if (m.n_in(), m.n_out()) != (n_in, n_out) {
                return Err(format!(
                    "{name} map must map {n_in} inputs to {n_out} outputs, has {} to {}",
                    m.n_in(),
                    m.n_out()
                ));
            }
        }
        if self.synergies.is_malformed() {
            return Err("motor synergies: none, mismatched or not finite".into());
        }
        if self.gaze.is_malformed() {
            return Err("gaze controller: a back-off of a joint other than neck yaw or pitch, or a value not finite".into());
        }
        Ok(())
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Trials finished so far.
    pub fn trials_done(&self) -> u64 {
        self.trials_done
    }

    /// Control ticks stepped so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The outcome of the trial that just ended, once.
    pub fn take_outcome(&mut self) -> Option<TrialOutcome> {
        self.outcome.take()
    }

    /// The arm-head forward map `q_head = fwd(q_arm)`.
    pub fn forward_map(&self) -> &Map<4, 3> {
        &self.models.forward
    }

    /// The visuo-arm inverse map.
    pub fn inverse_map(&self) -> &InverseMap {
        &self.models.inverse
    }

    /// The initialization map.
    pub fn init_map(&self) -> &InitMap {
        &self.models.init
    }

    /// The reachable-space map.
    pub fn reachable_map(&self) -> &ReachableMap {
        &self.models.reachable
    }

    /// Change-aware forgetting's state, forward and inverse map, when on.
    pub fn adapters(&self) -> Option<&[MapAdapter; 2]> {
        self.adapt.as_deref()
    }

    /// Mutable access to the agent's learners, e.g. to freeze or replace
    /// them in a probe.
    pub fn maps_mut(
        &mut self,
    ) -> (
        &mut Map<4, 3>,
        &mut InverseMap,
        &mut InitMap,
        &mut ReachableMap,
    ) {
        let m = &mut self.models;
        (
            &mut m.forward,
            &mut m.inverse,
            &mut m.init,
            &mut m.reachable,
        )
    }

    /// Samples and receptive fields of every map.
    pub fn map_stats(&self) -> AllMapStats {
        self.models.stats()
    }

    /// alpha(N) of eq. 6 for the forward map's current sample count.
    pub fn alpha(&self) -> f64 {
        let o = &self.config.open_loop;
        alpha(self.models.forward.n_updates() as f64, o.alpha_a, o.alpha_b)
    }

    /// The eq. 3 posture for head target `q_head` from arm posture `q_c`:
    /// `alpha q~S + (1 - alpha) q^N`, clamped to the joint box; draws the
    /// synergy noise from the agent's RNG. Returns the posture, alpha and
    /// the inversion status (None: no map yet or null output, q~S alone).
    pub fn open_loop_posture(
        &mut self,
        q_head: &Vector3<f64>,
        q_c: &Vector4<f64>,
    ) -> (Vector4<f64>, f64, Option<InversionStatus>) {
        let qs = self.synergies.sample(q_head, &mut self.rng);
        let (lo, hi) = (self.limits.arm_lo, self.limits.arm_hi);
        let seed = self.synergies.nearest(q_head);
        let (q, a, status) = self.models.open_loop_posture(
            &self.inverter,
            qs,
            seed,
            self.alpha(),
            q_head,
            q_c,
            &lo,
            &hi,
        );
        (Vector4::from_fn(|i, _| q[i].clamp(lo[i], hi[i])), a, status)
    }

    /// One control tick: observation in, joint velocities out. Never fails:
    /// learner errors (non-finite samples) skip the sample.
    pub fn step(&mut self, obs: &Observation) -> Command {
        self.ticks += 1;
        let t = obs.time;
        let moving = matches!(
            self.phase,
            Phase::OpenLoop { .. } | Phase::ClosedLoop { .. }
        );
        let new_frame = self.observe(obs, moving, true);
        let seq = obs.vision.map(|f| f.seq);
        let mut cmd = Command::default();
        match self.phase {
            Phase::Attend {
                after_seq,
                after_time,
            } => {
                let fresh = match (seq, after_seq) {
                    (Some(s), Some(a)) => s > a,
                    (Some(_), None) => true,
                    _ => false,
                } && match (obs.vision, after_time) {
                    (Some(f), Some(end)) => f.time > end,
                    _ => true,
                };
                if fresh {
                    self.trial = Trial::new(t);
                    self.gaze.reset();
                    self.phase = Phase::FixateTarget { since: t };
                    return self.step_fixate_target(obs, t, t, true);
                }
            }
            Phase::FixateTarget { since } => {
                return self.step_fixate_target(obs, t, since, new_frame)
            }
            Phase::OpenLoop { trajectory } => {
                let (_, v_ref) = trajectory.at(t + self.limits.dt);
                // the position error compares like with like: the reference
                // at the encoders' sampling time (late encoders)
                let (q_ref, _) = trajectory.at(obs.encoder_time + self.limits.dt);
                cmd.qdot_arm = v_ref + (q_ref - obs.q_arm) * TRACK_GAIN;
                // sampling misses needs the motion's end: it is not cut
                // short when the hand enters the central square
                let sample = self
                    .config
                    .adapt
                    .ballistic_sample_px
                    .filter(|_| self.models.learns());
                let in_square = sample.is_none() && self.hand_in_central_square(obs);
                let over = trajectory.finished(t);
                if (new_frame && in_square) || over {
                    match self.hand {
                        Sight::Stereo(x) => {
                            self.trial.ballistic_error_px = Some(x.norm());
                            if sample.is_some_and(|px| x.norm() > px) {
                                // the motion ended off the target: stop and
                                // sample the forward map here
                                self.gaze.reset();
                                self.phase = Phase::FixateBallisticHand { since: t };
                                return Command::default();
                            }
                            self.phase = Phase::ClosedLoop {
                                since: t,
                                start_error: x.norm(),
                            };
                            return self.step_closed_loop(obs, t, t, x.norm(), false);
                        }
                        _ if over => {
                            self.fail(Ending::HandNotVisible, t);
                            return Command::default();
                        }
                        _ => {}
                    }
                }
            }
            Phase::ClosedLoop { since, start_error } => {
                return self.step_closed_loop(obs, t, since, start_error, new_frame)
            }
            Phase::FixateBallisticHand { since } => {
                return self.step_fixate_ballistic_hand(obs, t, since, new_frame)
            }
            Phase::RefixateTarget { since } => {
                return self.step_refixate_target(obs, t, since, new_frame)
            }
            Phase::FixateHand { since } => return self.step_fixate_hand(obs, t, since, new_frame),
        }
        self.clamp(cmd)
    }

    /// Takes in a new frame, if any (true), updating the sights and, when
    /// `learn`, training the inverse and initialization maps; `moving`: the
    /// arm is under the open or closed loop.
    fn observe(&mut self, obs: &Observation, moving: bool, learn: bool) -> bool {
        self.history.push(Reading {
            t: obs.encoder_time,
            q_arm: obs.q_arm,
            q_head: obs.q_head,
            moving,
        });
        let new_frame = match (&obs.vision, self.last_seq) {
            (Some(f), Some(s)) => f.seq != s,
            (Some(_), None) => true,
            _ => false,
        };
        if new_frame {
            self.last_seq = obs.vision.map(|f| f.seq);
            if let Some(f) = obs.vision {
                self.hand = Sight::of(&f.hand);
                self.target = Sight::of(&f.target);
                let at = self.history.at(f.time).unwrap_or(Reading {
                    t: f.time,
                    q_arm: obs.q_arm,
                    q_head: obs.q_head,
                    moving,
                });
                self.frame_q = Some((at.q_arm, at.q_head));
                if learn && self.models.learns() {
                    self.learn_from_frame(f.seq, &at, &f.hand);
                } else {
                    self.last_frame = None;
                }
            }
        }
        new_frame
    }

    /// Stop (`true`) or resume the visuo-arm inverse map's learning from
    /// frame pairs; the initialization map goes on learning. With an empty
    /// inverse map frozen, the closed loop runs on the initialization map
    /// alone, as in the paper's Fig. 3. Off in a new agent and after a
    /// checkpoint is loaded.
    pub fn freeze_inverse_map(&mut self, frozen: bool) {
        self.inverse_frozen = frozen;
    }

    /// Closed-loop probe (paper section 6.2, Figs. 7-8): one tick of eq. 9
    /// driving the hand to the visual goal `x_goal` instead of the fixation
    /// point (`f(q, x_goal - x)`), head still, the inverse and initialization
    /// maps learning when `learn`. Returns the command and the hand's
    /// visual state (None when not seen). Outside the trial state machine:
    /// use it between trials (after an outcome).
    pub fn servo_step(
        &mut self,
        obs: &Observation,
        x_goal: &Vector3<f64>,
        learn: bool,
    ) -> (Command, Option<Vector3<f64>>) {
        self.ticks += 1;
        self.observe(obs, true, learn);
        let Sight::Stereo(x) = self.hand else {
            return (Command::default(), None);
        };
        let (v, _) = self.closed_loop_command(false, &obs.q_arm, &obs.q_head, &(x - x_goal));
        (
            self.clamp(Command {
                qdot_arm: v,
                qdot_head: Vector3::zeros(),
            }),
            Some(x),
        )
    }

    /// Eq. 9 (or 10) for visual error `x`, or the nominal law in the
    /// analytic baseline.
    /// `stalled`: the initialization map's law alone
    /// (`closed_loop.stall_s`).
    fn closed_loop_command(
        &self,
        stalled: bool,
        q_arm: &Vector4<f64>,
        q_head: &Vector3<f64>,
        x: &Vector3<f64>,
    ) -> (Vector4<f64>, Source) {
        self.models
            .closed_loop_command(&self.closed, stalled, q_arm, q_head, x)
    }

    fn clamp(&self, mut c: Command) -> Command {
        for i in 0..4 {
            let v = self.limits.arm_vmax[i];
            c.qdot_arm[i] = c.qdot_arm[i].clamp(-v, v);
        }
        for i in 0..3 {
            let v = self.limits.head_vmax[i];
            c.qdot_head[i] = c.qdot_head[i].clamp(-v, v);
        }
        c
    }

    /// The hand inside the central square of both images.
    fn hand_in_central_square(&self, obs: &Observation) -> bool {
        let h = self.config.closed_loop.central_half_width_px;
        let inside =
            |p: &Option<nalgebra::Vector2<f64>>| p.is_some_and(|p| p.x.abs() < h && p.y.abs() < h);
        obs.vision
            .is_some_and(|f| inside(&f.hand.left) && inside(&f.hand.right))
    }

    /// The arm held still, the head gazing at (or searching for) `sight`.
    fn gaze_with_arm_still(
        &mut self,
        sight: Sight,
        q_head: &Vector3<f64>,
        new_frame: bool,
    ) -> Command {
        let v = self.gaze_at(sight, q_head, new_frame);
        self.clamp(Command {
            qdot_arm: Vector4::zeros(),
            qdot_head: v,
        })
    }

    fn gaze_at(&mut self, sight: Sight, q_head: &Vector3<f64>, new_frame: bool) -> Vector3<f64> {
        if new_frame {
            // the image pairs with the head as it was at the exposure
            let exposed = self.frame_q.map_or(*q_head, |(_, h)| h);
            self.gaze.observe(&sight, &exposed);
        }
        match self.gaze.command(&sight, q_head) {
            Some(v) => v,
            None => self.gaze.search_velocity(q_head),
        }
    }

    fn step_fixate_target(
        &mut self,
        obs: &Observation,
        t: f64,
        since: f64,
        new_frame: bool,
    ) -> Command {
        let sight = self.target;
        if new_frame && self.gaze.fixated(&sight) {
            // the head as it was when the fixating frame was exposed
            let q_head = self.frame_q.map_or(obs.q_head, |(_, h)| h);
            self.trial.target_q_head = Some(q_head);
            let r = &self.config.reachable;
            let reachable = &self.models.reachable;
            if r.skip_unreachable && reachable.model.n_updates() >= r.min_samples {
                if let Some(p) = reachable.probability(&q_head) {
                    if p < r.threshold {
                        self.finish(Ending::Skipped, t, None);
                        return Command::default();
                    }
                }
            }
            let (q1, a, status) = self.open_loop_posture(&q_head, &obs.q_arm);
            self.trial.alpha = a;
            self.trial.inversion = status;
            self.trial.ballistic_target = Some(q1);
            let o = &self.config.open_loop;
            self.phase = Phase::OpenLoop {
                trajectory: MinJerk::new(
                    obs.q_arm,
                    q1,
                    t,
                    o.peak_speed_deg_s.to_radians(),
                    o.min_duration_s,
                ),
            };
            return Command::default();
        }
        if t - since > self.config.gaze.timeout_s {
            self.finish(Ending::TargetNotFound, t, None);
            return Command::default();
        }
        self.gaze_with_arm_still(sight, &obs.q_head, new_frame)
    }

    fn step_closed_loop(
        &mut self,
        obs: &Observation,
        t: f64,
        since: f64,
        start_error: f64,
        new_frame: bool,
    ) -> Command {
        let c = &self.config.closed_loop;
        let Sight::Stereo(x) = self.hand else {
            // the hand left the images: the error has grown too much
            self.fail(Ending::ErrorGrew, t);
            return Command::default();
        };
        let err = x.norm();
        if new_frame || t == since {
            if err < c.success_tol_px {
                self.trial.ending = Some(Ending::Reached);
                self.phase = Phase::FixateHand { since: t };
                self.gaze.reset();
                return Command::default();
            }
            if err > c.growth_factor * start_error.max(c.min_abort_px) {
                self.fail(Ending::ErrorGrew, t);
                return Command::default();
            }
            // progress: a tenth off the best error so far
            let best = &mut self.trial.best_error;
            if t == since || err < 0.9 * best.0 {
                *best = (err, t);
            }
            if let Some(stall) = c.stall_s {
                self.trial.stalled |= t - best.1 > stall;
            }
        }
        if t - since > c.timeout_s {
            self.fail(Ending::Timeout, t);
            return Command::default();
        }
        let (v, source) = self.closed_loop_command(self.trial.stalled, &obs.q_arm, &obs.q_head, &x);
        let (lo, hi) = (&self.limits.arm_lo, &self.limits.arm_hi);
        let v = self
            .models
            .with_forward(|f| respect_limits(f, &obs.q_arm, v, lo, hi));
        let k = match source {
            Source::Inverse | Source::Nominal => 0,
            Source::Init => 1,
            Source::Ones => 2,
        };
        self.trial.closed_loop_ticks[k] += 1;
        self.clamp(Command {
            qdot_arm: v,
            qdot_head: Vector3::zeros(),
        })
    }

    /// A failed reach: stop the arm and gaze at the hand.
    fn fail(&mut self, ending: Ending, t: f64) {
        self.trial.ending = Some(ending);
        self.gaze.reset();
        self.phase = Phase::FixateHand { since: t };
    }

    fn step_fixate_hand(
        &mut self,
        obs: &Observation,
        t: f64,
        since: f64,
        new_frame: bool,
    ) -> Command {
        let sight = self.hand;
        if new_frame && self.gaze.fixated(&sight) {
            // Hand fixated: the forward map and the reachable map learn (the
            // analytic baseline only measures its model's error); after a
            // failed reach the reachable map only if so configured.
            let reached = self.trial.ending == Some(Ending::Reached);
            let label = reached || self.config.reachable.label_hand_after_failure;
            self.note_where_the_arm_stopped(&obs.q_arm);
            let err = self.learn_hand_at_frame(obs, true, label);
            let ending = self.trial.ending.unwrap_or(Ending::Timeout);
            self.finish(ending, t, Some(err));
            return Command::default();
        }
        if t - since > self.config.gaze.timeout_s {
            self.note_where_the_arm_stopped(&obs.q_arm);
            let ending = self.trial.ending.unwrap_or(Ending::Timeout);
            self.finish(ending, t, None);
            return Command::default();
        }
        self.gaze_with_arm_still(sight, &obs.q_head, new_frame)
    }

    /// Whether the arm, held still since the reach ended at `q_arm`,
    /// stands against a wall of its workspace: asked once, as the trial
    /// ends (before the forward map learns the posture), and only by the
    /// reachable-space map's evidence rule.
    fn note_where_the_arm_stopped(&mut self, q_arm: &Vector4<f64>) {
        if self.config.reachable.zero_labels == ZeroLabels::Evidence {
            let (lo, hi) = (&self.limits.arm_lo, &self.limits.arm_hi);
            self.trial.arm_at_wall = self
                .models
                .with_forward(|f| stopped_at_wall(f, q_arm, lo, hi));
        }
    }

    /// After a missed ballistic motion (`adapt.ballistic_sample_px`): the
    /// arm holds still, the head fixates the hand, and the forward and
    /// reachable maps learn the posture once the arm is still at the
    /// fixating frame's exposure. Then (or at the gaze timeout, without a
    /// sample) the head goes back to the target.
    fn step_fixate_ballistic_hand(
        &mut self,
        obs: &Observation,
        t: f64,
        since: f64,
        new_frame: bool,
    ) -> Command {
        let sight = self.hand;
        let fixated = new_frame && self.gaze.fixated(&sight) && self.arm_still_at_frame(obs);
        if fixated {
            // no detector: it keeps the paper's one sample per trial, so
            // that its alarm rate does not depend on how often reaches miss
            let _ = self.learn_hand_at_frame(obs, false, true);
        }
        if fixated || t - since > self.config.gaze.timeout_s {
            self.gaze.reset();
            self.phase = Phase::RefixateTarget { since: t };
            return Command::default();
        }
        self.gaze_with_arm_still(sight, &obs.q_head, new_frame)
    }

    /// Back to the target after [`Self::step_fixate_ballistic_hand`], the
    /// arm still: the head returns to the configuration that fixated the
    /// target (joint space, no vision: the hand near the target may hide
    /// it), and once a frame is exposed there the closed loop starts from
    /// where the hand is. Not there within the gaze timeout (a head that
    /// cannot follow its commands): `target_not_found`, the hand then
    /// fixated as after any failure.
    fn step_refixate_target(
        &mut self,
        obs: &Observation,
        t: f64,
        since: f64,
        new_frame: bool,
    ) -> Command {
        let Some(goal) = self.trial.target_q_head else {
            self.fail(Ending::TargetNotFound, t);
            return Command::default();
        };
        let tol = RETURN_TOL_DEG.to_radians();
        let exposed = self.frame_q.map(|(_, h)| h);
        if new_frame && exposed.is_some_and(|h| (h - goal).amax() < tol) {
            let Sight::Stereo(x) = self.hand else {
                self.fail(Ending::HandNotVisible, t);
                return Command::default();
            };
            self.phase = Phase::ClosedLoop {
                since: t,
                start_error: x.norm(),
            };
            return self.step_closed_loop(obs, t, t, x.norm(), false);
        }
        if t - since > self.config.gaze.timeout_s {
            self.fail(Ending::TargetNotFound, t);
            return Command::default();
        }
        self.clamp(Command {
            qdot_arm: Vector4::zeros(),
            qdot_head: (goal - obs.q_head) * RETURN_GAIN,
        })
    }

    /// The fixated hand teaches the forward and reachable maps, with the
    /// joints as they were when the fixating frame was exposed; `detect`:
    /// the forward map's change detector (if on) sees the sample too.
    /// Returns the forward model's prior error (deg).
    fn learn_hand_at_frame(
        &mut self,
        obs: &Observation,
        detect: bool,
        reachable: bool,
    ) -> Option<f64> {
        let (q_arm, q_head) = self.frame_q.unwrap_or((obs.q_arm, obs.q_head));
        let adapt = match detect {
            true => self.adapt.as_deref_mut().map(|a| &mut a[0]),
            false => None,
        };
        self.models.learn_fixated_hand(
            adapt,
            &self.config.maps.forward.norm_out,
            &q_arm,
            &q_head,
            reachable,
        )
    }

    /// The arm was still at the latest frame's exposure: its encoders moved
    /// less than [`STILL_DEG`] over the [`STILL_S`] before it.
    fn arm_still_at_frame(&self, obs: &Observation) -> bool {
        let Some(f) = obs.vision else {
            return false;
        };
        match (self.history.at(f.time), self.history.at(f.time - STILL_S)) {
            (Some(a), Some(b)) => (a.q_arm - b.q_arm).amax() < STILL_DEG.to_radians(),
            _ => false,
        }
    }

    /// Ends the trial; `fwd` is Some when the hand was fixated (with the
    /// forward map's prior error, if it had a prediction).
    fn finish(&mut self, ending: Ending, t: f64, fwd: Option<Option<f64>>) {
        let zero_label = shows_unreachable(
            self.config.reachable.zero_labels,
            ending,
            self.trial.inversion,
            self.trial.arm_at_wall,
        );
        self.trial.zero_label = match (zero_label, self.trial.target_q_head) {
            (true, Some(q)) => self.models.learn_unreachable(&q),
            _ => false,
        };
        let alarms = self.adapt.as_ref().map(|a| [a[0].alarms(), a[1].alarms()]);
        self.outcome =
            Some(
                self.trial
                    .outcome(self.trials_done, ending, t, fwd, self.map_stats(), alarms),
            );
        self.trials_done += 1;
        self.phase = Phase::Attend {
            after_seq: self.last_seq,
            after_time: Some(t),
        };
    }

    /// Training on a pair of frames (section 5.3): inverse map and
    /// initialization map, while the arm moves under the open or closed loop
    /// with the head still and the hand seen in both frames. The pair is
    /// (anchor, current frame): the anchor is the previous frame, held back
    /// while the arm has moved less than `min_pair_dq_deg` since it (and
    /// for at most `max_pair_frames`), so that slow closed-loop motion is
    /// not learned from displacements buried in pixel noise (which would
    /// attenuate the learned gains, slowing the next reaches further).
    fn learn_from_frame(&mut self, seq: u64, at: &Reading, hand: &StereoPoint) {
        let x = hand.visual_state();
        let c = &self.config.closed_loop;
        let moving = at.moving;
        let current = FrameMemo {
            seq,
            q_arm: at.q_arm,
            q_head: at.q_head,
            hand: x,
            moving,
        };
        let Some(anchor) = self.last_frame else {
            self.last_frame = Some(current);
            return;
        };
        let usable = moving
            && anchor.moving
            && x.is_some()
            && anchor.hand.is_some()
            && seq > anchor.seq
            && (at.q_head - anchor.q_head).amax() <= c.head_still_deg.to_radians();
        if !usable {
            self.last_frame = Some(current);
            return;
        }
        let dq = at.q_arm - anchor.q_arm;
        let frames = seq - anchor.seq;
        if dq.amax() < c.min_pair_dq_deg.to_radians() && frames < c.max_pair_frames {
            // keep the anchor: the pair is still too short
            return;
        }
        if let (Some(x), Some(xp)) = (x, anchor.hand) {
            let dx = x - xp;
            self.models.learn_pair(
                !self.inverse_frozen,
                self.adapt.as_deref_mut().map(|a| &mut a[1]),
                &self.config.maps.inverse.norm_out,
                c.broyden_min_dx_px,
                &anchor.q_arm,
                &anchor.q_head,
                &dx,
                &dq,
            );
        }
        self.last_frame = Some(current);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reading(t: f64, a: f64) -> Reading {
        Reading {
            t,
            q_arm: Vector4::repeat(a),
            q_head: Vector3::repeat(-a),
            moving: a > 0.5,
        }
    }

    #[test]
    fn the_history_gives_the_encoders_at_a_frames_exposure() {
        let mut h = EncoderHistory::default();
        assert!(h.at(0.0).is_none());
        for k in 0..200 {
            let t = f64::from(k) * 0.005;
            h.push(reading(t, t * 2.0));
        }
        // only the last HISTORY_S is kept
        assert!(h.readings.front().is_some_and(|r| r.t >= 0.995 - HISTORY_S));
        // a reading's own time: that reading, bit for bit (the ideal world)
        let t = 0.8 + 0.005 * 3.0;
        let r = h.at(t).expect("in span");
        let own = *h.readings.iter().find(|r| r.t == t).expect("sampled");
        assert_eq!(r, own);
        // between readings: linear (the arm moves at 2 rad/s here)
        let r = h.at(0.7023).expect("in span");
        assert!((r.q_arm[0] - 1.4046).abs() < 1e-12 && (r.q_head[2] + 1.4046).abs() < 1e-12);
        assert!(r.moving);
        // outside the span: the nearest reading
        assert_eq!(h.at(5.0).expect("newest").t, 0.995);
        assert_eq!(h.at(0.0).expect("oldest").t, h.readings[0].t);
        // a repeated or older time replaces the newer readings
        h.push(reading(0.99, 0.0));
        assert_eq!(h.at(1.0).expect("newest").t, 0.99);
    }
}
