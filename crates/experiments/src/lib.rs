//! # autoreach-experiments
//!
//! The paper's experiments (Jamone et al. 2012, section 6), probes, metrics,
//! figures and the HTML report, plus the comparisons the paper lacked.
//!
//! Filled by the reproduce issue; this crate holds only its documentation so far.
