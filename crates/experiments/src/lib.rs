//! # autoreach-experiments
//!
//! The paper's experiments (Jamone et al. 2012, section 6), probes, metrics,
//! figures and the HTML report, plus the comparisons the paper lacked.
//!
//! - [`run`]: the lifelong run loop behind `autoreach run`.
//! - [`checkpoint`]: atomic, versioned, self-checking checkpoints.

pub mod checkpoint;
pub mod run;
