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
//!
//! Of a 6 cm marker shift's effect on the fixating head angles over the
//! reaching box's postures (16.6 deg RMS), an affine fit leaves 1.1 deg,
//! about the 4 px at which the ballistic error levels off after the shift;
//! a quadratic one leaves 0.54 deg, a cubic one 0.21. [`Residual::polynomial`]
//! adds the 10 products `(q_i - c_i)(q_j - c_j)`, i <= j, about the arm
//! range's centre c (15 features), and for the cubic one the 20 products of
//! three (35). A correction made [`Residual::keeping`] does not hand its part
//! back: while it is in use the map learns `y - r(q)`, only what the
//! correction leaves.

use nalgebra::{Matrix3x4, SMatrix, SVector, Vector3, Vector4, Vector5};
use serde::{Deserialize, Serialize};

use crate::open_loop::{Eval, ForwardModel};

/// Features of the correction: [1, q] and the products of the centred
/// joints up to the cubic ones (zero beyond the correction's degree).
const F: usize = 35;

/// The affine correction's features [1, q].
const AFFINE: usize = 5;

/// The quadratic correction's features: [1, q] and the 10 products of two
/// joints.
const QUADRATIC: usize = AFFINE + 10;

/// Features of the correction of each degree (1, 2, 3).
const FEATURES: [usize; 3] = [AFFINE, QUADRATIC, F];

/// The joints multiplied in each feature after [1, q] (4: none): the 10
/// products of two, i <= j, then the 20 of three, i <= j <= k.
const MONOMIALS: [[usize; 3]; F - AFFINE] = {
    let mut m = [[4; 3]; F - AFFINE];
    let mut n = 0;
    let mut i = 0;
    while i < 4 {
        let mut j = i;
        while j < 4 {
            m[n] = [i, j, 4];
            n += 1;
            j += 1;
        }
        i += 1;
    }
    let mut i = 0;
    while i < 4 {
        let mut j = i;
        while j < 4 {
            let mut k = j;
            while k < 4 {
                m[n] = [i, j, k];
                n += 1;
                k += 1;
            }
            j += 1;
        }
        i += 1;
    }
    m
};

/// Recursive least squares of `y - fwd(q)` on its features with forgetting.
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
    /// The centre of the products (arm encoders, rad) and the degree (2
    /// or 3); none for the affine correction.
    centre: Option<(Vector4<f64>, u8)>,
    /// Whether the map learns `y - r(q)` while the correction is in use
    /// ([`Residual::keeping`]).
    keep: bool,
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

/// Prior variance of the offset (rad^2), of each slope (rad^2 per rad^2)
/// and of each product's coefficient. Also a bound: forgetting inflates the
/// covariance along directions the recent postures do not excite, and
/// unbounded it let a slope fitted to a few nearby postures grow wild there
/// (seed 6: ballistic RMSE at trial 500 23 px instead of 3); each variance
/// is held at most its prior (a congruence with a diagonal scaling keeps
/// the covariance positive definite). Slopes of a marker shift or a
/// recalibration are a few tenths at most, and so are a marker shift's
/// quadratic and cubic coefficients (at most 0.25 and 0.37 for 6 cm).
const PRIOR_VAR: [f64; F] = {
    let mut v = [0.1; F];
    v[0] = 1.0;
    v
};

impl Residual {
    /// An empty affine correction forgetting by `lambda` per sample (a
    /// memory of about `1 / (1 - lambda)` samples).
    pub fn new(lambda: f64) -> Self {
        Self {
            w: SMatrix::zeros(),
            p: SMatrix::from_diagonal(&SVector::from(PRIOR_VAR)),
            lambda,
            n: 0,
            err_map: 0.0,
            err_corrected: 0.0,
            centre: None,
            keep: false,
        }
    }

    /// An empty correction of `degree` (1 affine, 2 quadratic, 3 cubic;
    /// others are taken as the nearest) in the arm posture about `centre`
    /// (encoders, rad; the middle of the arm's ranges), forgetting by
    /// `lambda`.
    pub fn polynomial(lambda: f64, degree: u8, centre: Vector4<f64>) -> Self {
        Self {
            centre: (degree >= 2).then_some((centre, degree.min(3))),
            ..Self::new(lambda)
        }
    }

    /// The same correction, keeping what it has taken: while it is in use
    /// the map learns `y - r(q)` instead of `y`, so that the correction
    /// carries the smooth part of a change for good and the map learns
    /// only the rest (its target barely moves where the correction is
    /// right). Without it the map relearns the whole change field by field
    /// while the correction, fitted to what is left, hands its share back.
    pub fn keeping(self) -> Self {
        Self { keep: true, ..self }
    }

    /// The map's target for a fixated posture: `y - r(q)` while a keeping
    /// correction is in use, else `y`.
    pub fn map_target(&self, q: &Vector4<f64>, y: &Vector3<f64>) -> Vector3<f64> {
        if self.keep && self.active() {
            y - self.value(q)
        } else {
            *y
        }
    }

