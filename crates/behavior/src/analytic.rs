//! The analytic baseline the paper argues against (section 1): the body's
//! *nominal* kinematic and camera model, written once from its description
//! and never updated. [`NominalModel`] stands in for both learned maps of
//! the reaching controller:
//!
//! - the arm-head forward map `fwd(q_arm) -> q_head` (section 5.2): the head
//!   configuration that fixates the nominal hand position, so the open loop
//!   inverts it with the same constrained optimisation (eqs. 4-5);
//! - the visuo-arm inverse Jacobian (section 5.3, eq. 9): the pseudo-inverse
//!   of the nominal image Jacobian `d x / d q_arm`, so the closed loop is
//!   `qdot_arm = K J^+(q) (-x)`.
//!
//! Both are exact for the body as described and blind to every change of it
//! (a shifted marker, recalibrated encoders, a rotated image): the
//! experiment `analytic` measures how much that costs.

use autoreach_robot::vision::perceive;
use autoreach_robot::BodyDescription;
use nalgebra::{Matrix3, Matrix3x4, Matrix4x3, Vector2, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::open_loop::{Eval, ForwardModel};

/// Central-difference step of the model's Jacobians (rad): the model is
/// smooth, so the truncation error (h^2) and the rounding error (eps/h) are
/// both below 1e-9 of the derivative.
const FD_STEP: f64 = 1e-6;
/// Damping of the image Jacobian's pseudo-inverse (px^2): far below
/// `J J^T` (about 1e4 px^2 per rad^2 on a James-like body) except near a
/// singular arm, where it bounds the joint speed.
const PINV_DAMPING_PX2: f64 = 1.0;

/// The nominal model of a body: its description as written, for the
/// analytic controller ([`crate::Agent::analytic`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NominalModel {
    body: BodyDescription,
}

impl NominalModel {
    /// The model of `body` as described (usually the body file before any
    /// perturbation).
    pub fn new(body: BodyDescription) -> Self {
        Self { body }
    }

    /// The description the model was built from.
    pub fn body(&self) -> &BodyDescription {
        &self.body
    }

    /// `fwd(q_arm)`: the head encoders that fixate the nominal hand position
    /// at arm encoders `q_arm`; `None` where the head cannot fixate it.
    pub fn head_for_arm(&self, q_arm: &Vector4<f64>) -> Option<Vector3<f64>> {
        let p = self.body.marker_position(&self.body.decode_arm(q_arm));
        let h = self.body.head.fixate(&p).ok()?;
        let q = self.body.encode_head(&h);
        q.iter().all(|v| v.is_finite()).then_some(q)
    }

    /// `fwd(q_arm)` and its Jacobian `d q_head / d q_arm` (3x4, central
    /// differences).
    pub fn head_for_arm_with_jacobian(
        &self,
        q_arm: &Vector4<f64>,
    ) -> Option<(Vector3<f64>, Matrix3x4<f64>)> {
        let y = self.head_for_arm(q_arm)?;
        let j = jacobian(q_arm, |q| self.head_for_arm(q))?;
        Some((y, j))
    }

    /// The visual state `x` (px, paper eq. 2) of the nominal hand at arm
    /// encoders `q_arm` seen with head encoders `q_head`, image bounds
    /// ignored; `None` behind a camera.
    pub fn visual_state(
        &self,
        q_arm: &Vector4<f64>,
        q_head: &Vector3<f64>,
    ) -> Option<Vector3<f64>> {
        let frames = self.body.head.frames(&self.body.decode_head(q_head)).ok()?;
        let pp = self.body.cameras.map(|c| Vector2::new(c.cx, c.cy));
        let p = self.body.marker_position(&self.body.decode_arm(q_arm));
        perceive(&self.body.cameras, &frames, &pp, &p, false).visual_state()
    }

    /// The image Jacobian `d x / d q_arm` (px/rad, 3x4) with the head still.
    pub fn image_jacobian(
        &self,
        q_arm: &Vector4<f64>,
        q_head: &Vector3<f64>,
    ) -> Option<Matrix3x4<f64>> {
        jacobian(q_arm, |q| self.visual_state(q, q_head))
    }

    /// The arm displacement (rad) expected to move the hand by `dx` (px):
    /// the damped minimum-norm solution `J^T (J J^T + mu I)^-1 dx` (what the
    /// learned inverse map `f(q, dx)` of eq. 7 estimates).
    pub fn arm_displacement(
        &self,
        q_arm: &Vector4<f64>,
        q_head: &Vector3<f64>,
        dx: &Vector3<f64>,
    ) -> Option<Vector4<f64>> {
        let j = self.image_jacobian(q_arm, q_head)?;
        let jt: Matrix4x3<f64> = j.transpose();
        let a = j * jt + Matrix3::identity() * PINV_DAMPING_PX2;
        let dq = jt * a.try_inverse()? * dx;
        dq.iter().all(|v| v.is_finite()).then_some(dq)
    }
}

/// Central-difference Jacobian of `f` at `q` (3x4).
fn jacobian(
    q: &Vector4<f64>,
    f: impl Fn(&Vector4<f64>) -> Option<Vector3<f64>>,
) -> Option<Matrix3x4<f64>> {
    let mut j = Matrix3x4::zeros();
    for c in 0..4 {
        let mut hi = *q;
        let mut lo = *q;
        hi[c] += FD_STEP;
        lo[c] -= FD_STEP;
        let d = (f(&hi)? - f(&lo)?) / (2.0 * FD_STEP);
        j.set_column(c, &d);
    }
    Some(j)
}

impl ForwardModel for NominalModel {
    fn forward_with_jacobian(&self, q: &[f64]) -> Option<Eval> {
        if q.len() != 4 {
            return None;
        }
        self.head_for_arm_with_jacobian(&Vector4::from_column_slice(q))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> NominalModel {
        NominalModel::new(BodyDescription::james())
    }

    #[test]
    fn the_forward_model_fixates_the_hand() {
        // At the fixation configuration fwd(q) the hand must be at the image
        // centre in both eyes: x = 0 to rounding (the closed-form head
        // inverse is exact to about 1e-13 rad, i.e. 1e-10 px).
        let m = model();
        let q = Vector4::new(-0.6, 0.5, 0.3, 1.2);
        let h = m.head_for_arm(&q).expect("fixable");
        let x = m.visual_state(&q, &h).expect("seen");
        assert!(x.norm() < 1e-6, "x = {x}");
    }

    #[test]
    fn the_pseudo_inverse_cancels_a_small_visual_error() {
        // One step of dq = J^+ dx must move the hand by dx to first order:
        // for a 2 px step the second-order remainder is far below 0.05 px.
        let m = model();
        let q = Vector4::new(-0.6, 0.5, 0.3, 1.2);
        let h = m.head_for_arm(&q).expect("fixable");
        let dx = Vector3::new(0.5, 2.0, -1.5);
        let dq = m.arm_displacement(&q, &h, &dx).expect("regular");
        let moved =
            m.visual_state(&(q + dq), &h).expect("seen") - m.visual_state(&q, &h).expect("seen");
        assert!((moved - dx).norm() < 0.05, "moved {moved}, wanted {dx}");
    }
}
