//! LWPR, Locally Weighted Projection Regression (Vijayakumar, D'Souza & Schaal
//! 2005, "Incremental online learning in high dimensions", Neural Computation
//! 17). The alternative to RFWR for high input dimensions.
//!
//! Each output dimension has its own set of receptive fields (a sub-model
//! per output, as the LWPR library). A field fits a local linear model by
//! incremental partial least squares (PLS, Vijayakumar et al. 2005, Table 3):
//! projection directions u_r, input reductions p_r and per-projection
//! regressions beta_r, with projections added while each one halves the
//! residual error (add_threshold). Its distance metric D = M^T M follows the
//! penalised leave-one-out gradient of section 3.2 through the shared
//! metric code, with the LWPR library's safety rule (an over-large step
//! halves the rate and skips that element).
//!
//! The update order, the PLS statistics, the add-projection and add-field
//! rules, pruning, the null output and the confidence bound follow the LWPR
//! library (docs/learners.md, section LWPR), except:
//! - `update` returns the prediction made *before* the update (the library
//!   averages the fields' post-update predictions);
//! - the confidence bound's denominator sum_w - SSp is kept >= 1e-10;
//! - with several outputs, a prediction is `None` if any output has none.
//!
//! Speed: every field's per-projection state is one contiguous vector, and
//! each output keeps a packed copy of the fields' centres and metrics (for
//! a full metric, M's upper triangle) in blocks of a few fields, so the
//! activation scan reads memory in order, computes a block's q with its
//! sums in registers, and computes `exp` only where the result can matter;
//! the rows' z_r = (M (x - c))_r it finds are the full metric step's own.
//! The input size is a compile-time constant for n_in <= 4 and 10 (the
//! visuo-arm map's).
//!
//! Layout: `field` (one receptive field and its projections), `output` (the
//! fields of one output and the activation scan), `update` (the update of
//! a sample), `query` (predictions, Jacobian, confidence), `persist` (model
//! files and their checks).

mod field;
#[cfg(test)]
mod file_values;
mod output;
mod persist;
mod query;
#[cfg(test)]
mod reference_trace;
#[cfg(test)]
mod tests;
mod update;

use std::cell::RefCell;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{check_sample, check_sample_len, Result};
use crate::kernel::{activation, gaussian_q_for, weight};
use crate::metric::{tri, Metric, MetricStep, SafetyStyle};
use crate::params::{Kernel, MetricKind, Params, UPDATE_THRESHOLD};
use crate::persist::{check_values, non_negative, unit_interval, Persist};
use crate::regressor::OnlineRegressor;

use field::Field;
use output::{derivatives, q_limit, ScanBufs, SubModel};
use update::{Scratch, TEMPS};

/// BiSquare support in LWPR: w = (1 - q/4)^2 for q < 4 (the library's code;
/// its header comment says q/2, which the code does not do).
const BISQUARE_SUPPORT: f64 = 4.0;
/// Input dimension up to which `jacobian_into_slice` uses stack scratch
/// (no allocation).
const SMALL: usize = 16;
/// Scratch vectors (of n_in each) of `Lwpr::jacobian_core`.
const JACOBIAN_SCRATCH: usize = 8;
/// Squared norm below which a projection direction u_r is left as it was.
const MIN_U_NORM2: f64 = 1e-24;

// Layout of one projection's record in `Field::proj`: these scalars, then
// u_r, p_r, SXresYres_r and SSXres_r (n_in each).
/// beta_r = SSYres_r / SSs2_r.
const BETA: usize = 0;
/// SSs2_r, the sum of w s_r^2.
const SS_S2: usize = 1;
/// SSYres_r, the sum of w s_r res_{r-1}.
const SS_YRES: usize = 2;
/// Leave-one-out trace H_r of the metric gradient.
const H_TR: usize = 3;
/// Leave-one-out trace r_r of the metric gradient.
const R_TR: usize = 4;
/// Discounted sum of weights.
const SUM_W: usize = 5;
/// Discounted sum of w e_cv,r^2.
const SUM_E_CV2: usize = 6;
/// Discounted number of samples.
const N_DATA: usize = 7;
/// Forgetting factor lambda_r, annealed per projection.
const LAMBDA: usize = 8;
/// Number of scalars in a projection record.
const SCALARS: usize = 9;

/// The input dimension as a compile-time constant where one is given
/// (N > 0), so the small loops over inputs unroll; N = 0 means any n.
#[inline(always)]
fn dim<const N: usize>(n: usize) -> usize {
    if N == 0 {
        n
    } else {
        N
    }
}

