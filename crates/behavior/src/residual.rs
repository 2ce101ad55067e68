//! A fast global correction of the arm-head forward map (an option that
//! departs from the paper; docs/design.md, section The maps' learners).
//!
//! The forward map's receptive fields remember about a thousand trials, one
//! sample each, so a changed body (the hand marker moved, the encoders
//! recalibrated) is relearnt field by field over hundreds of trials. Such
//! changes are smooth over the arm's postures: to first order an offset and
//! a slope. [`Residual`] learns exactly that, `r(q) = W^T [1; q]` (3 outputs,
//! 5 features), from the forward map's own prediction errors `y - fwd(q)`
//! (made before the map learns the sample) by recursive least squares with
//! a short memory; the robot then uses `fwd(q) + r(q)`. While the map is
//! right its errors are noise and `r` stays near zero; after a change `r`
//! takes the smooth part within a few dozen trials and hands it back to the
//! map as the map relearns (its errors, and so `r`, shrink again).

use nalgebra::{Matrix3x4, SMatrix, SVector, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::open_loop::{Eval, ForwardModel};

/// Features [1, q] of the correction.
const F: usize = 5;

/// Recursive least squares of `y - fwd(q)` on `[1, q]` with forgetting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Residual {
    /// Weights, one column per output.
    w: SMatrix<f64, F, 3>,
    /// Inverse of the forgotten feature covariance.
    p: SMatrix<f64, F, F>,
    /// Forgetting factor per sample, in (0, 1).
    lambda: f64,
    /// Samples learned.
    n: u64,
    /// Running mean (same forgetting) of |e|^2, the map's squared error,
    /// and of |e - r(q)|^2, the corrected one, both before the update.
    err_map: f64,
    err_corrected: f64,
}

/// The correction is used only while its running squared error (each
/// made before the sample is learned) is below this fraction of the map's.
/// While the map is right, a correction fitted to its noise predicts worse
/// than the map and would only add noise (always on, the ballistic error
/// after 500 trials rose from 3.2 to 4.3 px, seeds 1-10); a quarter kept it
/// out after the marker shift too, where it helps (RMSE at trial 1200 12.3
/// px, as without it).
const GATE: f64 = 0.8;

/// Samples before the gate may open.
const MIN_SAMPLES: u64 = 10;

/// Prior variance of the offset (rad^2) and of each slope (rad^2 per
/// rad^2). Also a bound: forgetting inflates the covariance along
/// directions the recent postures do not excite, and unbounded it let a
/// slope fitted to a few nearby postures grow wild there (seed 6: ballistic
/// RMSE at trial 500 23 px instead of 3); each variance is held at most
/// its prior (a congruence with a diagonal scaling keeps the covariance
/// positive definite). Slopes of a marker shift or a recalibration are a
/// few tenths at most.
const PRIOR_VAR: [f64; F] = [1.0, 0.1, 0.1, 0.1, 0.1];

impl Residual {
    /// An empty correction forgetting by `lambda` per sample (a memory of
    /// about `1 / (1 - lambda)` samples).
    pub fn new(lambda: f64) -> Self {
        Self {
            w: SMatrix::zeros(),
            p: SMatrix::from_diagonal(&SVector::from(PRIOR_VAR)),
            lambda,
            n: 0,
            err_map: 0.0,
            err_corrected: 0.0,
        }
    }

    /// Whether the correction is in use: its recent errors (before each
    /// update) are clearly below the map's, over at least a few samples.
    pub fn active(&self) -> bool {
        self.n >= MIN_SAMPLES && self.err_corrected < GATE * self.err_map
    }

    fn features(q: &Vector4<f64>) -> SVector<f64, F> {
        SVector::from([1.0, q[0], q[1], q[2], q[3]])
    }

    /// `r(q)` (rad).
    pub fn value(&self, q: &Vector4<f64>) -> Vector3<f64> {
        self.w.transpose() * Self::features(q)
    }

    /// `d r / d q` (3x4).
    pub fn jacobian(&self) -> Matrix3x4<f64> {
        Matrix3x4::from_fn(|r, c| self.w[(c + 1, r)])
    }

    /// Whether the state is usable (decoded from an edited file): every
    /// value finite, the forgetting in (0, 1), the running errors >= 0.
    pub fn is_malformed(&self) -> bool {
        let in_range = self.lambda > 0.0
            && self.lambda < 1.0
            && self.err_map >= 0.0
            && self.err_corrected >= 0.0;
        !in_range || self.w.iter().chain(self.p.iter()).any(|v| !v.is_finite())
    }

    /// Samples learned.
    pub fn samples(&self) -> u64 {
        self.n
    }

