//! The integration tests of `autoreach-behavior`, one binary: the agent on
//! the simulated body and the inversion of a perfect forward map.

mod agent;
mod inversion;
