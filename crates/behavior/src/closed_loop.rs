//! Closed-loop controller (paper section 5.3): the visuo-arm inverse map
//! `dq_arm = f(q, dx)` (eq. 7), the control law `qdot_arm = K f(q, -x)`
//! (eq. 9), and its fall-backs: the initialization map `J_init(q_arm)` with
//! its Broyden-style update (eq. 10 and the four steps at the end of 5.3),
//! then the constant all-ones matrix; and the redundancy at the joint
//! limits ([`respect_limits`]: the arm's self-motion, the null space of the
//! forward map's Jacobian).

use nalgebra::{Matrix3, Matrix3x4, Matrix4x3, SVector, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::analytic::NominalModel;
use crate::config::{ClosedLoopConfig, MapConfig};
use crate::error::{BehaviorError, Result};
use crate::map::Map;
use crate::open_loop::ForwardModel;

/// A joint this close to its limit (deg) counts as at the limit.
pub const LIMIT_MARGIN_DEG: f64 = 0.5;
/// The self-motion must move the blocked joint by at least this fraction
/// of its norm to be used (else it would need a huge correction).
const NULL_COMPONENT_MIN: f64 = 0.2;

/// A joint at its limit is a wall of the workspace when the arm's
/// self-motion moves it inwards by at most this fraction of the motion's
/// norm. Measured on seeds 1-4 of `reachable-space` (timeouts at a limit,
/// ground truth): with 0.1, 7% of those so classed were reachable against
/// 35% of the rest; 0.05 and 0.2 trade the two and label worse.
pub const WALL_NULL_COMPONENT: f64 = 0.1;

/// Which model produced a closed-loop command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Source {
    /// The visuo-arm inverse map (eq. 9).
    Inverse,
    /// The initialization map (eq. 10).
    Init,
    /// The constant all-ones matrix (eq. 10 with the map null).
    Ones,
    /// The nominal model's pseudo-inverse (the analytic baseline).
    Nominal,
}

/// The visuo-arm inverse map `f(q, dx) -> dq_arm` (eq. 7): input
/// `[q_arm (4), q_head (3), dx (3)]` (rad, rad, px), output `dq_arm` (rad).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct InverseMap {
    /// The learner (10 -> 4).
    pub model: Map<10, 4>,
}

/// The inverse map's input `[q_arm, q_head, dx]`.
pub fn inverse_input(
    q_arm: &Vector4<f64>,
    q_head: &Vector3<f64>,
    dx: &Vector3<f64>,
) -> SVector<f64, 10> {
    SVector::from([
        q_arm[0], q_arm[1], q_arm[2], q_arm[3], q_head[0], q_head[1], q_head[2], dx[0], dx[1],
        dx[2],
    ])
}

impl InverseMap {
    /// An empty map.
    pub fn new(c: &MapConfig) -> Result<Self> {
        Ok(Self {
            model: Map::new(c, "inverse")?,
        })
    }

    /// Learns one pair of frames: configuration at the earlier frame, the
    /// hand's displacement dx and the arm's displacement dq between them.
    pub fn train(
        &mut self,
        q_arm: &Vector4<f64>,
        q_head: &Vector3<f64>,
        dx: &Vector3<f64>,
        dq: &Vector4<f64>,
    ) -> Result<()> {
        self.model
            .update(&inverse_input(q_arm, q_head, dx), dq)
            .map(|_| ())
            .map_err(|source| BehaviorError::Learner {
                map: "inverse",
                source,
            })
    }

    /// `f(q, dx)`, `None` for the null output.
    pub fn query(
        &self,
        q_arm: &Vector4<f64>,
        q_head: &Vector3<f64>,
        dx: &Vector3<f64>,
    ) -> Option<Vector4<f64>> {
        self.model
            .predict(&inverse_input(q_arm, q_head, dx))
            .filter(|y| y.iter().all(|v| v.is_finite()))
    }
}

/// The initialization map `q_arm -> J_init` (4x3, rad/px, stored row-major
/// as 12 outputs), with the Broyden-style incremental least-squares update
/// `J <- J + (dq - J dx) dx^T / (dx^T dx)` (section 5.3, steps 1-4).
///
/// Where the learner has no trusted field yet, the latest Broyden estimate
/// stands in before the all-ones matrix, as in Broyden's method itself: a
/// learner field needs more than 2 x 4 samples and inputs that vary in
/// every joint direction to be trusted, while under the all-ones matrix
/// every joint moves alike, so without it the update would never act
/// within a movement (Fig. 3).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct InitMap {
    /// The learner (4 -> 12).
    pub model: Map<4, 12>,
    /// Entries of the all-ones fall-back (rad/px).
    pub ones: f64,
    /// The latest Broyden estimate, row-major (rad/px), and the posture
    /// it was made at.
    pub latest: Option<([f64; 12], Vector4<f64>)>,
}

