//! Open-loop controller (paper section 5.2): motor synergies with noise
//! (`q~S`), the mixing coefficient alpha(N) (eq. 6), the inversion of the
//! learned arm-head forward map (eqs. 4-5) and the minimum-jerk ballistic
//! motion to the blended posture (eq. 3).

use autoreach_learn::OnlineRegressor;
use autoreach_robot::BodyInfo;
use std::cell::RefCell;

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Vector3, Vector4};
use optimization_engine::{
    alm::{AlmCache, AlmFactory, AlmOptimizer, AlmProblem, NO_JACOBIAN_MAPPING, NO_MAPPING},
    constraints::{Ball2, Rectangle},
    panoc::{PANOCCache, PANOCOptimizer},
    FunctionCallResult, Problem, SolverError,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::config::OpenLoopConfig;

/// Eq. 6: `alpha(N) = a - a (N/b - b) / sqrt(b + (N/b - b)^2)`, the weight of
/// the synergies against the learned map after N forward-map samples
/// (a = 0.5, b = 8: alpha(0) ~ 0.97, alpha(64) = 0.5, alpha(128) ~ 0.03).
pub fn alpha(n: f64, a: f64, b: f64) -> f64 {
    let t = n / b - b;
    a - a * t / (b + t * t).sqrt()
}

/// The Motor Synergies block: four stored arm postures `q_arm^S`, the one
/// whose head configuration is nearest to `q_head` (a nearest-neighbour
/// look-up table), plus white Gaussian noise (`q~S`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Synergies {
    keys: Vec<Vector3<f64>>,
    postures: Vec<Vector4<f64>>,
    noise: f64,
}

impl Synergies {
    /// Whether the table is unusable (decoded from an edited file): no
    /// posture, keys and postures of different counts, or a non-finite value.
    pub fn is_malformed(&self) -> bool {
        self.keys.is_empty()
            || self.keys.len() != self.postures.len()
            || !self.noise.is_finite()
            || self
                .keys
                .iter()
                .flatten()
                .chain(self.postures.iter().flatten())
                .any(|v| !v.is_finite())
    }

    /// From the configuration (degrees -> radians); `body`'s synergies
    /// where the configuration leaves them out.
    pub fn new(c: &OpenLoopConfig, body: &BodyInfo) -> Self {
        let (keys, postures) = match &c.synergies {
            Some(v) => v
                .iter()
                .map(|s| {
                    (
                        Vector3::from_fn(|i, _| s.head_deg[i].to_radians()),
                        Vector4::from_fn(|i, _| s.arm_deg[i].to_radians()),
                    )
                })
                .unzip(),
            None => body.synergies.iter().map(|s| (s.q_head, s.q_arm)).unzip(),
        };
        Self {
            keys,
            postures,
            noise: c.noise_deg.to_radians(),
        }
    }

    /// `q_arm^S`: the posture of the nearest key (no noise).
    pub fn nearest(&self, q_head: &Vector3<f64>) -> Vector4<f64> {
        let mut best = (f64::INFINITY, Vector4::zeros());
        for (k, p) in self.keys.iter().zip(&self.postures) {
            let d = (k - q_head).norm_squared();
            if d < best.0 {
                best = (d, *p);
            }
        }
        best.1
    }

    /// `q~S = q_arm^S + noise`, noise ~ N(0, sigma^2 I) from `rng`.
    pub fn sample(&self, q_head: &Vector3<f64>, rng: &mut ChaCha8Rng) -> Vector4<f64> {
        let s = self.nearest(q_head);
        s + Vector4::from_fn(|_, _| self.noise * rng.sample::<f64, _>(StandardNormal))
    }
}

/// How an inversion ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum InversionStatus {
    /// |fwd(q) - target| <= eps (eq. 5 as stated).
    Exact,
    /// The target is out of the map's reach: the closest point, with eps
    /// relaxed to its distance (rad).
    Relaxed(f64),
}

/// The outcome of one inversion of the forward map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Inversion {
    /// `q_arm^N`.
    pub q: Vector4<f64>,
    /// |fwd(q) - target| (rad).
    pub residual: f64,
    /// Exact or relaxed.
    pub status: InversionStatus,
    /// Total solver iterations (warm start + PANOC inner iterations).
    pub iterations: usize,
}

