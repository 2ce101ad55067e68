//! # autoreach-robot
//!
//! The body the learning runs on (Jamone et al. 2012, section 4;
//! docs/design.md, sections 2-4):
//!
//! - [`body_file`]: the TOML body description and its validation;
//! - [`kinematics`], [`head`], [`camera`]: arm DH chain, closed-form head
//!   fixation geometry and encoders, pinhole cameras;
//! - [`body`]: the [`Body`] trait, the hardware interface a lab implements;
//! - [`sim`]: [`SimHumanoid`], the simulated James-like humanoid;
//! - [`vision`]: oracle projection, rendering and colour segmentation;
//! - [`perturb`]: the paper's perturbations;
//! - [`world`]: [`World`], the simulator-only capabilities (targets,
//!   ground truth, perturbations) the runtime uses when a body has them;
//! - [`task`]: a body's task geometry (target boxes, ballistic probes,
//!   motor synergies, gaze search), from its file or derived from it;
//! - [`ground_truth`]: fixation, reachability, box fractions (tests and
//!   metrics only; the agent never sees them);
//! - [`check`]: the report of `autoreach robot check` (can a body run the
//!   task?) from them.

pub mod body;
pub mod body_file;
pub mod camera;
pub mod check;
pub mod ground_truth;
pub mod head;
pub mod kinematics;
pub mod perturb;
pub mod range;
pub mod sim;
pub mod task;
pub mod vision;
pub mod world;

pub use body::{Body, BodyError, BodyInfo, Command, Observation, StereoPoint, VisionFrame};
pub use body_file::{
    Actuators, BodyDescription, BodyFileError, Sensing, VisionMode, JAMES_IDEAL_TOML, JAMES_TOML,
};
pub use head::{HeadAngles, HeadGeometry};
pub use perturb::{Link, Perturbation, PerturbationError};
pub use range::Range;
pub use sim::SimHumanoid;
pub use task::{HeadBox, Synergy, TaskGeometry};
pub use world::{TargetRegion, World};