/// The latest Broyden estimate stands in within this distance (rad, largest
/// joint) of where it was made: a Jacobian is local, and farther away the
/// all-ones matrix (or a trusted field) is the better guess (a wider reach
/// made seeds 1-2's closed-loop test movements after 1200 trials less
/// straight, 1.12 -> 1.18 median).
pub const LATEST_REACH_RAD: f64 = 0.2;

/// The latest estimate stands in only while the map has fewer samples
/// than this: the newborn's bootstrap.
pub const NEWBORN_SAMPLES: u64 = 200;

impl InitMap {
    /// An empty map with fall-back entries `ones`.
    pub fn new(c: &MapConfig, ones: f64) -> Result<Self> {
        Ok(Self {
            model: Map::new(c, "init")?,
            ones,
            latest: None,
        })
    }

    /// `J_init(q_arm)`, `None` when the map is null.
    pub fn query(&self, q_arm: &Vector4<f64>) -> Option<Matrix4x3<f64>> {
        self.model
            .predict(q_arm)
            .filter(|y| y.iter().all(|v| v.is_finite()))
            .map(|y| Matrix4x3::from_row_slice(y.as_slice()))
    }

    /// `J_init(q_arm)`, else the latest Broyden estimate if made within
    /// [`LATEST_REACH_RAD`] (both [`Source::Init`]), else the all-ones
    /// matrix ([`Source::Ones`]).
    pub fn matrix(&self, q_arm: &Vector4<f64>) -> (Matrix4x3<f64>, Source) {
        let near = |q: &Vector4<f64>| {
            (q_arm - q).amax() <= LATEST_REACH_RAD && self.model.n_updates() < NEWBORN_SAMPLES
        };
        match (self.query(q_arm), &self.latest) {
            (Some(j), _) => (j, Source::Init),
            (None, Some((y, q))) if near(q) => (Matrix4x3::from_row_slice(y), Source::Init),
            _ => (Matrix4x3::from_element(self.ones), Source::Ones),
        }
    }

    /// Steps 1-4: retrieve J at q_arm, apply the Broyden step with the
    /// sample (dx, dq), train the map with the updated J.
    pub fn train(
        &mut self,
        q_arm: &Vector4<f64>,
        dx: &Vector3<f64>,
        dq: &Vector4<f64>,
    ) -> Result<()> {
        let n2 = dx.norm_squared();
        if n2 <= 0.0 {
            return Ok(());
        }
        let (j, _) = self.matrix(q_arm);
        let j = j + (dq - j * dx) * dx.transpose() / n2;
        let mut y = [0.0; 12];
        for r in 0..4 {
            for c in 0..3 {
                y[r * 3 + c] = j[(r, c)];
            }
        }
        self.model
            .update(q_arm, &SVector::from(y))
            .map_err(|source| BehaviorError::Learner {
                map: "init",
                source,
            })?;
        // the learner accepted it, so every entry is finite
        self.latest = Some((y, *q_arm));
        Ok(())
    }
}

/// The control law of eqs. 9-10 with its gain and speed limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopController {
    /// K (scalar times identity, 1/s).
    pub gain: f64,
    /// Joint speed cap (rad/s): the command is scaled down as a whole.
    pub max_speed: f64,
    /// Query the inverse map as f(q, -x) - f(q, 0).
    pub subtract_zero: bool,
}

impl ClosedLoopController {
    /// From the configuration.
    pub fn new(c: &ClosedLoopConfig) -> Self {
        Self {
            gain: c.gain,
            max_speed: c.max_speed_deg_s.to_radians(),
            subtract_zero: c.subtract_zero_displacement,
        }
    }

    /// `qdot_arm = K f(q, -x)` (eq. 9), or `K J_init(q_arm) (-x)` when the
    /// inverse map is null (eq. 10), or the all-ones matrix when both are.
    /// Every step queries both maps, as the paper's summary says.
    pub fn command(
        &self,
        inverse: &InverseMap,
        init: &InitMap,
        q_arm: &Vector4<f64>,
        q_head: &Vector3<f64>,
        x: &Vector3<f64>,
    ) -> (Vector4<f64>, Source) {
        let dq = match inverse.query(q_arm, q_head, &(-x)) {
            Some(dq) if self.subtract_zero => match inverse.query(q_arm, q_head, &Vector3::zeros())
            {
                Some(d0) => (dq - d0, Source::Inverse),
                None => (dq, Source::Inverse),
            },
            Some(dq) => (dq, Source::Inverse),
            // the initialization map only where the inverse map is null
            None => return self.init_command(init, q_arm, x),
        };
        (self.scaled(&dq.0), dq.1)
    }