    /// The number of features in use.
    fn n_features(&self) -> usize {
        FEATURES[usize::from(self.centre.map_or(1, |(_, d)| d)) - 1]
    }

    /// Whether the correction is in use: its recent errors (before each
    /// update) are clearly below the map's, over at least a few samples.
    pub fn active(&self) -> bool {
        self.n >= MIN_SAMPLES && self.err_corrected < GATE * self.err_map
    }

    /// The products in use, each with the centred joints `q - c` they
    /// multiply (a fifth entry 1 stands for "no factor"); none for the
    /// affine correction.
    fn products(&self, q: &Vector4<f64>) -> Option<(&'static [[usize; 3]], Vector5<f64>)> {
        let (c, _) = self.centre.as_ref()?;
        let d = Vector5::new(q[0] - c[0], q[1] - c[1], q[2] - c[2], q[3] - c[3], 1.0);
        Some((&MONOMIALS[..self.n_features() - AFFINE], d))
    }

    fn features(&self, q: &Vector4<f64>) -> SVector<f64, F> {
        let mut x = SVector::<f64, F>::zeros();
        x[0] = 1.0;
        x.fixed_rows_mut::<4>(1).copy_from(q);
        if let Some((monomials, d)) = self.products(q) {
            for (k, m) in monomials.iter().enumerate() {
                x[AFFINE + k] = d[m[0]] * d[m[1]] * d[m[2]];
            }
        }
        x
    }

    /// `r(q)` (rad).
    pub fn value(&self, q: &Vector4<f64>) -> Vector3<f64> {
        match self.n_features() {
            AFFINE => self.value_k::<AFFINE>(q),
            QUADRATIC => self.value_k::<QUADRATIC>(q),
            _ => self.value_k::<F>(q),
        }
    }

    /// `r(q)` over the first K features, the ones in use.
    fn value_k<const K: usize>(&self, q: &Vector4<f64>) -> Vector3<f64> {
        self.w.fixed_view::<K, 3>(0, 0).transpose() * self.head::<K>(q)
    }

    /// `d r / d q` at `q` (3x4; the same everywhere for the affine one).
    pub fn jacobian(&self, q: &Vector4<f64>) -> Matrix3x4<f64> {
        let mut j = Matrix3x4::from_fn(|r, c| self.w[(c + 1, r)]);
        if let Some((monomials, d)) = self.products(q) {
            for (k, m) in monomials.iter().enumerate() {
                // the product rule: each joint factor in turn differentiated
                for f in 0..3 {
                    if m[f] == 4 {
                        continue;
                    }
                    let rest: f64 = (0..3).filter(|&g| g != f).map(|g| d[m[g]]).product();
                    for r in 0..3 {
                        j[(r, m[f])] += self.w[(AFFINE + k, r)] * rest;
                    }
                }
            }
        }
        j
    }

    /// Whether the state is usable (decoded from an edited file): every
    /// value finite, the forgetting in (0, 1), the running errors >= 0.
    pub fn is_malformed(&self) -> bool {
        let in_range = self.lambda > 0.0
            && self.lambda < 1.0
            && self.err_map >= 0.0
            && self.err_corrected >= 0.0;
        let centre_ok = self
            .centre
            .is_none_or(|(c, d)| (2..=3).contains(&d) && c.iter().all(|v| v.is_finite()));
        !in_range || !centre_ok || self.w.iter().chain(self.p.iter()).any(|v| !v.is_finite())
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
        match self.n_features() {
            AFFINE => self.update_k::<AFFINE>(q, e),
            QUADRATIC => self.update_k::<QUADRATIC>(q, e),
            _ => self.update_k::<F>(q, e),
        }
    }

    /// The features' first K (the rest are zero): the affine correction
    /// computes in its own 5 dimensions, so it gives the numbers it gave
    /// before the quadratic terms existed, bit for bit.
    fn head<const K: usize>(&self, q: &Vector4<f64>) -> SVector<f64, K> {
        self.features(q).fixed_rows::<K>(0).into_owned()
    }

