//! The paper's perturbations (section 6; docs/design.md, section Perturbations), switched on
//! by an experiment at a trial number. Each changes what it names and
//! nothing else.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A link whose length [`Perturbation::LinkLength`] can change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Link {
    /// Shoulder to elbow: |D| of the shoulder-yaw link.
    UpperArm,
    /// Elbow to wrist: |D| of the fixed wrist link.
    Forearm,
}

/// One perturbation of the simulated body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Perturbation {
    /// Hand marker moved by this vector in the forearm frame (m), from its
    /// position in the body file (paper: 6 cm at trial 500). In the iCub
    /// forearm frame the forearm axis is y, pointing from the hand to the
    /// elbow: `(0, -0.06, 0)` moves the marker 6 cm towards the hand. Sets,
    /// not adds: a zero vector restores the marker.
    MarkerShift(Vector3<f64>),
    /// Rotate (x1, x2) of the visual state by this angle (rad, counter-
    /// clockwise) about the x0 axis (paper: 45 deg); 0 removes it. Applied to
    /// the detections, keeping the disparity x0.
    VisualRotation(f64),
    /// Add zero-mean Gaussian encoder offsets (standard deviation `sigma`,
    /// rad) to all 7 joints, drawn from `ChaCha8Rng::seed_from_u64(seed)`
    /// (paper: recalibration from noisy absolute sensors, trials 800 and
    /// 1000). Cumulative; the mechanical joint limits do not move.
    Recalibration {
        /// Seed of the offset draw.
        seed: u64,
        /// Standard deviation of each offset (rad).
        sigma: f64,
    },
    /// Set a link's length (m), keeping its direction.
    LinkLength {
        /// Which link.
        link: Link,
        /// New length (m, > 0).
        length: f64,
    },
    /// Shift the true principal points (px) of the left and right cameras
    /// from the body file's values; the robot keeps measuring from the
    /// nominal ones. Sets, not adds.
    CameraOffset {
        /// Left camera shift (u, v).
        left: Vector2<f64>,
        /// Right camera shift (u, v).
        right: Vector2<f64>,
    },
}

/// A perturbation that cannot be applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("perturbation {field} must be {requirement}, got {value}")]
pub struct PerturbationError {
    /// The parameter.
    pub field: &'static str,
    /// The allowed range.
    pub requirement: &'static str,
    /// The value given.
    pub value: String,
}

impl Perturbation {
    /// The kind's name as schedules write it (`marker_shift`, ...).
    pub fn kind(&self) -> &'static str {
        match self {
            Perturbation::MarkerShift(_) => "marker_shift",
            Perturbation::VisualRotation(_) => "visual_rotation",
            Perturbation::Recalibration { .. } => "recalibration",
            Perturbation::LinkLength { .. } => "link_length",
            Perturbation::CameraOffset { .. } => "camera_offset",
        }
    }

    /// Check the parameters (finite; lengths in (0, 1] m; sigma in [0, 0.2] rad).
    pub fn validate(&self) -> Result<(), PerturbationError> {
        let err = |field, requirement, value: String| {
            Err(PerturbationError {
                field,
                requirement,
                value,
            })
        };
        match *self {
            Perturbation::MarkerShift(v) if !v.iter().all(|x| x.is_finite() && x.abs() <= 1.0) => {
                err(
                    "marker_shift",
                    "finite, each |component| <= 1 m",
                    format!("{v:?}"),
                )
            }
            Perturbation::VisualRotation(a) if !a.is_finite() => {
                err("visual_rotation", "finite", a.to_string())
            }
            Perturbation::Recalibration { sigma, .. }
                if !(sigma.is_finite() && (0.0..=0.2).contains(&sigma)) =>
            {
                err("recalibration.sigma", "in [0, 0.2] rad", sigma.to_string())
            }
            Perturbation::LinkLength { length, .. }
                if !(length.is_finite() && length > 0.0 && length <= 1.0) =>
            {
                err("link_length.length", "in (0, 1] m", length.to_string())
            }
            Perturbation::CameraOffset { left, right }
                if !left
                    .iter()
                    .chain(right.iter())
                    .all(|x| x.is_finite() && x.abs() <= 1000.0) =>
            {
                err(
                    "camera_offset",
                    "finite, |shift| <= 1000 px",
                    format!("{left:?} {right:?}"),
                )
            }
            _ => Ok(()),
        }
    }
}
