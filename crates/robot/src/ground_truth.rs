//! Ground truth for tests and metrics (docs/design.md, section Ground truth;
//! the agent never sees it): reachability of points and head configurations
//! by bounded position-only IK, reachable fractions of head-space boxes, and
//! the fixation round trip. The boxes and the Table 1 configurations are the
//! body's task ([`crate::task`]).

use crate::body_file::BodyDescription;
use crate::head::HeadAngles;
use crate::range::Range;
use nalgebra::{Matrix3, Vector3, Vector4};

/// Settings of the reachability test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachOptions {
    /// A point is reachable when the marker can get this close (m); default
    /// 1 cm, the size of the paper's ball.
    pub tolerance: f64,
    /// Number of IK starting postures (at most 8).
    pub seeds: usize,
    /// Iterations per seed.
    pub max_iterations: usize,
}

/// The task's reach tolerance (m): 3 mm, the depth that 3 px of disparity
/// (the agent's success tolerance) spans at the reaching distance. The
/// default 1 cm would admit targets up to a centimetre beyond the folded
/// arm, which no reach can zero in the image.
pub const REACH_TOLERANCE_M: f64 = 0.003;

impl ReachOptions {
    /// The options the experiments and `robot check` judge targets by:
    /// [`REACH_TOLERANCE_M`], default seeds and iterations.
    pub fn task() -> Self {
        Self {
            tolerance: REACH_TOLERANCE_M,
            ..Self::default()
        }
    }
}

impl Default for ReachOptions {
    fn default() -> Self {
        Self {
            tolerance: 0.01,
            seeds: 8,
            max_iterations: 60,
        }
    }
}

/// Result of an IK query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachResult {
    /// Whether the residual is below the tolerance.
    pub reachable: bool,
    /// Smallest marker-to-point distance found (m).
    pub residual: f64,
    /// Arm encoder angles of the best posture found.
    pub q_arm: Vector4<f64>,
}

/// Bounded position-only IK for one body, with the shoulder-distance
/// pre-filter precomputed.
#[derive(Debug, Clone)]
pub struct Reacher<'a> {
    body: &'a BodyDescription,
    opts: ReachOptions,
    ranges: [Range; 4],
    shoulder: Vector3<f64>,
    r_min: f64,
    r_max: f64,
}

/// Seed postures as fractions of each joint range (spread over the box).
const SEEDS: [[f64; 4]; 8] = [
    [0.5, 0.5, 0.5, 0.5],
    [0.2, 0.2, 0.3, 0.3],
    [0.8, 0.2, 0.7, 0.7],
    [0.2, 0.8, 0.7, 0.3],
    [0.8, 0.8, 0.3, 0.7],
    [0.5, 0.1, 0.9, 0.5],
    [0.1, 0.5, 0.1, 0.8],
    [0.9, 0.5, 0.5, 0.2],
];

impl<'a> Reacher<'a> {
    /// Precompute joint bounds and the marker's shoulder-distance range (the
    /// shoulder is spherical, so it depends on the elbow only).
    pub fn new(body: &'a BodyDescription, opts: ReachOptions) -> Self {
        let ranges = body.arm_physical_ranges();
        let shoulder = body.arm.shoulder_centre();
        let (mut r_min, mut r_max) = (f64::INFINITY, 0.0f64);
        let margin = body.elasticity.unwrap_or(0.0);
        let e =
            Range::try_new(ranges[3].min() - margin, ranges[3].max() + margin).unwrap_or(ranges[3]);
        for k in 0..=400 {
            let q = Vector4::new(0.0, 0.0, 0.0, e.min() + e.span() * f64::from(k) / 400.0);
            let r = (body.arm.marker(&q, &body.marker_offset) - shoulder).norm();
            r_min = r_min.min(r);
            r_max = r_max.max(r);
        }
        Self {
            body,
            opts,
            ranges,
            shoulder,
            r_min,
            r_max,
        }
    }

    /// Whether (and how closely) the marker can reach root-frame point `p`.
    pub fn reach(&self, p: &Vector3<f64>) -> ReachResult {
        let mut best = ReachResult {
            reachable: false,
            residual: f64::INFINITY,
            q_arm: Vector4::zeros(),
        };
        if !p.iter().all(|x| x.is_finite()) {
            return best;
        }
        // 1 mm margin covers the elbow sampling of the distance range
        let r = (p - self.shoulder).norm();
        if r < self.r_min - self.opts.tolerance - 1e-3
            || r > self.r_max + self.opts.tolerance + 1e-3
        {
            let q = Vector4::from_fn(|i, _| self.ranges[i].mid());
            best.residual = (self.body.marker_position(&q) - p).norm();
            best.q_arm = self.body.encode_arm(&q);
            return best;
        }
        for seed in SEEDS.iter().take(self.opts.seeds.clamp(1, SEEDS.len())) {
            let q0 =
                Vector4::from_fn(|i, _| self.ranges[i].min() + seed[i] * self.ranges[i].span());
            let (q, res) = self.solve(q0, p);
            if res < best.residual {
                best = ReachResult {
                    reachable: res < self.opts.tolerance,
                    residual: res,
                    q_arm: self.body.encode_arm(&q),
                };
            }
            if best.reachable {
                break;
            }
        }
        best
    }