    fn update_k<const K: usize>(&mut self, q: &Vector4<f64>, e: &Vector3<f64>) {
        let x = self.head::<K>(q);
        let w0: SMatrix<f64, K, 3> = self.w.fixed_view::<K, 3>(0, 0).into_owned();
        let p0: SMatrix<f64, K, K> = self.p.fixed_view::<K, K>(0, 0).into_owned();
        // the corrected error is also the least-squares innovation
        let corrected = e - w0.transpose() * x;
        let l = self.lambda;
        self.err_map = l * self.err_map + (1.0 - l) * e.norm_squared();
        self.err_corrected = l * self.err_corrected + (1.0 - l) * corrected.norm_squared();
        let px = p0 * x;
        let k = px / (l + x.dot(&px));
        let w = w0 + k * corrected.transpose();
        let mut p = (p0 - k * px.transpose()) / l;
        let scale = SVector::<f64, K>::from_fn(|i, _| (PRIOR_VAR[i] / p[(i, i)]).sqrt().min(1.0));
        for r in 0..K {
            for c in 0..K {
                p[(r, c)] *= scale[r] * scale[c];
            }
        }
        if w.iter().chain(p.iter()).all(|v| v.is_finite()) {
            self.w.fixed_view_mut::<K, 3>(0, 0).copy_from(&w);
            // symmetric by construction; kept so against rounding
            self.p
                .fixed_view_mut::<K, K>(0, 0)
                .copy_from(&((p + p.transpose()) * 0.5));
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
        Some((y + self.residual.value(&q), j + self.residual.jacobian(&q)))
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
        let j = r.jacobian(&Vector4::zeros());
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

    /// Postures spread over [-0.6, 0.6] rad about `c` (a deterministic walk).
    fn spread(k: usize, c: &Vector4<f64>) -> Vector4<f64> {
        let t = k as f64;
        c + Vector4::new(
            (t * 0.7).sin(),
            (t * 1.3).cos(),
            (t * 0.4).sin(),
            (t * 2.1).cos(),
        ) * 0.6
    }

    #[test]
    fn a_quadratic_correction_takes_a_curved_change_that_an_affine_one_cannot() {
        let c = Vector4::new(-0.8, 1.4, 0.6, 1.0);
        let truth = |q: &Vector4<f64>| {
            let d = q - c;
            Vector3::new(0.05 + 0.2 * d[0] * d[1], -0.15 * d[3] * d[3], 0.1 * d[2])
        };
        let (mut affine, mut quad) = (Residual::new(0.97), Residual::polynomial(0.97, 2, c));
        for k in 0..300 {
            let q = spread(k, &c);
            affine.update(&q, &truth(&q));
            quad.update(&q, &truth(&q));
        }
        // RMS miss over postures it has not seen: the affine fit cannot
        // bend; the quadratic one has the right form, and what it misses
        // is the shrinkage of the bounded covariance, which over a memory
        // of about 33 samples holds the curvature terms near their prior
        // (measured 0.021 against 0.044 rad)
        let miss = |r: &Residual| {
            let n = 50;
            let s: f64 = (0..n)
                .map(|k| {
                    let q = spread(1000 + 3 * k, &c);
                    (r.value(&q) - truth(&q)).norm_squared()
                })
                .sum();
            (s / n as f64).sqrt()
        };
        let (a, b) = (miss(&affine), miss(&quad));
        assert!(b < 0.6 * a, "quadratic {b:.4} rad, affine {a:.4} rad");
        assert!(quad.active());
    }

    #[test]
    fn the_jacobian_of_every_degree_is_the_derivative_of_its_value() {
        let c = Vector4::new(-0.8, 1.4, 0.6, 1.0);
        for degree in 1..=3 {
            let mut r = Residual::polynomial(0.97, degree, c);
            // a smooth cubic change, learned to non-zero weights of every kind
            let truth = |q: &Vector4<f64>| {
                let d = q - c;
                Vector3::new(d[0] * d[1] * d[2], 0.3 * d[3] * d[3] - d[1], 0.2 + d[0])
            };
            for k in 0..200 {
                let q = spread(k, &c);
                r.update(&q, &truth(&q));
            }
            let q = Vector4::new(-0.5, 1.1, 0.9, 1.3);
            let j = r.jacobian(&q);
            // central differences: error O(h^2) times the third
            // derivatives (order 1), far below the tolerance
            let h = 1e-5;
            for k in 0..4 {
                let mut dq = Vector4::zeros();
                dq[k] = h;
                let fd = (r.value(&(q + dq)) - r.value(&(q - dq))) / (2.0 * h);
                for o in 0..3 {
                    assert!(
                        (fd[o] - j[(o, k)]).abs() < 1e-7,
                        "degree {degree}, d r_{o} / d q_{k}: {} against {}",
                        j[(o, k)],
                        fd[o]
                    );
                }
            }
        }
    }

    #[test]
    fn a_keeping_correction_takes_its_part_out_of_the_map_s_target() {
        let c = Vector4::zeros();
        let truth = |q: &Vector4<f64>| Vector3::new(0.1 + 0.2 * q[0], -0.05, 0.0);
        let mut r = Residual::polynomial(0.95, 1, c).keeping();
        let (q, y) = (
            Vector4::new(0.2, -0.1, 0.3, 0.1),
            Vector3::new(1.0, 2.0, 3.0),
        );
        // not yet in use: the map learns y itself
        assert_eq!(r.map_target(&q, &y), y);
        for k in 0..100 {
            let p = spread(k, &c);
            r.update(&p, &truth(&p));
        }
        assert!(r.active());
        assert_eq!(r.map_target(&q, &y), y - r.value(&q));
        // without keeping, always y
        let mut h = Residual::new(0.95);
        for k in 0..100 {
            let p = spread(k, &c);
            h.update(&p, &truth(&p));
        }
        assert!(h.active());
        assert_eq!(h.map_target(&q, &y), y);
    }
}
