//! [`AgentConfig`]: every choice of the behaviour as a parameter, the paper's
//! value as default (section 5), loadable from TOML with validation.
//!
//! Units at this edge follow docs/design.md, section Units and frames:
//! degrees and degrees per second in the file, pixels for image quantities,
//! seconds for times; radians inside the agent.

use autoreach_learn::{ChangeParams, LearnerKind, Params};
use autoreach_robot::body_file::toml_error;
use serde::{Deserialize, Serialize};

use crate::error::{BehaviorError, Result};

/// How the gaze turns the visual state into head velocities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GazeLaw {
    /// Eq. 1 as printed: `qdot_head = -G x` with the constant diagonal G
    /// (the default).
    #[default]
    Diagonal,
    /// Eq. 1's G as the initial estimate of the image Jacobian, refined
    /// during each fixation by Broyden updates; damped least squares over
    /// the head joints not held at a range limit (crate::gaze). A deviation
    /// from the paper: the diagonal law cannot fixate near yaw 90 deg, where
    /// the neck pitch rolls the image instead of tilting it. Option, off by
    /// default: on seeds 1-3 of `reachable-space` it cuts the in-band
    /// `target_not_found` rate from 0.51 / 0.41 / 0.46 to 0.18 / 0.16 / 0.19,
    /// but the targets it adds are mostly failed reaches of reachable
    /// targets (false 0-labels), and accuracy moves by -0.012 / -0.006 /
    /// -0.002.
    Broyden,
    /// The Broyden law with a memory: the image Jacobian is learned online
    /// as a map of the head configuration, `J(q_head)` (`maps.gaze`, the
    /// way the initialization map learns the arm's), trained with every
    /// Broyden step; each fixation starts from the map's estimate where it
    /// has one and from the previous fixation's final estimate elsewhere,
    /// eq. 1's G for a newborn (crate::gaze). A deviation from the paper,
    /// for a head whose image Jacobian is not eq. 1's (near yaw 90 deg) or
    /// changes (a rotated camera). Option, off by default: after a 90 deg
    /// rotation of the visual space it reaches on 0.98 of the next 200
    /// trials where eq. 1 fixates nothing (seeds 1-10), but the targets it
    /// newly fixates near yaw 90 deg are mostly failed reaches, which
    /// mislabel the reachable-space map (docs/design.md, Options).
    Learned,
}

impl GazeLaw {
    /// The name in a configuration file (`diagonal`, `broyden`, `learned`).
    pub fn name(self) -> &'static str {
        match self {
            GazeLaw::Diagonal => "diagonal",
            GazeLaw::Broyden => "broyden",
            GazeLaw::Learned => "learned",
        }
    }
}

/// Gaze controller (section 5.1, eq. 1): `qdot_head = -G x`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GazeConfig {
    /// Closed-loop bandwidth of each head axis (1/s) for [x0, x1, x2]; the
    /// gain per pixel is `bandwidth / focal_px`. Default 2.5/s: a 0.4 s time
    /// constant. The realistic world's loop delay is about 0.135 s
    /// (detections 75 ms late, held half a frame, 33 ms, neck lag 25 ms):
    /// a phase margin of 90 - 2.5 * 0.135 rad = 71 deg. A rotation of the
    /// visual space by an angle phi turns the diagonal gain by phi and takes
    /// phi off that margin, so the margin must exceed the 45 deg of the
    /// paper's rotation test: with 4/s (59 deg, the ideal world's value)
    /// 96 of 100 rotated trials never fixated their target (seed 1), with
    /// 2.5/s 91 of 100 reached it.
    pub bandwidth: [f64; 3],
    /// Focal length (px) used to turn the bandwidth into rad/s per px; the
    /// iCub cameras' 257 px. Only the order of magnitude matters.
    pub focal_px: f64,
    /// Sign of the diagonal of `-G` per [vergence, yaw, pitch]: the motor
    /// direction that reduces [x0, x1, x2]. Default none: the body's
    /// (`BodyInfo::gaze_sign`, from its head encoder signs; [1, 1, -1] for
    /// james: nearer target -> positive disparity -> vergence up; target
    /// right -> yaw up; target below -> pitch down). A value here overrides.
    pub sign: Option<[f64; 3]>,
    /// Fixation test: |x| below this (px) on consecutive frames. Default 2 (about twice the noise of |x| at 0.5 px per detection).
    /// No separate "head still" test is needed, with latency either: under
    /// 2 px eq. 1 turns the head at most 4/s * 2 px / 257 px = 1.8 deg/s, and
    /// the fixated configuration is read at the frame's exposure, not now.
    pub fixation_tol_px: f64,
    /// Consecutive frames under the tolerance to call it fixated. Default 2.
    pub fixation_frames: u32,
    /// Give up fixating after this long (s), in (0, 600]. Default 8: time
    /// for the search pattern to sweep the reachable-space box.
    pub timeout_s: f64,
    /// Search pattern: neck (yaw, pitch) way-points in encoder degrees,
    /// visited in turn while the object is not seen (section 5.1). Default
    /// none: the body's (`BodyInfo::search_points`; for james a snake over
    /// the reachable-space box, yaw 10-90, pitch -30-30 deg, in steps the
    /// 62 x 50 deg field of view overlaps). A value here overrides.
    pub search_points_deg: Option<Vec<[f64; 2]>>,
    /// Search speed (deg/s). Default 80 (the neck allows 100).
    pub search_speed_deg_s: f64,
    /// Vergence the search returns to (encoder deg). Default 0.
    pub search_vergence_deg: f64,
    /// The law: `diagonal` (default: eq. 1 as printed, the paper's),
    /// `broyden` (see [`GazeLaw::Broyden`]) or `learned` (see
    /// [`GazeLaw::Learned`]).
    pub law: GazeLaw,
    /// Broyden law: head motion (deg, norm over the three joints) between
    /// the two frames of one update. Default 1: about 4.5 px of image
    /// motion, well above the ~1 px noise of a difference of two frames.
    pub broyden_min_dq_deg: f64,
    /// Broyden law: damping of the pseudo-inverse (px/rad). Default 25, a
    /// tenth of the focal length: the law is eq. 1 where the head is well
    /// conditioned and slows a joint down where it hardly moves the image
    /// (near the singular yaw 90 deg), instead of driving it to its limit.
    pub broyden_damping_px: f64,
}

impl Default for GazeConfig {
    fn default() -> Self {
        Self {
            bandwidth: [2.5, 2.5, 2.5],
            focal_px: 257.34,
            sign: None,
            fixation_tol_px: 2.0,
            fixation_frames: 2,
            timeout_s: 8.0,
            search_points_deg: None,
            search_speed_deg_s: 80.0,
            search_vergence_deg: 0.0,
            law: GazeLaw::Diagonal,
            broyden_min_dq_deg: 1.0,
            broyden_damping_px: 25.0,
        }
    }
}

/// One motor synergy: an arm posture and the head configuration it serves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Synergy {
    /// Head configuration (encoder deg) the nearest-neighbour look-up keys on.
    pub head_deg: [f64; 3],
    /// Arm posture `q_arm^S` (encoder deg).
    pub arm_deg: [f64; 4],
}