    /// Learns that the map erred by `e = y - fwd(q)` at `q`; a non-finite
    /// sample is skipped.
    pub fn update(&mut self, q: &Vector4<f64>, e: &Vector3<f64>) {
        if !(q.iter().chain(e.iter()).all(|v| v.is_finite())) {
            return;
        }
        let x = Self::features(q);
        // the corrected error is also the least-squares innovation
        let corrected = e - self.w.transpose() * x;
        let l = self.lambda;
        self.err_map = l * self.err_map + (1.0 - l) * e.norm_squared();
        self.err_corrected = l * self.err_corrected + (1.0 - l) * corrected.norm_squared();
        let px = self.p * x;
        let k = px / (l + x.dot(&px));
        let w = self.w + k * corrected.transpose();
        let mut p = (self.p - k * px.transpose()) / l;
        let scale = SVector::<f64, F>::from_fn(|i, _| (PRIOR_VAR[i] / p[(i, i)]).sqrt().min(1.0));
        for r in 0..F {
            for c in 0..F {
                p[(r, c)] *= scale[r] * scale[c];
            }
        }
        if w.iter().chain(p.iter()).all(|v| v.is_finite()) {
            self.w = w;
            // symmetric by construction; kept so against rounding
            self.p = (p + p.transpose()) * 0.5;
            self.n += 1;
        }
    }
}

/// A forward map with the correction added (while it is
/// [`Residual::active`]): what the open loop inverts.
pub struct Corrected<'a, M: ForwardModel + ?Sized> {
    /// The map.
    pub map: &'a M,
    /// The correction.
    pub residual: &'a Residual,
}

impl<M: ForwardModel + ?Sized> ForwardModel for Corrected<'_, M> {
    fn forward_with_jacobian(&self, q: &[f64]) -> Option<Eval> {
        let (y, j) = self.map.forward_with_jacobian(q)?;
        if !self.residual.active() {
            return Some((y, j));
        }
        let q = Vector4::from_column_slice(q);
        Some((y + self.residual.value(&q), j + self.residual.jacobian()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_learns_an_offset_and_a_slope_within_a_hundred_samples() {
        let mut r = Residual::new(0.95);
        let truth = |q: &Vector4<f64>| Vector3::new(0.1 + 0.2 * q[0], -0.05, 0.3 * q[3]);
        let posture = |k: usize| {
            let t = k as f64;
            Vector4::new(
                (t * 0.7).sin(),
                (t * 1.3).cos(),
                (t * 0.4).sin(),
                (t * 2.1).cos(),
            ) * 0.5
        };
        // postures spread as reaching spreads them (a deterministic walk)
        for k in 0..100 {
            let q = posture(k);
            r.update(&q, &truth(&q));
        }
        // the bounded covariance makes the slopes converge over tens of
        // samples: after 100 the correction takes over 90% of the error
        // at a posture it has not seen, the offset all of it
        let q = Vector4::new(0.2, -0.1, 0.3, 0.1);
        let miss = (r.value(&q) - truth(&q)).norm();
        assert!(
            miss < 0.1 * truth(&q).norm(),
            "{} vs {}",
            r.value(&q),
            truth(&q)
        );
        assert!((r.value(&Vector4::zeros())[1] + 0.05).abs() < 1e-3);
        // the bound acts as a ridge that forgetting does not wash out:
        // slopes come out shrunk by about a quarter at this spread of
        // postures (0.14 for 0.2, 0.22 for 0.3), the price of never growing
        // wild where the postures do not reach
        let j = r.jacobian();
        let shrunk = |got: f64, truth: f64| got > 0.6 * truth && got <= truth;
        assert!(shrunk(j[(0, 0)], 0.2) && shrunk(j[(2, 3)], 0.3), "{j}");
        assert!(j[(1, 1)].abs() < 0.01, "{j}");
        // it has taken most of the error: in use
        assert!(r.active());
        // a NaN teaches nothing
        let before = r.clone();
        r.update(&q, &Vector3::new(f64::NAN, 0.0, 0.0));
        assert_eq!(r, before);
    }

    #[test]
    fn it_stays_out_of_use_while_the_errors_are_noise() {
        // zero-mean errors without structure: fitting them halves nothing
        let mut r = Residual::new(0.95);
        let mut s = 0.3f64;
        for k in 0..500 {
            let t = k as f64;
            let q = Vector4::new(
                (t * 0.7).sin(),
                (t * 1.3).cos(),
                (t * 0.4).sin(),
                (t * 2.1).cos(),
            ) * 0.5;
            // a deterministic pseudo-random stream in [-0.01, 0.01]
            s = (s * 9301.0 + 49297.0) % 233280.0;
            let e = 0.01 * (2.0 * s / 233280.0 - 1.0);
            r.update(&q, &Vector3::new(e, -e, 0.5 * e));
            assert!(!r.active(), "in use at sample {k}");
        }
    }
}
