//! Learner parameters: one plain struct for both learners, with the reference
//! defaults of Schaal's `rfwr.m` ([`Params::rfwr`]) and of the LWPR library
//! ([`Params::lwpr`]) (docs/learners.md, section Parameters and defaults). A
//! model validates its parameters once, when it is built, and keeps the
//! checked copy.

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};

/// Receptive-field kernel, a function of the squared Mahalanobis distance
/// q = (x - c)^T D (x - c).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Kernel {
    /// w = exp(-q / 2).
    #[default]
    Gaussian,
    /// Compact support: w = (1 - q / 2)^2 for q < 2 in RFWR (as `rfwr.m`),
    /// w = (1 - q / 4)^2 for q < 4 in LWPR (as the LWPR library's code);
    /// 0 outside.
    BiSquare,
}

/// Shape of the distance metric D = M^T M.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum MetricKind {
    /// Diagonal D: O(n) activation and metric update.
    #[default]
    Diagonal,
    /// Full D with upper-triangular Cholesky factor M: O(n^2).
    Full,
}

/// Parameters of an online locally weighted regressor.
///
/// Build with [`Params::rfwr`] or [`Params::lwpr`] to get the reference
/// defaults, then change fields with struct-update syntax. Fields used by
/// only one learner say so.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Input dimension, >= 1.
    pub n_in: usize,
    /// Output dimension, >= 1.
    pub n_out: usize,
    /// Per-input scale: the learner sees x / norm_in. Default ones; each > 0.
    pub norm_in: Vec<f64>,
    /// Per-output scale: the learner fits y / norm_out. Default ones; each > 0.
    pub norm_out: Vec<f64>,
    /// Kernel. Default Gaussian.
    pub kernel: Kernel,
    /// Diagonal or full distance metric. Default diagonal.
    pub metric: MetricKind,
    /// Diagonal of the initial distance metric D of a new receptive field, in
    /// normalised input units; length n_in, each > 0. Default 25 (both references).
    pub init_d: Vec<f64>,
    /// Initial learning rate of the distance metric, > 0. Default 250 for
    /// RFWR (its test scripts), 50 for LWPR.
    pub init_alpha: f64,
    /// A new receptive field is created when no activation exceeds w_gen;
    /// in (0, 1). Default 0.1.
    pub w_gen: f64,
    /// Two receptive fields both active above w_prune: one is removed (RFWR
    /// the narrower, as `rfwr.m`; LWPR the wider, as the LWPR library's C
    /// code); in (0, 1], 1 disables pruning. Default 0.9 (RFWR), 1.0 (LWPR).
    pub w_prune: f64,
    /// Initial forgetting factor lambda, in (0, 1]. Default 0.999.
    pub init_lambda: f64,
    /// Final forgetting factor, in [init_lambda, 1]. Default 0.9999 (RFWR),
    /// 0.99999 (LWPR).
    pub final_lambda: f64,
    /// Annealing rate: lambda <- tau lambda + (1 - tau) final_lambda per
    /// update of a receptive field; in [0, 1). Default 0.99999 (RFWR), 0.9999 (LWPR).
    pub tau_lambda: f64,
    /// Penalty gamma on large D in the cost (smoothness), >= 0. Default 1e-6.
    pub penalty: f64,
    /// Adapt the distance metric by gradient descent. Default true.
    pub update_d: bool,
    /// Meta learning (IDBD) of the metric learning rate. Default false.
    pub meta: bool,
    /// Meta learning rate, > 0. Default 250.
    pub meta_rate: f64,
    /// RFWR only (LWPR: must stay at the default): initial diagonal of the
    /// recursive-least-squares inverse covariance P, > 0. Default 1e10.
    pub init_p: f64,
    /// LWPR only (RFWR: must stay at the default): initial sum of squared
    /// projections SSs2, > 0. Default 1e-10.
    pub init_s2: f64,
    /// LWPR only (RFWR: must stay at the default): a PLS projection is added
    /// when the residual error falls
    /// below add_threshold times the previous one; in (0, 1]. Default 0.5.
    pub add_threshold: f64,
    /// Activation below which a receptive field is ignored by predictions;
    /// in (0, 1). Default 0.001 (the value every reference test passes).
    pub cutoff: f64,
    /// Upper bound on the number of receptive fields (per output for LWPR),
    /// at least 1. Once reached, RFWR replaces the field updated longest ago
    /// by each new one; LWPR creates no new field. None (default) = unbounded.
    pub max_rfs: Option<usize>,
    /// RFWR only (LWPR, ISSGPR: must stay none): the inputs, by index, that
    /// the local linear models regress on; the others only place the
    /// receptive fields (they enter the distance metric, not the slopes).
    /// Ascending, distinct, each below n_in, at least one. None (default) =
    /// all inputs, the reference's rule.
    ///
    /// For a map whose data tie some inputs to others: the visuo-arm
    /// inverse map learns dq from (q, dx) on movements that converge on the
    /// fixation point, so within a field dx is nearly a function of q, and
    /// a slope on q would take part of what belongs to dx. Regressing on
    /// dx alone leaves q to say where a field applies.
    #[serde(default)]
    pub regress_on: Option<Vec<usize>>,
}

