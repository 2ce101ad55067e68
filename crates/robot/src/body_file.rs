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
//! | `[task]` (optional) | `reaching_box_min_deg/max_deg`, `reachable_space_box_min_deg/max_deg` (head encoder deg), `ballistic_probes_deg` ([vergence, yaw, pitch] list), `search_points_deg` ([yaw, pitch] list), `[[task.synergies]]`: `head_deg`, `arm_deg`; each left out is derived ([`crate::task`]) |
//! | `[sensing]` (optional) | `vision_delay_ms` (exposure to delivery), `vision_jitter_ms` (s.d. of the exposure time), `encoder_delay_ticks` |
//! | `[actuators]` (optional) | `arm_time_constant_ms` (4), `head_time_constant_ms` (3): first-order velocity response; `velocity_noise` (relative s.d.), `velocity_noise_correlation_ms` |
//!
//! An absent `[sensing]` or `[actuators]` section is the ideal world:
//! detections of the current tick, current encoders, velocities followed
//! at once and exactly.
//!
//! Joint ranges and velocities are in the encoder frame. Unknown keys,
//! missing fields and out-of-range values are errors that name the field.
//! Beyond each field's own range, [`workable`] rejects bodies that parse but
//! cannot work (principal point outside the image, a folding distortion,
//! degenerate links, ...).

use crate::camera::Camera;
use crate::head::{EncoderMap, HeadGeometry};
use crate::kinematics::{ArmChain, DhLink};
use crate::range::Range;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

/// The default body `james` (docs/design.md, section The simulated robot), shipped in the crate and, for users to copy, as `bodies/james.toml` at the workspace root (a test keeps the two identical).
pub const JAMES_TOML: &str = include_str!("../bodies/james.toml");

/// The same body in the ideal world (oracle detections, no sensing
/// latency, instant joints), shipped as `bodies/james-ideal.toml` too.
pub const JAMES_IDEAL_TOML: &str = include_str!("../bodies/james-ideal.toml");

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

/// Longest part of a TOML error's message that an error quotes.
const TOML_MESSAGE_MAX: usize = 200;

/// A TOML parse error of `text` as one short line: `line L, column C:
/// message`, without the excerpt of the offending line the parser quotes
/// (a binary or minified file makes that kilobytes long), control
/// characters escaped and the message cut at 200 characters. Shared by
/// every reader of a TOML file (body, agent configuration, schedule).
pub fn toml_error(e: &toml::de::Error, text: &str) -> String {
    let mut out = String::new();
    if let Some(span) = e.span() {
        let before = text.get(..span.start).unwrap_or(text);
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        out.push_str(&format!("line {line}, column {column}: "));
    }
    let message = e.message().trim();
    for (i, c) in message.chars().enumerate() {
        if i == TOML_MESSAGE_MAX {
            out.push_str("...");
            break;
        }
        if c == '\n' {
            out.push_str("; ");
        } else {
            out.extend(c.escape_debug());
        }
    }
    out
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
    task: Option<crate::task::RawTask>,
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

/// How the simulator produces detections (docs/design.md, section Cameras and vision).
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
    /// Control period (s); docs/design.md, section Units and frames.
    pub control_dt: f64,
    /// Arm kinematic chain (docs/design.md, section Arm).
    pub arm: ArmChain,
    /// Arm joint limits in the encoder frame, [pitch, roll, yaw, elbow].
    pub arm_limits: [JointLimits; 4],
    /// Head closed-form geometry (docs/design.md, section Head).
    pub head: HeadGeometry,
    /// Head joint limits in the encoder frame, [vergence, yaw, pitch].
    pub head_limits: [JointLimits; 3],
    /// Arm encoder maps (docs/design.md, section Encodings).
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
    /// Tendon elasticity amplitude (rad), None = rigid (docs/design.md, section Elasticity).
    pub elasticity: Option<f64>,
    /// Vision frame rate (Hz).
    pub vision_rate_hz: f64,
    /// Detection noise standard deviation (px), added in both vision modes.
    pub pixel_noise: f64,
    /// Vision mode.
    pub vision_mode: VisionMode,
    /// Task geometry: target boxes, ballistic probes, synergies, gaze
    /// search (from `[task]`, or derived from the body, [`crate::task`]).
    pub task: crate::task::TaskGeometry,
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

    /// `james` in the ideal world ([`JAMES_IDEAL_TOML`]).
    pub fn james_ideal() -> Self {
        // checked by the test suite like `james`
        #[allow(clippy::expect_used)]
        Self::from_toml(JAMES_IDEAL_TOML).expect("embedded bodies/james-ideal.toml is valid")
    }

    /// Parse and validate a body file.
    pub fn from_toml(text: &str) -> Result<Self, BodyFileError> {
        let raw: RawBody =
            toml::from_str(text).map_err(|e| BodyFileError::Parse(toml_error(&e, text)))?;
        Self::from_raw(raw)
    }

    fn from_raw(raw: RawBody) -> Result<Self, BodyFileError> {
        if raw.name.trim().is_empty() {
            return Err(invalid("name", "non-empty", "\"\""));
        }
        let control_rate = positive("control.rate_hz", raw.control.rate_hz)?;
        let (lo, hi) = CONTROL_RATE_HZ;
        if !(lo..=hi).contains(&control_rate) {
            return Err(invalid(
                "control.rate_hz",
                format!("in [{lo}, {hi}] Hz"),
                control_rate,
            ));
        }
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
        let mut body = Self {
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
            task: crate::task::TaskGeometry::placeholder(),
        };
        workable(&body)?;
        body.task = crate::task::TaskGeometry::resolve(raw.task, &body)?;
        Ok(body)
    }
}

