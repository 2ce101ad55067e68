//! Typed errors of the learners. Every variant names the offending item, the
//! allowed range and the value, so a message reads like
//! "w_gen must be in (0, 1), got 1.5".

use thiserror::Error;

/// Everything that can go wrong when building, updating, querying, saving or
/// loading a learner. A call that returns an error leaves the model unchanged.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LearnError {
    /// A scalar parameter outside its allowed range.
    #[error("{name} must be in {range}, got {value}")]
    OutOfRange {
        /// Parameter name as in [`crate::Params`].
        name: &'static str,
        /// The allowed range, in interval notation.
        range: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A vector parameter or a sample of the wrong length.
    #[error("{name} must have length {expected}, got {got}")]
    Dimension {
        /// Which vector (`x`, `y`, `norm_in`, ...).
        name: &'static str,
        /// Required length.
        expected: usize,
        /// Length received.
        got: usize,
    },
    /// An element of a parameter vector or a sample outside its allowed range
    /// (NaN and infinities included).
    #[error("{name}[{index}] must be {range}, got {value}")]
    ElementOutOfRange {
        /// Which vector.
        name: &'static str,
        /// Index of the offending element.
        index: usize,
        /// The allowed range, in words or interval notation.
        range: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A parameter the method does not use was changed from its default
    /// (it would be silently ignored).
    #[error("{name} is not used by {learner}: leave it at its default {default}, got {value}")]
    UnusedParameter {
        /// Parameter name.
        name: &'static str,
        /// Learner name.
        learner: &'static str,
        /// The default it must keep.
        default: f64,
        /// The value given.
        value: f64,
    },
    /// The method has no such output (for example confidence bounds in RFWR).
    #[error("{learner} does not provide {what}")]
    Unsupported {
        /// Learner name.
        learner: &'static str,
        /// The missing feature.
        what: &'static str,
    },
    /// A saved model that cannot be decoded (truncated, garbage, inconsistent).
    #[error("malformed {format} model: {reason}")]
    Malformed {
        /// `json` or `postcard`.
        format: &'static str,
        /// What was wrong.
        reason: String,
    },
    /// A saved model of another format version.
    #[error("model file has format version {found}, this build reads version {expected}")]
    Version {
        /// Version in the file.
        found: u32,
        /// Version this build writes and reads.
        expected: u32,
    },
    /// A saved model of another learner (an LWPR file loaded as RFWR, say).
    #[error("model file holds a {found} model, expected {expected}")]
    WrongLearner {
        /// Learner named in the file.
        found: String,
        /// Learner asked for.
        expected: &'static str,
    },
    /// A file that could not be read or written.
    #[error("cannot {action} {path}: {reason}")]
    Io {
        /// `read` or `write`.
        action: &'static str,
        /// The path.
        path: String,
        /// The operating system's message.
        reason: String,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, LearnError>;

/// Checks that `v` has length `expected` and only finite elements.
/// A buffer of the wrong length is a dimension error naming it.
pub(crate) fn check_sample_len(name: &'static str, got: usize, expected: usize) -> Result<()> {
    if got == expected {
        Ok(())
    } else {
        Err(LearnError::Dimension {
            name,
            expected,
            got,
        })
    }
}

pub(crate) fn check_sample(name: &'static str, v: &[f64], expected: usize) -> Result<()> {
    if v.len() != expected {
        return Err(LearnError::Dimension {
            name,
            expected,
            got: v.len(),
        });
    }
    if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(LearnError::ElementOutOfRange {
            name,
            index,
            range: "finite",
            value,
        });
    }
    Ok(())
}
