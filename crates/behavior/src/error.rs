//! Typed errors of the behaviour crate.

use autoreach_learn::LearnError;

/// Why a configuration, a map or an agent cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BehaviorError {
    /// A configuration value outside its documented range.
    #[error("{name} must be {range}, got {value}")]
    OutOfRange {
        /// Dotted name of the field, e.g. `closed_loop.gain`.
        name: String,
        /// The allowed range, e.g. `in (0, 50]`.
        range: &'static str,
        /// The value given.
        value: f64,
    },
    /// A list of the wrong length.
    #[error("{name} must have {expected} elements, got {got}")]
    Length {
        /// Dotted name of the field.
        name: String,
        /// Required length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The TOML text does not parse or has unknown fields.
    #[error("agent config: {0}")]
    Toml(String),
    /// A learner refused its parameters or a sample (the learner's error
    /// is the cause, printed after this message in a chain of causes).
    #[error("learner of the {map} map")]
    Learner {
        /// Which map (`forward`, `inverse`, `init`, `reachable`).
        map: &'static str,
        /// The learner's error.
        source: LearnError,
    },
    /// The body cannot be controlled by this agent (e.g. an empty joint range).
    #[error("body: {0}")]
    Body(String),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, BehaviorError>;
