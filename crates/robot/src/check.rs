//! The report of `autoreach robot check`: whether a body description can
//! run the task, with its summary and ground-truth numbers.
//!
//! [`check`] measures a body ([`CheckReport`]: the reachable fractions of
//! its reaching and reachable-space boxes, the reachability of its
//! ballistic probes, its task geometry in encoder degrees, the fixation
//! round-trip and camera triangulation errors); the report prints as text
//! (`Display`) or serializes as the JSON of `robot check --json`, and
//! [`CheckReport::verdict`] says whether the body can run the task.

use std::fmt;

use serde::Serialize;

use crate::body_file::{BodyDescription, JointLimits, VisionMode};
use crate::camera::Camera;
use crate::ground_truth::{self, ReachOptions, Reacher};
use crate::task::TaskGeometry;

/// The check fails when less than this fraction of the reaching box is
/// reachable: then most reaching targets are unreachable, the run's target
/// draw mostly rejects them and a reach experiment measures the task
/// geometry, not the learning (james: 0.997).
pub const MIN_REACHING_FRACTION: f64 = 0.5;

/// The check fails when the fixation round trip (head angles -> point ->
/// head angles) is off by more than this (rad): the gaze would then report
/// a different configuration than the one it fixates (james: about 1e-15).
pub const MAX_ROUNDTRIP_ERROR_RAD: f64 = 1e-6;

/// Grid (vergence, yaw, pitch points) of the reaching box's fraction: 0.5
/// deg in vergence (its span is small), 2 deg in yaw and pitch.
pub const REACHING_GRID: [usize; 3] = [9, 21, 21];

/// Grid of the reachable-space box's fraction: 1 deg in vergence, 2 deg in
/// yaw and pitch.
pub const SPACE_GRID: [usize; 3] = [11, 41, 31];

/// Head configurations per joint of the round-trip and triangulation grids.
const ERROR_GRID: usize = 15;

/// Why a body cannot run the task.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckFailure {
    /// Too little of the reaching box is reachable.
    #[error(
        "body {name}: only {fraction:.3} of the reaching box is reachable (needs >= {MIN_REACHING_FRACTION}); \
         move the box ([task] reaching_box_min_deg/max_deg) to where the arm reaches, or leave [task] out to derive it"
    )]
    ReachingBox {
        /// The body's name.
        name: String,
        /// Its reachable fraction.
        fraction: f64,
    },
    /// The fixation round trip is off (or not a number).
    #[error(
        "body {name}: the fixation round trip is off by {error:.3e} rad (must be <= {MAX_ROUNDTRIP_ERROR_RAD}); \
         check the head geometry and the head ranges"
    )]
    Roundtrip {
        /// The body's name.
        name: String,
        /// The largest round-trip error (rad).
        error: f64,
    },
}

/// One joint's limits in the encoder frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointSummary {
    /// The joint's name.
    pub name: String,
    /// Lower limit (deg).
    pub min_deg: f64,
    /// Upper limit (deg).
    pub max_deg: f64,
    /// Speed limit (deg/s).
    pub max_velocity_deg_s: f64,
}

/// A motor synergy in encoder degrees.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SynergySummary {
    /// Head configuration [vergence, yaw, pitch] (deg).
    pub head_deg: [f64; 3],
    /// Its arm posture (deg).
    pub arm_deg: [f64; 4],
}

/// The body's task geometry ([`TaskGeometry`]) in encoder degrees.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskSummary {
    /// Reaching box, lower corner.
    pub reaching_box_min_deg: [f64; 3],
    /// Reaching box, upper corner.
    pub reaching_box_max_deg: [f64; 3],
    /// Reachable-space box, lower corner.
    pub reachable_space_box_min_deg: [f64; 3],
    /// Reachable-space box, upper corner.
    pub reachable_space_box_max_deg: [f64; 3],
    /// The ballistic probes (Table 1).
    pub ballistic_probes_deg: Vec<[f64; 3]>,
    /// The motor synergies.
    pub synergies: Vec<SynergySummary>,
    /// The gaze search points [yaw, pitch].
    pub search_points_deg: Vec<[f64; 2]>,
}