    /// Eq. 10 alone, `K J_init(q_arm) (-x)` (the all-ones matrix when the
    /// initialization map is null): a reach the inverse map stalled.
    pub fn init_command(
        &self,
        init: &InitMap,
        q_arm: &Vector4<f64>,
        x: &Vector3<f64>,
    ) -> (Vector4<f64>, Source) {
        let (j, source) = init.matrix(q_arm);
        (self.scaled(&(j * (-x))), source)
    }

    /// `K dq`, scaled down as a whole to the joint speed cap.
    pub fn scaled(&self, dq: &Vector4<f64>) -> Vector4<f64> {
        let mut v = dq * self.gain;
        let m = v.amax();
        if m > self.max_speed {
            v *= self.max_speed / m;
        }
        v
    }

    /// The analytic baseline's law `K J^+(q) (-x)` with the nominal image
    /// Jacobian; a zero command where the model has no answer.
    pub fn nominal_command(
        &self,
        model: &NominalModel,
        q_arm: &Vector4<f64>,
        q_head: &Vector3<f64>,
        x: &Vector3<f64>,
    ) -> (Vector4<f64>, Source) {
        let dq = model
            .arm_displacement(q_arm, q_head, &(-x))
            .unwrap_or_else(Vector4::zeros);
        (self.scaled(&dq), Source::Nominal)
    }
}

/// The null vector of a 3x4 matrix: its signed 3x3 minors (the 4-D
/// analogue of the cross product).
fn null_vector(a: &Matrix3x4<f64>) -> Vector4<f64> {
    Vector4::from_fn(|j, _| {
        // the columns other than j, in order
        let col = |c: usize| if c < j { c } else { c + 1 };
        let m = Matrix3::from_fn(|r, c| a[(r, col(c))]);
        let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
        sign * m.determinant()
    })
}

/// Whether arm posture `q` has a joint within [`LIMIT_MARGIN_DEG`] of its
/// range [`lo`, `hi`].
pub fn at_limit(q: &Vector4<f64>, lo: &Vector4<f64>, hi: &Vector4<f64>) -> bool {
    let margin = LIMIT_MARGIN_DEG.to_radians();
    (0..4).any(|i| q[i] <= lo[i] + margin || q[i] >= hi[i] - margin)
}

/// Whether the arm stopped at posture `q` against a wall of its workspace
/// (what [`ZeroLabels::Evidence`](crate::config::ZeroLabels::Evidence)
/// asks of a timeout): a joint within [`LIMIT_MARGIN_DEG`] of its range
/// [`lo`, `hi`] that the arm's self-motion (the null space of the forward
/// map's Jacobian, motions that keep the hand where it is) cannot move
/// inwards by more than [`WALL_NULL_COMPONENT`] of the motion. The elbow
/// at full extension is one (no self-motion bends it); the shoulder at
/// its limit is often not (another posture holds the hand at the same
/// point with the shoulder off its limit, and may reach on). Without a
/// forward-map answer every limit counts as a wall.
pub fn stopped_at_wall<M: ForwardModel + ?Sized>(
    forward: &M,
    q: &Vector4<f64>,
    lo: &Vector4<f64>,
    hi: &Vector4<f64>,
) -> bool {
    let margin = LIMIT_MARGIN_DEG.to_radians();
    // +1: the joint may only increase, -1: only decrease, 0: free
    let inward = Vector4::from_fn(|i, _| {
        if q[i] <= lo[i] + margin {
            1.0
        } else if q[i] >= hi[i] - margin {
            -1.0
        } else {
            0.0
        }
    });
    if inward.iter().all(|&d| d == 0.0) {
        return false;
    }
    let n = match forward.forward_with_jacobian(q.as_slice()) {
        Some((_, j)) => null_vector(&j),
        None => return true,
    };
    let norm = n.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return true;
    }
    let frees = |sign: f64| {
        (0..4).all(|i| inward[i] == 0.0 || sign * n[i] * inward[i] > WALL_NULL_COMPONENT * norm)
    };
    !(frees(1.0) || frees(-1.0))
}

