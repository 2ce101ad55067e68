//! # autoreach-robot
//!
//! The body the learning runs on: body description (kinematic chains, joint
//! ranges, stereo cameras), the `Body` trait that a real robot implements,
//! the simulated James-like humanoid, its perturbations, vision and ground
//! truth (Jamone et al. 2012, section 4; `DESIGN.md` sections 2-3).
//!
//! Filled by the robot issue; this crate holds only its documentation so far.