/// Open-loop controller (section 5.2, eqs. 3-6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OpenLoopConfig {
    /// The motor synergies, the only a-priori knowledge. Default none: the
    /// body's (`BodyInfo::synergies`; for james the ground-truth postures
    /// for the centres of the four quadrants of the reaching box, yaw 30 /
    /// 50, pitch -10 / 10 deg, rounded to degrees,
    /// `examples/choose_synergies.rs`). A value here overrides.
    pub synergies: Option<Vec<Synergy>>,
    /// Standard deviation of the white Gaussian noise added to `q_arm^S`
    /// (deg per joint). Default 3.
    pub noise_deg: f64,
    /// `a` of eq. 6. Default 0.5.
    pub alpha_a: f64,
    /// `b` of eq. 6. Default 8.
    pub alpha_b: f64,
    /// `eps` of eq. 5 (rad). Default 1e-4.
    pub eps: f64,
    /// ALM outer iterations of the inversion. Default 10.
    pub max_outer_iterations: usize,
    /// PANOC iterations per ALM step (and of the closest-point solve). Default 100.
    pub max_inner_iterations: usize,
    /// Damped-least-squares warm-start iterations. Default 30.
    pub warm_start_iterations: usize,
    /// Peak joint speed of the minimum-jerk ballistic motion (deg/s), in
    /// [1, 10000]. Default 40.
    pub peak_speed_deg_s: f64,
    /// Shortest ballistic motion (s). Default 0.6.
    pub min_duration_s: f64,
}

impl Default for OpenLoopConfig {
    fn default() -> Self {
        Self {
            synergies: None,
            noise_deg: 3.0,
            alpha_a: 0.5,
            alpha_b: 8.0,
            eps: 1e-4,
            max_outer_iterations: 10,
            max_inner_iterations: 100,
            warm_start_iterations: 30,
            peak_speed_deg_s: 40.0,
            min_duration_s: 0.6,
        }
    }
}

/// Closed-loop controller (section 5.3, eqs. 7-10) and the reach's stop rules
/// (section 5.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClosedLoopConfig {
    /// `K` of eq. 9, a scalar times identity (1/s). Default 3: a 0.33 s
    /// time constant, for the realistic world's loop delay of about 0.16 s
    /// (75 ms from exposure to detection + 33 ms of a frame held + 35-60 ms
    /// of arm lag): K * delay = 0.48 rad, a phase margin of 62 deg and a
    /// third of the critical gain (pi / (2 * 0.16 s) = 9.8/s). With K = 5
    /// (margin 44 deg, the gain that served the ideal world) the delayed
    /// loop overshoots by about 20% and bends the paths: median
    /// straightness at trial 1200 1.14 against 1.08 with K = 3 (seed 1),
    /// at the same success rate and ballistic error.
    pub gain: f64,
    /// Half-width (px) of the central square of both images in which the
    /// hand starts the closed loop. Default 60. With latency the frame
    /// shows the hand 75 ms ago: at the 40 deg/s ballistic peak about 3 deg
    /// of arm motion, some 25 px, well inside the 100 px to the image edge.
    pub central_half_width_px: f64,
    /// Success when |x| is below this (px) on a frame. Default 3 (the ball
    /// is 2 cm; about 1 cm at the reaching distance).
    pub success_tol_px: f64,
    /// Failure when |x| exceeds this factor times max(|x| at the start,
    /// `min_abort_px`). Default 2.
    pub growth_factor: f64,
    /// Floor of the growth test (px). Default 30.
    pub min_abort_px: f64,
    /// Failure when not reached after this long (s). Default 8: with K = 3
    /// the error falls by e every 0.33 s, and reaches that creep along a
    /// joint limit or start on a poor early map need several seconds; at 5 s
    /// (the value for K = 5) the mirrored left-arm body timed out on 1 in 7
    /// of trials 100-300 (success 0.86 against 0.96 at 8 s, seed 1). In
    /// (0, 600].
    pub timeout_s: f64,
    /// Joint speed limit of the closed loop (deg/s). Default 30.
    pub max_speed_deg_s: f64,
    /// Entries of the constant all-ones fallback of eq. 10, rad per px
    /// (ones times 1/257: one pixel of error asks about one focal-length
    /// radian of motion per joint, a sane exploratory velocity with `K`).
    pub fallback_rad_per_px: f64,
    /// Query the inverse map as `f(q, -x) - f(q, 0)`: the displacement-
    /// independent part learned from the correlation of position and
    /// velocity along ballistic trajectories is not a correction. Default true.
    pub subtract_zero_displacement: bool,
    /// Training pairs of frames count only while the head moved less than
    /// this (deg) between them: the map assumes a still head. Default 0.05.
    /// Measured between the encoders at the two frames' exposures.
    pub head_still_deg: f64,
    /// Broyden steps of the initialization map need |dx| above this (px),
    /// above the pixel noise. Default 2.
    pub broyden_min_dx_px: f64,
    /// A training pair of frames spans at least this much arm motion
    /// (deg, largest joint) ... Default 2.5: about 1 cm of hand motion, a
    /// disparity change well above its 0.7 px noise (with 1 deg the learned
    /// depth gain came out attenuated and reaches crawled in depth). The
    /// span is a guard against pixel noise, which latency does not change;
    /// the pair's dq is taken between the encoders at the frames' exposures
    /// (interpolated, exact to far below 0.1 deg), so it stands.
    pub min_pair_dq_deg: f64,
    /// ... or this many frames, whichever comes first. Default 15 (1 s).
    pub max_pair_frames: u64,
    /// A stalled reach goes on with the initialization map: when |x| has
    /// not fallen below 0.9 of its best value for this long (s) while the
    /// visuo-arm inverse map drives, the rest of the reach follows eq. 10's
    /// `J_init` (the Broyden estimate) instead. In (0, 600] s; none (the
    /// default) = off, the paper's loop, which waits for the timeout.
    pub stall_s: Option<f64>,
}

impl Default for ClosedLoopConfig {
    fn default() -> Self {
        Self {
            gain: 3.0,
            central_half_width_px: 60.0,
            success_tol_px: 3.0,
            growth_factor: 2.0,
            min_abort_px: 30.0,
            timeout_s: 8.0,
            max_speed_deg_s: 30.0,
            fallback_rad_per_px: 1.0 / 257.34,
            subtract_zero_displacement: true,
            head_still_deg: 0.05,
            broyden_min_dx_px: 2.0,
            min_pair_dq_deg: 2.5,
            max_pair_frames: 15,
            stall_s: None,
        }
    }
}

/// Which failed reaches teach the reachable-space map `(target, S = 0)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ZeroLabels {
    /// Every failed reach of a fixated target (section 5.5 as printed; the
    /// default).
    #[default]
    EveryFailure,
    /// Only a failed reach that shows the target is out of the arm's reach
    /// (crate::reachable::shows_unreachable): the open loop's inversion
    /// had to fall back to the closest point of the forward map, and then
    /// either the image error grew or the closed loop ran out of time with
    /// the arm against a wall of its workspace (a joint at its limit that
    /// the arm's self-motion cannot move off,
    /// crate::closed_loop::stopped_at_wall). Reaches that fail for control
    /// reasons (the hand left the images, the model thought the target
    /// reachable, the loop timed out with the arm free or at a limit
    /// another posture would leave) teach nothing. A deviation from the
    /// paper: about a fifth of its 0-labels fall on reachable targets,
    /// throughout learning rather than only at its start, so forgetting
    /// does not wash them out (section 5.5). Option, off by default
    /// (`configs/reachable-evidence.toml` sets it with its companions).
    Evidence,
}

/// Reachable-space map use (section 5.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReachableConfig {
    /// Skip targets the map rates below `threshold` once it has `min_samples`
    /// (off by default, for comparisons).
    pub skip_unreachable: bool,
    /// Probability threshold in [0, 1]. Default 0.5.
    pub threshold: f64,
    /// Samples before the map is trusted. Default 200.
    pub min_samples: u64,
    /// Which failed reaches give `(target, 0)`: `every_failure` (default,
    /// the paper's rule) or `evidence` (see [`ZeroLabels::Evidence`]).
    pub zero_labels: ZeroLabels,
    /// Whether the hand's fixation after a failed reach also teaches
    /// `(hand, 1)`. Default true, the paper's rule (every hand fixation).
    /// False: a trial teaches the map once, at its target (1 when reached,
    /// 0 when `zero_labels` says so, else nothing). The hand stops of
    /// failed reaches lie at the edge of the workspace, one for every
    /// failure towards an unreachable target, and that crowd of 1-labels
    /// just inside the edge pushes the map's 0.5 crossing outwards.
    pub label_hand_after_failure: bool,
}

