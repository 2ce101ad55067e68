//! The TOML body description (units at the edge: metres, degrees, pixels,
//! hertz) and its validation into a [`BodyDescription`] in SI units.
//! The documented example is `bodies/james.toml`, embedded as [`JAMES_TOML`].
//!
//! | table | fields |
//! |---|---|
//! | top level | `name` |
//! | `[control]` | `rate_hz` (control ticks per second) |
//! | `[arm]` | `base` (root -> first link, row-major 4x4, m); `[[arm.joints]]` x4 in chain order: `name, a, d, alpha_deg, offset_deg` (standard DH), `min_deg, max_deg, max_velocity_deg_s`; `[arm.wrist]`: fixed link `a, d, alpha_deg, offset_deg` to the forearm frame |
//! | `[head]` | `pitch_axis_point` (P0), `yaw_axis_forward` (e_f), `yaw_axis_height` (h_c), `cyclopean_forward` (e_c), `baseline` (b); `[head.vergence]`, `[head.yaw]`, `[head.pitch]`: `min_deg, max_deg, max_velocity_deg_s` |
//! | `[encoders]` | `arm_sign`, `arm_offset_deg` (4), `head_sign`, `head_offset_deg` (3): encoder = sign * angle + offset |
//! | `[cameras.left]`, `[cameras.right]` | `width, height, fx, fy, cx, cy` (px), optional `k1, k2` |
//! | `[marker]` | `offset` (forearm frame, m), `radius` (m) |
//! | `[target]` | `radius` (m) |
//! | `[elasticity]` (optional) | `amplitude_deg` |
//! | `[vision]` | `rate_hz`, `pixel_noise` (px s.d.), `mode` (`"oracle"` or `"render"`) |
//! | `[sensing]` (optional) | `vision_delay_ms` (exposure to delivery), `vision_jitter_ms` (s.d. of the exposure time), `encoder_delay_ticks` |
//! | `[actuators]` (optional) | `arm_time_constant_ms` (4), `head_time_constant_ms` (3): first-order velocity response; `velocity_noise` (relative s.d.), `velocity_noise_correlation_ms` |
//!
//! An absent `[sensing]` or `[actuators]` section is the ideal world:
//! detections of the current tick, current encoders, velocities followed
//! at once and exactly.
//!
//! Joint ranges and velocities are in the encoder frame. Unknown keys,
//! missing fields and out-of-range values are errors that name the field.

use crate::camera::Camera;
use crate::head::{EncoderMap, HeadGeometry};
use crate::kinematics::{ArmChain, DhLink};
use crate::range::Range;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

/// The default body `james` (DESIGN.md section 3), shipped in the crate and, for users to copy, as `bodies/james.toml` at the workspace root (a test keeps the two identical).
pub const JAMES_TOML: &str = include_str!("../bodies/james.toml");

/// A body file that cannot be used, naming the field and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BodyFileError {
    /// Not TOML, a missing field, a wrong type or an unknown key.
    #[error("body file: {0}")]
    Parse(String),
    /// A field whose value is outside what the body can use.
    #[error("{field} must be {requirement}, got {value}")]
    Invalid {
        /// Dotted path of the field, e.g. `arm.joints[0].min_deg`.
        field: String,
        /// The allowed range or relation.
        requirement: String,
        /// The offending value(s).
        value: String,
    },
}

fn invalid(
    field: impl Into<String>,
    requirement: impl Into<String>,
    value: impl std::fmt::Display,
) -> BodyFileError {
    BodyFileError::Invalid {
        field: field.into(),
        requirement: requirement.into(),
        value: value.to_string(),
    }
}

