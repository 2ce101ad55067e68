//! # autoreach-runtime
//!
//! The lifelong loop of Jamone et al. 2012 (section 5.4: goal-directed
//! exploration, trial after trial, with no babbling phase) over any robot
//! that implements [`autoreach_robot::Body`]: `Body::sense -> Agent::step ->
//! Body::act`, one control tick at a time, until the agent reports each
//! trial's outcome.
//!
//! - [`lifelong`]: trial sequencing, outcomes, one [`lifelong::TrialRow`]
//!   per trial, the [`lifelong::RunSummary`], `trials.csv` and
//!   `summary.json`, checkpoint and resume.
//! - [`session`]: a run written to a folder as it goes (streamed rows,
//!   small checkpoints, an atomic summary that marks it complete).
//! - [`probes`]: the ballistic and closed-loop probes of the learned
//!   behaviour (Figs. 5 and 7) on any body.
//! - [`schedule`]: perturbations scheduled by trial number, read from TOML.
//! - [`config`]: a run's configuration file (agent + schedule).
//! - [`checkpoint`]: atomic, versioned, self-checking checkpoint files.
//!
//! What only a simulator can give (placing targets, ground truth, ballistic
//! error on a copy, perturbations) comes through the body's
//! [`autoreach_robot::World`], when it has one. Without it the runtime
//! lets the attention system find whatever it is shown, and the
//! ground-truth columns stay empty.

pub mod checkpoint;
pub mod config;
pub mod lifelong;
pub mod probes;
pub mod schedule;
pub mod session;

pub use config::{ConfigError, RunConfig};
pub use lifelong::{
    run, run_resumable, RunCheckpoint, RunError, RunProgress, RunSettings, RunSummary, Targets,
    TrialRow,
};
pub use schedule::{ScheduleError, ScheduledPerturbation};