/// Inversion of the arm-head forward map (eqs. 4-5):
/// `q_arm^N = argmin |q - q_C|^2 over the joint box s.t. |q_head - fwd(q)| <= eps`,
/// solved with OpEn's augmented Lagrangian + PANOC using the map's analytic
/// Jacobian; warm-started by damped least squares with a null-space pull
/// towards `q_C`. Infeasible targets: the closest-point problem
/// `min |fwd(q) - q_head|^2` first, then eps relaxed to that distance
/// (docs/design.md, section Open loop). Solve effort is bounded by
/// iteration counts (no wall-clock limit, so results are deterministic).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Inverter {
    /// eps of eq. 5 (rad).
    pub eps: f64,
    /// ALM outer iterations.
    pub max_outer: usize,
    /// PANOC iterations per outer step and for the closest point.
    pub max_inner: usize,
    /// Damped-least-squares warm-start iterations.
    pub warm_iterations: usize,
}

/// Damping of the warm start (rad): keeps steps finite near singular maps.
const DLS_DAMPING: f64 = 1e-2;
/// Largest warm-start step (rad).
const DLS_MAX_STEP: f64 = 0.2;
/// A residual within this factor of eps counts as meeting eq. 5 (ALM stops
/// at its own tolerance, a hair around eps).
const EXACT_SLACK: f64 = 1.05;
/// The warm start is taken as the solution of eqs. 4-5 (no ALM needed) when
/// it meets eps and the pull towards q_C left in the constraint's null space
/// is below this (rad): far below the synergy noise.
const KKT_TOL: f64 = 1e-3;
/// Null-space pull towards q_C per warm-start iteration.
const NULL_PULL: f64 = 0.5;

/// What the inversion of eqs. 4-5 needs of a forward map `fwd(q_arm) ->
/// q_head`: its value and Jacobian (3x4), `None` for a null output. Every
/// learner has it; so does the nominal model of [`crate::analytic`].
pub trait ForwardModel {
    /// `fwd(q)` and `d fwd / d q` at `q` (4 arm joints), or `None`.
    fn forward_with_jacobian(&self, q: &[f64]) -> Option<Eval>;
}

impl<M: OnlineRegressor + ?Sized> ForwardModel for M {
    fn forward_with_jacobian(&self, q: &[f64]) -> Option<Eval> {
        match self.predict_with_jacobian(q) {
            Ok(Some((y, j)))
                if y.len() == 3 && j.shape() == (3, 4) && y.iter().all(|v| v.is_finite()) =>
            {
                Some((
                    Vector3::new(y[0], y[1], y[2]),
                    Matrix3x4::from_fn(|r, c| j[(r, c)]),
                ))
            }
            _ => None,
        }
    }
}

/// The map evaluated through a one-entry cache: PANOC asks for F1(u) and
/// then for J(u)^T d at the same u, and each answer costs a full
/// prediction with Jacobian.
struct Memo<'a, M: ?Sized> {
    map: &'a M,
    last: RefCell<Option<([f64; 4], Option<Eval>)>>,
}

/// fwd(q) and its Jacobian d fwd / d q (3x4).
pub type Eval = (Vector3<f64>, Matrix3x4<f64>);

impl<'a, M: ForwardModel + ?Sized> Memo<'a, M> {
    fn new(map: &'a M) -> Self {
        Self {
            map,
            last: RefCell::new(None),
        }
    }

    fn get(&self, u: &[f64]) -> Option<Eval> {
        let key = [u[0], u[1], u[2], u[3]];
        if let Some((k, v)) = *self.last.borrow() {
            if k == key {
                return v;
            }
        }
        let v = self.map.forward_with_jacobian(u);
        *self.last.borrow_mut() = Some((key, v));
        v
    }
}

/// Result of the damped-least-squares warm start.
#[derive(Debug, Clone, Copy)]
struct WarmStart {
    q: Vector4<f64>,
    residual: f64,
    iterations: usize,
    kkt: bool,
}

impl Inverter {
    /// From the configuration.
    pub fn new(c: &OpenLoopConfig) -> Self {
        Self {
            eps: c.eps,
            max_outer: c.max_outer_iterations,
            max_inner: c.max_inner_iterations,
            warm_iterations: c.warm_start_iterations,
        }
    }

    /// `q_arm^N` for head target `target`, current arm `q_c`, joint box
    /// [`lo`, `hi`]; `None` when the map answers null at `q_c` and along the
    /// solve (then the caller uses `q~S` alone).
    pub fn invert<M: ForwardModel + ?Sized>(
        &self,
        map: &M,
        target: &Vector3<f64>,
        q_c: &Vector4<f64>,
        lo: &Vector4<f64>,
        hi: &Vector4<f64>,
    ) -> Option<Inversion> {
        self.invert_seeded(map, target, q_c, lo, hi, &[])
    }