/// What `robot check` measures of a body. Serialized, it is the JSON of
/// `robot check --json`; the fields only the text shows are not in it.
/// Degrees are rounded to 1e-9 so that 60 prints as 60.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckReport {
    /// The body's name.
    pub name: String,
    /// Arm joints.
    pub arm_joints: Vec<JointSummary>,
    /// Head joints.
    pub head_joints: Vec<JointSummary>,
    /// Reachable fraction of the reaching box ([`REACHING_GRID`]).
    pub reaching_box_reachable_fraction: f64,
    /// Reachable fraction of the reachable-space box ([`SPACE_GRID`]).
    pub reachable_space_box_reachable_fraction: f64,
    /// Whether each ballistic probe's fixation point is reachable.
    pub ballistic_probes_reachable: Vec<bool>,
    /// The inverse kinematics' residual at each (m).
    pub ballistic_probes_residual_m: Vec<f64>,
    /// The task geometry.
    pub task: TaskSummary,
    /// Largest fixation round-trip error over a head grid (rad).
    pub fixation_roundtrip_max_error: f64,
    /// Largest camera triangulation error over a head grid (m).
    pub camera_triangulation_max_error_m: f64,
    /// Reachability tolerance of the fractions and probes (m).
    pub reach_tolerance_m: f64,
    /// See [`REACHING_GRID`].
    pub grid_reaching_box: [usize; 3],
    /// See [`SPACE_GRID`].
    pub grid_reachable_space_box: [usize; 3],
    /// Control rate (Hz).
    #[serde(skip)]
    pub control_hz: f64,
    /// Camera frame rate (Hz).
    #[serde(skip)]
    pub vision_rate_hz: f64,
    /// Rendered or oracle vision.
    #[serde(skip)]
    pub vision_mode: VisionMode,
    /// Pixel noise (px).
    #[serde(skip)]
    pub pixel_noise: f64,
    /// Left and right camera.
    #[serde(skip)]
    pub cameras: [Camera; 2],
    /// Marker offset in the forearm frame (m).
    #[serde(skip)]
    pub marker_offset: [f64; 3],
    /// Marker radius (m).
    #[serde(skip)]
    pub marker_radius: f64,
    /// Largest elastic deflection (rad); `None`: a rigid arm.
    #[serde(skip)]
    pub elasticity: Option<f64>,
}

/// Degrees rounded to 1e-9 so 60 prints as 60, not 59.99999999999999.
fn round9(x: f64) -> f64 {
    (x * 1e9).round() / 1e9
}

fn deg<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| round9(v[i].to_degrees()))
}

fn joints(limits: &[JointLimits]) -> Vec<JointSummary> {
    limits
        .iter()
        .map(|l| JointSummary {
            name: l.name.clone(),
            min_deg: round9(l.range.min().to_degrees()),
            max_deg: round9(l.range.max().to_degrees()),
            max_velocity_deg_s: round9(l.max_velocity.to_degrees()),
        })
        .collect()
}

fn task_summary(t: &TaskGeometry) -> TaskSummary {
    TaskSummary {
        reaching_box_min_deg: deg(t.reaching_box.min.as_slice()),
        reaching_box_max_deg: deg(t.reaching_box.max.as_slice()),
        reachable_space_box_min_deg: deg(t.reachable_space_box.min.as_slice()),
        reachable_space_box_max_deg: deg(t.reachable_space_box.max.as_slice()),
        ballistic_probes_deg: t
            .ballistic_probes
            .iter()
            .map(|q| deg(q.as_slice()))
            .collect(),
        synergies: t
            .synergies
            .iter()
            .map(|s| SynergySummary {
                head_deg: deg(s.q_head.as_slice()),
                arm_deg: deg(s.q_arm.as_slice()),
            })
            .collect(),
        search_points_deg: t.search_points.iter().map(|p| deg(p.as_slice())).collect(),
    }
}