// ---- raw file format (serde), degrees at the edge ----

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBody {
    name: String,
    control: RawControl,
    arm: RawArm,
    head: RawHead,
    encoders: RawEncoders,
    cameras: RawCameras,
    marker: RawMarker,
    target: RawTarget,
    elasticity: Option<RawElasticity>,
    vision: RawVision,
    sensing: Option<RawSensing>,
    actuators: Option<RawActuators>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawControl {
    rate_hz: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArm {
    base: [[f64; 4]; 4],
    joints: Vec<RawArmJoint>,
    wrist: RawLink,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArmJoint {
    name: String,
    a: f64,
    d: f64,
    alpha_deg: f64,
    offset_deg: f64,
    min_deg: f64,
    max_deg: f64,
    max_velocity_deg_s: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLink {
    a: f64,
    d: f64,
    alpha_deg: f64,
    offset_deg: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHead {
    pitch_axis_point: [f64; 3],
    yaw_axis_forward: f64,
    yaw_axis_height: f64,
    cyclopean_forward: f64,
    baseline: f64,
    vergence: RawJointLimits,
    yaw: RawJointLimits,
    pitch: RawJointLimits,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawJointLimits {
    min_deg: f64,
    max_deg: f64,
    max_velocity_deg_s: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEncoders {
    arm_sign: [i32; 4],
    arm_offset_deg: [f64; 4],
    head_sign: [i32; 3],
    head_offset_deg: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCameras {
    left: RawCamera,
    right: RawCamera,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    #[serde(default)]
    k1: f64,
    #[serde(default)]
    k2: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMarker {
    offset: [f64; 3],
    radius: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTarget {
    radius: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawElasticity {
    amplitude_deg: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVision {
    rate_hz: f64,
    pixel_noise: f64,
    mode: VisionMode,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensing {
    vision_delay_ms: f64,
    vision_jitter_ms: f64,
    encoder_delay_ticks: u32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawActuators {
    arm_time_constant_ms: [f64; 4],
    head_time_constant_ms: [f64; 3],
    velocity_noise: f64,
    velocity_noise_correlation_ms: f64,
}

// ---- validated description, SI units ----

/// Sensing latency (the optional `[sensing]` section): when detections and
/// encoder readings reach the controller.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, Deserialize)]
pub struct Sensing {
    /// Time from a frame's exposure to its detections reaching the
    /// controller (s); the frame keeps its exposure time.
    pub vision_delay: f64,
    /// Standard deviation of each exposure time around its nominal slot
    /// `k / vision_rate_hz` (s); draws are clipped to 3 s.d.
    pub vision_jitter: f64,
    /// Encoder readings are this many control ticks old.
    pub encoder_delay_ticks: u32,
}

/// Actuator dynamics (the optional `[actuators]` section): each joint's
/// velocity follows the (clamped) command through a first-order lag,
/// times a slowly varying gain error `1 + velocity_noise * n(t)`, `n` a
/// unit-variance Ornstein-Uhlenbeck process per joint.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, Deserialize)]
pub struct Actuators {
    /// Time constants (s) of [shoulder pitch, roll, yaw, elbow]; 0 = instant.
    pub arm_time_constant: [f64; 4],
    /// Time constants (s) of [vergence, yaw, pitch]; 0 = instant.
    pub head_time_constant: [f64; 3],
    /// Relative standard deviation of the velocity gain error.
    pub velocity_noise: f64,
    /// Correlation time of the gain error (s); 0 = white, new every tick.
    pub velocity_noise_correlation: f64,
}

/// How the simulator produces detections (DESIGN.md section 3.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum VisionMode {
    /// Project the ball centres and add noise (fast).
    Oracle,
    /// Rasterise RGB frames and segment the balls by colour.
    Render,
}

/// Limits of one joint, in the encoder frame (radians, rad/s).
#[derive(Debug, Clone, PartialEq, serde::Serialize, Deserialize)]
pub struct JointLimits {
    /// Joint name.
    pub name: String,
    /// Position range (encoder frame, rad).
    pub range: Range,
    /// Maximum speed (rad/s).
    pub max_velocity: f64,
}

/// A validated body description in SI units (radians, metres).
#[derive(Debug, Clone, PartialEq, serde::Serialize, Deserialize)]
pub struct BodyDescription {
    /// Body name.
    pub name: String,
    /// Control period (s), DESIGN.md section 2.
    pub control_dt: f64,
    /// Arm kinematic chain (DESIGN.md 3.1).
    pub arm: ArmChain,
    /// Arm joint limits in the encoder frame, [pitch, roll, yaw, elbow].
    pub arm_limits: [JointLimits; 4],
    /// Head closed-form geometry (DESIGN.md 3.2).
    pub head: HeadGeometry,
    /// Head joint limits in the encoder frame, [vergence, yaw, pitch].
    pub head_limits: [JointLimits; 3],
    /// Arm encoder maps (DESIGN.md 3.3).
    pub arm_encoders: [EncoderMap; 4],
    /// Head encoder maps, [vergence, yaw, pitch] (the James encoding).
    pub head_encoders: [EncoderMap; 3],
    /// Left and right cameras.
    pub cameras: [Camera; 2],
    /// Hand marker centre in the forearm frame (m).
    pub marker_offset: Vector3<f64>,
    /// Hand marker ball radius (m).
    pub marker_radius: f64,
    /// Target ball radius (m).
    pub target_radius: f64,
    /// Tendon elasticity amplitude (rad), None = rigid (DESIGN.md 3.5).
    pub elasticity: Option<f64>,
    /// Vision frame rate (Hz).
    pub vision_rate_hz: f64,
    /// Detection noise standard deviation (px), added in both vision modes.
    pub pixel_noise: f64,
    /// Vision mode.
    pub vision_mode: VisionMode,
    /// Sensing latency, None = ideal (current detections and encoders).
    pub sensing: Option<Sensing>,
    /// Actuator dynamics, None = ideal (the command is the velocity).
    pub actuators: Option<Actuators>,
}

fn finite(field: &str, x: f64) -> Result<f64, BodyFileError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(invalid(field, "finite", x))
    }
}

fn positive(field: &str, x: f64) -> Result<f64, BodyFileError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(invalid(field, "> 0", x))
    }
}

fn non_negative(field: &str, x: f64) -> Result<f64, BodyFileError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(invalid(field, ">= 0", x))
    }
}

fn limits(
    field: &str,
    name: &str,
    min_deg: f64,
    max_deg: f64,
    vel_deg: f64,
) -> Result<JointLimits, BodyFileError> {
    finite(&format!("{field}.min_deg"), min_deg)?;
    finite(&format!("{field}.max_deg"), max_deg)?;
    let range = Range::try_new(min_deg.to_radians(), max_deg.to_radians()).map_err(|_| {
        invalid(
            format!("{field}.min_deg"),
            "<= max_deg",
            format!("min {min_deg} > max {max_deg}"),
        )
    })?;
    let max_velocity = positive(&format!("{field}.max_velocity_deg_s"), vel_deg)?.to_radians();
    Ok(JointLimits {
        name: name.to_string(),
        range,
        max_velocity,
    })
}

fn link(
    field: &str,
    a: f64,
    d: f64,
    alpha_deg: f64,
    offset_deg: f64,
) -> Result<DhLink, BodyFileError> {
    Ok(DhLink {
        a: finite(&format!("{field}.a"), a)?,
        d: finite(&format!("{field}.d"), d)?,
        alpha: finite(&format!("{field}.alpha_deg"), alpha_deg)?.to_radians(),
        offset: finite(&format!("{field}.offset_deg"), offset_deg)?.to_radians(),
    })
}

fn sign(field: &str, s: i32) -> Result<f64, BodyFileError> {
    match s {
        1 => Ok(1.0),
        -1 => Ok(-1.0),
        _ => Err(invalid(field, "1 or -1", s)),
    }
}

fn camera(field: &str, c: &RawCamera) -> Result<Camera, BodyFileError> {
    if !(8..=4096).contains(&c.width) {
        return Err(invalid(format!("{field}.width"), "in [8, 4096]", c.width));
    }
    if !(8..=4096).contains(&c.height) {
        return Err(invalid(format!("{field}.height"), "in [8, 4096]", c.height));
    }
    Ok(Camera {
        width: c.width,
        height: c.height,
        fx: positive(&format!("{field}.fx"), c.fx)?,
        fy: positive(&format!("{field}.fy"), c.fy)?,
        cx: finite(&format!("{field}.cx"), c.cx)?,
        cy: finite(&format!("{field}.cy"), c.cy)?,
        k1: finite(&format!("{field}.k1"), c.k1)?,
        k2: finite(&format!("{field}.k2"), c.k2)?,
    })
}

fn base(m: &[[f64; 4]; 4]) -> Result<Isometry3<f64>, BodyFileError> {
    for (i, row) in m.iter().enumerate() {
        for (j, &x) in row.iter().enumerate() {
            finite(&format!("arm.base[{i}][{j}]"), x)?;
        }
    }
    if m[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(invalid(
            "arm.base[3]",
            "[0, 0, 0, 1]",
            format!("{:?}", m[3]),
        ));
    }
    let r = Matrix3::from_fn(|i, j| m[i][j]);
    // 6-digit published values: orthonormal to ~1e-6
    let err = (r.transpose() * r - Matrix3::identity()).abs().max();
    if err > 1e-4 || r.determinant() <= 0.0 {
        return Err(invalid(
            "arm.base",
            "a rotation (orthonormal to 1e-4, determinant +1) plus translation",
            format!(
                "orthonormality error {err:.2e}, determinant {:.4}",
                r.determinant()
            ),
        ));
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r));
    Ok(Isometry3::from_parts(
        Translation3::new(m[0][3], m[1][3], m[2][3]),
        rot,
    ))
}

impl BodyDescription {
    /// The default body `james`.
    pub fn james() -> Self {
        // The embedded file is checked by the test suite, so this cannot fail.
        #[allow(clippy::expect_used)]
        Self::from_toml(JAMES_TOML).expect("embedded bodies/james.toml is valid")
    }

    /// Parse and validate a body file.
    pub fn from_toml(text: &str) -> Result<Self, BodyFileError> {
        let raw: RawBody = toml::from_str(text).map_err(|e| BodyFileError::Parse(e.to_string()))?;
        Self::from_raw(raw)
    }

    fn from_raw(raw: RawBody) -> Result<Self, BodyFileError> {
        if raw.name.trim().is_empty() {
            return Err(invalid("name", "non-empty", "\"\""));
        }
        let control_rate = positive("control.rate_hz", raw.control.rate_hz)?;
        if raw.arm.joints.len() != 4 {
            return Err(invalid(
                "arm.joints",
                "exactly 4 joints (shoulder pitch, roll, yaw, elbow)",
                format!("{} joints", raw.arm.joints.len()),
            ));
        }
        let mut links = [DhLink {
            a: 0.0,
            d: 0.0,
            alpha: 0.0,
            offset: 0.0,
        }; 4];
        let mut arm_limits = Vec::with_capacity(4);
        for (i, j) in raw.arm.joints.iter().enumerate() {
            let field = format!("arm.joints[{i}]");
            if j.name.trim().is_empty() {
                return Err(invalid(format!("{field}.name"), "non-empty", "\"\""));
            }
            let field = format!("{field} ({})", j.name);
            links[i] = link(&field, j.a, j.d, j.alpha_deg, j.offset_deg)?;
            arm_limits.push(limits(
                &field,
                &j.name,
                j.min_deg,
                j.max_deg,
                j.max_velocity_deg_s,
            )?);
        }
        let w = &raw.arm.wrist;
        let wrist = link("arm.wrist", w.a, w.d, w.alpha_deg, w.offset_deg)?;
        let arm = ArmChain {
            base: base(&raw.arm.base)?,
            links,
            wrist,
        };

        let h = &raw.head;
        let p0 = Vector3::new(
            finite("head.pitch_axis_point[0]", h.pitch_axis_point[0])?,
            finite("head.pitch_axis_point[1]", h.pitch_axis_point[1])?,
            finite("head.pitch_axis_point[2]", h.pitch_axis_point[2])?,
        );
        let head = HeadGeometry {
            pitch_axis_point: p0,
            yaw_axis_forward: finite("head.yaw_axis_forward", h.yaw_axis_forward)?,
            yaw_axis_height: non_negative("head.yaw_axis_height", h.yaw_axis_height)?,
            cyclopean_forward: finite("head.cyclopean_forward", h.cyclopean_forward)?,
            baseline: positive("head.baseline", h.baseline)?,
        };
        let head_limits = [
            limits(
                "head.vergence",
                "vergence",
                h.vergence.min_deg,
                h.vergence.max_deg,
                h.vergence.max_velocity_deg_s,
            )?,
            limits(
                "head.yaw",
                "yaw",
                h.yaw.min_deg,
                h.yaw.max_deg,
                h.yaw.max_velocity_deg_s,
            )?,
            limits(
                "head.pitch",
                "pitch",
                h.pitch.min_deg,
                h.pitch.max_deg,
                h.pitch.max_velocity_deg_s,
            )?,
        ];

        let e = &raw.encoders;
        let mut arm_encoders = [EncoderMap {
            sign: 1.0,
            offset: 0.0,
        }; 4];
        for (i, enc) in arm_encoders.iter_mut().enumerate() {
            *enc = EncoderMap {
                sign: sign(&format!("encoders.arm_sign[{i}]"), e.arm_sign[i])?,
                offset: finite(
                    &format!("encoders.arm_offset_deg[{i}]"),
                    e.arm_offset_deg[i],
                )?
                .to_radians(),
            };
        }
        let mut head_encoders = [EncoderMap {
            sign: 1.0,
            offset: 0.0,
        }; 3];
        for (i, enc) in head_encoders.iter_mut().enumerate() {
            *enc = EncoderMap {
                sign: sign(&format!("encoders.head_sign[{i}]"), e.head_sign[i])?,
                offset: finite(
                    &format!("encoders.head_offset_deg[{i}]"),
                    e.head_offset_deg[i],
                )?
                .to_radians(),
            };
        }
        // Physical vergence must stay in (0, 180) deg for the axes to meet.
        let ve = head_encoders[0];
        let v_phys = head_limits[0].range.affine(ve.sign, -ve.sign * ve.offset);
        if v_phys.min() <= 0.0 || v_phys.max() >= std::f64::consts::PI {
            return Err(invalid(
                "head.vergence.min_deg/max_deg",
                "a physical vergence (encoder decoded with encoders.head_offset_deg[0]) inside (0, 180) deg",
                format!("[{:.3}, {:.3}] deg", v_phys.min().to_degrees(), v_phys.max().to_degrees()),
            ));
        }

        let cameras = [
            camera("cameras.left", &raw.cameras.left)?,
            camera("cameras.right", &raw.cameras.right)?,
        ];
        let m = &raw.marker;
        let marker_offset = Vector3::new(
            finite("marker.offset[0]", m.offset[0])?,
            finite("marker.offset[1]", m.offset[1])?,
            finite("marker.offset[2]", m.offset[2])?,
        );
        let elasticity = match &raw.elasticity {
            None => None,
            Some(el) => {
                let a = el.amplitude_deg;
                if !(a.is_finite() && (0.0..=10.0).contains(&a)) {
                    return Err(invalid("elasticity.amplitude_deg", "in [0, 10]", a));
                }
                Some(a.to_radians())
            }
        };
        let v = &raw.vision;
        let vision_rate_hz = positive("vision.rate_hz", v.rate_hz)?;
        if vision_rate_hz > control_rate {
            return Err(invalid(
                "vision.rate_hz",
                format!("<= control.rate_hz ({control_rate})"),
                vision_rate_hz,
            ));
        }
        let sensing = raw
            .sensing
            .as_ref()
            .map(|s| sensing(s, vision_rate_hz))
            .transpose()?;
        let actuators = raw.actuators.as_ref().map(actuators).transpose()?;
        Ok(Self {
            name: raw.name,
            control_dt: 1.0 / control_rate,
            arm,
            arm_limits: to_array(arm_limits)?,
            head,
            head_limits,
            arm_encoders,
            head_encoders,
            cameras,
            marker_offset,
            marker_radius: positive("marker.radius", m.radius)?,
            target_radius: positive("target.radius", raw.target.radius)?,
            elasticity,
            vision_rate_hz,
            pixel_noise: non_negative("vision.pixel_noise", v.pixel_noise)?,
            vision_mode: v.mode,
            sensing,
            actuators,
        })
    }
}

fn in_range(field: &str, x: f64, lo: f64, hi: f64, unit: &str) -> Result<f64, BodyFileError> {
    if x.is_finite() && (lo..=hi).contains(&x) {
        Ok(x)
    } else {
        Err(invalid(field, format!("in [{lo}, {hi}] {unit}"), x))
    }
}

fn sensing(s: &RawSensing, vision_rate_hz: f64) -> Result<Sensing, BodyFileError> {
    // a tenth of the frame period keeps the clipped exposure times in order
    let max_jitter_ms = 100.0 / vision_rate_hz;
    if s.encoder_delay_ticks > 100 {
        return Err(invalid(
            "sensing.encoder_delay_ticks",
            "in [0, 100]",
            s.encoder_delay_ticks,
        ));
    }
    Ok(Sensing {
        vision_delay: in_range(
            "sensing.vision_delay_ms",
            s.vision_delay_ms,
            0.0,
            1000.0,
            "ms",
        )? / 1000.0,
        vision_jitter: in_range(
            "sensing.vision_jitter_ms",
            s.vision_jitter_ms,
            0.0,
            max_jitter_ms,
            "ms (a tenth of the frame period)",
        )? / 1000.0,
        encoder_delay_ticks: s.encoder_delay_ticks,
    })
}

fn actuators(a: &RawActuators) -> Result<Actuators, BodyFileError> {
    let tau = |field: String, x: f64| in_range(&field, x, 0.0, 2000.0, "ms").map(|x| x / 1000.0);
    let mut arm = [0.0; 4];
    for (i, t) in arm.iter_mut().enumerate() {
        *t = tau(
            format!("actuators.arm_time_constant_ms[{i}]"),
            a.arm_time_constant_ms[i],
        )?;
    }
    let mut head = [0.0; 3];
    for (i, t) in head.iter_mut().enumerate() {
        *t = tau(
            format!("actuators.head_time_constant_ms[{i}]"),
            a.head_time_constant_ms[i],
        )?;
    }
    Ok(Actuators {
        arm_time_constant: arm,
        head_time_constant: head,
        velocity_noise: in_range("actuators.velocity_noise", a.velocity_noise, 0.0, 0.5, "")?,
        velocity_noise_correlation: in_range(
            "actuators.velocity_noise_correlation_ms",
            a.velocity_noise_correlation_ms,
            0.0,
            10_000.0,
            "ms",
        )? / 1000.0,
    })
}

fn to_array(v: Vec<JointLimits>) -> Result<[JointLimits; 4], BodyFileError> {
    v.try_into()
        .map_err(|_| invalid("arm.joints", "exactly 4 joints", "another count"))
}

/// Joint-space helpers: encoders, mechanical ranges and the true arm
/// kinematics including tendon elasticity (DESIGN.md 3.3, 3.5).
impl BodyDescription {
    /// Mechanical arm ranges (physical motor angles, rad).
    pub fn arm_physical_ranges(&self) -> [Range; 4] {
        std::array::from_fn(|i| {
            let e = self.arm_encoders[i];
            self.arm_limits[i].range.affine(e.sign, -e.sign * e.offset)
        })
    }

    /// Mechanical head ranges ([vergence, yaw, pitch] physical angles, rad).
    pub fn head_physical_ranges(&self) -> [Range; 3] {
        std::array::from_fn(|i| {
            let e = self.head_encoders[i];
            self.head_limits[i].range.affine(e.sign, -e.sign * e.offset)
        })
    }

    /// Physical head angles of a head encoder vector `q_head`.
    pub fn decode_head(&self, q_head: &Vector3<f64>) -> crate::head::HeadAngles {
        let e = &self.head_encoders;
        crate::head::HeadAngles {
            vergence: e[0].decode(q_head[0]),
            yaw: e[1].decode(q_head[1]),
            pitch: e[2].decode(q_head[2]),
        }
    }

    /// Head encoder vector of physical head angles.
    pub fn encode_head(&self, h: &crate::head::HeadAngles) -> Vector3<f64> {
        let e = &self.head_encoders;
        Vector3::new(
            e[0].encode(h.vergence),
            e[1].encode(h.yaw),
            e[2].encode(h.pitch),
        )
    }

    /// Physical motor angles of an arm encoder vector.
    pub fn decode_arm(&self, q_arm: &nalgebra::Vector4<f64>) -> nalgebra::Vector4<f64> {
        nalgebra::Vector4::from_fn(|i, _| self.arm_encoders[i].decode(q_arm[i]))
    }

    /// Arm encoder vector of physical motor angles.
    pub fn encode_arm(&self, motor: &nalgebra::Vector4<f64>) -> nalgebra::Vector4<f64> {
        nalgebra::Vector4::from_fn(|i, _| self.arm_encoders[i].encode(motor[i]))
    }

    /// Link angles of the arm for motor angles `motor`: equal without
    /// elasticity; with it, the motor angle plus a smooth gravity-like
    /// deflection `a tanh(-J_z,i / 0.15 m)` (`J_z,i` = the marker's vertical
    /// lever arm about joint i, up to about 0.29 m), so |deflection| < a and
    /// postures with a long lever arm get close to a.
    pub fn arm_link_angles(&self, motor: &nalgebra::Vector4<f64>) -> nalgebra::Vector4<f64> {
        match self.elasticity {
            None => *motor,
            Some(a) => {
                let j = self.arm.pose(motor, &self.marker_offset, true).jacobian;
                nalgebra::Vector4::from_fn(|i, _| motor[i] + a * (-j[(2, i)] / 0.15).tanh())
            }
        }
    }

    /// True hand marker centre (root frame) at motor angles `motor`.
    pub fn marker_position(&self, motor: &nalgebra::Vector4<f64>) -> Vector3<f64> {
        self.arm
            .marker(&self.arm_link_angles(motor), &self.marker_offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_james_is_valid_and_in_si_units() {
        let b = BodyDescription::james();
        assert_eq!(b.name, "james");
        assert!((b.control_dt - 0.005).abs() < 1e-15);
        assert!((b.arm_limits[0].range.min() - (-95.5f64).to_radians()).abs() < 1e-12);
        assert!((b.head_encoders[0].offset - (-20.0f64).to_radians()).abs() < 1e-12);
        assert_eq!(b.vision_mode, VisionMode::Oracle);
    }
}