/// Receptive fields are updated only where their activation exceeds this
/// (hard-coded 0.001 in all references).
pub(crate) const UPDATE_THRESHOLD: f64 = 0.001;

impl Params {
    /// Defaults of Schaal's `rfwr.m` (and its test scripts) for `n_in` inputs
    /// and `n_out` outputs.
    pub fn rfwr(n_in: usize, n_out: usize) -> Self {
        Self {
            n_in,
            n_out,
            norm_in: vec![1.0; n_in],
            norm_out: vec![1.0; n_out],
            kernel: Kernel::Gaussian,
            metric: MetricKind::Diagonal,
            init_d: vec![25.0; n_in],
            init_alpha: 250.0,
            w_gen: 0.1,
            w_prune: 0.9,
            init_lambda: 0.999,
            final_lambda: 0.9999,
            tau_lambda: 0.99999,
            penalty: 1e-6,
            update_d: true,
            meta: false,
            meta_rate: 250.0,
            init_p: 1e10,
            init_s2: 1e-10,
            add_threshold: 0.5,
            cutoff: 0.001,
            max_rfs: None,
            regress_on: None,
        }
    }

    /// Defaults of the LWPR library (`lwpr_init_model`) for `n_in` inputs and
    /// `n_out` outputs.
    pub fn lwpr(n_in: usize, n_out: usize) -> Self {
        Self {
            init_alpha: 50.0,
            w_prune: 1.0,
            final_lambda: 0.99999,
            tau_lambda: 0.9999,
            ..Self::rfwr(n_in, n_out)
        }
    }

    /// The fields ISSGPR reads ([`crate::IssgprParams::from_params`]:
    /// `n_in`, `n_out`, `norm_in`, `norm_out`, and `init_d` as its kernel's
    /// length scale); every other field keeps these defaults (RFWR's).
    pub fn issgpr(n_in: usize, n_out: usize) -> Self {
        Self::rfwr(n_in, n_out)
    }