/// Measures `body` (ground truth with the default reach tolerance).
pub fn check(body: &BodyDescription) -> CheckReport {
    let opts = ReachOptions::default();
    let reacher = Reacher::new(body, opts);
    let t = &body.task;
    let (rmin, rmax) = (t.reaching_box.min, t.reaching_box.max);
    let (smin, smax) = (t.reachable_space_box.min, t.reachable_space_box.max);
    let table: Vec<_> = t
        .ballistic_probes
        .iter()
        .map(|q| reacher.reach_head(q))
        .collect();
    CheckReport {
        name: body.name.clone(),
        arm_joints: joints(&body.arm_limits),
        head_joints: joints(&body.head_limits),
        reaching_box_reachable_fraction: reacher.box_fraction(&rmin, &rmax, REACHING_GRID),
        reachable_space_box_reachable_fraction: reacher.box_fraction(&smin, &smax, SPACE_GRID),
        ballistic_probes_reachable: table.iter().map(|r| r.reachable).collect(),
        ballistic_probes_residual_m: table.iter().map(|r| r.residual).collect(),
        task: task_summary(t),
        fixation_roundtrip_max_error: ground_truth::fixation_roundtrip_max_error(body, ERROR_GRID),
        camera_triangulation_max_error_m: ground_truth::camera_triangulation_max_error(
            body, ERROR_GRID,
        ),
        reach_tolerance_m: opts.tolerance,
        grid_reaching_box: REACHING_GRID,
        grid_reachable_space_box: SPACE_GRID,
        control_hz: 1.0 / body.control_dt,
        vision_rate_hz: body.vision_rate_hz,
        vision_mode: body.vision_mode,
        pixel_noise: body.pixel_noise,
        cameras: body.cameras,
        marker_offset: [
            body.marker_offset[0],
            body.marker_offset[1],
            body.marker_offset[2],
        ],
        marker_radius: body.marker_radius,
        elasticity: body.elasticity,
    }
}

impl CheckReport {
    /// Whether the body can run the task: enough of its reaching box is
    /// reachable ([`MIN_REACHING_FRACTION`]) and its gaze reports the
    /// configuration it fixates ([`MAX_ROUNDTRIP_ERROR_RAD`]).
    pub fn verdict(&self) -> Result<(), CheckFailure> {
        let fraction = self.reaching_box_reachable_fraction;
        if fraction < MIN_REACHING_FRACTION {
            return Err(CheckFailure::ReachingBox {
                name: self.name.clone(),
                fraction,
            });
        }
        let error = self.fixation_roundtrip_max_error;
        if error.is_nan() || error > MAX_ROUNDTRIP_ERROR_RAD {
            return Err(CheckFailure::Roundtrip {
                name: self.name.clone(),
                error,
            });
        }
        Ok(())
    }
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "body {}", self.name)?;
        writeln!(
            f,
            "  control {:.0} Hz, vision {:.1} Hz {:?}, pixel noise {} px",
            self.control_hz, self.vision_rate_hz, self.vision_mode, self.pixel_noise
        )?;
        for (eye, c) in ["left", "right"].iter().zip(self.cameras.iter()) {
            writeln!(
                f,
                "  camera {eye}: {}x{} fx {} fy {} cx {} cy {} k1 {} k2 {}",
                c.width, c.height, c.fx, c.fy, c.cx, c.cy, c.k1, c.k2
            )?;
        }
        writeln!(f, "  joints (encoder frame, deg):")?;
        for j in self.arm_joints.iter().chain(self.head_joints.iter()) {
            writeln!(
                f,
                "    {:16} [{:8.2}, {:8.2}]  max {:6.1} deg/s",
                j.name, j.min_deg, j.max_deg, j.max_velocity_deg_s
            )?;
        }
        writeln!(
            f,
            "  marker offset {:?} m, radius {} m",
            self.marker_offset, self.marker_radius
        )?;
        writeln!(
            f,
            "  elasticity: {}",
            self.elasticity
                .map_or("none (rigid arm)".to_string(), |a| format!(
                    "up to {:.2} deg",
                    a.to_degrees()
                ))
        )?;
        writeln!(
            f,
            "reaching box reachable fraction:        {:.4}",
            self.reaching_box_reachable_fraction
        )?;
        writeln!(
            f,
            "reachable-space box reachable fraction: {:.4}",
            self.reachable_space_box_reachable_fraction
        )?;
        let t = &self.task;
        writeln!(
            f,
            "task (encoder deg): reaching box {:?}..{:?}, reachable-space box {:?}..{:?}",
            t.reaching_box_min_deg,
            t.reaching_box_max_deg,
            t.reachable_space_box_min_deg,
            t.reachable_space_box_max_deg
        )?;
        writeln!(f, "  ballistic probes {:?}", t.ballistic_probes_deg)?;
        for s in &t.synergies {
            writeln!(f, "  synergy head {:?} -> arm {:?}", s.head_deg, s.arm_deg)?;
        }
        writeln!(f, "  search points {:?}", t.search_points_deg)?;
        writeln!(
            f,
            "ballistic probes reachable: {:?}",
            self.ballistic_probes_reachable
        )?;
        writeln!(
            f,
            "fixation round-trip max error: {:.3e} rad",
            self.fixation_roundtrip_max_error
        )?;
        writeln!(
            f,
            "camera triangulation max error: {:.3e} m",
            self.camera_triangulation_max_error_m
        )
    }
}