impl Default for ReachableConfig {
    fn default() -> Self {
        Self {
            skip_unreachable: false,
            threshold: 0.5,
            min_samples: 200,
            zero_labels: ZeroLabels::EveryFailure,
            label_hand_after_failure: true,
        }
    }
}

/// Learner of one map: the method and the parameters that differ from the
/// method's reference defaults (`Params::rfwr` / `Params::lwpr`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapConfig {
    /// Method. Default RFWR, the paper's.
    #[serde(default)]
    pub learner: LearnerKind,
    /// Input scales (user units per normalised unit), one per input.
    pub norm_in: Vec<f64>,
    /// Output scales, one per output.
    pub norm_out: Vec<f64>,
    /// Initial distance metric diagonal (normalised units), one per input.
    pub init_d: Vec<f64>,
    /// New field when no activation exceeds this.
    pub w_gen: f64,
    /// Adapt the distance metric.
    #[serde(default = "yes")]
    pub update_d: bool,
    /// Cap on receptive fields, >= 1 (none = unbounded). At the cap RFWR
    /// replaces the field updated longest ago, LWPR adds no field. Default
    /// 400 (forward, init), 300 (inverse), 100 (reachable-space). In a
    /// file, a map table without it is unbounded.
    #[serde(default)]
    pub max_rfs: Option<usize>,
    /// Forgetting factor (init, final, annealing rate tau); none = the
    /// method's reference schedule. Each value in (0, 1], final >= init.
    #[serde(default)]
    pub forgetting: Option<[f64; 3]>,
    /// RFWR only: the inputs (by index) the fields' linear models regress
    /// on; the others only say where a field applies
    /// (`autoreach_learn::Params::regress_on`). Default none (all inputs,
    /// the paper's), but the inverse map's `[4, 5, 6, 7, 8, 9]`. In a file,
    /// a map table without it regresses on all inputs.
    #[serde(default)]
    pub regress_on: Option<Vec<usize>>,
}

fn yes() -> bool {
    true
}

impl MapConfig {
    /// The learner parameters: the method's defaults with these fields.
    pub fn params(&self) -> Params {
        let n_in = self.norm_in.len();
        let n_out = self.norm_out.len();
        let mut p = Params {
            norm_in: self.norm_in.clone(),
            norm_out: self.norm_out.clone(),
            init_d: self.init_d.clone(),
            w_gen: self.w_gen,
            update_d: self.update_d,
            max_rfs: self.max_rfs,
            regress_on: self.regress_on.clone(),
            ..self.learner.default_params(n_in, n_out)
        };
        if let Some([init, fin, tau]) = self.forgetting {
            p.init_lambda = init;
            p.final_lambda = fin;
            p.tau_lambda = tau;
        }
        p
    }
}

/// The maps' learners: the four of the paper and the learned gaze law's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapsConfig {
    /// Arm-head forward map q_arm (4, rad) -> q_head (3, rad). Joints
    /// normalised by 1 rad, outputs by 0.1 rad (the head range of the
    /// reaching box); init_d 10: fields about 0.7 rad wide, so a few dozen
    /// trials cover the reaching postures (eq. 6 trusts it from ~64).
    /// RFWR's reference forgetting schedule (0.999 -> 0.9999). The map
    /// gets about one sample per trial, so that schedule remembers about
    /// 1000 trials and a changed body is unlearned slowly; `forgetting =
    /// [0.995, 0.995, 0.99999]` tracks faster (seeds 1-10 of `reaching`:
    /// RMSE 300 trials after the marker shift 8.8 px instead of 11.4, at
    /// trial 500 unchanged at 3.6) but changes the postures the closed loop
    /// is trained at, and is not the default until that is understood.
    pub forward: MapConfig,
    /// Visuo-arm inverse map [q_arm, q_head (rad), dx (px)] (10) -> dq_arm
    /// (4, rad). Joints by 1 rad, dx by 50 px so both are of order one;
    /// init_d 10 along joints and 0.05 along dx: the map is locally linear
    /// in dx, so its fields span the whole displacement range.
    ///
    /// `regress_on = [4, 5, 6, 7, 8, 9]` (the default; the paper's RFWR
    /// regresses on all 10 inputs): its fields regress on the head joints
    /// and dx, the arm joints only placing them. The samples come from
    /// movements that converge on the fixation point, so along a movement
    /// dx (seen through pixel noise) is nearly a function of the arm's
    /// posture (noise-free), and least squares gives the slopes on the arm
    /// joints part of what belongs to dx: the learned direction errs and
    /// the closed loop's paths bend. The slopes on q never reach the
    /// command (eq. 9 subtracts the answer at dx = 0); they only absorb
    /// offsets in the data, which is why some q must stay: on dx alone the
    /// Python test body's reaches time out. Seeds 1-10 of `reaching`, mean
    /// median straightness at trial 1200 (20 seeds): all inputs 1.104
    /// (1.112), this 1.100 (1.090), dx alone 1.077 (1.081); ballistic RMSE
    /// at 500 3.76 / 3.22 / 3.88 px; success unchanged.
    pub inverse: MapConfig,
    /// Initialization map q_arm (4) -> vec(J_init) (12, row-major 4x3,
    /// rad/px), outputs scaled by the fallback's 1/257; wide fields (init_d
    /// 4): fast and coarse by design (section 5.3).
    pub init: MapConfig,
    /// Reachable-space map q_head (3, rad) -> S (1), init_d 25 in
    /// normalised units: fields about 0.3 units wide. Vergence is
    /// normalised by 0.2 rad, yaw and pitch by 1 rad, in proportion to the
    /// head's ranges (the reachable-space box spans 10 deg of vergence but
    /// 80 and 60 deg of yaw and pitch): with 1 rad for all three a field
    /// was wider than the whole vergence range and the map could not
    /// resolve the reach boundary in depth (seeds 1-3: accuracy 0.87-0.89
    /// -> 0.90-0.91, ROC AUC 0.94-0.95 -> 0.967).
    pub reachable: MapConfig,
    /// Image Jacobian of the head (`gaze.law = "learned"` only): q_head (3,
    /// rad) -> vec(dx/dq_head) (9, row-major 3x3, px/rad), outputs scaled
    /// by the focal length (257 px/rad), so eq. 1's G is of order one.
    /// init_d 25 along yaw and pitch (a new field about 25 deg from the
    /// nearest: a dozen over the reachable-space box, so the coupling that
    /// grows towards yaw 90 deg is resolved) and 4 along vergence (it
    /// changes the Jacobian little). Constant forgetting 0.98 (a memory of
    /// about 50 Broyden steps per field, two or three fixations): the map
    /// is only the starting guess of each fixation, and a changed camera
    /// must reach it within a few trials.
    pub gaze: MapConfig,
}

/// LWPR's forgetting schedule (init, final, tau) for the inverse and the
/// forward map under [`AgentConfig::with_learner`].
const LWPR_FORGETTING: [f64; 3] = [0.98, 0.99999, 0.9999];