/// Length of one projection record for `n` inputs.
#[inline]
const fn stride(n: usize) -> usize {
    SCALARS + 4 * n
}

/// Locally Weighted Projection Regression (Vijayakumar, D'Souza & Schaal 2005).
///
/// Each output has its own receptive fields; [`OnlineRegressor::n_receptive_fields`]
/// is their sum. A prediction is `None` when some output has no trustworthy
/// field above the cutoff.
///
/// ```
/// use autoreach_learn::{Lwpr, OnlineRegressor, Params};
/// let mut model = Lwpr::new(Params::lwpr(1, 1)).unwrap();
/// for i in 0..4000 {
///     let x = (i % 200) as f64 / 100.0 - 1.0;
///     model.update(&[x], &[x.sin()]).unwrap();
/// }
/// let y = model.predict(&[0.3]).unwrap().expect("trained region");
/// assert!((y[0] - 0.3_f64.sin()).abs() < 0.02);
/// ```
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(from = "persist::LwprFile")]
pub struct Lwpr {
    params: Params,
    subs: Vec<SubModel>,
    n_updates: u64,
    /// q beyond which an activation cannot matter to the update, and to a
    /// prediction (derived from `params`).
    #[serde(skip)]
    q_skip: (f64, f64),
    #[serde(skip)]
    scratch: Scratch,
}

/// Activations below UPDATE_THRESHOLD, the cutoff, 0.1 w_gen and w_prune
/// cannot matter to any rule of the update; below the cutoff, to a prediction.
fn q_skips(p: &Params) -> (f64, f64) {
    let update = gaussian_q_for(
        p.cutoff
            .min(UPDATE_THRESHOLD)
            .min(0.1 * p.w_gen)
            .min(p.w_prune),
    );
    (update, gaussian_q_for(p.cutoff))
}

impl Lwpr {
    /// A model with no receptive fields, after validating `params`.
    pub fn new(params: Params) -> Result<Self> {
        params.validate_for("lwpr")?;
        let subs = vec![
            SubModel {
                fields: Vec::new(),
                scan: Vec::new(),
                cap: 0,
            };
            params.n_out
        ];
        Ok(Self {
            q_skip: q_skips(&params),
            params,
            subs,
            n_updates: 0,
            scratch: Scratch::default(),
        })
    }

    /// The checked parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Number of receptive fields of each output dimension.
    pub fn n_receptive_fields_per_output(&self) -> Vec<usize> {
        self.subs.iter().map(|s| s.fields.len()).collect()
    }

    /// Number of PLS projections (R) of each receptive field of output `out`
    /// (empty for an output that does not exist).
    pub fn n_projections(&self, out: usize) -> Vec<usize> {
        self.subs
            .get(out)
            .map(|s| s.fields.iter().map(|f| f.n_reg).collect())
            .unwrap_or_default()
    }

    fn full(&self) -> bool {
        self.params.metric == MetricKind::Full
    }

    fn check_x(&self, x: &[f64]) -> Result<()> {
        check_sample("x", x, self.params.n_in)
    }
}

