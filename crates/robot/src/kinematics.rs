//! Denavit-Hartenberg chains and the arm's forward kinematics
//! (docs/design.md, section Arm; iKin's standard DH convention).

use nalgebra::{Isometry3, Matrix3, Matrix3x4, Translation3, UnitQuaternion, Vector3, Vector4};

/// One standard DH link: `H = RotZ(q + offset) TransZ(d) TransX(a) RotX(alpha)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DhLink {
    /// Link length A (m).
    pub a: f64,
    /// Link offset D (m).
    pub d: f64,
    /// Twist alpha (rad).
    pub alpha: f64,
    /// Joint angle offset (rad).
    pub offset: f64,
}

impl DhLink {
    /// The link transform at joint angle `q` (rad).
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        let (st, ct) = (q + self.offset).sin_cos();
        let (sa, ca) = self.alpha.sin_cos();
        let r = Matrix3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca);
        let rot = UnitQuaternion::from_matrix(&r);
        Isometry3::from_parts(Translation3::new(self.a * ct, self.a * st, self.d), rot)
    }

    /// Rotation and translation of [`DhLink::transform`] as raw matrices
    /// (the hot path of forward kinematics avoids quaternion conversion).
    fn raw(&self, q: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let (st, ct) = (q + self.offset).sin_cos();
        let (sa, ca) = self.alpha.sin_cos();
        (
            Matrix3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca),
            Vector3::new(self.a * ct, self.a * st, self.d),
        )
    }
}

/// The 4-joint arm: base transform, shoulder pitch, roll, yaw, elbow and the
/// fixed wrist link whose end frame is the forearm frame (wrist centre).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ArmChain {
    /// Root -> frame of the first actuated link.
    pub base: Isometry3<f64>,
    /// Actuated links in chain order.
    pub links: [DhLink; 4],
    /// Fixed link (wrist pronosupination at 0) to the forearm frame.
    pub wrist: DhLink,
}

/// Arm positions needed by reachability and the simulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPose {
    /// Marker (hand) centre in the root frame.
    pub marker: Vector3<f64>,
    /// Position Jacobian d marker / d q (3x4).
    pub jacobian: Matrix3x4<f64>,
}

impl ArmChain {
    /// Forearm frame (wrist centre, after the fixed wrist link) at link angles `q`.
    pub fn forearm_frame(&self, q: &Vector4<f64>) -> Isometry3<f64> {
        let mut t = self.base;
        for (link, &qi) in self.links.iter().zip(q.iter()) {
            t *= link.transform(qi);
        }
        t * self.wrist.transform(0.0)
    }

    /// Marker centre in the root frame; `marker_offset` is in the forearm frame.
    pub fn marker(&self, q: &Vector4<f64>, marker_offset: &Vector3<f64>) -> Vector3<f64> {
        self.pose(q, marker_offset, false).marker
    }

    /// Marker centre and (if `with_jacobian`) its position Jacobian, from the
    /// revolute-joint formula `J_i = z_i x (p - o_i)`.
    pub fn pose(
        &self,
        q: &Vector4<f64>,
        marker_offset: &Vector3<f64>,
        with_jacobian: bool,
    ) -> ArmPose {
        let mut r: Matrix3<f64> = *self.base.rotation.to_rotation_matrix().matrix();
        let mut o = self.base.translation.vector;
        let mut axes = [(Vector3::zeros(), Vector3::zeros()); 4];
        for (i, (link, &qi)) in self.links.iter().zip(q.iter()).enumerate() {
            axes[i] = (r.column(2).into_owned(), o);
            let (lr, lt) = link.raw(qi);
            o += r * lt;
            r *= lr;
        }
        let (wr, wt) = self.wrist.raw(0.0);
        o += r * wt;
        r *= wr;
        let marker = o + r * marker_offset;
        let mut jacobian = Matrix3x4::zeros();
        if with_jacobian {
            for (i, (z, oi)) in axes.iter().enumerate() {
                jacobian.set_column(i, &z.cross(&(marker - oi)));
            }
        }
        ArmPose { marker, jacobian }
    }

    /// Shoulder centre: the point where the shoulder axes meet (spherical
    /// shoulder on iCub; origin of the frame after the first link).
    pub fn shoulder_centre(&self) -> Vector3<f64> {
        (self.base * self.links[0].transform(0.0))
            .translation
            .vector
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn icub_right() -> ArmChain {
        let deg = std::f64::consts::PI / 180.0;
        let m = nalgebra::Matrix4::new(
            -0.965926, 0.0, 0.258819, 0.017069, -0.258819, 0.0, -0.965926, 0.006047, 0.0, -1.0,
            0.0, 0.1753, 0.0, 0.0, 0.0, 1.0,
        );
        let rot = nalgebra::Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
        ArmChain {
            base: Isometry3::from_parts(
                Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
                UnitQuaternion::from_rotation_matrix(&rot),
            ),
            links: [
                DhLink {
                    a: 0.0,
                    d: -0.10774,
                    alpha: 90.0 * deg,
                    offset: -90.0 * deg,
                },
                DhLink {
                    a: 0.0,
                    d: 0.0,
                    alpha: -90.0 * deg,
                    offset: -90.0 * deg,
                },
                DhLink {
                    a: -0.015,
                    d: -0.15228,
                    alpha: -90.0 * deg,
                    offset: -105.0 * deg,
                },
                DhLink {
                    a: 0.015,
                    d: 0.0,
                    alpha: 90.0 * deg,
                    offset: 0.0,
                },
            ],
            wrist: DhLink {
                a: 0.0,
                d: -0.1373,
                alpha: 90.0 * deg,
                offset: -90.0 * deg,
            },
        }
    }

    #[test]
    fn matches_published_icub_v1_positions() {
        // iCub v1 values from iKin's chains: shoulder centre (-0.0108, 0.1101, 0.1753),
        // wrist at q = 0 (-0.0108, 0.1101, -0.1143), at q = (-90,0,0,0) deg
        // (-0.29, 0.035, 0.175); published to 0.1 mm / 5 mm.
        let arm = icub_right();
        let s = arm.shoulder_centre();
        assert!((s - Vector3::new(-0.0108, 0.1101, 0.1753)).norm() < 2e-4);
        let w = arm.marker(&Vector4::zeros(), &Vector3::zeros());
        assert!(
            (w - Vector3::new(-0.0108, 0.1101, -0.1143)).norm() < 2e-4,
            "{w}"
        );
        let fwd = arm.marker(
            &Vector4::new(-std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0),
            &Vector3::zeros(),
        );
        assert!(
            (fwd - Vector3::new(-0.29, 0.035, 0.175)).norm() < 5e-3,
            "{fwd}"
        );
        assert!((arm.forearm_frame(&Vector4::zeros()).translation.vector - w).norm() < 1e-12);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let arm = icub_right();
        let q = Vector4::new(-0.7, 0.4, 0.3, 0.9);
        let off = Vector3::new(0.01, -0.02, 0.03);
        let j = arm.pose(&q, &off, true).jacobian;
        for i in 0..4 {
            let mut dq = Vector4::zeros();
            dq[i] = 1e-6;
            let fd = (arm.marker(&(q + dq), &off) - arm.marker(&(q - dq), &off)) / 2e-6;
            // central differences are accurate to ~1e-9 here
            assert!((fd - j.column(i)).norm() < 1e-7);
        }
    }
}