    /// [`Inverter::invert`] with extra warm-start postures tried when the
    /// one from `q_c` misses eps (e.g. the nearest synergy: the damped
    /// least squares from q_C can stall against a joint limit).
    pub fn invert_seeded<M: ForwardModel + ?Sized>(
        &self,
        map: &M,
        target: &Vector3<f64>,
        q_c: &Vector4<f64>,
        lo: &Vector4<f64>,
        hi: &Vector4<f64>,
        seeds: &[Vector4<f64>],
    ) -> Option<Inversion> {
        let clamp = |q: Vector4<f64>| Vector4::from_fn(|i, _| q[i].clamp(lo[i], hi[i]));
        let q0 = clamp(*q_c);
        let mut warm_best: Option<WarmStart> = None;
        let mut iterations = 0;
        for start in std::iter::once(&q0).chain(seeds) {
            if warm_best.is_some_and(|w| w.residual <= self.eps) {
                break;
            }
            if let Some(w) = self.warm_start(map, target, &q0, &clamp(*start), lo, hi) {
                iterations += w.iterations;
                if warm_best.is_none_or(|b| w.residual < b.residual) {
                    warm_best = Some(w);
                }
            }
        }
        let w = warm_best?;
        let (warm, warm_res) = (w.q, w.residual);
        let mut best = Inversion {
            q: warm,
            residual: warm_res,
            status: InversionStatus::Exact,
            iterations,
        };
        if w.kkt {
            // already a first-order solution of eqs. 4-5
            return Some(best);
        }
        let (lo_s, hi_s) = (lo.as_slice(), hi.as_slice());
        let residual = |q: &[f64]| {
            map.forward_with_jacobian(q)
                .map(|(y, _)| (y - target).norm())
        };

        // Closest point when the warm start did not meet eps.
        let mut start = warm;
        let mut eps = self.eps;
        if warm_res > self.eps {
            if let Some((q, res, it)) = self.closest_point(map, target, &warm, lo_s, hi_s) {
                iterations += it;
                if res < best.residual {
                    best = Inversion {
                        q,
                        residual: res,
                        status: InversionStatus::Relaxed(res),
                        iterations,
                    };
                    start = q;
                }
            }
            if best.residual > self.eps {
                // a hair above the distance so the relaxed set is non-empty
                eps = best.residual * (1.0 + 1e-3) + 1e-9;
            }
        }

        // Eqs. 4-5 with ALM + PANOC.
        let f = |u: &[f64], c: &mut f64| -> FunctionCallResult {
            *c = u
                .iter()
                .zip(q0.iter())
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            Ok(())
        };
        let df = |u: &[f64], g: &mut [f64]| -> FunctionCallResult {
            for ((g, a), b) in g.iter_mut().zip(u).zip(q0.iter()) {
                *g = 2.0 * (a - b);
            }
            Ok(())
        };
        let memo = Memo::new(map);
        let f1 = |u: &[f64], out: &mut [f64]| -> FunctionCallResult {
            let (y, _) = memo
                .get(u)
                .ok_or(SolverError::Cost("forward map is null"))?;
            for k in 0..3 {
                out[k] = y[k] - target[k];
            }
            Ok(())
        };
        let jf1t = |u: &[f64], d: &[f64], res: &mut [f64]| -> FunctionCallResult {
            let (_, j) = memo
                .get(u)
                .ok_or(SolverError::Cost("forward map is null"))?;
            for (i, r) in res.iter_mut().enumerate() {
                *r = (0..3).map(|k| j[(k, i)] * d[k]).sum();
            }
            Ok(())
        };
        // aim a little inside eps so that ALM's stopping tolerance lands within it
        let set_c = Ball2::new(None, 0.9 * eps);
        let bounds = Rectangle::new(Some(lo_s), Some(hi_s));
        let factory = AlmFactory::new(
            f,
            df,
            Some(f1),
            Some(jf1t),
            NO_MAPPING,
            NO_JACOBIAN_MAPPING,
            Some(set_c),
            0,
        );
        let problem = AlmProblem::new(
            bounds,
            Some(set_c),
            Some(Ball2::new(None, 1e8)),
            |u: &[f64], xi: &[f64], c: &mut f64| factory.psi(u, xi, c),
            |u: &[f64], xi: &[f64], g: &mut [f64]| factory.d_psi(u, xi, g),
            Some(f1),
            NO_MAPPING,
            3,
            0,
        );
        let mut cache = AlmCache::new(PANOCCache::new(4, 1e-6, 5), 3, 0);
        let mut optimizer = AlmOptimizer::new(&mut cache, problem)
            .with_max_outer_iterations(self.max_outer)
            .with_max_inner_iterations(self.max_inner)
            .with_delta_tolerance(0.1 * eps)
            .with_epsilon_tolerance(1e-5)
            .with_initial_inner_tolerance(1e-3)
            .with_initial_penalty(100.0)
            .with_penalty_update_factor(10.0);
        let mut u = [start[0], start[1], start[2], start[3]];
        if let Ok(status) = optimizer.solve(&mut u) {
            iterations += status.num_inner_iterations();
            let q = clamp(Vector4::from_column_slice(&u));
            if let Some(res) = residual(q.as_slice()) {
                // accept when it meets the (possibly relaxed) eps and is
                // nearer q_C, or when it is strictly closer to the target
                let closer_to_c = (q - q0).norm() < (best.q - q0).norm();
                if (res <= eps * 1.01 && (closer_to_c || res < best.residual))
                    || (res < best.residual && best.residual > eps)
                {
                    best = Inversion {
                        q,
                        residual: res,
                        status: if res <= self.eps {
                            InversionStatus::Exact
                        } else {
                            InversionStatus::Relaxed(res)
                        },
                        iterations,
                    };
                }
            }
        }
        best.iterations = iterations;
        // the solvers stop within a few percent of eps
        best.status = if best.residual <= self.eps * EXACT_SLACK {
            InversionStatus::Exact
        } else {
            InversionStatus::Relaxed(best.residual)
        };
        Some(best)
    }