    /// Damped least squares with clamping to the joint box; joints at a bound
    /// whose gradient points outwards are frozen (a small active set).
    fn solve(&self, mut q: Vector4<f64>, p: &Vector3<f64>) -> (Vector4<f64>, f64) {
        let body = self.body;
        let mut best = (q, f64::INFINITY);
        // converge well below the tolerance so the posture is usable
        let stop = (0.01 * self.opts.tolerance).max(1e-6);
        for _ in 0..self.opts.max_iterations {
            let link = body.arm_link_angles(&q);
            let pose = body.arm.pose(&link, &body.marker_offset, true);
            let e = p - pose.marker;
            let res = e.norm();
            if res < best.1 {
                best = (q, res);
            }
            if res < stop {
                break;
            }
            let mut j = pose.jacobian;
            let g = j.transpose() * e;
            for i in 0..4 {
                let at_min = q[i] <= self.ranges[i].min() + 1e-12 && g[i] < 0.0;
                let at_max = q[i] >= self.ranges[i].max() - 1e-12 && g[i] > 0.0;
                if at_min || at_max {
                    j.column_mut(i).fill(0.0);
                }
            }
            // damping lambda = 5 mm: stable near singular postures
            let a = j * j.transpose() + Matrix3::identity() * 2.5e-5;
            let Some(inv) = a.try_inverse() else { break };
            let mut dq = j.transpose() * (inv * e);
            let n = dq.norm();
            if n > 0.5 {
                dq *= 0.5 / n;
            }
            q = Vector4::from_fn(|i, _| self.ranges[i].clamp(q[i] + dq[i]));
        }
        best
    }

    /// Reachability of the point fixated by head encoder angles `q_head`;
    /// unreachable if the configuration fixates nothing.
    pub fn reach_head(&self, q_head: &Vector3<f64>) -> ReachResult {
        let h = self.body.decode_head(q_head);
        match self.body.head.fixation_point(&h) {
            Ok(p) => self.reach(&p),
            Err(_) => ReachResult {
                reachable: false,
                residual: f64::INFINITY,
                q_arm: Vector4::zeros(),
            },
        }
    }

    /// Fraction of a grid over the head-encoder box `[min, max]` (with `n`
    /// points per axis, endpoints included) whose fixation point is reachable.
    pub fn box_fraction(&self, min: &Vector3<f64>, max: &Vector3<f64>, n: [usize; 3]) -> f64 {
        let axis = |k: usize, i: usize| {
            if n[k] <= 1 {
                0.5 * (min[k] + max[k])
            } else {
                min[k] + (max[k] - min[k]) * i as f64 / (n[k] - 1) as f64
            }
        };
        let (mut hit, mut total) = (0usize, 0usize);
        for a in 0..n[0].max(1) {
            for b in 0..n[1].max(1) {
                for c in 0..n[2].max(1) {
                    total += 1;
                    if self
                        .reach_head(&Vector3::new(axis(0, a), axis(1, b), axis(2, c)))
                        .reachable
                    {
                        hit += 1;
                    }
                }
            }
        }
        hit as f64 / total as f64
    }
}

/// An `n^3` grid (n >= 2) over the body's head ranges, 1e-6 rad inside the
/// bounds, for the ground-truth consistency checks below.
fn head_grid(body: &BodyDescription, n: usize) -> impl Iterator<Item = HeadAngles> {
    let r = body.head_physical_ranges();
    let n = n.max(2);
    let at = move |k: usize, i: usize| {
        r[k].min() + 1e-6 + (r[k].span() - 2e-6) * i as f64 / (n - 1) as f64
    };
    (0..n * n * n).map(move |i| HeadAngles {
        vergence: at(0, i / (n * n)),
        yaw: at(1, (i / n) % n),
        pitch: at(2, i % n),
    })
}

/// Largest angle error (rad) of the round trip head angles -> fixation point
/// -> head angles over an `n^3` grid of the body's head ranges.
pub fn fixation_roundtrip_max_error(body: &BodyDescription, n: usize) -> f64 {
    head_grid(body, n)
        .map(|h| {
            match body
                .head
                .fixation_point(&h)
                .and_then(|p| body.head.fixate(&p))
            {
                Ok(g) => (g.vergence - h.vergence)
                    .abs()
                    .max((g.yaw - h.yaw).abs())
                    .max((g.pitch - h.pitch).abs()),
                Err(_) => f64::INFINITY,
            }
        })
        .fold(0.0, f64::max)
}

/// Largest distance (m) between the closed-form fixation point and the
/// stereo triangulation (common perpendicular midpoint) of the simulator's
/// two camera optical axes, over an `n^3` grid of the head ranges: checks
/// that the cameras the simulator renders with look where the formula says.
pub fn camera_triangulation_max_error(body: &BodyDescription, n: usize) -> f64 {
    head_grid(body, n)
        .map(|h| {
            body.head
                .frames(&h)
                .ok()
                .and_then(|f| {
                    let [l, rr] = f.eyes;
                    let z = |t: &nalgebra::Isometry3<f64>| t.rotation * Vector3::z();
                    let p = crate::head::triangulate(
                        &l.translation.vector,
                        &z(&l),
                        &rr.translation.vector,
                        &z(&rr),
                    )?;
                    Some((p - f.fixation).norm())
                })
                .unwrap_or(f64::INFINITY)
        })
        .fold(0.0, f64::max)
}
