//! A trial's types: where the agent is within one ([`Phase`]), how it
//! ended ([`Ending`]) and what happened ([`TrialOutcome`], with the maps'
//! sizes after it). Kept apart from the agent so that the modules that
//! judge a trial (e.g. [`crate::reachable::shows_unreachable`]) depend on
//! these types only.

use nalgebra::{Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::open_loop::{InversionStatus, MinJerk};

/// Where the agent is within a trial (section 5.4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Phase {
    /// Waiting for the first frame newer than `after_seq` and exposed
    /// after `after_time` (the attention system offers a new object; with
    /// sensing latency a frame delivered after the trial ended can show
    /// the scene from before it).
    Attend {
        /// Frame sequence number at which the previous trial ended.
        after_seq: Option<u64>,
        /// Body time at which it ended (s).
        after_time: Option<f64>,
    },
    /// Gazing at (or searching for) the target.
    FixateTarget {
        /// Start time (s).
        since: f64,
    },
    /// Ballistic motion to the eq. 3 posture.
    OpenLoop {
        /// The minimum-jerk reference.
        trajectory: MinJerk,
    },
    /// Visual servoing with eqs. 9-10.
    ClosedLoop {
        /// Start time (s).
        since: f64,
        /// |x| when the closed loop started (px).
        start_error: f64,
    },
    /// The arm stopped after a ballistic motion that missed by more than
    /// `adapt.ballistic_sample_px`; gazing at the hand for a second
    /// forward-map sample (an option).
    FixateBallisticHand {
        /// Start time (s).
        since: f64,
    },
    /// Gazing back at the target before the closed loop (after
    /// [`Phase::FixateBallisticHand`]).
    RefixateTarget {
        /// Start time (s).
        since: f64,
    },
    /// Gazing at (or searching for) the hand after the reach.
    FixateHand {
        /// Start time (s).
        since: f64,
    },
}

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// |x| under the success tolerance.
    Reached,
    /// The closed loop's error grew beyond the growth factor, or the hand
    /// left the images.
    ErrorGrew,
    /// The closed loop did not zero the error in time.
    Timeout,
    /// The ballistic motion ended with the hand not visible.
    HandNotVisible,
    /// The target was not fixated in time.
    TargetNotFound,
    /// The reachable-space map rated the target unreachable (option).
    Skipped,
}

impl Ending {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Ending::Reached => "reached",
            Ending::ErrorGrew => "error_grew",
            Ending::Timeout => "timeout",
            Ending::HandNotVisible => "hand_not_visible",
            Ending::TargetNotFound => "target_not_found",
            Ending::Skipped => "skipped",
        }
    }
}

/// Samples and receptive fields of one map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct MapStats {
    /// Samples learned.
    pub samples: u64,
    /// Receptive fields.
    pub receptive_fields: usize,
}

/// The four maps' sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct AllMapStats {
    /// Arm-head forward map.
    pub forward: MapStats,
    /// Visuo-arm inverse map.
    pub inverse: MapStats,
    /// Initialization map.
    pub init: MapStats,
    /// Reachable-space map.
    pub reachable: MapStats,
}

/// What happened in one trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialOutcome {
    /// Trial number, from 0.
    pub index: u64,
    /// Whether the hand reached the target (|x| < tol).
    pub success: bool,
    /// How it ended.
    pub ending: Ending,
    /// The target's head configuration after fixation (encoder rad).
    pub target_q_head: Option<Vector3<f64>>,
    /// Trial duration on the body clock (s).
    pub duration: f64,
    /// |x| of the hand (px) when the open loop handed over (central square
    /// entered or motion over); `None` if the hand was not visible.
    pub ballistic_error_px: Option<f64>,
    /// The eq. 3 posture the ballistic motion aimed at.
    pub ballistic_target: Option<Vector4<f64>>,
    /// alpha(N) used (eq. 6).
    pub alpha: f64,
    /// How the inversion ended, if it ran.
    pub inversion: Option<InversionStatus>,
    /// The hand was fixated at the end (a forward-map sample was taken).
    pub hand_fixated: bool,
    /// Forward-map prediction error before its update (mean absolute over
    /// the 3 head joints, deg; Fig. 6); `None` if no sample or null output.
    pub fwd_error_before_update_deg: Option<f64>,
    /// Closed-loop ticks driven by each source: inverse map, init map, ones.
    pub closed_loop_ticks: [u64; 3],
    /// Map sizes after the trial.
    pub maps: AllMapStats,
    /// Change-aware forgetting (when on): the alarms of the forward and the
    /// inverse map's detectors so far.
    pub alarms: Option<[u64; 2]>,
    /// The reachable-space map learned `(target, S = 0)` from this trial
    /// (a failed reach, under `reachable.zero_labels`).
    #[serde(default)]
    pub zero_label: bool,
}

/// The trial in progress.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Trial {
    pub(crate) start: f64,
    pub(crate) target_q_head: Option<Vector3<f64>>,
    pub(crate) ballistic_error_px: Option<f64>,
    pub(crate) ballistic_target: Option<Vector4<f64>>,
    pub(crate) alpha: f64,
    pub(crate) inversion: Option<InversionStatus>,
    pub(crate) ending: Option<Ending>,
    pub(crate) closed_loop_ticks: [u64; 3],
    /// The arm stopped against a wall of its workspace
    /// ([`crate::closed_loop::stopped_at_wall`]).
    pub(crate) arm_at_wall: bool,
    /// The closed loop's smallest |x| so far (px) and when it was seen (s).
    pub(crate) best_error: (f64, f64),
    /// The reachable-space map learned `(target, S = 0)` at the end.
    pub(crate) zero_label: bool,
    /// The closed loop stalled and follows the initialization map
    /// (`closed_loop.stall_s`).
    pub(crate) stalled: bool,
}

impl Trial {
    pub(crate) fn new(start: f64) -> Self {
        Self {
            start,
            target_q_head: None,
            ballistic_error_px: None,
            ballistic_target: None,
            alpha: 1.0,
            inversion: None,
            ending: None,
            closed_loop_ticks: [0; 3],
            arm_at_wall: false,
            zero_label: false,
            // finite: an agent serialises to JSON too
            best_error: (f64::MAX, start),
            stalled: false,
        }
    }

    /// The outcome of this trial as trial number `index`, ended by
    /// `ending` at body time `t`; `fwd` is Some when the hand was fixated
    /// (with the forward map's prior error, if it had a prediction).
    pub(crate) fn outcome(
        &self,
        index: u64,
        ending: Ending,
        t: f64,
        fwd: Option<Option<f64>>,
        maps: AllMapStats,
        alarms: Option<[u64; 2]>,
    ) -> TrialOutcome {
        TrialOutcome {
            index,
            success: ending == Ending::Reached,
            ending,
            target_q_head: self.target_q_head,
            duration: t - self.start,
            ballistic_error_px: self.ballistic_error_px,
            ballistic_target: self.ballistic_target,
            alpha: self.alpha,
            inversion: self.inversion,
            hand_fixated: fwd.is_some(),
            fwd_error_before_update_deg: fwd.flatten(),
            closed_loop_ticks: self.closed_loop_ticks,
            maps,
            alarms,
            zero_label: self.zero_label,
        }
    }
}
