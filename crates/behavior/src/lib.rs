//! # autoreach-behavior
//!
//! The paper's reaching behaviour (Jamone et al. 2012, section 5): gaze
//! controller, open-loop controller (motor synergies, alpha(N), inversion of
//! the learned arm-head forward map), closed-loop controller (initialization
//! map and visuo-arm inverse map), goal-directed exploration and the
//! reachable-space map. Depends on `autoreach-learn` and on the traits and
//! types of `autoreach-robot`, never on the simulator.
//!
//! Filled by the behaviour issue; this crate holds only its documentation so far.