impl OnlineRegressor for Lwpr {
    fn name(&self) -> &'static str {
        "lwpr"
    }

    fn n_in(&self) -> usize {
        self.params.n_in
    }

    fn n_out(&self) -> usize {
        self.params.n_out
    }

    /// Sum over the outputs' receptive-field sets.
    fn n_receptive_fields(&self) -> usize {
        self.subs.iter().map(|s| s.fields.len()).sum()
    }

    fn n_updates(&self) -> u64 {
        self.n_updates
    }

    /// Learns one sample; the returned prediction is the model's before the
    /// update (None if any output had no trustworthy field above the cutoff).
    fn update(&mut self, x: &[f64], y: &[f64]) -> Result<Option<Vec<f64>>> {
        let mut before = vec![0.0; self.params.n_out];
        Ok(self.update_into_slice(x, y, &mut before)?.then_some(before))
    }

    fn update_into_slice(&mut self, x: &[f64], y: &[f64], before: &mut [f64]) -> Result<bool> {
        self.check_x(x)?;
        check_sample("y", y, self.params.n_out)?;
        check_sample_len("before", before.len(), self.params.n_out)?;
        let Self {
            params,
            subs,
            q_skip,
            scratch: s,
            ..
        } = self;
        let n = params.n_in;
        let full = params.metric == MetricKind::Full;
        s.xn.clear();
        s.xn.extend(x.iter().zip(&params.norm_in).map(|(x, s)| x / s));
        s.yn.clear();
        s.yn.extend(y.iter().zip(&params.norm_out).map(|(y, s)| y / s));
        s.z.resize(n, 0.0);
        s.temps.resize(2 * TEMPS * n, 0.0);
        if full {
            s.metric_buf.resize(Metric::full_scratch(n), 0.0);
        }
        let q_skip = q_skip.0;
        let mut all = true;
        for (o, sub) in subs.iter_mut().enumerate() {
            let yo = match n {
                1 if !full => Self::update_output::<1, false>(params, sub, o, s, q_skip),
                2 if !full => Self::update_output::<2, false>(params, sub, o, s, q_skip),
                3 if !full => Self::update_output::<3, false>(params, sub, o, s, q_skip),
                4 if !full => Self::update_output::<4, false>(params, sub, o, s, q_skip),
                // 10: the visuo-arm map's input (7 joints and a 3-D
                // displacement), a constant for the loops too.
                10 if !full => Self::update_output::<10, false>(params, sub, o, s, q_skip),
                1 => Self::update_output::<1, true>(params, sub, o, s, q_skip),
                2 => Self::update_output::<2, true>(params, sub, o, s, q_skip),
                3 => Self::update_output::<3, true>(params, sub, o, s, q_skip),
                4 => Self::update_output::<4, true>(params, sub, o, s, q_skip),
                10 => Self::update_output::<10, true>(params, sub, o, s, q_skip),
                _ => Self::update_output::<0, false>(params, sub, o, s, q_skip),
            };
            // Every output is updated; the prediction before is whole only
            // if each output had one.
            match yo {
                Some(yo) => before[o] = yo * params.norm_out[o],
                None => all = false,
            }
        }
        self.n_updates += 1;
        Ok(all)
    }

    fn predict(&self, x: &[f64]) -> Result<Option<Vec<f64>>> {
        self.check_x(x)?;
        Ok(self.predict_all(x, false).map(|(y, _)| y))
    }

    fn predict_with_jacobian(&self, x: &[f64]) -> Result<Option<(Vec<f64>, DMatrix<f64>)>> {
        self.check_x(x)?;
        let (n, m) = (self.params.n_in, self.params.n_out);
        let mut buf = vec![0.0; JACOBIAN_SCRATCH * n];
        let mut y = vec![0.0; m];
        let mut jac = DMatrix::<f64>::zeros(m, n);
        Ok(self
            .jacobian_core(x, &mut buf, &mut y, jac.as_mut_slice())
            .then_some((y, jac)))
    }

    fn predict_into_slice(&self, x: &[f64], y: &mut [f64]) -> Result<bool> {
        self.check_x(x)?;
        check_sample_len("y", y.len(), self.params.n_out)?;
        // As predict_all, into y (the query buffers are thread-local and
        // reused, so nothing is allocated once they have grown).
        Ok(self.with_query(x, |xn, z, bufs| {
            for ((sub, s), yo) in self.subs.iter().zip(&self.params.norm_out).zip(y) {
                match self.blend_dispatch(sub, xn, z, bufs, false) {
                    Some((v, _)) => *yo = v * s,
                    None => return false,
                }
            }
            true
        }))
    }

    fn jacobian_into_slice(&self, x: &[f64], y: &mut [f64], jac: &mut [f64]) -> Result<bool> {
        self.check_x(x)?;
        let (n, m) = (self.params.n_in, self.params.n_out);
        check_sample_len("y", y.len(), m)?;
        check_sample_len("jacobian", jac.len(), m * n)?;
        let mut stack = [0.0; JACOBIAN_SCRATCH * SMALL];
        let mut heap = Vec::new();
        let buf = if n <= SMALL {
            &mut stack[..JACOBIAN_SCRATCH * n]
        } else {
            heap.resize(JACOBIAN_SCRATCH * n, 0.0);
            &mut heap[..]
        };
        Ok(self.jacobian_core(x, buf, y, jac))
    }

    /// Per-output one-sigma confidence of the library's bound, user units.
    fn predict_with_confidence(&self, x: &[f64]) -> Result<Option<(Vec<f64>, Vec<f64>)>> {
        self.check_x(x)?;
        Ok(self.predict_all(x, true))
    }

    /// The fields' own memory and the activation scan's copy of their
    /// centres and metrics (with room for `cap` fields per output).
    fn rf_bytes(&self) -> usize {
        let fields: usize = self
            .subs
            .iter()
            .flat_map(|s| &s.fields)
            .map(Field::heap_bytes)
            .sum();
        let scans: usize = self.subs.iter().map(|s| 8 * s.scan.len()).sum();
        fields + scans
    }
}