/// Control rates a run can use (Hz). Below 10 Hz one tick at the neck's
/// 100 deg/s moves the head 10 deg, several times the field a fixation
/// settles in, and a 15 Hz camera cannot be sampled; above 2000 Hz (ten
/// times james's 200 Hz) a run costs ten times the ticks for no change in
/// behaviour (and at absurd rates such as 1e9 it never ends).
pub const CONTROL_RATE_HZ: (f64, f64) = (10.0, 2000.0);

/// Smallest usable image (px, width x height): a tenth of james's 320 x 240
/// per side. Smaller, the 2 cm balls (about 15-30 px across at reaching
/// distance with james's lens) cover most of the image and the hand and the
/// target cannot be seen apart.
pub const MIN_IMAGE_PX: (u32, u32) = (32, 24);

/// Largest detection noise (px s.d.). The visual error |x| then has an rms
/// noise of sqrt(3) sigma, 35 px at 20 px: above the agent's default 30 px
/// floor of the abort test and ten times its 3 px success tolerance, so a
/// noisier body cannot tell a reached target from a missed one.
pub const MAX_PIXEL_NOISE_PX: f64 = 20.0;

/// Shortest upper arm (shoulder centre to elbow axis) and forearm (elbow
/// axis to wrist), m: about a fifth of james's 15 / 14 cm. Shorter, the
/// hand moves by less than a marker diameter (4 cm) over a joint's range.
pub const MIN_LINK_M: f64 = 0.03;

/// Largest neck yaw |psi| of the closed-form fixation (deg): beyond it the
/// gaze points backwards and the inverse returns another configuration.
pub const MAX_HEAD_YAW_DEG: f64 = 90.0;

