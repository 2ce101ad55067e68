//! The `Body` trait: the hardware interface a lab implements for its robot
//! (docs/design.md, sections 1-2). The simulator [`crate::SimHumanoid`] is one
//! implementation. Everything crossing it is in the robot's *encoder* frame
//! (radians, rad/s) and in pixels relative to each camera's principal point
//! (u right, v down).

use crate::range::Range;
use crate::world::World;
use nalgebra::{Vector2, Vector3, Vector4};
use serde::{Deserialize, Serialize};

/// Detections of one ball in the two images; None where it is not seen.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StereoPoint {
    /// Left image (px from the principal point).
    pub left: Option<Vector2<f64>>,
    /// Right image (px from the principal point).
    pub right: Option<Vector2<f64>>,
}

impl StereoPoint {
    /// The visual state `x = [uL - uR, (uL + uR)/2, (vL + vR)/2]` (paper eq. 2,
    /// matrix form; docs/design.md, section Units and frames) when both images see the point.
    pub fn visual_state(&self) -> Option<Vector3<f64>> {
        let (l, r) = (self.left?, self.right?);
        Some(Vector3::new(
            l.x - r.x,
            0.5 * (l.x + r.x),
            0.5 * (l.y + r.y),
        ))
    }
}

/// One stereo vision frame: what the attention system found.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VisionFrame {
    /// Capture time on the body's clock (s).
    pub time: f64,
    /// Frame counter, increasing by one per frame (to tell new frames apart).
    pub seq: u64,
    /// The hand marker (green ball).
    pub hand: StereoPoint,
    /// The target object (red ball).
    pub target: StereoPoint,
}

/// What the body reports each control tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Body clock (s).
    pub time: f64,
    /// When the encoder readings below were sampled (s, body clock): `time`
    /// when they are current, earlier when they arrive late. A vision
    /// frame's `time` is on the same clock, so a controller can pair a
    /// frame with the encoders at its exposure.
    pub encoder_time: f64,
    /// Arm encoders `q_arm` = [shoulder pitch, roll, yaw, elbow] (rad).
    pub q_arm: Vector4<f64>,
    /// Head encoders `q_head` = [vergence, yaw, pitch] (rad).
    pub q_head: Vector3<f64>,
    /// The latest vision frame delivered, None before the first one. Its
    /// detections may be older than the encoders (sensing latency).
    pub vision: Option<VisionFrame>,
}

/// Joint velocity command (encoder frame, rad/s), held for one control tick.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Command {
    /// Arm joint velocities.
    pub qdot_arm: Vector4<f64>,
    /// Head joint velocities.
    pub qdot_head: Vector3<f64>,
}

/// Static facts about a body the controller needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyInfo {
    /// Body name.
    pub name: String,
    /// Control period (s).
    pub control_dt: f64,
    /// Arm joint names.
    pub arm_names: [String; 4],
    /// Arm ranges (encoder frame, rad).
    pub arm_ranges: [Range; 4],
    /// Arm velocity limits (rad/s).
    pub arm_max_velocity: Vector4<f64>,
    /// Head ranges (encoder frame, rad), [vergence, yaw, pitch].
    pub head_ranges: [Range; 3],
    /// Head velocity limits (rad/s).
    pub head_max_velocity: Vector3<f64>,
    /// Image width and height (px), both cameras.
    pub image_size: (u32, u32),
    /// Per head joint [vergence, yaw, pitch], the sign of the encoder
    /// velocity that reduces the matching component of the visual state
    /// [x0, x1, x2] (eq. 1's diagonal): a nearer target (x0 > 0) needs more
    /// vergence, a target to the right (x1 > 0) the neck turned right, a
    /// target below (x2 > 0) the neck pitched down, each in encoder terms.
    pub gaze_sign: Vector3<f64>,
    /// The a-priori motor synergies (section 5.2; encoder frame, rad).
    pub synergies: Vec<crate::task::Synergy>,
    /// Gaze search way-points, neck [yaw, pitch] (encoder frame, rad),
    /// visited in turn while the object is not seen (section 5.1).
    pub search_points: Vec<nalgebra::Vector2<f64>>,
}

/// A command the body refused; the body then holds still for that tick.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BodyError {
    /// NaN or infinite velocity.
    #[error("command {joint} velocity must be finite, got {value}")]
    NonFiniteCommand {
        /// Joint name.
        joint: String,
        /// The value sent.
        value: f64,
    },
    /// A hardware driver failure (not produced by the simulator).
    #[error("body driver: {0}")]
    Driver(String),
    /// A saved body state that cannot be restored (another body, corrupt
    /// bytes, or a body that cannot restore state at all).
    #[error("body state: {0}")]
    State(String),
}

/// The hardware interface: read encoders and detections, send velocities,
/// one control tick at a time. A driver for a real robot implements these
/// four methods; the experiment loop is `sense -> agent -> act`.
pub trait Body {
    /// Names, ranges, velocity limits, tick and image size.
    fn info(&self) -> BodyInfo;
    /// Current encoders and the latest vision frame.
    fn sense(&self) -> Observation;
    /// Send joint velocities and advance one control tick. Velocities are
    /// clamped to the velocity limits and the motion to the joint ranges.
    /// A non-finite command is refused (the body holds still this tick).
    fn act(&mut self, command: &Command) -> Result<(), BodyError>;
    /// Body clock (s).
    fn time(&self) -> f64;
    /// A failure that must end the run, if one happened (a driver that lost
    /// its robot, a body written in Python that raised): the runtime checks
    /// it after every tick and stops with it. Default: never.
    fn fault(&self) -> Option<String> {
        None
    }
    /// The simulator-only capabilities, if this body has them (a simulator
    /// returns itself; a real robot keeps the default `None`).
    fn world(&self) -> Option<&dyn World> {
        None
    }
    /// Mutable form of [`Body::world`].
    fn world_mut(&mut self) -> Option<&mut dyn World> {
        None
    }
    /// The body's own state for a checkpoint, if it can save one. A real
    /// robot cannot (default `None`): a resumed run continues with the body
    /// as it stands.
    fn save_state(&self) -> Option<Vec<u8>> {
        None
    }
    /// Restore a state written by [`Body::save_state`] of the same kind of
    /// body; the state is unchanged on error.
    fn load_state(&mut self, state: &[u8]) -> Result<(), BodyError> {
        let _ = state;
        Err(BodyError::State(
            "this body cannot restore a saved state".into(),
        ))
    }
}