    /// Damped least squares from `start` with a null-space pull towards
    /// q_C (`q0`), clamped to the box: (q, residual, iterations), `None` if
    /// the map is null at `start`.
    fn warm_start<M: ForwardModel + ?Sized>(
        &self,
        map: &M,
        target: &Vector3<f64>,
        q0: &Vector4<f64>,
        start: &Vector4<f64>,
        lo: &Vector4<f64>,
        hi: &Vector4<f64>,
    ) -> Option<WarmStart> {
        let clamp = |q: Vector4<f64>| Vector4::from_fn(|i, _| q[i].clamp(lo[i], hi[i]));
        let mut q = *start;
        let mut best: Option<WarmStart> = None;
        let mut it = 0;
        while let Some((y, mut j)) = map.forward_with_jacobian(q.as_slice()) {
            let e = target - y;
            let res = e.norm();
            // a small active set: joints at a bound whose descent direction
            // points outwards are frozen so the others compensate
            let g = j.transpose() * e;
            for i in 0..4 {
                if (q[i] <= lo[i] + 1e-9 && g[i] < 0.0) || (q[i] >= hi[i] - 1e-9 && g[i] > 0.0) {
                    j.column_mut(i).fill(0.0);
                }
            }
            let jjt = j * j.transpose() + Matrix3::identity() * (DLS_DAMPING * DLS_DAMPING);
            let Some(inv) = jjt.try_inverse() else {
                break;
            };
            let pinv = j.transpose() * inv;
            let null = Matrix4::identity() - pinv * j;
            let pull = null * (q0 - q);
            // first-order optimality of eq. 4 on the constraint manifold:
            // no component of q_C - q left along the free directions
            let kkt = res <= self.eps && pull.norm() < KKT_TOL;
            let better = match &best {
                None => true,
                Some(b) if res <= self.eps => b.residual > self.eps || kkt,
                Some(b) => res < b.residual,
            };
            if better {
                best = Some(WarmStart {
                    q,
                    residual: res,
                    iterations: it,
                    kkt,
                });
            }
            if kkt || it >= self.warm_iterations {
                break;
            }
            it += 1;
            let mut dq = pinv * e + pull * NULL_PULL;
            let n = dq.norm();
            if n > DLS_MAX_STEP {
                dq *= DLS_MAX_STEP / n;
            }
            q = clamp(q + dq);
        }
        best.map(|b| WarmStart {
            iterations: it,
            ..b
        })
    }

    /// `min |fwd(q) - target|^2` over the box by PANOC from `start`.
    fn closest_point<M: ForwardModel + ?Sized>(
        &self,
        map: &M,
        target: &Vector3<f64>,
        start: &Vector4<f64>,
        lo: &[f64],
        hi: &[f64],
    ) -> Option<(Vector4<f64>, f64, usize)> {
        let memo = Memo::new(map);
        let f = |u: &[f64], c: &mut f64| -> FunctionCallResult {
            let (y, _) = memo
                .get(u)
                .ok_or(SolverError::Cost("forward map is null"))?;
            *c = (y - target).norm_squared();
            Ok(())
        };
        let df = |u: &[f64], g: &mut [f64]| -> FunctionCallResult {
            let (y, j) = memo
                .get(u)
                .ok_or(SolverError::Cost("forward map is null"))?;
            let e = y - target;
            for (i, gi) in g.iter_mut().enumerate() {
                *gi = 2.0 * (0..3).map(|k| j[(k, i)] * e[k]).sum::<f64>();
            }
            Ok(())
        };
        let bounds = Rectangle::new(Some(lo), Some(hi));
        let problem = Problem::new(&bounds, df, f);
        let mut cache = PANOCCache::new(4, 1e-10, 5);
        let mut panoc = PANOCOptimizer::new(problem, &mut cache).with_max_iter(self.max_inner);
        let mut u = [start[0], start[1], start[2], start[3]];
        let status = panoc.solve(&mut u).ok()?;
        let q = Vector4::from_column_slice(&u);
        let (y, _) = map.forward_with_jacobian(&u)?;
        Some((q, (y - target).norm(), status.iterations()))
    }
}