    /// Sets every element of `init_d` to `d` (a spherical initial metric).
    pub fn with_init_d(mut self, d: f64) -> Self {
        self.init_d = vec![d; self.n_in];
        self
    }

    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<()> {
        if self.n_in == 0 {
            return Err(out_of_range("n_in", ">= 1", 0.0));
        }
        if self.n_out == 0 {
            return Err(out_of_range("n_out", ">= 1", 0.0));
        }
        check_positive_vec("norm_in", &self.norm_in, self.n_in)?;
        check_positive_vec("norm_out", &self.norm_out, self.n_out)?;
        check_positive_vec("init_d", &self.init_d, self.n_in)?;
        check("init_alpha", "(0, inf)", self.init_alpha, |v| {
            v > 0.0 && v.is_finite()
        })?;
        check("w_gen", "(0, 1)", self.w_gen, |v| v > 0.0 && v < 1.0)?;
        check("w_prune", "(0, 1]", self.w_prune, |v| v > 0.0 && v <= 1.0)?;
        check("init_lambda", "(0, 1]", self.init_lambda, |v| {
            v > 0.0 && v <= 1.0
        })?;
        if !(self.final_lambda >= self.init_lambda && self.final_lambda <= 1.0) {
            return Err(out_of_range(
                "final_lambda",
                "[init_lambda, 1]",
                self.final_lambda,
            ));
        }
        check("tau_lambda", "[0, 1)", self.tau_lambda, |v| {
            (0.0..1.0).contains(&v)
        })?;
        check("penalty", "[0, inf)", self.penalty, |v| {
            v >= 0.0 && v.is_finite()
        })?;
        check("meta_rate", "(0, inf)", self.meta_rate, |v| {
            v > 0.0 && v.is_finite()
        })?;
        check("init_p", "(0, inf)", self.init_p, |v| {
            v > 0.0 && v.is_finite()
        })?;
        check("init_s2", "(0, inf)", self.init_s2, |v| {
            v > 0.0 && v.is_finite()
        })?;
        check("add_threshold", "(0, 1]", self.add_threshold, |v| {
            v > 0.0 && v <= 1.0
        })?;
        check("cutoff", "(0, 1)", self.cutoff, |v| v > 0.0 && v < 1.0)?;
        if self.max_rfs == Some(0) {
            return Err(out_of_range("max_rfs", ">= 1 or none", 0.0));
        }
        if let Some(r) = &self.regress_on {
            if r.is_empty() {
                return Err(LearnError::Dimension {
                    name: "regress_on",
                    expected: 1,
                    got: 0,
                });
            }
            let bad = (0..r.len()).find(|&k| r[k] >= self.n_in || (k > 0 && r[k] <= r[k - 1]));
            if let Some(index) = bad {
                return Err(LearnError::ElementOutOfRange {
                    name: "regress_on",
                    index,
                    range: "an input index below n_in, above the one before it",
                    value: r[index] as f64,
                });
            }
        }
        Ok(())
    }
}

