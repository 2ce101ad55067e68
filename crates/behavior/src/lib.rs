//! # autoreach-behavior
//!
//! The paper's reaching behaviour (Jamone et al. 2012, section 5): gaze
//! controller, open-loop controller (motor synergies, alpha(N), inversion of
//! the learned arm-head forward map), closed-loop controller (initialization
//! map and visuo-arm inverse map), goal-directed exploration and the
//! reachable-space map. Depends on `autoreach-learn` and on the traits and
//! types of `autoreach-robot`, never on the simulator.
//!
//! Modules, one per component of section 5:
//! - [`config`]: [`AgentConfig`], every parameter with the paper's default;
//! - [`gaze`]: eq. 1-2, the fixation test, the search pattern (5.1);
//! - [`open_loop`]: synergies, alpha(N) (eq. 6), the inversion of eqs. 4-5,
//!   minimum-jerk motion (5.2);
//! - [`closed_loop`]: the visuo-arm inverse map and the initialization map
//!   (eqs. 7-10) (5.3), and the redundancy at the joint limits (the forward map's null space);
//! - [`reachable`]: the reachable-space map (5.5);
//! - [`map`]: [`Map`], a learner typed by its dimensions (fixed-size
//!   vectors in and out), the form of all four maps;
//! - [`trial`]: a trial's phases, endings and [`TrialOutcome`];
//! - [`agent`]: the goal-directed exploration state machine (5.4) that owns
//!   all four maps: [`Agent::step`] turns an observation into a command;
//!   the maps and the choice between them and the nominal model live in a
//!   private module (`models`), the one place that tells the two apart;
//! - [`adapt`]: change-aware forgetting of the forward and inverse maps
//!   (an option, off by default);
//! - [`residual`]: a fast global correction of the forward map (an
//!   option, off by default);
//! - [`analytic`]: the nominal kinematic model that replaces the learned
//!   maps in the analytic baseline ([`Agent::analytic`]).

pub mod adapt;
pub mod agent;
pub mod analytic;
pub mod closed_loop;
pub mod config;
mod error;
pub mod gaze;
pub mod map;
mod models;
pub mod open_loop;
pub mod reachable;
pub mod residual;
pub mod trial;

pub use agent::Agent;
pub use config::AgentConfig;
pub use error::{BehaviorError, Result};
pub use map::Map;
pub use trial::{Phase, TrialOutcome};