/// Redundancy at the joint limits: a closed-loop velocity `v` at arm
/// posture `q` that pushes a joint against its limit in [`lo`, `hi`]
/// (which the body would clamp, stalling the reach) is corrected along the
/// arm's self-motion, the null space of the forward map's Jacobian
/// d fwd / d q_arm (motions that keep the hand at the same fixated point,
/// so the same to first order in the image), so that the blocked joint
/// stops and the others compensate. Without a forward-map answer the
/// blocked component is just zeroed.
pub fn respect_limits<M: ForwardModel + ?Sized>(
    forward: &M,
    q: &Vector4<f64>,
    mut v: Vector4<f64>,
    lo: &Vector4<f64>,
    hi: &Vector4<f64>,
) -> Vector4<f64> {
    let margin = LIMIT_MARGIN_DEG.to_radians();
    let blocked = |i: usize, v: &Vector4<f64>| {
        (q[i] <= lo[i] + margin && v[i] < 0.0) || (q[i] >= hi[i] - margin && v[i] > 0.0)
    };
    let Some(i) = (0..4).find(|&i| blocked(i, &v)) else {
        return v;
    };
    if let Some((_, j)) = forward.forward_with_jacobian(q.as_slice()) {
        let n = null_vector(&j);
        if n[i].abs() > NULL_COMPONENT_MIN * n.norm() {
            v -= n * (v[i] / n[i]);
        }
    }
    for k in 0..4 {
        if blocked(k, &v) {
            v[k] = 0.0;
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::MapsConfig;

    /// A linear forward model `fwd(q) = J q` (None: no answer anywhere).
    struct Linear(Option<Matrix3x4<f64>>);

    impl ForwardModel for Linear {
        fn forward_with_jacobian(&self, q: &[f64]) -> Option<crate::open_loop::Eval> {
            let j = self.0?;
            Some((j * Vector4::from_column_slice(q), j))
        }
    }

    #[test]
    fn a_wall_is_a_limit_that_self_motion_cannot_leave() {
        let (lo, hi) = (Vector4::repeat(-1.0), Vector4::repeat(1.0));
        // self-motion along joint 3 alone
        let along_3 = Linear(Some(Matrix3x4::new(
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        )));
        let free = Vector4::zeros();
        assert!(
            !stopped_at_wall(&along_3, &free, &lo, &hi),
            "no joint at a limit"
        );
        // joint 3 at either limit: self-motion moves it off, not a wall
        for end in [-1.0, 1.0] {
            let q = Vector4::new(0.0, 0.0, 0.0, end);
            assert!(!stopped_at_wall(&along_3, &q, &lo, &hi), "joint 3 at {end}");
        }
        // joint 0 at a limit: no self-motion moves it, a wall
        let q = Vector4::new(-1.0, 0.0, 0.0, 0.0);
        assert!(stopped_at_wall(&along_3, &q, &lo, &hi));
        // no forward-map answer: every limit is a wall, no limit none
        assert!(stopped_at_wall(&Linear(None), &q, &lo, &hi));
        assert!(!stopped_at_wall(&Linear(None), &free, &lo, &hi));
        // self-motion moves joints 0 and 1 together: both at their lower
        // limits it frees them (one direction raises both); one at its
        // lower, the other at its upper, no direction frees both
        let together = Linear(Some(Matrix3x4::new(
            1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        )));
        let both_low = Vector4::new(-1.0, -1.0, 0.0, 0.0);
        assert!(!stopped_at_wall(&together, &both_low, &lo, &hi));
        let opposite = Vector4::new(-1.0, 1.0, 0.0, 0.0);
        assert!(stopped_at_wall(&together, &opposite, &lo, &hi));
    }

    #[test]
    fn broyden_update_learns_a_constant_jacobian() {
        // A true inverse Jacobian; the map starts from the all-ones matrix
        // and, fed exact samples at one posture, must approach it on the
        // span of the samples (here all of R^3). The learner averages its
        // targets (forgetting factor near 1), so the approach is slow, like
        // a 1/n step: ask for a fifth of the initial error after 2000 steps.
        let truth = Matrix4x3::new(
            0.004, -0.001, 0.0, 0.0, 0.003, 0.001, -0.002, 0.0, 0.004, 0.001, 0.001, -0.003,
        );
        let mut m = InitMap::new(&MapsConfig::default().init, 1.0 / 257.34).expect("map");
        let q = Vector4::new(-0.8, 0.7, 0.4, 1.4);
        let dirs = [
            Vector3::new(5.0, 0.0, 0.0),
            Vector3::new(0.0, 5.0, 0.0),
            Vector3::new(0.0, 0.0, 5.0),
            Vector3::new(3.0, -3.0, 2.0),
        ];
        let start = (Matrix4x3::from_element(1.0 / 257.34) - truth).amax();
        for k in 0..2000 {
            let dx = dirs[k % 4];
            m.train(&q, &dx, &(truth * dx)).expect("train");
        }
        let (j, src) = m.matrix(&q);
        assert_eq!(src, Source::Init);
        assert!((j - truth).amax() < 0.2 * start, "{j}");
    }
}