impl Params {
    /// [`Params::validate`], then the fields `learner` (`rfwr`, `lwpr` or
    /// `issgpr`) does not use: each must keep its default, else it is an
    /// error (not silently ignored). RFWR does not use `init_s2` and
    /// `add_threshold`, LWPR does not use `init_p`, ISSGPR uses only the
    /// dimensions, the scales and `init_d`; only RFWR uses `regress_on`
    /// (flags and enums compare as 0/1, `max_rfs` none as 0, `regress_on` by
    /// its length, none as 0).
    pub fn validate_for(&self, learner: &'static str) -> Result<()> {
        self.validate()?;
        let d = Params::rfwr(self.n_in, self.n_out);
        let flag = |b: bool| f64::from(u8::from(b));
        let rfs = |r: Option<usize>| r.map_or(0.0, |n| n as f64);
        // regress_on compares by its length (none as 0)
        let regress_on = (
            "regress_on",
            self.regress_on.as_ref().map_or(0.0, |r| r.len() as f64),
            0.0,
        );
        let issgpr = [
            ("kernel", flag(self.kernel == Kernel::BiSquare), 0.0),
            ("metric", flag(self.metric == MetricKind::Full), 0.0),
            ("init_alpha", self.init_alpha, d.init_alpha),
            ("w_gen", self.w_gen, d.w_gen),
            ("w_prune", self.w_prune, d.w_prune),
            ("init_lambda", self.init_lambda, d.init_lambda),
            ("final_lambda", self.final_lambda, d.final_lambda),
            ("tau_lambda", self.tau_lambda, d.tau_lambda),
            ("penalty", self.penalty, d.penalty),
            ("update_d", flag(self.update_d), flag(d.update_d)),
            ("meta", flag(self.meta), flag(d.meta)),
            ("meta_rate", self.meta_rate, d.meta_rate),
            ("init_p", self.init_p, d.init_p),
            ("init_s2", self.init_s2, d.init_s2),
            ("add_threshold", self.add_threshold, d.add_threshold),
            ("cutoff", self.cutoff, d.cutoff),
            ("max_rfs", rfs(self.max_rfs), rfs(d.max_rfs)),
            regress_on,
        ];
        let unused: &[(&'static str, f64, f64)] = match learner {
            "rfwr" => &[
                ("init_s2", self.init_s2, d.init_s2),
                ("add_threshold", self.add_threshold, d.add_threshold),
            ],
            "lwpr" => &[("init_p", self.init_p, d.init_p), regress_on],
            "issgpr" => &issgpr,
            _ => &[],
        };
        match unused.iter().find(|(_, v, default)| v != default) {
            Some(&(name, value, default)) => Err(LearnError::UnusedParameter {
                name,
                learner,
                default,
                value,
            }),
            None => Ok(()),
        }
    }
}

fn out_of_range(name: &'static str, range: &'static str, value: f64) -> LearnError {
    LearnError::OutOfRange { name, range, value }
}

fn check(
    name: &'static str,
    range: &'static str,
    value: f64,
    ok: impl Fn(f64) -> bool,
) -> Result<()> {
    if ok(value) {
        Ok(())
    } else {
        Err(out_of_range(name, range, value))
    }
}

fn check_positive_vec(name: &'static str, v: &[f64], expected: usize) -> Result<()> {
    if v.len() != expected {
        return Err(LearnError::Dimension {
            name,
            expected,
            got: v.len(),
        });
    }
    match v
        .iter()
        .enumerate()
        .find(|(_, &x)| !(x > 0.0 && x.is_finite()))
    {
        Some((index, &value)) => Err(LearnError::ElementOutOfRange {
            name,
            index,
            range: "in (0, inf)",
            value,
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        Params::rfwr(3, 2).validate().expect("rfwr defaults");
        Params::lwpr(3, 2).validate().expect("lwpr defaults");
        // Either method's defaults suit the other: the fields differ only
        // in ones both use.
        for p in [Params::rfwr(3, 2), Params::lwpr(3, 2)] {
            p.validate_for("rfwr").expect("for rfwr");
            p.validate_for("lwpr").expect("for lwpr");
        }
    }

    #[test]
    fn a_field_the_method_does_not_use_is_an_error() {
        for (learner, p) in [
            (
                "rfwr",
                Params {
                    init_s2: 1e-3,
                    ..Params::rfwr(2, 1)
                },
            ),
            (
                "rfwr",
                Params {
                    add_threshold: 0.9,
                    ..Params::rfwr(2, 1)
                },
            ),
            (
                "lwpr",
                Params {
                    init_p: 1e4,
                    ..Params::lwpr(2, 1)
                },
            ),
        ] {
            p.validate().expect("in range");
            let e = p.validate_for(learner).expect_err("unused field changed");
            assert!(
                e.to_string().contains(&format!("not used by {learner}")),
                "{e}"
            );
        }
    }

    #[test]
    fn out_of_range_message_names_item_range_and_value() {
        let p = Params {
            w_gen: 1.5,
            ..Params::rfwr(2, 1)
        };
        let e = p.validate().expect_err("w_gen 1.5 is out of range");
        assert_eq!(e.to_string(), "w_gen must be in (0, 1), got 1.5");
        let p = Params {
            norm_in: vec![1.0, f64::NAN],
            ..Params::rfwr(2, 1)
        };
        let e = p.validate().expect_err("NaN norm_in");
        assert_eq!(e.to_string(), "norm_in[1] must be in (0, inf), got NaN");
    }
}
