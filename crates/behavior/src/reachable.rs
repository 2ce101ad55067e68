//! The reachable-space map (paper section 5.5): a learner `q_head -> S`,
//! S = 1 when the hand has been fixated at `q_head` (a posture reaching that
//! point exists), S = 0 for the target of a failed reach. Its output,
//! clipped to [0, 1], estimates the probability that the fixated point is
//! reachable.

use autoreach_learn::{Learner, OnlineRegressor};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::config::MapConfig;
use crate::error::{BehaviorError, Result};

/// The reachable-space map.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReachableMap {
    /// The learner (3 -> 1).
    pub model: Learner,
}

impl ReachableMap {
    /// An empty map.
    pub fn new(c: &MapConfig) -> Result<Self> {
        Ok(Self {
            model: Learner::new(c.learner, c.params()).map_err(|source| {
                BehaviorError::Learner {
                    map: "reachable",
                    source,
                }
            })?,
        })
    }

    /// Learns `<q_head, S>`.
    pub fn train(&mut self, q_head: &Vector3<f64>, reachable: bool) -> Result<()> {
        let s = if reachable { 1.0 } else { 0.0 };
        self.model
            .update(q_head.as_slice(), &[s])
            .map(|_| ())
            .map_err(|source| BehaviorError::Learner {
                map: "reachable",
                source,
            })
    }

    /// Estimated P(reachable) in [0, 1]; `None` where the map is null.
    pub fn probability(&self, q_head: &Vector3<f64>) -> Option<f64> {
        match self.model.predict(q_head.as_slice()) {
            Ok(Some(y)) if y.len() == 1 && y[0].is_finite() => Some(y[0].clamp(0.0, 1.0)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::MapsConfig;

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