/// `closed_loop.stall_s` under [`AgentConfig::with_learner`] for LWPR (s).
/// Seeds 1-10 of `reaching-lwpr`: success after trial 25 0.978 with 1 s,
/// 0.968 with 0.5 s, 0.977 with 2 s, 0.966 without. For RFWR it gains
/// nothing (0.9962 with 1 s against 0.9972), so it is off there.
const LWPR_STALL_S: f64 = 1.0;

impl Default for MapsConfig {
    fn default() -> Self {
        // Every map's fields are capped (at the cap RFWR replaces the field
        // updated longest ago), so a lifelong run's memory and cost per
        // trial stay bounded. The caps are above what any of the paper's
        // protocols reaches, so those never meet them: the reachable-space
        // experiment's 1400 trials over its wider box make about 190
        // inverse, 250 init and 30 reachable-space fields, babbling's 4000
        // movements over the whole joint space over 100 forward ones.
        let m = |norm_in: Vec<f64>, norm_out: Vec<f64>, init_d: Vec<f64>, w_gen, cap| MapConfig {
            learner: LearnerKind::Rfwr,
            norm_in,
            norm_out,
            init_d,
            w_gen,
            update_d: true,
            max_rfs: Some(cap),
            forgetting: None,
            regress_on: None,
        };
        let mut inv_norm = vec![1.0; 7];
        inv_norm.extend([50.0; 3]);
        let mut inv_d = vec![10.0; 7];
        inv_d.extend([0.05; 3]);
        let mut inverse = m(inv_norm, vec![0.05; 4], inv_d, 0.1, 300);
        inverse.regress_on = Some((4..10).collect());
        Self {
            forward: m(vec![1.0; 4], vec![0.1; 3], vec![10.0; 4], 0.1, 400),
            inverse,
            init: m(vec![1.0; 4], vec![1.0 / 257.34; 12], vec![4.0; 4], 0.1, 400),
            reachable: m(vec![0.2, 1.0, 1.0], vec![1.0], vec![25.0; 3], 0.1, 100),
            gaze: MapConfig {
                forgetting: Some([0.98, 0.98, 0.99999]),
                ..m(
                    vec![1.0; 3],
                    vec![257.34; 9],
                    vec![4.0, 25.0, 25.0],
                    0.1,
                    100,
                )
            },
        }
    }
}

/// Change-aware forgetting of one map (crate::adapt).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapAdaptConfig {
    /// The change detector on the map's prediction errors (outputs divided
    /// by the map's `norm_out`, Euclidean norm): `autoreach_learn::ChangeParams`,
    /// its defaults (warm-up 20 samples, scale rate 0.02, allowance 1.5,
    /// threshold 8, cap 5).
    pub detector: ChangeParams,
    /// A sample counts only where the largest activation of a trustworthy
    /// field reaches this, in [0, 1]. Default 0.3: a field within about
    /// 1.5 of its widths; beyond, errors are the map's ignorance of a
    /// region, not evidence of a change.
    pub min_support: f64,
    /// At a surprising sample in alarm with score u, each field active at
    /// it (activation w) keeps `forget_factor^(w s)` of its past, s = (u -
    /// allowance) / (cap - allowance) in (0, 1]: the more surprising, the
    /// more is forgotten, and forgetting fades as the map relearns instead
    /// of discarding the new data too. In (0, 1]. Default 0.5 (the maps
    /// override it: [`AdaptConfig`]).
    pub forget_factor: f64,
}

impl Default for MapAdaptConfig {
    fn default() -> Self {
        Self {
            detector: ChangeParams::default(),
            min_support: 0.3,
            forget_factor: 0.5,
        }
    }
}

/// Change-aware forgetting (crate::adapt): a departure from the paper,
/// whose maps forget only on RFWR's slow annealed schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdaptConfig {
    /// On or off. Default off.
    pub enabled: bool,
    /// The arm-head forward map's (one sample per trial). Defaults: the
    /// detector's warm-up 200 samples (the map is young and its errors fall
    /// for about 200 trials; with 20 a growth spurt at trial 150-180 raised
    /// an alarm on seed 1), threshold 12 (at 8, 2 of 20 unperturbed runs of
    /// 1200 trials had an alarm) and `forget_factor` 0.05 (seeds 1-10 of
    /// `reaching`, docs/design.md, section The maps' learners).
    pub forward: MapAdaptConfig,
    /// The visuo-arm inverse map's (a sample per training pair of frames,
    /// about 7 per trial). Defaults: warm-up 1000 samples, threshold 40 (at
    /// 8 it alarmed before the shift on 8 of seeds 1-10: the map learns all
    /// the time and its errors are heavy-tailed; 40 is at least 12 capped
    /// samples, two trials of a changed Jacobian), `forget_factor` 0.2.
    pub inverse: MapAdaptConfig,
    /// The forward map's fast global correction (crate::residual): its
    /// forgetting factor per trial, in (0, 1); none (the default) = off.
    /// Independent of `enabled`. With 0.95 (seeds 1-10 of `reaching`) the
    /// ballistic RMSE 50 trials after the marker shift is 15.9 instead of
    /// 30.5 px, at 1200 6.6 instead of 13.8, at 500 3.4 instead of 3.2
    /// (docs/design.md, section The maps' learners).
    pub residual_forgetting: Option<f64>,
    /// The correction's degree in the arm posture: 1 (the default), an
    /// offset and a slope; 2 adds the quadratic terms and 3 the cubic
    /// ones. Of a 6 cm marker shift an affine fit leaves 1.1 deg, a
    /// quadratic one 0.54 and a cubic one 0.21 (crate::residual). 1, 2 or
    /// 3; other than 1 only with `residual_forgetting` (else an error).
    pub residual_degree: u8,
    /// While the correction is in use, the forward map learns its target
    /// minus the correction, so that the correction keeps the smooth part
    /// of a change and the map learns only the rest; off (the default), the
    /// map relearns the whole change and the correction hands its share
    /// back. Only with `residual_forgetting` (else an error).
    pub residual_keep: bool,
    /// A second forward-map sample in a trial whose ballistic motion
    /// misses: when the hand ends more than this many px (|x|, the visual
    /// state's norm) from the fixation point, the arm stops, the head
    /// fixates the hand, and once the arm is still the forward map (and
    /// the reachable map, with S = 1) learn that posture; then the head
    /// fixates the target again and the closed loop corrects. The sample
    /// bypasses the change detector, which keeps one sample per trial.
    /// In (0, 1000] px; none (the default) = off, the paper's one sample
    /// per trial.
    pub ballistic_sample_px: Option<f64>,
}

impl Default for AdaptConfig {
    fn default() -> Self {
        let base = MapAdaptConfig::default();
        Self {
            enabled: false,
            residual_forgetting: None,
            residual_degree: 1,
            residual_keep: false,
            ballistic_sample_px: None,
            forward: MapAdaptConfig {
                detector: ChangeParams {
                    warmup: 200.0,
                    threshold: 12.0,
                    ..base.detector
                },
                forget_factor: 0.05,
                ..base
            },
            inverse: MapAdaptConfig {
                detector: ChangeParams {
                    warmup: 1000.0,
                    threshold: 40.0,
                    ..base.detector
                },
                forget_factor: 0.2,
                ..base
            },
        }
    }
}

/// Everything the agent needs to know, the paper's values by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct AgentConfig {
    /// Gaze controller.
    pub gaze: GazeConfig,
    /// Open-loop controller.
    pub open_loop: OpenLoopConfig,
    /// Closed-loop controller.
    pub closed_loop: ClosedLoopConfig,
    /// Reachable-space map use.
    pub reachable: ReachableConfig,
    /// Learners of the maps.
    pub maps: MapsConfig,
    /// Change-aware forgetting of the forward and inverse maps (off by
    /// default).
    pub adapt: AdaptConfig,
}

