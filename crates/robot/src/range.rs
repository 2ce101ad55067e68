//! Closed joint ranges (like `openrr/k`'s `Range`): checked construction,
//! `clamp` and `contains`.

use serde::{Deserialize, Serialize};

/// Error of [`Range::try_new`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("range must have finite min <= max, got min {min} > max {max} (or non-finite)")]
pub struct RangeError {
    /// The rejected lower bound.
    pub min: f64,
    /// The rejected upper bound.
    pub max: f64,
}

/// A closed interval `[min, max]` of joint values (radians inside the crate).
/// Deserialisation goes through [`Range::try_new`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RangeRepr")]
pub struct Range {
    min: f64,
    max: f64,
}

/// Unchecked serde form of [`Range`].
#[derive(Deserialize)]
struct RangeRepr {
    min: f64,
    max: f64,
}

impl TryFrom<RangeRepr> for Range {
    type Error = RangeError;
    fn try_from(r: RangeRepr) -> Result<Self, RangeError> {
        Range::try_new(r.min, r.max)
    }
}

impl Range {
    /// A range from finite bounds with `min <= max`.
    pub fn try_new(min: f64, max: f64) -> Result<Self, RangeError> {
        if min.is_finite() && max.is_finite() && min <= max {
            Ok(Self { min, max })
        } else {
            Err(RangeError { min, max })
        }
    }

    /// Lower bound.
    pub fn min(&self) -> f64 {
        self.min
    }

    /// Upper bound.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// Midpoint.
    pub fn mid(&self) -> f64 {
        0.5 * (self.min + self.max)
    }

    /// Width `max - min`.
    pub fn span(&self) -> f64 {
        self.max - self.min
    }

    /// `x` limited to the range; NaN maps to the midpoint so a bad value
    /// can never escape the range.
    pub fn clamp(&self, x: f64) -> f64 {
        if x.is_nan() {
            self.mid()
        } else {
            x.clamp(self.min, self.max)
        }
    }

    /// Whether `min <= x <= max`.
    pub fn contains(&self, x: f64) -> bool {
        self.min <= x && x <= self.max
    }

    /// The range mapped through the affine map `x -> sign * x + offset`
    /// (bounds swap when `sign < 0`).
    pub fn affine(&self, sign: f64, offset: f64) -> Self {
        let a = sign * self.min + offset;
        let b = sign * self.max + offset;
        Self {
            min: a.min(b),
            max: a.max(b),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_inverted_and_nan_bounds() {
        assert!(Range::try_new(1.0, 0.0).is_err());
        assert!(Range::try_new(f64::NAN, 0.0).is_err());
        assert!(Range::try_new(0.0, 0.0).is_ok());
    }

    #[test]
    fn clamp_keeps_values_inside_even_for_nan() {
        let r = Range::try_new(-1.0, 2.0).expect("valid");
        assert_eq!(r.clamp(5.0), 2.0);
        assert_eq!(r.clamp(-5.0), -1.0);
        assert!(r.contains(r.clamp(f64::NAN)));
        let flipped = r.affine(-1.0, 0.5);
        let bad: Result<Range, _> = toml::from_str("min = 2.0\nmax = 1.0");
        assert!(bad.is_err(), "deserialising must check min <= max");
        assert_eq!((flipped.min(), flipped.max()), (-1.5, 1.5));
    }
}
