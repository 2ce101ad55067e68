//! The head: closed-form fixation geometry (docs/design.md, section Head), the
//! eye camera frames, and the encoder maps of the James encoding (section
//! Encodings).

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Physical head angles (radians, iCub signs): the link angles, not encoders.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeadAngles {
    /// Vergence `v` (> 0 converges; left pan = +v/2, right pan = -v/2).
    pub vergence: f64,
    /// Neck yaw `psi` (+ looks to the robot's left).
    pub yaw: f64,
    /// Neck pitch `theta` (+ looks up).
    pub pitch: f64,
}

/// Why a head configuration or a point has no fixation solution.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FixationError {
    /// Vergence outside (0, pi): the optical axes do not meet in front.
    #[error("vergence must be in (0, 180) degrees for the optical axes to meet, got {0} rad")]
    Vergence(f64),
    /// The point lies within `h_c` of the pitch axis (no pitch angle aims at it).
    #[error("point is {rho} m from the neck pitch axis, must be > yaw_axis_height {h_c} m")]
    TooCloseToPitchAxis {
        /// Distance of the point from the pitch axis in the sagittal plane.
        rho: f64,
        /// `h_c`.
        h_c: f64,
    },
    /// The point is behind or at the cyclopean point (needs D > 0).
    #[error("point is at depth {depth} m from the cyclopean point, must be > 0")]
    BehindEyes {
        /// The fixation distance D that the point would need.
        depth: f64,
    },
    /// A coordinate or angle is NaN or infinite.
    #[error("non-finite input")]
    NonFinite,
}

/// Closed-form head constants (docs/design.md, section Head; `P0, e_f, h_c, e_c, b`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeadGeometry {
    /// Point on the neck pitch axis `P0` (the axis is parallel to y), m.
    pub pitch_axis_point: Vector3<f64>,
    /// `e_f`: yaw axis forward of the pitch axis, m.
    pub yaw_axis_forward: f64,
    /// `h_c`: cyclopean point height above the pitch axis along the yaw axis, m.
    pub yaw_axis_height: f64,
    /// `e_c`: cyclopean point in front of the yaw axis, m.
    pub cyclopean_forward: f64,
    /// `b`: eye baseline, m.
    pub baseline: f64,
}

/// Gaze direction after pitch, `f(theta)`.
fn f_dir(theta: f64) -> Vector3<f64> {
    Vector3::new(-theta.cos(), 0.0, theta.sin())
}

/// Yaw axis after pitch, `n(theta)`.
fn n_dir(theta: f64) -> Vector3<f64> {
    Vector3::new(theta.sin(), 0.0, theta.cos())
}

/// The robot's left, `l`.
const L_DIR: Vector3<f64> = Vector3::new(0.0, -1.0, 0.0);

/// Frames of one head configuration, in the root frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadFrames {
    /// Cyclopean point (midway between the eye centres).
    pub cyclopean: Vector3<f64>,
    /// Unit gaze direction of the cyclopean point.
    pub gaze: Vector3<f64>,
    /// Camera -> root pose of the left and right eye (x = u right, y = v down, z = optical axis).
    pub eyes: [Isometry3<f64>; 2],
    /// Fixation point, where both optical axes meet.
    pub fixation: Vector3<f64>,
}

impl HeadGeometry {
    /// Fixation distance from the cyclopean point, `D = (b/2) / tan(v/2)`.
    fn depth(&self, vergence: f64) -> Result<f64, FixationError> {
        if !vergence.is_finite() {
            return Err(FixationError::NonFinite);
        }
        if vergence <= 0.0 || vergence >= std::f64::consts::PI {
            return Err(FixationError::Vergence(vergence));
        }
        Ok(0.5 * self.baseline / (0.5 * vergence).tan())
    }

    /// The 3D point fixated by head angles `h` (docs/design.md, section Head: forward).
    pub fn fixation_point(&self, h: &HeadAngles) -> Result<Vector3<f64>, FixationError> {
        Ok(self.frames(h)?.fixation)
    }