/// Whether a body that parsed can work at all: principal points inside the
/// images, images large enough, head yaw inside the fixation's domain,
/// radial distortion monotonic over the image, bounded pixel noise,
/// non-degenerate arm links, and a bounded control rate. Each error names
/// the field, the allowed range and the value.
pub fn workable(body: &BodyDescription) -> Result<(), BodyFileError> {
    let rate = 1.0 / body.control_dt;
    let (lo, hi) = CONTROL_RATE_HZ;
    // 1e-9: the rate -> period -> rate round trip
    if !(rate >= lo * (1.0 - 1e-9) && rate <= hi * (1.0 + 1e-9)) {
        return Err(invalid(
            "control.rate_hz",
            format!("in [{lo}, {hi}] Hz"),
            rate,
        ));
    }
    for (c, side) in body.cameras.iter().zip(["left", "right"]) {
        let f = format!("cameras.{side}");
        let (w, h) = MIN_IMAGE_PX;
        if c.width < w {
            return Err(invalid(format!("{f}.width"), format!(">= {w} px"), c.width));
        }
        if c.height < h {
            return Err(invalid(
                format!("{f}.height"),
                format!(">= {h} px"),
                c.height,
            ));
        }
        let (wf, hf) = (f64::from(c.width), f64::from(c.height));
        if !(0.0..=wf).contains(&c.cx) {
            return Err(invalid(
                format!("{f}.cx"),
                format!("in [0, {wf}] px (inside the image)"),
                c.cx,
            ));
        }
        if !(0.0..=hf).contains(&c.cy) {
            return Err(invalid(
                format!("{f}.cy"),
                format!("in [0, {hf}] px (inside the image)"),
                c.cy,
            ));
        }
        distortion_monotonic(&f, c)?;
    }
    if body.pixel_noise > MAX_PIXEL_NOISE_PX {
        return Err(invalid(
            "vision.pixel_noise",
            format!("in [0, {MAX_PIXEL_NOISE_PX}] px"),
            body.pixel_noise,
        ));
    }
    let yaw = body.head_physical_ranges()[1];
    let m = MAX_HEAD_YAW_DEG.to_radians();
    // 1e-9 rad: the degree -> radian conversion of a 90 deg bound
    if yaw.min() < -m - 1e-9 || yaw.max() > m + 1e-9 {
        return Err(invalid(
            "head.yaw.min_deg/max_deg",
            format!(
                "a neck yaw (encoder decoded with encoders.head_sign[1] and head_offset_deg[1]) inside [-{MAX_HEAD_YAW_DEG}, {MAX_HEAD_YAW_DEG}] deg, where the closed-form fixation is unique"
            ),
            format!(
                "[{:.3}, {:.3}] deg",
                yaw.min().to_degrees(),
                yaw.max().to_degrees()
            ),
        ));
    }
    links_non_degenerate(body)
}

/// `r (1 + k1 r^2 + k2 r^4)` must increase from the image centre until it
/// reaches the normalised radius of the farthest image corner: otherwise
/// two directions land on one pixel (the model folds back inside the image).
fn distortion_monotonic(field: &str, c: &Camera) -> Result<(), BodyFileError> {
    if c.k1 == 0.0 && c.k2 == 0.0 {
        return Ok(());
    }
    let (wf, hf) = (f64::from(c.width), f64::from(c.height));
    let corner = [(0.0, 0.0), (wf, 0.0), (0.0, hf), (wf, hf)]
        .iter()
        .map(|&(u, v)| ((u - c.cx) / c.fx).hypot((v - c.cy) / c.fy))
        .fold(0.0, f64::max);
    let distorted = |r: f64| r * (1.0 + c.k1 * r * r + c.k2 * r.powi(4));
    let slope = |r: f64| 1.0 + 3.0 * c.k1 * r * r + 5.0 * c.k2 * r.powi(4);
    // steps of 1/2000 of the corner radius, up to 10 corner radii
    let dr = corner / 2000.0;
    for i in 0..=20_000 {
        let r = dr * f64::from(i);
        if distorted(r) >= corner {
            return Ok(());
        }
        if slope(r) <= 0.0 {
            return Err(invalid(
                format!("{field}.k1/k2"),
                format!(
                    "a radial distortion r (1 + k1 r^2 + k2 r^4) increasing up to the image corner's normalised radius {corner:.3}"
                ),
                format!(
                    "k1 = {}, k2 = {}: it turns back at r = {r:.3}, radius {:.3}",
                    c.k1,
                    c.k2,
                    distorted(r)
                ),
            ));
        }
    }
    Err(invalid(
        format!("{field}.k1/k2"),
        format!("a radial distortion reaching the image corner's normalised radius {corner:.3} within 10 times that radius"),
        format!("k1 = {}, k2 = {}", c.k1, c.k2),
    ))
}

