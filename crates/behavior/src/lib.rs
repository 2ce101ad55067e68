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
//!   (eqs. 7-10) (5.3);
//! - [`reachable`]: the reachable-space map (5.5);
//! - [`agent`]: the goal-directed exploration state machine (5.4) that owns
//!   all four maps: [`Agent::step`] turns an observation into a command;
//! - [`adapt`]: change-aware forgetting of the forward and inverse maps
//!   (an option, off by default);
//! - [`analytic`]: the nominal kinematic model that replaces the learned
//!   maps in the analytic baseline ([`Agent::analytic`]).

pub mod adapt;
pub mod agent;
pub mod analytic;
pub mod closed_loop;
pub mod config;
mod error;
pub mod gaze;
pub mod open_loop;
pub mod reachable;

pub use agent::{Agent, Phase, TrialOutcome};
pub use config::AgentConfig;
pub use error::{BehaviorError, Result};
