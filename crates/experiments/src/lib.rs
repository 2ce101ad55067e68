//! # autoreach-experiments
//!
//! The paper's experiments (Jamone et al. 2012, section 6), probes, metrics,
//! figures and the HTML report, plus the comparisons the paper lacked. The
//! trial loop itself is the runtime's ([`autoreach_runtime`]); these are the
//! scenarios around it on the simulated body.
//!
//! - [`reaching`]: the lifelong reaching experiment (1200 trials, marker shift, recalibrations),
//!   also run with LWPR (`reaching-lwpr`) and with the nominal model
//!   instead of learned maps (`analytic`).
//! - [`probes`]: ballistic (Fig. 5) and closed-loop (Fig. 7) probes on clones.
//! - [`probes_rotation`]: experiment `rotation` (Fig. 8).
//! - [`probes_init_map`]: experiment `init-map` (Fig. 3).
//! - [`rotation_sweep`]: experiment `rotation-sweep`, visual rotations from
//!   -90 to 90 deg under eq. 1 and under the learned gaze law.
//! - [`reproduce`]: the experiment registry behind `autoreach reproduce`.
//! - [`report`]: the self-contained `report.html`.
//! - [`figures`]: plotters figures with an embedded font (PNG + SVG).
//! - [`job`]: experiments as resumable state machines, checkpointed.
//! - [`reachable_space`]: the reachable-space map experiment (Figs. 9-10).
//! - [`babbling`]: motor babbling against goal-directed learning.
//! - [`setup`]: the body, agent and schedule an experiment runs with.
//! - [`stats`]: means, medians, fractions, ROC AUC, calibration, stream seeds.

pub mod babbling;
pub mod figures;
pub mod job;
pub mod probes;
pub mod probes_init_map;
pub mod probes_rotation;
pub mod reachable_space;
pub mod reaching;
pub mod report;
pub mod reproduce;
pub mod rotation_sweep;
pub mod setup;
pub mod stats;
