//! Change-aware forgetting of the learned maps (an option that departs from
//! the paper; docs/design.md, section The maps' learners): each map's own
//! prediction errors, made before a sample is learned, feed a
//! [`ChangeDetector`]; while it is in alarm, every *surprising* sample
//! (error above the detector's allowance times its running scale) makes the
//! receptive fields active at it forget their past
//! ([`autoreach_learn::Learner::forget_active`]), so a changed body or
//! changed eyes are relearnt where the robot meets the change, and the
//! reference's slow schedule holds everywhere else and once the errors
//! settle.
//!
//! A sample counts only where the map had data: the largest activation of a
//! trustworthy field there ([`autoreach_learn::Learner::support`]) must
//! reach `min_support`. Errors where the map extrapolates (a posture the
//! robot rarely visits) are the map's ignorance, not evidence of a change.

use autoreach_learn::ChangeDetector;
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::config::MapAdaptConfig;
use crate::error::{BehaviorError, Result};
use crate::map::Map;

/// The detector and the forgetting of one map.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MapAdapter {
    detector: ChangeDetector,
    min_support: f64,
    factor: f64,
    /// Samples at which the map was made to forget.
    forgets: u64,
}

impl MapAdapter {
    /// A fresh adapter with configuration `c` for the map `map` (its name
    /// in errors).
    pub fn new(c: &MapAdaptConfig, map: &'static str) -> Result<Self> {
        Ok(Self {
            detector: ChangeDetector::new(c.detector)
                .map_err(|source| BehaviorError::Learner { map, source })?,
            min_support: c.min_support,
            factor: c.forget_factor,
            forgets: 0,
        })
    }

    /// Alarms raised so far.
    pub fn alarms(&self) -> u64 {
        self.detector.alarms()
    }

    /// Samples at which the map forgot.
    pub fn forgets(&self) -> u64 {
        self.forgets
    }

    /// The detector.
    pub fn detector(&self) -> &ChangeDetector {
        &self.detector
    }

    /// Before `map` learns `(x, y)`: its prediction error at x (outputs
    /// divided by `norm_out`) goes to the detector and, in alarm at a
    /// surprising sample, the fields active at x forget. A null prediction
    /// or a learner error teaches the detector nothing.
    pub fn before_update<const I: usize, const O: usize>(
        &mut self,
        map: &mut Map<I, O>,
        x: &SVector<f64, I>,
        y: &SVector<f64, O>,
        norm_out: &[f64],
    ) {
        let Some(p) = map.predict(x) else {
            return;
        };
        let Ok(support) = map.learner().support(x.as_slice()) else {
            return;
        };
        let e = p
            .iter()
            .zip(y)
            .zip(norm_out)
            .map(|((p, y), s)| ((y - p) / s).powi(2))
            .sum::<f64>()
            .sqrt();
        let weight = if support >= self.min_support {
            1.0
        } else {
            0.0
        };
        let Ok(v) = self.detector.observe(e, weight) else {
            return;
        };
        if v.alarm && v.surprising {
            // the more surprising, the more is forgotten: all of `factor` at
            // the score's cap, nothing at the allowance, so that forgetting
            // fades as the map relearns instead of discarding the new data
            let c = self.detector.params();
            let strength = ((v.score - c.allowance) / (c.cap - c.allowance)).clamp(0.0, 1.0);
            if map
                .learner_mut()
                .forget_active(x.as_slice(), self.factor.powf(strength))
                .is_ok()
            {
                self.forgets += 1;
            }
        }
    }
}