    /// Eye frames and fixation point of `h`. The eyes sit at -+b/2 along the
    /// head's right axis from the cyclopean point and each optical axis goes
    /// through the fixation point (eye pan +-v/2, tilt and version 0).
    pub fn frames(&self, h: &HeadAngles) -> Result<HeadFrames, FixationError> {
        if !(h.yaw.is_finite() && h.pitch.is_finite()) {
            return Err(FixationError::NonFinite);
        }
        let d = self.depth(h.vergence)?;
        let (f, n) = (f_dir(h.pitch), n_dir(h.pitch));
        let (sp, cp) = h.yaw.sin_cos();
        let gaze = cp * f + sp * L_DIR;
        let right = -cp * L_DIR + sp * f;
        let cyclopean = self.pitch_axis_point
            + self.yaw_axis_forward * f
            + self.yaw_axis_height * n
            + self.cyclopean_forward * gaze;
        let fixation = cyclopean + d * gaze;
        let (sv, cv) = (0.5 * h.vergence).sin_cos();
        let y = -n;
        let eye = |sign: f64| {
            // sign -1: left eye (at -b/2 right, turned towards +right)
            let centre = cyclopean + sign * 0.5 * self.baseline * right;
            let z = cv * gaze - sign * sv * right;
            let x = y.cross(&z);
            let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
            Isometry3::from_parts(
                Translation3::from(centre),
                UnitQuaternion::from_rotation_matrix(&rot),
            )
        };
        Ok(HeadFrames {
            cyclopean,
            gaze,
            eyes: [eye(-1.0), eye(1.0)],
            fixation,
        })
    }

    /// Head angles that fixate point `p` (docs/design.md, section Head: inverse; exact).
    pub fn fixate(&self, p: &Vector3<f64>) -> Result<HeadAngles, FixationError> {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return Err(FixationError::NonFinite);
        }
        let d = p - self.pitch_axis_point;
        let (x, z) = (-d.x, d.z);
        let rho = x.hypot(z);
        let h_c = self.yaw_axis_height;
        if rho <= h_c {
            return Err(FixationError::TooCloseToPitchAxis { rho, h_c });
        }
        let pitch = z.atan2(x) - (h_c / rho).asin();
        let f = f_dir(pitch);
        let u_f = (d - self.yaw_axis_forward * f).dot(&f);
        let u_l = -d.y;
        let yaw = u_l.atan2(u_f);
        let depth = u_f.hypot(u_l) - self.cyclopean_forward;
        if depth <= 0.0 {
            return Err(FixationError::BehindEyes { depth });
        }
        let vergence = 2.0 * (0.5 * self.baseline / depth).atan();
        Ok(HeadAngles {
            vergence,
            yaw,
            pitch,
        })
    }
}

/// Encoder map of one joint: `encoder = sign * angle + offset` (docs/design.md, section Encodings).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EncoderMap {
    /// +1 or -1.
    pub sign: f64,
    /// Offset (rad).
    pub offset: f64,
}

impl EncoderMap {
    /// Encoder reading of a joint angle.
    pub fn encode(&self, angle: f64) -> f64 {
        self.sign * angle + self.offset
    }

    /// Joint angle of an encoder reading.
    pub fn decode(&self, encoder: f64) -> f64 {
        self.sign * (encoder - self.offset)
    }
}

/// Stereo triangulation: midpoint of the common perpendicular of two rays
/// `p_i + t z_i` (as iKin's `computeFixationPointData`); None if parallel.
pub fn triangulate(
    p_l: &Vector3<f64>,
    z_l: &Vector3<f64>,
    p_r: &Vector3<f64>,
    z_r: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let q1 = z_r.dot(z_l);
    let den = q1 * q1 - 1.0;
    if den.abs() < 1e-12 {
        return None;
    }
    let h1 = p_l - p_r;
    let t_l = (z_l - q1 * z_r).dot(&h1) / den;
    let t_r = (q1 * z_l - z_r).dot(&h1) / den;
    Some(0.5 * (p_l + t_l * z_l + p_r + t_r * z_r))
}
