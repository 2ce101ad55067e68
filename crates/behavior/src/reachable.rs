//! The reachable-space map (paper section 5.5): a learner `q_head -> S`,
//! S = 1 when the hand has been fixated at `q_head` (a posture reaching that
//! point exists), S = 0 for the target of a failed reach. Its output,
//! clipped to [0, 1], estimates the probability that the fixated point is
//! reachable.

use nalgebra::{Vector1, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::{MapConfig, ZeroLabels};
use crate::error::{BehaviorError, Result};
use crate::map::Map;
use crate::open_loop::InversionStatus;
use crate::trial::Ending;

/// Whether a failed reach of a fixated target teaches `(target, S = 0)`
/// under `rule`: the trial's `ending`, how the open loop's inversion ended
/// (`None`: no forward map yet or a null answer) and whether the arm
/// stopped against a wall of its workspace
/// ([`stopped_at_wall`](crate::closed_loop::stopped_at_wall)).
///
/// [`ZeroLabels::Evidence`] asks for two signs of the arm's own limits.
/// First, the forward map put the target beyond every posture it knows
/// (the inversion fell back to the closest point, eqs. 4-5 relaxed):
/// without it the robot's model thinks the target reachable, so the
/// failure is one of control (or of the model). Second, the reach ended
/// on the workspace's edge: the image error grew (the hand was driven
/// along the edge, away from the target), or the closed loop ran out of
/// time with the arm against a wall. A timeout with the arm free, or at a
/// limit that another posture holding the hand would leave, says nothing
/// about the workspace.
pub fn shows_unreachable(
    rule: ZeroLabels,
    ending: Ending,
    inversion: Option<InversionStatus>,
    arm_at_wall: bool,
) -> bool {
    let failed = !matches!(
        ending,
        Ending::Reached | Ending::Skipped | Ending::TargetNotFound
    );
    match rule {
        ZeroLabels::EveryFailure => failed,
        ZeroLabels::Evidence => {
            matches!(inversion, Some(InversionStatus::Relaxed(_)))
                && (ending == Ending::ErrorGrew || (ending == Ending::Timeout && arm_at_wall))
        }
    }
}

/// The reachable-space map.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReachableMap {
    /// The learner (3 -> 1).
    pub model: Map<3, 1>,
}

impl ReachableMap {
    /// An empty map.
    pub fn new(c: &MapConfig) -> Result<Self> {
        Ok(Self {
            model: Map::new(c, "reachable")?,
        })
    }

    /// Learns `<q_head, S>`.
    pub fn train(&mut self, q_head: &Vector3<f64>, reachable: bool) -> Result<()> {
        let s = if reachable { 1.0 } else { 0.0 };
        self.model
            .update(q_head, &Vector1::new(s))
            .map(|_| ())
            .map_err(|source| BehaviorError::Learner {
                map: "reachable",
                source,
            })
    }

    /// Estimated P(reachable) in [0, 1]; `None` where the map is null.
    pub fn probability(&self, q_head: &Vector3<f64>) -> Option<f64> {
        self.model
            .predict(q_head)
            .map(|y| y[0])
            .filter(|p| p.is_finite())
            .map(|p| p.clamp(0.0, 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::MapsConfig;

    #[test]
    fn zero_labels_need_evidence_of_unreachability() {
        let relaxed = Some(InversionStatus::Relaxed(0.05));
        let exact = Some(InversionStatus::Exact);
        let ev = |e, inv, lim| shows_unreachable(ZeroLabels::Evidence, e, inv, lim);
        let paper = |e, inv, lim| shows_unreachable(ZeroLabels::EveryFailure, e, inv, lim);
        // the closed loop stalled against a wall, the model put the target
        // out of reach: a 0-label under both rules
        assert!(ev(Ending::Timeout, relaxed, true));
        assert!(paper(Ending::Timeout, relaxed, true));
        // a timeout with the arm free (or at a limit it could leave), the
        // model thinking it reachable, or no model at all: the paper's rule
        // labels 0, the evidence rule not
        assert!(!ev(Ending::Timeout, relaxed, false));
        assert!(!ev(Ending::Timeout, exact, true));
        assert!(!ev(Ending::Timeout, None, true));
        assert!(paper(Ending::Timeout, exact, false));
        // the error grew towards a target the model puts out of reach: the
        // hand ran along the workspace's edge, a 0-label wherever the arm is
        for wall in [true, false] {
            assert!(ev(Ending::ErrorGrew, relaxed, wall));
            assert!(!ev(Ending::ErrorGrew, exact, wall));
        }
        // the hand lost: a control failure
        assert!(!ev(Ending::HandNotVisible, relaxed, true));
        for e in [Ending::ErrorGrew, Ending::HandNotVisible] {
            assert!(paper(e, relaxed, true));
        }
        // never a 0-label without a reach
        for e in [Ending::Reached, Ending::Skipped, Ending::TargetNotFound] {
            for rule in [ZeroLabels::Evidence, ZeroLabels::EveryFailure] {
                assert!(!shows_unreachable(rule, e, relaxed, true));
            }
        }
    }

    #[test]
    fn learns_a_half_space_and_clips() {
        let mut m = ReachableMap::new(&MapsConfig::default().reachable).expect("map");
        // reachable when yaw < 0.6 rad, on a grid, a few passes
        for _ in 0..10 {
            for i in 0..30 {
                for j in 0..10 {
                    let q =
                        Vector3::new(0.0, 0.2 + 0.03 * f64::from(i), -0.3 + 0.06 * f64::from(j));
                    m.train(&q, q[1] < 0.6).expect("train");
                }
            }
        }
        let p_in = m
            .probability(&Vector3::new(0.0, 0.3, 0.0))
            .expect("trained");
        let p_out = m
            .probability(&Vector3::new(0.0, 1.0, 0.0))
            .expect("trained");
        // well inside each side: a clear separation, and always in [0, 1]
        assert!(p_in > 0.8 && p_in <= 1.0, "{p_in}");
        assert!((0.0..0.2).contains(&p_out), "{p_out}");
    }
}