/// Upper arm and forearm at least [`MIN_LINK_M`], and a wrist that gets at
/// least that far from the shoulder somewhere in the elbow range.
fn links_non_degenerate(body: &BodyDescription) -> Result<(), BodyFileError> {
    let arm = &body.arm;
    let shoulder = arm.shoulder_centre();
    let mut t = arm.base;
    for link in &arm.links[..3] {
        t *= link.transform(0.0);
    }
    let elbow = t.translation.vector;
    let upper = (elbow - shoulder).norm();
    if upper < MIN_LINK_M {
        return Err(invalid(
            "arm.joints[0..2] (a, d)",
            format!("an upper arm (shoulder centre to elbow axis) >= {MIN_LINK_M} m"),
            format!("{upper:.4} m"),
        ));
    }
    let forearm = (arm
        .forearm_frame(&nalgebra::Vector4::zeros())
        .translation
        .vector
        - elbow)
        .norm();
    if forearm < MIN_LINK_M {
        return Err(invalid(
            "arm.joints[3], arm.wrist (a, d)",
            format!("a forearm (elbow axis to wrist) >= {MIN_LINK_M} m"),
            format!("{forearm:.4} m"),
        ));
    }
    let e = body.arm_physical_ranges()[3];
    let reach = (0..=100)
        .map(|k| {
            let q =
                nalgebra::Vector4::new(0.0, 0.0, 0.0, e.min() + e.span() * f64::from(k) / 100.0);
            (arm.forearm_frame(&q).translation.vector - shoulder).norm()
        })
        .fold(0.0, f64::max);
    if reach < MIN_LINK_M {
        return Err(invalid(
            "arm",
            format!("a shoulder-wrist distance >= {MIN_LINK_M} m somewhere in the elbow range"),
            format!("at most {reach:.4} m"),
        ));
    }
    Ok(())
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
/// kinematics including tendon elasticity (docs/design.md, sections Encodings
/// and Elasticity).
impl BodyDescription {
    /// Mechanical arm ranges (physical motor angles, rad).
    pub fn arm_physical_ranges(&self) -> [Range; 4] {
        std::array::from_fn(|i| {
            let e = self.arm_encoders[i];
            self.arm_limits[i].range.affine(e.sign, -e.sign * e.offset)
        })
    }

    /// Eq. 1's gaze signs in the encoder frame ([`crate::BodyInfo::gaze_sign`]):
    /// in physical angles ([`crate::HeadAngles`]) more vergence reduces the
    /// disparity x0, and the yaw (+ left) and pitch (+ up) reduce x1 (+ right)
    /// and x2 (+ down) when they decrease, whatever the geometry's sizes;
    /// each encoder sign then maps that onto the encoder.
    pub fn gaze_sign(&self) -> Vector3<f64> {
        const PHYSICAL: [f64; 3] = [1.0, -1.0, -1.0];
        Vector3::from_fn(|i, _| PHYSICAL[i] * self.head_encoders[i].sign)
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
        // the realistic world is the default; the ideal one is named
        assert_eq!(b.vision_mode, VisionMode::Render);
        assert!(b.sensing.is_some() && b.actuators.is_some());
        let i = BodyDescription::james_ideal();
        assert_eq!(i.vision_mode, VisionMode::Oracle);
        assert!(i.sensing.is_none() && i.actuators.is_none());
    }

    /// James's file with `from` replaced by `to` (which must occur).
    fn james_with(from: &str, to: &str) -> Result<BodyDescription, BodyFileError> {
        assert!(JAMES_TOML.contains(from), "{from:?} not in james.toml");
        BodyDescription::from_toml(&JAMES_TOML.replacen(from, to, 1))
    }

    fn rejects(from: &str, to: &str, message: &str) {
        let e = james_with(from, to).expect_err(to);
        assert_eq!(e.to_string(), message);
    }

    #[test]
    fn principal_point_outside_the_image_is_rejected() {
        rejects(
            "cx = 160.0",
            "cx = 5000.0",
            "cameras.left.cx must be in [0, 320] px (inside the image), got 5000",
        );
    }

    #[test]
    fn image_too_small_for_the_markers_is_rejected() {
        rejects(
            "height = 240",
            "height = 8",
            "cameras.left.height must be >= 24 px, got 8",
        );
    }

    #[test]
    fn head_yaw_beyond_the_fixation_domain_is_rejected() {
        // encoder 100 deg decodes to psi = -100 deg
        rejects(
            "min_deg = -55.0\nmax_deg = 90.0",
            "min_deg = -55.0\nmax_deg = 100.0",
            "head.yaw.min_deg/max_deg must be a neck yaw (encoder decoded with encoders.head_sign[1] and head_offset_deg[1]) inside [-90, 90] deg, where the closed-form fixation is unique, got [-100.000, 55.000] deg",
        );
    }

    #[test]
    fn distortion_folding_inside_the_image_is_rejected() {
        rejects(
            "cy = 120.0\n",
            "cy = 120.0\nk1 = -2.0\n",
            "cameras.left.k1/k2 must be a radial distortion r (1 + k1 r^2 + k2 r^4) increasing up to the image corner's normalised radius 0.777, got k1 = -2, k2 = 0: it turns back at r = 0.408, radius 0.272",
        );
        // a mild barrel distortion is fine (k1 = -0.38 is not: its radius
        // peaks at 0.62, inside the 0.78 of the image corner)
        james_with("cy = 120.0\n", "cy = 120.0\nk1 = -0.1\n").expect("mild barrel");
    }

    #[test]
    fn excessive_pixel_noise_is_rejected() {
        rejects(
            "pixel_noise = 0.5",
            "pixel_noise = 1e6",
            "vision.pixel_noise must be in [0, 20] px, got 1000000",
        );
    }

    #[test]
    fn zero_length_forearm_is_rejected() {
        rejects(
            "d = -0.1373",
            "d = 0.0",
            "arm.joints[3], arm.wrist (a, d) must be a forearm (elbow axis to wrist) >= 0.03 m, got 0.0150 m",
        );
    }

    #[test]
    fn zero_length_upper_arm_is_rejected() {
        rejects(
            "a = -0.015\nd = -0.15228",
            "a = 0.0\nd = 0.0",
            "arm.joints[0..2] (a, d) must be an upper arm (shoulder centre to elbow axis) >= 0.03 m, got 0.0000 m",
        );
    }

    #[test]
    fn absurd_control_rates_are_rejected() {
        rejects(
            "rate_hz = 200.0",
            "rate_hz = 1e9",
            "control.rate_hz must be in [10, 2000] Hz, got 1000000000",
        );
        rejects(
            "rate_hz = 200.0",
            "rate_hz = 5.0",
            "control.rate_hz must be in [10, 2000] Hz, got 5",
        );
    }

    #[test]
    fn vision_faster_than_control_is_rejected() {
        rejects(
            "rate_hz = 15.0",
            "rate_hz = 300.0",
            "vision.rate_hz must be <= control.rate_hz (200), got 300",
        );
    }

    #[test]
    fn task_values_outside_the_head_ranges_are_rejected() {
        rejects(
            "reaching_box_max_deg = [2.0, 60.0, 20.0]",
            "reaching_box_max_deg = [2.0, 95.0, 20.0]",
            "task.reaching_box_max_deg[1] must be inside the head yaw encoder range [-55, 90] deg, got 95 deg",
        );
        rejects(
            "reaching_box_max_deg = [2.0, 60.0, 20.0]",
            "reaching_box_max_deg = [2.0, 10.0, 20.0]",
            "task.reaching_box_min_deg[1] must be < task.reaching_box_max_deg[1], got min 20 >= max 10",
        );
        rejects(
            "arm_deg = [-53.0, 42.0, 40.0, 84.0]",
            "arm_deg = [-53.0, 42.0, 40.0, 184.0]",
            "task.synergies[0].arm_deg[3] must be inside the elbow encoder range [5.5, 106] deg, got 184 deg",
        );
    }

    #[test]
    fn james_task_is_the_paper_s() {
        let t = BodyDescription::james().task;
        let deg = |v: Vector3<f64>| v.map(|x| (x.to_degrees() * 1e9).round() / 1e9);
        assert_eq!(deg(t.reaching_box.min), Vector3::new(-2.0, 20.0, -20.0));
        assert_eq!(
            deg(t.reachable_space_box.max),
            Vector3::new(5.0, 90.0, 30.0)
        );
        assert_eq!(t.ballistic_probes.len(), 8);
        assert_eq!(t.synergies.len(), 4);
        assert_eq!(t.search_points.len(), 9);
        // eq. 1's signs for the James encoding
        assert_eq!(
            BodyDescription::james().gaze_sign(),
            Vector3::new(1.0, 1.0, -1.0)
        );
    }
}
