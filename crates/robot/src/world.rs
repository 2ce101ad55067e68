//! [`World`]: what only a simulator (or an instrumented lab) can give the
//! lifelong runtime, beside the [`crate::Body`] interface every robot has:
//! placing targets, ground truth about them, and perturbations on demand.
//!
//! A real robot implements [`crate::Body`] alone; the runtime then lets the
//! attention system find whatever the lab shows it, records no
//! ground-truth columns and measures the ballistic error by real
//! execution only. [`crate::SimHumanoid`] implements both.

use nalgebra::{Vector3, Vector4};

use crate::perturb::{Perturbation, PerturbationError};

/// Which of the body's target regions (head-encoder boxes) to draw from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TargetRegion {
    /// The reaching box: where the reaching experiment puts its targets.
    Reaching,
    /// The larger reachable-space box, reachable or not (paper section 6.3).
    ReachableSpace,
}

/// Simulator-only capabilities the runtime uses when a body offers them
/// (see [`crate::Body::world`]). All head configurations are in the
/// encoder frame (rad), as the robot reports them.
pub trait World {
    /// The box `(min, max)` of head configurations targets are drawn from.
    fn target_region(&self, region: TargetRegion) -> (Vector3<f64>, Vector3<f64>);
    /// Ground truth: the hand can be brought to the point fixated by
    /// `q_head`, for the body as it is now (perturbations included).
    fn reachable(&self, q_head: &Vector3<f64>) -> bool;
    /// Whether a target at the point fixated by `q_head` would be in clear
    /// view of both eyes (fixating it) with the body as it is now: an
    /// experimenter shows the robot an object it can see, not one behind
    /// or touching its hand. Worlds without occlusion answer true.
    fn in_clear_view(&self, q_head: &Vector3<f64>) -> bool {
        let _ = q_head;
        true
    }
    /// Put the target object at the point fixated by `q_head`; false (and
    /// no target) when those angles fixate no point.
    fn place_target(&mut self, q_head: &Vector3<f64>) -> bool;
    /// Ground truth: the visual error |x| (px) the hand would have at arm
    /// posture `q_arm` with the head at `q_head`, evaluated without moving
    /// the body; `None` if the hand would be behind a camera.
    fn visual_error_at(&self, q_head: &Vector3<f64>, q_arm: &Vector4<f64>) -> Option<f64>;
    /// Change the body or the eyes (marker shift, visual rotation, ...).
    fn perturb(&mut self, p: &Perturbation) -> Result<(), PerturbationError>;
}