/// Minimum-jerk joint trajectory from `q0` to `q1` over `duration` s:
/// `q(t) = q0 + (q1 - q0) (10 s^3 - 15 s^4 + 6 s^5)`, s = t / duration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MinJerk {
    /// Start posture.
    pub q0: Vector4<f64>,
    /// End posture.
    pub q1: Vector4<f64>,
    /// Start time (s, body clock).
    pub t0: f64,
    /// Duration (s).
    pub duration: f64,
}

impl MinJerk {
    /// A trajectory whose peak joint speed (1.875 |dq|_max / T) stays below
    /// `peak_speed`, at least `min_duration` long.
    pub fn new(
        q0: Vector4<f64>,
        q1: Vector4<f64>,
        t0: f64,
        peak_speed: f64,
        min_duration: f64,
    ) -> Self {
        let d = (q1 - q0).amax();
        Self {
            q0,
            q1,
            t0,
            duration: (1.875 * d / peak_speed).max(min_duration),
        }
    }

    /// Position and velocity at time `t` (clamped to the ends).
    pub fn at(&self, t: f64) -> (Vector4<f64>, Vector4<f64>) {
        let s = ((t - self.t0) / self.duration).clamp(0.0, 1.0);
        let p = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let v = 30.0 * s * s * (1.0 - s) * (1.0 - s) / self.duration;
        let d = self.q1 - self.q0;
        (self.q0 + d * p, d * v)
    }

    /// Whether the motion is over at `t`.
    pub fn finished(&self, t: f64) -> bool {
        t >= self.t0 + self.duration
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use autoreach_robot::{Body, SimHumanoid};

    #[test]
    fn synergies_are_the_body_s_unless_the_config_gives_them() {
        let info = SimHumanoid::james(0).info();
        let q_head = info.synergies[1].q_head;
        let from_body = Synergies::new(&OpenLoopConfig::default(), &info);
        assert_eq!(from_body.nearest(&q_head), info.synergies[1].q_arm);
        let c = OpenLoopConfig {
            synergies: Some(vec![crate::config::Synergy {
                head_deg: [0.0, 0.0, 0.0],
                arm_deg: [-10.0, 20.0, 30.0, 40.0],
            }]),
            ..OpenLoopConfig::default()
        };
        let own = Synergies::new(&c, &info).nearest(&q_head);
        let want = Vector4::new(-10.0f64, 20.0, 30.0, 40.0).map(f64::to_radians);
        assert_eq!(own, want);
    }

    #[test]
    fn alpha_follows_eq_6() {
        let a = |n: f64| alpha(n, 0.5, 8.0);
        // the values docs/design.md, section Open loop, quotes
        assert!((a(0.0) - 0.9714).abs() < 1e-3, "{}", a(0.0));
        assert!((a(64.0) - 0.5).abs() < 1e-12);
        assert!((a(128.0) - 0.0286).abs() < 1e-3, "{}", a(128.0));
        // monotone decreasing, in (0, 1)
        let mut prev = 1.0;
        for n in 0..400 {
            let v = a(f64::from(n));
            assert!(v < prev && v > 0.0);
            prev = v;
        }
    }

    #[test]
    fn min_jerk_ends_at_rest_at_the_goal() {
        let q0 = Vector4::zeros();
        let q1 = Vector4::new(1.0, -0.5, 0.2, 0.0);
        let m = MinJerk::new(q0, q1, 2.0, 1.0, 0.5);
        assert!((m.duration - 1.875).abs() < 1e-12);
        let (p, v) = m.at(2.0 + m.duration);
        assert!((p - q1).norm() < 1e-12 && v.norm() < 1e-12);
        let (_, v) = m.at(2.0 + 0.5 * m.duration);
        // peak speed = 1.875 * 1 rad / 1.875 s
        assert!((v.amax() - 1.0).abs() < 1e-9);
    }
}