fn range_err(name: impl Into<String>, range: &'static str, value: f64) -> BehaviorError {
    BehaviorError::OutOfRange {
        name: name.into(),
        range,
        value,
    }
}

fn positive(name: &str, v: f64) -> Result<()> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(range_err(name, "in (0, inf)", v))
    }
}

/// A phase timeout: bounded, so that every trial a valid configuration
/// allows ends in finite body time ([`AgentConfig::max_trial_s`]).
fn timeout(name: &str, v: f64) -> Result<()> {
    if v > 0.0 && v <= MAX_TIMEOUT_S {
        Ok(())
    } else {
        Err(range_err(name, "in (0, 600] s", v))
    }
}

/// Largest phase timeout a configuration accepts (s).
pub const MAX_TIMEOUT_S: f64 = 600.0;

fn within(name: &str, v: f64, lo: f64, hi: f64, range: &'static str) -> Result<()> {
    if v >= lo && v <= hi {
        Ok(())
    } else {
        Err(range_err(name, range, v))
    }
}

/// Writes `user` over `base`, table by table.
fn merge(base: &mut toml::Table, user: toml::Table) {
    for (k, v) in user {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(u)) => merge(b, u),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

impl AgentConfig {
    /// Parses TOML (unknown fields are errors) and validates it. A table
    /// given in part keeps its own defaults for the fields it leaves out,
    /// also `[adapt.forward]` and `[adapt.inverse]`, whose defaults differ
    /// from [`MapAdaptConfig::default`] ([`Self::from_table`]).
    pub fn from_toml(text: &str) -> Result<Self> {
        // parsed straight first: its errors name the line
        let _: Self =
            toml::from_str(text).map_err(|e| BehaviorError::Toml(toml_error(&e, text)))?;
        let table: toml::Table =
            toml::from_str(text).map_err(|e| BehaviorError::Toml(toml_error(&e, text)))?;
        Self::from_table(table)
    }

    /// [`Self::from_toml`] from parsed TOML. `[adapt.forward]` and
    /// `[adapt.inverse]` given in part are laid over those maps' defaults
    /// (for the forward map a warm-up of 200 samples, threshold 12 and
    /// `forget_factor` 0.05), not over [`MapAdaptConfig::default`]'s (20,
    /// 8, 0.5): `min_support = 0.5` alone changes only that.
    pub fn from_table(mut table: toml::Table) -> Result<Self> {
        if let Some(toml::Value::Table(adapt)) = table.get_mut("adapt") {
            let d = AdaptConfig::default();
            for (name, default) in [("forward", d.forward), ("inverse", d.inverse)] {
                if let Some(toml::Value::Table(user)) = adapt.get_mut(name) {
                    let base = toml::Table::try_from(default)
                        .map_err(|e| BehaviorError::Toml(e.to_string()))?;
                    let given = std::mem::replace(user, base);
                    merge(user, given);
                }
            }
        }
        let c: Self = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| BehaviorError::Toml(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// The configuration as TOML.
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| BehaviorError::Toml(e.to_string()))
    }

    /// The longest body time (s) one trial can take under this
    /// configuration, on an arm whose widest joint range is `arm_span`
    /// rad: fixating the target and then the hand (`gaze.timeout_s`
    /// each; two more with `adapt.ballistic_sample_px`), the ballistic motion (the longer of
    /// `open_loop.min_duration_s` and a minimum-jerk move across
    /// `arm_span` at `open_loop.peak_speed_deg_s`) and the closed loop
    /// (`closed_loop.timeout_s`). The wait for a fresh frame before the
    /// trial and the frame latency at each phase change are not included.
    pub fn max_trial_s(&self, arm_span: f64) -> f64 {
        let o = &self.open_loop;
        let ballistic = (1.875 * arm_span / o.peak_speed_deg_s.to_radians()).max(o.min_duration_s);
        // two more fixations when a missed ballistic motion is sampled
        let fixations = if self.adapt.ballistic_sample_px.is_some() {
            4.0
        } else {
            2.0
        };
        fixations * self.gaze.timeout_s + ballistic + self.closed_loop.timeout_s
    }

    /// The maps' learners as a label (checkpoints name it): one name when
    /// all the maps in use agree (`rfwr`), else each map's (`forward rfwr,
    /// inverse lwpr, init rfwr, reachable rfwr`; the gaze map's only under
    /// the learned gaze law).
    pub fn learner_label(&self) -> String {
        let m = &self.maps;
        let mut maps = vec![
            ("forward", m.forward.learner),
            ("inverse", m.inverse.learner),
            ("init", m.init.learner),
            ("reachable", m.reachable.learner),
        ];
        if self.gaze.law == GazeLaw::Learned {
            maps.push(("gaze", m.gaze.learner));
        }
        if maps.iter().all(|(_, k)| *k == maps[0].1) {
            return maps[0].1.name().to_string();
        }
        maps.iter()
            .map(|(n, k)| format!("{n} {}", k.name()))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Uses `kind` for all the maps, keeping their parameters (ISSGPR: no
    /// cap on fields, it has none; only RFWR regresses on a subset of the
    /// inputs, another kind on all). Change-aware forgetting needs RFWR: any
    /// other kind turns it off.
    ///
    /// LWPR's partial least squares is not scale-invariant, and a field adds
    /// a projection only after `0.5 / (1 - lambda)` samples, so two of its
    /// maps get settings of their own:
    /// - inverse: dx normalised by a tenth of its `norm_in` (5 px by default)
    ///   and `init_d` along dx by a hundredth, the same field widths. The
    ///   disparity's spread in the samples is about 3 px, 0.06 in 50 px
    ///   units, so the projections hardly saw it and the learned dx -> dq
    ///   gain came out attenuated (0.68 of the sample's, RFWR 0.80, replayed
    ///   offline on one run's stream; 0.88 with 5 px);
    /// - inverse and forward: forgetting from 0.98 instead of 0.999 (then
    ///   the reference's 0.99999 and 0.9999), so that a field's third
    ///   projection may come after 25 samples rather than 500: with about a
    ///   sample per trial (forward) or a few thousand spread over a hundred
    ///   fields (inverse), the fields stayed rank 2 for 3 outputs. An
    ///   explicit `forgetting` is kept.
    ///
    /// And the closed loop goes on with the initialization map after 1 s
    /// without progress (`closed_loop.stall_s`, unless set): the young LWPR
    /// inverse map's answer along some errors is almost zero, and such a
    /// reach crept until its timeout.
    ///
    /// Seeds 1-10 of `reaching-lwpr`, success after trial 25: 0.78 with the
    /// parameters as they are, 0.966 with the map settings, 0.978 with the
    /// stall rule too (docs/design.md).
    pub fn with_learner(mut self, kind: LearnerKind) -> Self {
        if kind != LearnerKind::Rfwr {
            self.adapt.enabled = false;
        }
        for m in [
            &mut self.maps.forward,
            &mut self.maps.inverse,
            &mut self.maps.init,
            &mut self.maps.reachable,
            &mut self.maps.gaze,
        ] {
            m.learner = kind;
            if kind != LearnerKind::Rfwr {
                m.regress_on = None;
            }
            if kind == LearnerKind::Issgpr {
                // No receptive fields: its cost is fixed by its features.
                m.max_rfs = None;
            }
        }
        if kind == LearnerKind::Lwpr {
            let inv = &mut self.maps.inverse;
            for i in 7..inv.norm_in.len().min(inv.init_d.len()) {
                inv.norm_in[i] /= 10.0;
                inv.init_d[i] /= 100.0;
            }
            for m in [&mut self.maps.inverse, &mut self.maps.forward] {
                m.forgetting = m.forgetting.or(Some(LWPR_FORGETTING));
            }
            let c = &mut self.closed_loop;
            c.stall_s = c.stall_s.or(Some(LWPR_STALL_S));
        }
        self
    }

    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<()> {
        let g = &self.gaze;
        for (i, b) in g.bandwidth.iter().enumerate() {
            within(
                &format!("gaze.bandwidth[{i}]"),
                *b,
                1e-3,
                50.0,
                "in [0.001, 50] 1/s",
            )?;
        }
        positive("gaze.focal_px", g.focal_px)?;
        for (i, s) in g.sign.iter().flatten().enumerate() {
            if *s != 1.0 && *s != -1.0 {
                return Err(range_err(format!("gaze.sign[{i}]"), "1 or -1", *s));
            }
        }
        positive("gaze.fixation_tol_px", g.fixation_tol_px)?;
        if g.fixation_frames == 0 {
            return Err(range_err("gaze.fixation_frames", ">= 1", 0.0));
        }
        timeout("gaze.timeout_s", g.timeout_s)?;
        // none: the body's pattern, validated with the body
        let search = g.search_points_deg.as_deref().unwrap_or(&[]);
        if g.search_points_deg.is_some() && search.is_empty() {
            return Err(BehaviorError::Length {
                name: "gaze.search_points_deg".into(),
                expected: 1,
                got: 0,
            });
        }
        for (i, p) in search.iter().enumerate() {
            for (k, v) in p.iter().enumerate() {
                within(
                    &format!("gaze.search_points_deg[{i}][{k}]"),
                    *v,
                    -180.0,
                    180.0,
                    "in [-180, 180] deg",
                )?;
            }
        }
        positive("gaze.search_speed_deg_s", g.search_speed_deg_s)?;
        within(
            "gaze.search_vergence_deg",
            g.search_vergence_deg,
            -90.0,
            90.0,
            "in [-90, 90] deg",
        )?;
        within(
            "gaze.broyden_min_dq_deg",
            g.broyden_min_dq_deg,
            0.01,
            30.0,
            "in [0.01, 30] deg",
        )?;
        within(
            "gaze.broyden_damping_px",
            g.broyden_damping_px,
            0.0,
            1e4,
            "in [0, 10000] px/rad",
        )?;

        let o = &self.open_loop;
        // none: the body's synergies, validated with the body
        let synergies = o.synergies.as_deref().unwrap_or(&[]);
        if o.synergies.is_some() && synergies.is_empty() {
            return Err(BehaviorError::Length {
                name: "open_loop.synergies".into(),
                expected: 4,
                got: 0,
            });
        }
        for (i, s) in synergies.iter().enumerate() {
            for (k, v) in s.head_deg.iter().chain(&s.arm_deg).enumerate() {
                within(
                    &format!("open_loop.synergies[{i}] value {k}"),
                    *v,
                    -360.0,
                    360.0,
                    "in [-360, 360] deg",
                )?;
            }
        }
        within(
            "open_loop.noise_deg",
            o.noise_deg,
            0.0,
            45.0,
            "in [0, 45] deg",
        )?;
        within("open_loop.alpha_a", o.alpha_a, 0.0, 0.5, "in [0, 0.5]")?;
        positive("open_loop.alpha_b", o.alpha_b)?;
        within("open_loop.eps", o.eps, 1e-9, 0.1, "in [1e-9, 0.1] rad")?;
        for (name, v) in [
            ("open_loop.max_outer_iterations", o.max_outer_iterations),
            ("open_loop.max_inner_iterations", o.max_inner_iterations),
        ] {
            if v == 0 || v > 100_000 {
                return Err(range_err(name, "in [1, 100000]", v as f64));
            }
        }
        if o.warm_start_iterations > 10_000 {
            return Err(range_err(
                "open_loop.warm_start_iterations",
                "in [0, 10000]",
                o.warm_start_iterations as f64,
            ));
        }
        within(
            "open_loop.peak_speed_deg_s",
            o.peak_speed_deg_s,
            1.0,
            1e4,
            "in [1, 10000] deg/s",
        )?;
        within(
            "open_loop.min_duration_s",
            o.min_duration_s,
            0.01,
            60.0,
            "in [0.01, 60] s",
        )?;

        let c = &self.closed_loop;
        within("closed_loop.gain", c.gain, 1e-3, 50.0, "in [0.001, 50] 1/s")?;
        positive("closed_loop.central_half_width_px", c.central_half_width_px)?;
        positive("closed_loop.success_tol_px", c.success_tol_px)?;
        within(
            "closed_loop.growth_factor",
            c.growth_factor,
            1.0,
            100.0,
            "in [1, 100]",
        )?;
        positive("closed_loop.min_abort_px", c.min_abort_px)?;
        timeout("closed_loop.timeout_s", c.timeout_s)?;
        if let Some(t) = c.stall_s {
            timeout("closed_loop.stall_s", t)?;
        }
        positive("closed_loop.max_speed_deg_s", c.max_speed_deg_s)?;
        positive("closed_loop.fallback_rad_per_px", c.fallback_rad_per_px)?;
        within(
            "closed_loop.head_still_deg",
            c.head_still_deg,
            0.0,
            10.0,
            "in [0, 10] deg",
        )?;
        within(
            "closed_loop.broyden_min_dx_px",
            c.broyden_min_dx_px,
            0.0,
            1000.0,
            "in [0, 1000] px",
        )?;

        within(
            "closed_loop.min_pair_dq_deg",
            c.min_pair_dq_deg,
            0.0,
            90.0,
            "in [0, 90] deg",
        )?;
        if c.max_pair_frames == 0 {
            return Err(range_err("closed_loop.max_pair_frames", ">= 1", 0.0));
        }
        let r = &self.reachable;
        within("reachable.threshold", r.threshold, 0.0, 1.0, "in [0, 1]")?;

        for (name, m, n_in, n_out) in [
            ("maps.forward", &self.maps.forward, 4, 3),
            ("maps.inverse", &self.maps.inverse, 10, 4),
            ("maps.init", &self.maps.init, 4, 12),
            ("maps.reachable", &self.maps.reachable, 3, 1),
        ] {
            for (field, len, want) in [
                ("norm_in", m.norm_in.len(), n_in),
                ("init_d", m.init_d.len(), n_in),
                ("norm_out", m.norm_out.len(), n_out),
            ] {
                if len != want {
                    return Err(BehaviorError::Length {
                        name: format!("{name}.{field}"),
                        expected: want,
                        got: len,
                    });
                }
            }
            // per method: a field the map's learner does not use is an error
            m.params()
                .validate_for(m.learner.name())
                .map_err(|e| BehaviorError::Toml(format!("{name}: {e}")))?;
        }
        let a = &self.adapt;
        if let Some(l) = a.residual_forgetting {
            if !(l > 0.0 && l < 1.0) {
                return Err(range_err("adapt.residual_forgetting", "in (0, 1)", l));
            }
        }
        if !(1..=3).contains(&a.residual_degree) {
            return Err(range_err(
                "adapt.residual_degree",
                "1, 2 or 3",
                f64::from(a.residual_degree),
            ));
        }
        // the correction's shape without the correction would be ignored
        if a.residual_forgetting.is_none() {
            for (set, key) in [
                (a.residual_degree != 1, "adapt.residual_degree"),
                (a.residual_keep, "adapt.residual_keep"),
            ] {
                if set {
                    return Err(BehaviorError::Toml(format!(
                        "{key} applies to the forward map's correction: set \
                         adapt.residual_forgetting too"
                    )));
                }
            }
        }
        if let Some(px) = a.ballistic_sample_px {
            if !(px > 0.0 && px <= 1000.0) {
                return Err(range_err(
                    "adapt.ballistic_sample_px",
                    "in (0, 1000] px",
                    px,
                ));
            }
        }
        for (name, m, learner) in [
            ("adapt.forward", &a.forward, self.maps.forward.learner),
            ("adapt.inverse", &a.inverse, self.maps.inverse.learner),
        ] {
            m.detector
                .validate()
                .map_err(|e| BehaviorError::Toml(format!("{name}.detector: {e}")))?;
            within(
                &format!("{name}.min_support"),
                m.min_support,
                0.0,
                1.0,
                "in [0, 1]",
            )?;
            if !(m.forget_factor > 0.0 && m.forget_factor <= 1.0) {
                return Err(range_err(
                    format!("{name}.forget_factor"),
                    "in (0, 1]",
                    m.forget_factor,
                ));
            }
            if a.enabled && learner != LearnerKind::Rfwr {
                return Err(BehaviorError::Toml(format!(
                    "{name}: change-aware forgetting needs an rfwr map, got {learner}"
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timeouts_are_bounded_and_bound_the_trial() {
        let c = AgentConfig::default();
        // defaults: 8 + 8 + 8 s of fixations and closed loop, and a move
        // across a 1.5 rad joint range at 40 deg/s (4.0 s, above 0.6 s)
        let want = 24.0 + 1.875 * 1.5 / 40f64.to_radians();
        assert!((c.max_trial_s(1.5) - want).abs() < 1e-9);
        // the top of the range is accepted, one step above it refused
        let top = AgentConfig::from_toml("[closed_loop]\ntimeout_s = 600.0\n").expect("top");
        assert!(top.max_trial_s(1.5) > 600.0);
        let e = AgentConfig::from_toml("[gaze]\ntimeout_s = 600.5\n").expect_err("over");
        assert_eq!(
            e.to_string(),
            "gaze.timeout_s must be in (0, 600] s, got 600.5"
        );
        let e = AgentConfig::from_toml("[adapt]\nresidual_forgetting = 1.0\n").expect_err("1");
        assert_eq!(
            e.to_string(),
            "adapt.residual_forgetting must be in (0, 1), got 1"
        );
        assert!(AgentConfig::from_toml("[adapt]\nresidual_forgetting = 0.95\n").is_ok());
        let with = "[adapt]\nresidual_forgetting = 0.97\n";
        let e = AgentConfig::from_toml(&format!("{with}residual_degree = 4\n")).expect_err("4");
        assert_eq!(
            e.to_string(),
            "adapt.residual_degree must be 1, 2 or 3, got 4"
        );
        assert!(AgentConfig::from_toml(&format!("{with}residual_degree = 2\n")).is_ok());
        // without the correction its shape would do nothing: an error
        for line in ["residual_degree = 2", "residual_keep = true"] {
            let e = AgentConfig::from_toml(&format!("[adapt]\n{line}\n")).expect_err(line);
            assert!(
                e.to_string().contains("set adapt.residual_forgetting too"),
                "{e}"
            );
        }
        let e = AgentConfig::from_toml("[adapt]\nballistic_sample_px = -2.0\n").expect_err("<0");
        assert_eq!(
            e.to_string(),
            "adapt.ballistic_sample_px must be in (0, 1000] px, got -2"
        );
        assert!(AgentConfig::from_toml("[adapt]\nballistic_sample_px = 10.0\n").is_ok());
        let e = AgentConfig::from_toml("[closed_loop]\nstall_s = 0.0\n").expect_err("0 s");
        assert_eq!(
            e.to_string(),
            "closed_loop.stall_s must be in (0, 600] s, got 0"
        );
        let e = AgentConfig::from_toml("[open_loop]\npeak_speed_deg_s = 0.5\n").expect_err("slow");
        assert!(e.to_string().contains("[1, 10000]"), "{e}");
    }

    #[test]
    fn defaults_validate_and_round_trip_through_toml() {
        let c = AgentConfig::default();
        c.validate().expect("defaults are valid");
        let text = c.to_toml().expect("serialises");
        let back = AgentConfig::from_toml(&text).expect("parses");
        assert_eq!(back, c);
        // an empty file is the defaults
        assert_eq!(AgentConfig::from_toml("").expect("empty"), c);
        // overrides of the body's signs, search and synergies round-trip
        let mut o = AgentConfig::default();
        o.gaze.sign = Some([1.0, -1.0, -1.0]);
        o.gaze.search_points_deg = Some(vec![[-40.0, 0.0]]);
        o.open_loop.synergies = Some(vec![Synergy {
            head_deg: [0.0, -30.0, 0.0],
            arm_deg: [-50.0, 40.0, 40.0, 80.0],
        }]);
        let back = AgentConfig::from_toml(&o.to_toml().expect("serialises")).expect("parses");
        assert_eq!(back, o);
        let e = AgentConfig::from_toml("[gaze]\nsign = [1.0, 0.5, -1.0]\n").expect_err("sign 0.5");
        assert_eq!(e.to_string(), "gaze.sign[1] must be 1 or -1, got 0.5");
        let e = AgentConfig::from_toml("[open_loop]\nsynergies = []\n").expect_err("empty");
        assert_eq!(
            e.to_string(),
            "open_loop.synergies must have 4 elements, got 0"
        );
    }

    #[test]
    fn change_aware_forgetting_is_validated_and_needs_rfwr() {
        let e = AgentConfig::from_toml("[adapt.forward]\nforget_factor = 0.0\n").expect_err("0");
        assert_eq!(
            e.to_string(),
            "adapt.forward.forget_factor must be in (0, 1], got 0"
        );
        let e = AgentConfig::from_toml("[adapt.inverse]\nmin_support = 1.5\n").expect_err("1.5");
        assert_eq!(
            e.to_string(),
            "adapt.inverse.min_support must be in [0, 1], got 1.5"
        );
        let e = AgentConfig::from_toml("[adapt.forward.detector]\nthreshold = -1.0\n")
            .expect_err("negative threshold");
        assert!(
            e.to_string()
                .contains("threshold must be in (0, 10000], got -1"),
            "{e}"
        );
        let on = AgentConfig::from_toml("[adapt]\nenabled = true\n").expect("on");
        assert!(on.adapt.enabled);
        // LWPR has no forget_active: refused when on, and with_learner turns it off
        let mut lwpr = on.clone();
        lwpr.maps.inverse.learner = LearnerKind::Lwpr;
        lwpr.maps.inverse.regress_on = None;
        let e = lwpr.validate().expect_err("lwpr");
        assert!(e.to_string().contains("needs an rfwr map"), "{e}");
        assert!(!on.with_learner(LearnerKind::Lwpr).adapt.enabled);
    }

    #[test]
    fn errors_name_field_range_and_value() {
        let e = AgentConfig::from_toml("[closed_loop]\ngain = -1.0\n").expect_err("negative gain");
        assert_eq!(
            e.to_string(),
            "closed_loop.gain must be in [0.001, 50] 1/s, got -1"
        );
        let e = AgentConfig::from_toml("[open_loop]\nalpha_a = 0.9\n").expect_err("a > 0.5");
        assert_eq!(
            e.to_string(),
            "open_loop.alpha_a must be in [0, 0.5], got 0.9"
        );
        let e = AgentConfig::from_toml("[gaze]\nbogus = 1\n").expect_err("unknown field");
        assert!(e.to_string().contains("bogus"), "{e}");
        let e = AgentConfig::from_toml(
            "[maps.forward]\nnorm_in = [1.0]\nnorm_out = [1.0, 1.0, 1.0]\ninit_d = [1.0]\nw_gen = 0.1\n",
        )
        .expect_err("wrong length");
        assert_eq!(
            e.to_string(),
            "maps.forward.norm_in must have 4 elements, got 1"
        );
        let e = AgentConfig::from_toml(
            "[maps.forward]\nnorm_in = [1.0, 1.0, 1.0, 1.0]\nnorm_out = [0.1, 0.1, 0.1]\ninit_d = [10.0, 10.0, 10.0, 10.0]\nw_gen = 0.1\nforgetting = [1.5, 1.5, 0.99]\n",
        )
        .expect_err("forgetting factor above 1");
        let msg = e.to_string();
        assert!(
            msg.contains("maps.forward") && msg.contains("init_lambda") && msg.contains("1.5"),
            "{msg}"
        );
    }

    #[test]
    fn lwpr_maps_get_their_dx_scale_and_forgetting_and_keep_the_field_widths() {
        let rfwr = AgentConfig::default();
        let lwpr = rfwr.clone().with_learner(LearnerKind::Lwpr);
        let (a, b) = (&rfwr.maps.inverse, &lwpr.maps.inverse);
        // joints as they were, dx by 5 px instead of 50
        assert_eq!(b.norm_in[..7], a.norm_in[..7]);
        assert_eq!(b.norm_in[7..], [5.0; 3]);
        // the same width in px: D / norm^2 is unchanged along every input
        for i in 0..10 {
            let (wa, wb) = (
                a.init_d[i] / a.norm_in[i].powi(2),
                b.init_d[i] / b.norm_in[i].powi(2),
            );
            assert!((wa - wb).abs() <= 1e-12 * wa, "input {i}: {wa} vs {wb}");
        }
        assert_eq!(b.forgetting, Some(LWPR_FORGETTING));
        assert_eq!(lwpr.maps.forward.forgetting, Some(LWPR_FORGETTING));
        // the other maps, and every RFWR map, keep their parameters
        assert_eq!(lwpr.maps.init.forgetting, None);
        assert_eq!(lwpr.maps.reachable.forgetting, None);
        let same = rfwr.clone().with_learner(LearnerKind::Rfwr);
        assert_eq!(same, rfwr);
        // an explicit schedule is the user's
        let mut own = AgentConfig::default();
        own.maps.forward.forgetting = Some([0.995, 0.995, 0.99999]);
        let own = own.with_learner(LearnerKind::Lwpr);
        assert_eq!(own.maps.forward.forgetting, Some([0.995, 0.995, 0.99999]));
        assert!(lwpr.validate().is_ok());
    }

    #[test]
    fn a_partial_adapt_table_keeps_that_maps_defaults() {
        let d = AdaptConfig::default();
        let c = AgentConfig::from_toml("[adapt.forward]\nmin_support = 0.5\n").expect("toml");
        assert_eq!(
            c.adapt.forward,
            MapAdaptConfig {
                min_support: 0.5,
                ..d.forward
            }
        );
        assert_eq!(c.adapt.inverse, d.inverse);
        // also one level down: the detector keeps the forward map's warm-up
        let c =
            AgentConfig::from_toml("[adapt.forward.detector]\nthreshold = 20.0\n").expect("toml");
        assert_eq!(c.adapt.forward.detector.warmup, 200.0);
        assert_eq!(c.adapt.forward.detector.threshold, 20.0);
        assert_eq!(c.adapt.forward.forget_factor, 0.05);
        // unknown fields are still errors, with the line when parsed from text
        let e = AgentConfig::from_toml("[adapt.forward]\nmin_suport = 0.5\n").expect_err("typo");
        assert!(
            e.to_string().contains("min_suport") && e.to_string().contains("line 2"),
            "{e}"
        );
        // the table form is the same parse
        let t: toml::Table =
            toml::from_str("[adapt.inverse]\nforget_factor = 0.3\n").expect("toml");
        let c = AgentConfig::from_table(t).expect("table");
        assert_eq!(c.adapt.inverse.detector, d.inverse.detector);
        assert_eq!(c.adapt.inverse.forget_factor, 0.3);
    }

    #[test]
    fn the_shipped_lifelong_config_is_the_default_with_the_three_relearning_options() {
        let text = include_str!("../../../configs/lifelong.toml");
        let c = AgentConfig::from_toml(text).expect("configs/lifelong.toml parses");
        let mut want = AgentConfig::default();
        want.adapt.enabled = true;
        want.adapt.residual_forgetting = Some(0.97);
        want.adapt.residual_degree = 2;
        want.adapt.residual_keep = true;
        want.adapt.ballistic_sample_px = Some(10.0);
        want.adapt.forward.min_support = 0.5;
        assert_eq!(c, want);
    }

    #[test]
    fn the_shipped_reachable_evidence_config_changes_only_the_reachable_map() {
        let text = include_str!("../../../configs/reachable-evidence.toml");
        let c = AgentConfig::from_toml(text).expect("configs/reachable-evidence.toml parses");
        let mut want = AgentConfig::default();
        want.reachable.zero_labels = ZeroLabels::Evidence;
        want.reachable.label_hand_after_failure = false;
        let r = &mut want.maps.reachable;
        r.norm_in = vec![0.1, 1.0, 1.0];
        r.init_d = vec![100.0; 3];
        r.w_gen = 0.2;
        r.max_rfs = Some(300);
        assert_eq!(c, want);
    }

    #[test]
    fn the_shipped_learned_gaze_config_changes_only_the_gaze_law() {
        let text = include_str!("../../../configs/learned-gaze.toml");
        let c = AgentConfig::from_toml(text).expect("configs/learned-gaze.toml parses");
        let mut want = AgentConfig::default();
        want.gaze.law = GazeLaw::Learned;
        assert_eq!(c, want);
    }

    #[test]
    fn the_shipped_lwpr_reaching_config_samples_misses_from_5_px() {
        let text = include_str!("../../../configs/lwpr-reaching.toml");
        let c = AgentConfig::from_toml(text).expect("configs/lwpr-reaching.toml parses");
        let mut want = AgentConfig::default();
        want.adapt.ballistic_sample_px = Some(5.0);
        assert_eq!(c, want);
        // with LWPR's own settings on top, the stall rule too
        let l = c.with_learner(LearnerKind::Lwpr);
        assert_eq!(l.closed_loop.stall_s, Some(1.0));
        assert_eq!(l.adapt.ballistic_sample_px, Some(5.0));
    }

    #[test]
    fn the_shipped_all_inputs_config_is_the_default_inverse_map_as_the_paper_has_it() {
        let text = include_str!("../../../configs/inverse-all-inputs.toml");
        let c = AgentConfig::from_toml(text).expect("configs/inverse-all-inputs.toml parses");
        let mut want = AgentConfig::default();
        assert_eq!(want.maps.inverse.regress_on, Some(vec![4, 5, 6, 7, 8, 9]));
        want.maps.inverse.regress_on = None;
        assert_eq!(c, want);
        // a bad index names the map, the field and the value
        let bad = format!("{text}regress_on = [7, 8, 10]\n");
        let e = AgentConfig::from_toml(&bad).expect_err("index 10 of 10 inputs");
        assert_eq!(
            e.to_string(),
            "agent config: maps.inverse: regress_on[2] must be an input index below n_in, above the one before it, got 10"
        );
        // only RFWR regresses on a subset
        let lwpr = format!("{text}regress_on = [7, 8, 9]\n")
            .replace("learner = \"rfwr\"", "learner = \"lwpr\"");
        let e = AgentConfig::from_toml(&lwpr).expect_err("lwpr");
        assert!(
            e.to_string().contains("regress_on is not used by lwpr"),
            "{e}"
        );
        // and switching every map to another method drops the default's
        assert_eq!(
            AgentConfig::default()
                .with_learner(LearnerKind::Lwpr)
                .maps
                .inverse
                .regress_on,
            None
        );
    }
}
