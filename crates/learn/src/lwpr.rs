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
//! each output keeps a packed copy of the fields' centres and metrics, so
//! the activation scan over all fields reads memory in order and computes
//! `exp` only where the result can matter.

use std::cell::RefCell;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{check_sample, check_sample_len, Result};
use crate::kernel::{activation, gaussian_q_for, weight};
use crate::metric::{Metric, MetricStep, SafetyStyle};
use crate::params::{Kernel, MetricKind, Params, UPDATE_THRESHOLD};
use crate::persist::{check_values, non_negative, unit_interval, Persist};
use crate::regressor::OnlineRegressor;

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

/// One receptive field of LWPR: centre c, metric D, weighted means, and the
/// incremental PLS state of Vijayakumar et al. (2005), Table 3, for
/// R = n_reg projections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Field {
    /// Centre c, weighted input mean x_0 and weighted input variance, n_in each.
    x: Vec<f64>,
    metric: Metric,
    /// Weighted output mean beta_0.
    beta0: f64,
    n_reg: usize,
    /// n_reg projection records (see the layout constants above).
    proj: Vec<f64>,
    /// Discounted sum of w e^2 (the fitted, not cross-validated, error).
    sum_e2: f64,
    /// Sufficient statistic of the confidence bound.
    ssp: f64,
    trustworthy: bool,
}

impl Field {
    /// A fresh field at `c` with `n_reg` projections along the first input
    /// axes (U = P = the first n_reg columns of I).
    fn new(params: &Params, c: &[f64], metric: Metric, beta0: f64, n_reg: usize) -> Self {
        let n = params.n_in;
        let mut x = Vec::with_capacity(3 * n);
        // The weighted mean starts at 0, as the library's (behind a weight
        // of 1e-10, the first update moves it to that sample).
        x.extend_from_slice(c);
        x.extend(std::iter::repeat_n(0.0, 2 * n));
        let mut f = Self {
            x,
            metric,
            beta0,
            n_reg: 0,
            proj: Vec::with_capacity(n_reg * stride(n)),
            sum_e2: 0.0,
            ssp: 0.0,
            trustworthy: false,
        };
        for _ in 0..n_reg {
            f.push_projection(params, 1e-10);
        }
        f
    }

    #[inline]
    fn c(&self, n: usize) -> &[f64] {
        &self.x[..n]
    }

    #[inline]
    fn rec(&self, r: usize, n: usize) -> &[f64] {
        &self.proj[r * stride(n)..(r + 1) * stride(n)]
    }

    #[inline]
    fn get(&self, r: usize, n: usize, k: usize) -> f64 {
        self.proj[r * stride(n) + k]
    }

    /// Projections used for prediction: the newest one is left out until it
    /// has seen more than 2 n_in samples (the library's safety heuristic).
    #[inline]
    fn n_used(&self, n: usize) -> usize {
        if self.get(self.n_reg - 1, n, N_DATA) <= 2.0 * n as f64 {
            self.n_reg - 1
        } else {
            self.n_reg
        }
    }

    /// Local prediction beta_0 + sum_r beta_r s_r at `xn` (normalised), with
    /// sum_r s_r^2 / SSs2_r for the confidence bound. `z` is scratch of n_in.
    #[inline(always)]
    fn predict<const N: usize>(&self, xn: &[f64], z: &mut [f64]) -> (f64, f64) {
        let n = dim::<N>(xn.len());
        let (xn, z) = (&xn[..n], &mut z[..n]);
        for ((z, x), m) in z.iter_mut().zip(xn).zip(&self.x[n..2 * n]) {
            *z = x - m;
        }
        let used = self.n_used(n);
        let mut y = self.beta0;
        let mut s2 = 0.0;
        for r in 0..used {
            let rec = self.rec(r, n);
            let (u, p) = (
                &rec[SCALARS..SCALARS + n],
                &rec[SCALARS + n..SCALARS + 2 * n],
            );
            let s: f64 = u.iter().zip(z.iter()).map(|(a, b)| a * b).sum();
            y += rec[BETA] * s;
            s2 += s * s / rec[SS_S2];
            if r + 1 < used {
                for (z, p) in z.iter_mut().zip(p) {
                    *z -= s * p;
                }
            }
        }
        (y, s2)
    }

    /// d(local prediction)/d xn by reverse accumulation through the
    /// projections: adj_{R+1} = 0, adj_r = adj_{r+1} + u_r (beta_r - p_r .
    /// adj_{r+1}), gradient = adj_1 (as z_{r+1} = z_r - p_r u_r^T z_r).
    fn gradient(&self, n: usize, adj: &mut [f64]) {
        adj.iter_mut().for_each(|a| *a = 0.0);
        for r in (0..self.n_used(n)).rev() {
            let rec = self.rec(r, n);
            let (u, p) = (
                &rec[SCALARS..SCALARS + n],
                &rec[SCALARS + n..SCALARS + 2 * n],
            );
            let pa: f64 = p.iter().zip(adj.iter()).map(|(a, b)| a * b).sum();
            let k = rec[BETA] - pa;
            for (a, u) in adj.iter_mut().zip(u) {
                *a += k * u;
            }
        }
    }

    /// Appends projection n_reg along input axis n_reg, with U = P = e_r,
    /// SSs2 = init_S2 and the given sum of weights and data count.
    fn push_projection(&mut self, params: &Params, n_data: f64) {
        let (n, r) = (params.n_in, self.n_reg);
        let start = self.proj.len();
        self.proj.resize(start + stride(n), 0.0);
        let rec = &mut self.proj[start..];
        rec[SS_S2] = params.init_s2;
        rec[SUM_W] = 1e-10;
        rec[N_DATA] = n_data;
        rec[LAMBDA] = params.init_lambda;
        rec[SCALARS + r] = 1.0;
        rec[SCALARS + n + r] = 1.0;
        self.n_reg += 1;
    }

    /// Every number of a loaded field (of consistent shape) finite and in
    /// the range the update keeps it in.
    fn check_values(&self, at: &str, n: usize) -> std::result::Result<(), String> {
        check_values(at, "c", "finite", self.c(n), f64::is_finite)?;
        check_values(at, "mean_x", "finite", &self.x[n..2 * n], f64::is_finite)?;
        check_values(
            at,
            "var_x",
            "finite and >= 0",
            &self.x[2 * n..],
            non_negative,
        )?;
        check_values(at, "beta0", "finite", &[self.beta0], f64::is_finite)?;
        check_values(at, "ssp", "finite and >= 0", &[self.ssp], non_negative)?;
        check_values(
            at,
            "sum_e2",
            "finite and >= 0",
            &[self.sum_e2],
            non_negative,
        )?;
        let st = stride(n);
        for r in 0..self.n_reg {
            let rec = &self.proj[r * st..(r + 1) * st];
            let at = format!("{at}, projection {r}");
            check_values(&at, "u, p, statistics", "finite", rec, f64::is_finite)?;
            for (name, k) in [
                ("sum_w", SUM_W),
                ("sum_e_cv2", SUM_E_CV2),
                ("n_data", N_DATA),
            ] {
                check_values(&at, name, "finite and >= 0", &rec[k..=k], non_negative)?;
            }
            check_values(&at, "ss_s2", "in (0, inf)", &rec[SS_S2..=SS_S2], |v| {
                v > 0.0 && v.is_finite()
            })?;
            check_values(
                &at,
                "lambda",
                "in (0, 1]",
                &rec[LAMBDA..=LAMBDA],
                unit_interval,
            )?;
        }
        self.metric.check_values(at)
    }

    fn heap_bytes(&self) -> usize {
        let m = &self.metric;
        let lens = [
            self.x.len(),
            self.proj.len(),
            m.m.len(),
            m.d.len(),
            m.alpha.len(),
            m.b.len(),
            m.h.len(),
        ];
        8 * lens.iter().sum::<usize>() + std::mem::size_of::<Self>()
    }

    /// Length check of a decoded field (the values: `check_values`).
    fn check(&self, n: usize, full: bool) -> bool {
        (1..=n).contains(&self.n_reg)
            && self.x.len() == 3 * n
            && self.proj.len() == self.n_reg * stride(n)
            && self.metric.n == n
            && self.metric.full == full
            && self.metric.is_consistent()
    }
}

/// The receptive fields of one output dimension (the library's
/// `LWPR_SubModel`): each output is learned independently.
///
/// `scan` holds each field's centre and metric (D's diagonal, or the full M)
/// for the activation scan, by component: component j of field k is at
/// j cap + k, so that the scan computes the q of several fields at once
/// (SIMD). It is derived state, rebuilt when a file is read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "SubModelFile")]
struct SubModel {
    fields: Vec<Field>,
    #[serde(skip)]
    scan: Vec<f64>,
    /// Number of fields `scan` has room for.
    #[serde(skip)]
    cap: usize,
}

/// What a sub-model file holds.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SubModelFile {
    fields: Vec<Field>,
}

impl From<SubModelFile> for SubModel {
    fn from(file: SubModelFile) -> Self {
        let mut sub = Self {
            fields: Vec::new(),
            scan: Vec::new(),
            cap: 0,
        };
        // Lengths are checked afterwards (Persist::check); fields of mixed or
        // malformed shapes leave the scan empty here, never a panic.
        let shape = file.fields.first().map(|f| (f.metric.n, f.metric.full));
        let fits = |f: &Field, (n, full): (usize, bool)| {
            f.x.len() >= n
                && f.metric.n == n
                && f.metric.full == full
                && Self::scan_metric(&f.metric).len() == Self::scan_stride(n, full) - n
        };
        match shape {
            Some(shape) if file.fields.iter().all(|f| fits(f, shape)) => {
                for f in file.fields {
                    sub.push(f, shape.0);
                }
            }
            _ => sub.fields = file.fields,
        }
        sub
    }
}

impl SubModel {
    /// Components per field in `scan`.
    #[inline]
    fn scan_stride(n: usize, full: bool) -> usize {
        if full {
            n + n * n
        } else {
            2 * n
        }
    }

    /// The part of the metric the activation needs: diag(D), or M.
    #[inline]
    fn scan_metric(m: &Metric) -> &[f64] {
        if m.full {
            &m.m
        } else {
            &m.d
        }
    }

    /// Component j of every field (a slice of the field count).
    #[inline(always)]
    fn component(&self, j: usize) -> &[f64] {
        &self.scan[j * self.cap..j * self.cap + self.fields.len()]
    }

    /// Refreshes field k's metric in `scan` after its metric changed.
    #[inline]
    fn sync_metric<const N: usize>(&mut self, k: usize, n: usize) {
        let n = dim::<N>(n);
        let m = &self.fields[k].metric;
        let src = if m.full { &m.m[..n * n] } else { &m.d[..n] };
        for (j, v) in src.iter().enumerate() {
            self.scan[(n + j) * self.cap + k] = *v;
        }
    }

    fn push(&mut self, f: Field, n: usize) {
        let (len, comps) = (self.fields.len(), Self::scan_stride(n, f.metric.full));
        if len == self.cap {
            // Double the room, moving each component's run to its new place.
            let cap = (2 * self.cap).max(16);
            let mut scan = vec![0.0; comps * cap];
            for j in 0..comps {
                scan[j * cap..j * cap + len].copy_from_slice(self.component(j));
            }
            self.scan = scan;
            self.cap = cap;
        }
        let values = f.c(n).iter().chain(Self::scan_metric(&f.metric));
        for (j, v) in values.enumerate() {
            self.scan[j * self.cap + len] = *v;
        }
        self.fields.push(f);
    }

    /// Removes field k; the last field takes its place (as the library).
    fn remove(&mut self, k: usize, n: usize, full: bool) {
        let len = self.fields.len();
        for j in 0..Self::scan_stride(n, full) {
            let start = j * self.cap;
            self.scan[start + k] = self.scan[start + len - 1];
        }
        self.fields.swap_remove(k);
    }

    /// Fills `q` with every field's q and the front of `active` with the
    /// indices of those below `q_lim`, in order; returns their number.
    /// Branch-free over all fields, so that only the few active ones take
    /// the unpredictable branches and the `exp`. (`active` keeps the length
    /// of `q`, so that it need not be refilled each time.)
    #[inline(always)]
    fn scan<const N: usize>(
        &self,
        xn: &[f64],
        full: bool,
        q_lim: f64,
        q: &mut Vec<f64>,
        active: &mut Vec<usize>,
    ) -> usize {
        let n = dim::<N>(xn.len());
        let xn = &xn[..n];
        let len = self.fields.len();
        q.resize(len, 0.0);
        active.resize(len, 0);
        // Plain slices: the stores to q cannot then make the compiler reload
        // the `active` vector's pointer and length.
        let (q, act) = (&mut q[..], &mut active[..]);
        if full {
            self.q_full::<N>(xn, q);
        } else {
            self.q_diagonal::<N>(xn, q);
        }
        let mut count = 0;
        for (k, &v) in q.iter().enumerate() {
            act[count] = k;
            count += usize::from(v < q_lim);
        }
        count
    }

    /// q_k = sum_i D_k,ii (x_i - c_k,i)^2 of every field, one input at a time
    /// over all fields (loops the compiler vectorises). Each q_k gets its
    /// terms in the order i = 1..n, as a sum per field would.
    #[inline(always)]
    fn q_diagonal<const N: usize>(&self, xn: &[f64], q: &mut [f64]) {
        let n = xn.len();
        let term = |x: f64, c: f64, d: f64| {
            let v = x - c;
            d * v * v
        };
        for ((q, c), d) in q.iter_mut().zip(self.component(0)).zip(self.component(n)) {
            *q = term(xn[0], *c, *d);
        }
        for i in 1..dim::<N>(n) {
            for ((q, c), d) in q
                .iter_mut()
                .zip(self.component(i))
                .zip(self.component(n + i))
            {
                *q += term(xn[i], *c, *d);
            }
        }
    }

    /// q_k = |M_k (x - c_k)|^2 of every field, M upper triangular.
    #[inline(always)]
    fn q_full<const N: usize>(&self, xn: &[f64], q: &mut [f64]) {
        let n = dim::<N>(xn.len());
        for (k, qk) in q.iter_mut().enumerate() {
            let mut sum = 0.0;
            for r in 0..n {
                let z: f64 = (r..n)
                    .map(|l| self.component(n + r * n + l)[k] * (xn[l] - self.component(l)[k]))
                    .sum();
                sum += z * z;
            }
            *qk = sum;
        }
    }
}

/// The q beyond which the kernel's activation is below the one of `q_skip`
/// (Gaussian) or zero (BiSquare).
#[inline]
fn q_limit(kernel: Kernel, q_skip: f64) -> f64 {
    match kernel {
        Kernel::Gaussian => q_skip,
        Kernel::BiSquare => BISQUARE_SUPPORT,
    }
}

/// dw/dq and d2w/dq2 from w and q, without a second `exp`.
#[inline]
fn derivatives(kernel: Kernel, w: f64, q: f64) -> (f64, f64) {
    match kernel {
        Kernel::Gaussian => (-0.5 * w, 0.25 * w),
        Kernel::BiSquare => {
            let a = activation(kernel, q, BISQUARE_SUPPORT);
            (a.dwdq, a.d2wdq2)
        }
    }
}

/// Reusable buffers of one update, so the hot path does not allocate.
#[derive(Debug, Clone, Default)]
struct Scratch {
    xn: Vec<f64>,
    yn: Vec<f64>,
    /// q of each field of the current output, and the fields that can be active.
    q: Vec<f64>,
    active: Vec<usize>,
    /// The activations of the fields in `active`, and their mean updates'
    /// weights.
    acts: Vec<Act>,
    /// Residual input for `Field::predict`.
    z: Vec<f64>,
    /// The temporaries of one field update (see `split_temps`) for n_in > 4;
    /// smaller inputs keep them on the stack.
    temps: Vec<f64>,
}

/// An active field's activation w, and the weights of its mean update:
/// lw = lambda_0 sum_w_0 and inv = 1 / (lw + w).
#[derive(Debug, Clone, Copy, Default)]
struct Act {
    w: f64,
    lw: f64,
    inv: f64,
}

/// What the second half of a field update (`finish_field`) needs from the
/// first (`start_field`). z_1 and 1 / SSs2_r are here for N > 0 and in the
/// field's temporaries otherwise.
#[derive(Debug, Clone, Copy)]
struct Started<const N: usize> {
    w: f64,
    q: f64,
    /// y - beta_0 after the mean update.
    y0: f64,
    /// The leave-one-out error of the last projection used for prediction.
    e_cv: f64,
    /// lambda of the last projection.
    lam_last: f64,
    /// Projections used for prediction.
    used: usize,
    /// Whether the field has enough data for the error sums and the metric.
    ready: bool,
    z1: [f64; N],
    inv_s2: [f64; N],
}

/// Number of n_in-long temporaries of one field update.
const TEMPS: usize = 5;

/// The temporaries of one field update in `buf` (TEMPS n_in values):
/// - z: the residual input z_r of the projection at hand (old U, P, mean),
///   then the re-projection's residual;
/// - z1: z_1 with the updated mean, kappa (x - x_0);
/// - dx: x - c for the metric gradient;
/// - s_new: s_r re-computed with the new U, P (0 for projections not used);
/// - inv_s2: 1 / SSs2_r after the update.
///
/// With n a constant, the pieces have constant offsets and lengths, so the
/// loops over them need no bounds checks.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn split_temps(
    buf: &mut [f64],
    n: usize,
) -> (&mut [f64], &mut [f64], &mut [f64], &mut [f64], &mut [f64]) {
    let (z, rest) = buf[..TEMPS * n].split_at_mut(n);
    let (z1, rest) = rest.split_at_mut(n);
    let (dx, rest) = rest.split_at_mut(n);
    let (s_new, inv_s2) = rest.split_at_mut(n);
    (z, z1, dx, s_new, inv_s2)
}

/// Buffers of the `&self` queries.
struct Query {
    /// Normalised x, then the residual input z.
    xz: Vec<f64>,
    q: Vec<f64>,
    active: Vec<usize>,
}

thread_local! {
    static QUERY: RefCell<Query> = const {
        RefCell::new(Query {
            xz: Vec::new(),
            q: Vec::new(),
            active: Vec::new(),
        })
    };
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
#[serde(from = "LwprFile")]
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

/// What a model file holds; the rest is derived.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LwprFile {
    params: Params,
    subs: Vec<SubModel>,
    n_updates: u64,
}

impl From<LwprFile> for Lwpr {
    fn from(file: LwprFile) -> Self {
        Self {
            q_skip: q_skips(&file.params),
            params: file.params,
            subs: file.subs,
            n_updates: file.n_updates,
            scratch: Scratch::default(),
        }
    }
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

    /// Runs `body` with the normalised input and the query buffers.
    fn with_query<T>(
        &self,
        x: &[f64],
        body: impl FnOnce(&[f64], &mut [f64], &mut Vec<f64>, &mut Vec<usize>) -> T,
    ) -> T {
        let n = self.params.n_in;
        QUERY.with(|cell| {
            let mut guard = cell.borrow_mut();
            let buf = &mut *guard;
            buf.xz.resize(2 * n, 0.0);
            let (xn, z) = buf.xz.split_at_mut(n);
            for ((o, x), s) in xn.iter_mut().zip(x).zip(&self.params.norm_in) {
                *o = x / s;
            }
            body(xn, z, &mut buf.q, &mut buf.active)
        })
    }

    /// Weighted mean of the trustworthy fields of one output above the
    /// cutoff, normalised units, and the confidence bound when asked for:
    /// conf = sqrt|sum w sigma^2 + sum w y_k^2 - sum w yhat^2| / sum w, with
    /// sigma^2 = sum_e_cv2_R / (sum_w_R - SSp) (1 + w sum s_r^2 / SSs2_r).
    /// None when no field qualifies.
    fn blend<const N: usize>(
        &self,
        sub: &SubModel,
        xn: &[f64],
        z: &mut [f64],
        (q, active): (&mut Vec<f64>, &mut Vec<usize>),
        want_conf: bool,
    ) -> Option<(f64, f64)> {
        let p = &self.params;
        let (n, full) = (dim::<N>(p.n_in), self.full());
        let q_skip = self.q_skip.1;
        let count = sub.scan::<N>(xn, full, q_limit(p.kernel, q_skip), q, active);
        let (mut sw, mut swy, mut swyy, mut swsig) = (0.0, 0.0, 0.0, 0.0);
        for &k in &active[..count] {
            let f = &sub.fields[k];
            let w = weight(p.kernel, q[k], BISQUARE_SUPPORT, q_skip);
            if w > p.cutoff && f.trustworthy {
                let (y, s2) = f.predict::<N>(xn, z);
                sw += w;
                swy += w * y;
                if want_conf {
                    let r = f.n_reg - 1;
                    // Guard the library's denominator, which can reach zero early on.
                    let dof = (f.get(r, n, SUM_W) - f.ssp).max(1e-10);
                    swsig += w * f.get(r, n, SUM_E_CV2) / dof * (1.0 + w * s2);
                    swyy += w * y * y;
                }
            }
        }
        (sw > 0.0).then(|| {
            let y = swy / sw;
            let conf = if want_conf {
                (swsig + swyy - sw * y * y).abs().sqrt() / sw
            } else {
                0.0
            };
            (y, conf)
        })
    }

    /// The prediction and its Jacobian (column-major n_out x n_in) at x
    /// (checked) into y and jac, false for the null output; `buf`:
    /// JACOBIAN_SCRATCH n_in scratch. Per output, d/dx of sum w y_k / sum w
    /// over the trustworthy fields above the cutoff.
    fn jacobian_core(&self, x: &[f64], buf: &mut [f64], y: &mut [f64], jac: &mut [f64]) -> bool {
        let (n, m) = (self.params.n_in, self.params.n_out);
        let p = &self.params;
        buf.fill(0.0);
        let mut parts = buf.chunks_exact_mut(n);
        let mut next = || parts.next().expect("JACOBIAN_SCRATCH parts");
        let (xn, dx, ddx, z) = (next(), next(), next(), next());
        let (g, sum_dw, sum_dw_y, sum_w_g) = (next(), next(), next(), next());
        for ((o, x), s) in xn.iter_mut().zip(x).zip(&p.norm_in) {
            *o = x / s;
        }
        for (o, sub) in self.subs.iter().enumerate() {
            let mut sum_w = 0.0;
            let mut sum_wy = 0.0;
            for v in [&mut *sum_dw, &mut *sum_dw_y, &mut *sum_w_g] {
                v.iter_mut().for_each(|v| *v = 0.0);
            }
            for f in sub.fields.iter().filter(|f| f.trustworthy) {
                for ((d, x), c) in dx.iter_mut().zip(xn.iter()).zip(f.c(n)) {
                    *d = x - c;
                }
                let a = activation(p.kernel, f.metric.q(dx), BISQUARE_SUPPORT);
                if a.w <= p.cutoff {
                    continue;
                }
                let (yk, _) = f.predict::<0>(xn, z);
                f.gradient(n, g);
                // dw/dx = dw/dq 2 D (x - c).
                f.metric.d_times(dx, ddx);
                sum_w += a.w;
                sum_wy += a.w * yk;
                for j in 0..n {
                    let dw = 2.0 * a.dwdq * ddx[j];
                    sum_dw[j] += dw;
                    sum_dw_y[j] += dw * yk;
                    sum_w_g[j] += a.w * g[j];
                }
            }
            if sum_w <= 0.0 {
                return false;
            }
            // d/dx of sum w y_k / sum w, then back to user units; (o, j) of
            // the m x n Jacobian is at j m + o.
            let yhat = sum_wy / sum_w;
            for j in 0..n {
                let jn = (sum_dw_y[j] - yhat * sum_dw[j] + sum_w_g[j]) / sum_w;
                jac[j * m + o] = jn * p.norm_out[o] / p.norm_in[j];
            }
            y[o] = yhat * p.norm_out[o];
        }
        true
    }

    /// Prediction (and confidence) of every output, user units; None if any
    /// output has no qualifying field.
    fn predict_all(&self, x: &[f64], want_conf: bool) -> Option<(Vec<f64>, Vec<f64>)> {
        self.with_query(x, |xn, z, q, active| {
            let m = self.params.n_out;
            let mut y = Vec::with_capacity(m);
            let mut conf = Vec::with_capacity(if want_conf { m } else { 0 });
            for (sub, s) in self.subs.iter().zip(&self.params.norm_out) {
                let (yo, co) = match self.params.n_in {
                    1 => self.blend::<1>(sub, xn, z, (q, active), want_conf),
                    2 => self.blend::<2>(sub, xn, z, (q, active), want_conf),
                    3 => self.blend::<3>(sub, xn, z, (q, active), want_conf),
                    4 => self.blend::<4>(sub, xn, z, (q, active), want_conf),
                    _ => self.blend::<0>(sub, xn, z, (q, active), want_conf),
                }?;
                y.push(yo * s);
                if want_conf {
                    conf.push(co * s);
                }
            }
            Some((y, conf))
        })
    }

    /// The first half of a field's update: the mean and the PLS update
    /// (Vijayakumar et al. 2005, Table 3, in the library's order). Returns
    /// the field's prediction before the update (normalised units) and what
    /// `finish_field` needs. `temps` holds the update's temporaries
    /// (`split_temps`).
    ///
    /// Speed: one pass over the projections does the prediction before the
    /// update and the PLS update, as projection r needs only the residual
    /// z_r of the old U, P, which the pass carries along. The loops run over
    /// slices of length n and over r < n_reg <= n, so with n a constant
    /// (N > 0) they unroll and need (almost) no bounds checks.
    #[inline(always)]
    fn start_field<const N: usize, const R: usize>(
        params: &Params,
        f: &mut Field,
        xn: &[f64],
        temps: &mut [f64],
        y: f64,
        a: Act,
        q: f64,
    ) -> (f64, Started<N>) {
        let n = dim::<N>(params.n_in);
        let st = stride(n);
        // n_reg <= n always; the min tells the compiler so. R > 0: the
        // caller has checked that n_reg = R.
        debug_assert!(R == 0 || f.n_reg == R);
        let r_n = dim::<R>(f.n_reg.min(n));
        let xn = &xn[..n];
        let (z, z1_temp, _, _, inv_s2_temp) = split_temps(temps, n);
        let (mut z1_own, mut inv_s2_own) = ([0.0; N], [0.0; N]);
        let z1 = if N > 0 { &mut z1_own[..] } else { z1_temp };
        let inv_s2 = if N > 0 {
            &mut inv_s2_own[..]
        } else {
            inv_s2_temp
        };
        let proj = &mut f.proj[..r_n * st];
        // Projections used for prediction (as Field::n_used); n_data changes
        // only at the end, so the re-projection uses as many.
        let used = r_n - usize::from(proj[(r_n - 1) * st + N_DATA] <= 2.0 * n as f64);
        // 1. Weighted means with lambda_0 and sum_w_0 (lw and inv from the
        // caller). With the updated mean the residuals are the old ones times
        // kappa = lw / (lw + w), as x - x_0' = kappa (x - x_0), so the PLS
        // update reuses them.
        let Act { w, lw, inv } = a;
        let kappa = lw * inv;
        {
            let (mean, var) = f.x[n..3 * n].split_at_mut(n);
            for i in 0..n {
                let xi = xn[i];
                z[i] = xi - mean[i];
                z1[i] = kappa * z[i];
                mean[i] = (lw * mean[i] + w * xi) * inv;
                let d = xi - mean[i];
                var[i] = (lw * var[i] + w * d * d) * inv;
            }
        }
        // The field's prediction before the update, as Field::predict, from
        // the old beta_0 and beta_r.
        let mut y_before = f.beta0;
        f.beta0 = (lw * f.beta0 + w * y) * inv;
        let y0 = y - f.beta0;
        // The sums of w e_cv,r^2 and of w e^2 are updated once the field has
        // enough data (the LWPR library's test on projection 1).
        let ready = proj[N_DATA] * (1.0 - proj[LAMBDA]) > 0.1;
        // 2. Per projection: s_r = u_r . z_r and z_{r+1} = z_r - s_r p_r
        // with the old u_r, p_r (before the update: z_1 = x - x_0); the
        // target res_{r-1} and e_cv,r with the old beta_r; then the PLS
        // statistics, and u_r, beta_r, p_r from them.
        let mut res = y0;
        let mut lev = 0.0;
        let mut e_cv = 0.0;
        // The leave-one-out error of the metric update is that of the last
        // projection used for prediction (as the library).
        let cv_at = used.max(1) - 1;
        for r in 0..r_n {
            let rec = &mut proj[r * st..(r + 1) * st];
            let (sc, mats) = rec.split_at_mut(SCALARS);
            let (u, mats) = mats.split_at_mut(n);
            let (p, mats) = mats.split_at_mut(n);
            let (sxy, ssx) = mats.split_at_mut(n);
            let s_old: f64 = u.iter().zip(z.iter()).map(|(a, b)| a * b).sum();
            if r < used {
                y_before += sc[BETA] * s_old;
            }
            let sr = kappa * s_old;
            let yt = res;
            res -= sc[BETA] * sr;
            if r == cv_at {
                e_cv = res;
            }
            let lam = sc[LAMBDA];
            let slow = 0.9 + 0.1 * lam;
            sc[SUM_W] = lam * sc[SUM_W] + w;
            let mut norm2 = 0.0;
            for (a, z) in sxy.iter_mut().zip(z.iter()) {
                *a = slow * *a + w * yt * (kappa * z);
                norm2 += *a * *a;
            }
            if norm2 > MIN_U_NORM2 {
                let k = 1.0 / norm2.sqrt();
                for (u, a) in u.iter_mut().zip(sxy.iter()) {
                    *u = a * k;
                }
            }
            sc[SS_S2] = lam * sc[SS_S2] + w * sr * sr;
            sc[SS_YRES] = lam * sc[SS_YRES] + w * yt * sr;
            let k = 1.0 / sc[SS_S2];
            inv_s2[r] = k;
            sc[BETA] = sc[SS_YRES] * k;
            let next = r + 1 < r_n;
            for ((a, p), z) in ssx.iter_mut().zip(p.iter_mut()).zip(z.iter_mut()) {
                *a = lam * *a + w * sr * (kappa * *z);
                if next {
                    // z_{r+1} from the old p_r, before it is replaced.
                    *z -= s_old * *p;
                }
                *p = *a * k;
            }
            lev += sr * sr * k;
            if ready {
                sc[SUM_E_CV2] = lam * sc[SUM_E_CV2] + w * res * res;
            }
        }
        let lam_last = proj[(r_n - 1) * st + LAMBDA];
        f.ssp = lam_last * f.ssp + w * w * lev;
        let started = Started {
            w,
            q,
            y0,
            e_cv,
            lam_last,
            used,
            ready,
            z1: z1_own,
            inv_s2: inv_s2_own,
        };
        (y_before, started)
    }

    /// The second half of a field's update (after `start_field`): the
    /// re-projection, the metric, the add-projection check, and the data
    /// counts and forgetting factors. `temps`: the ones `start_field` had,
    /// for N = 0.
    #[inline(always)]
    fn finish_field<const N: usize, const R: usize, const F: bool>(
        params: &Params,
        f: &mut Field,
        xn: &[f64],
        temps: &mut [f64],
        started: &Started<N>,
    ) {
        let n = dim::<N>(params.n_in);
        let st = stride(n);
        let r_n = dim::<R>(f.n_reg.min(n));
        let xn = &xn[..n];
        let (z, z1_temp, _, s_new, _) = split_temps(temps, n);
        let z1 = if N > 0 { &started.z1[..] } else { z1_temp };
        let Started {
            w,
            y0,
            lam_last,
            used,
            ready,
            ..
        } = *started;
        let proj = &mut f.proj[..r_n * st];
        // Re-projection with the new U, P: the fitted error e. Projections
        // left out have s_new = 0.
        z.copy_from_slice(z1);
        s_new.fill(0.0);
        let mut yp = 0.0;
        for r in 0..used {
            let rec = &proj[r * st..(r + 1) * st];
            let (u, p) = (
                &rec[SCALARS..SCALARS + n],
                &rec[SCALARS + n..SCALARS + 2 * n],
            );
            let sr: f64 = u.iter().zip(z.iter()).map(|(a, b)| a * b).sum();
            if r + 1 < used {
                for (z, p) in z.iter_mut().zip(p) {
                    *z -= sr * p;
                }
            }
            s_new[r] = sr;
            yp += rec[BETA] * sr;
        }
        let e = y0 - yp;
        if ready {
            f.sum_e2 = lam_last * f.sum_e2 + w * e * e;
        }
        if proj[N_DATA] > 2.0 * n as f64 {
            f.trustworthy = true;
        }
        // 4. Distance metric, once the field has enough data for a gradient.
        if params.update_d && ready {
            Self::update_metric::<N, R, F>(params, f, xn, temps, started, e);
        }
        // 5. Add a projection?
        if r_n < n && r_n >= 2 {
            let mse = |r: usize| f.get(r, n, SUM_E_CV2) / f.get(r, n, SUM_W) + 1e-10;
            let last = r_n - 1;
            let nd_last = f.get(last, n, N_DATA);
            if mse(last) < params.add_threshold * mse(last - 1)
                && nd_last > 0.99 * f.proj[N_DATA]
                && nd_last * (1.0 - f.get(last, n, LAMBDA)) > 0.5
            {
                f.push_projection(params, 0.0);
                f.ssp = 0.0;
            }
        }
        // 6. Data counts and annealed forgetting factors, of the new
        // projection too. (With R = n, there is none.)
        let tau = params.tau_lambda;
        let lf = params.final_lambda * (1.0 - tau);
        let r_n = if R > 0 { R } else { f.n_reg.min(n) };
        let proj = &mut f.proj[..r_n * st];
        for r in 0..r_n {
            let sc = &mut proj[r * st..r * st + SCALARS];
            sc[N_DATA] = sc[LAMBDA] * sc[N_DATA] + 1.0;
            sc[LAMBDA] = tau * sc[LAMBDA] + lf;
        }
    }

    /// Gradient step on the penalised leave-one-out cost of one field
    /// (Vijayakumar et al. 2005, eqs. 12-14, in the projection form of the
    /// library): dJ1/dw = (-E/W + e_cv^2 - sum_r (2 Pse_r H_r + 2 Ps_r^2 r_r))
    /// / W with Ps_r = s_r / SSs2_r, Pse_r = Ps_r e, and the transient
    /// multiplier (sum_e2 / E)^4 clipped to 1. Projections with too little
    /// data (n_data_r (1 - lambda_1) <= 0.1, the library's test) are left out. e is the fitted
    /// error, `started.e_cv` the leave-one-out error of the last projection used for prediction.
    #[inline(always)]
    fn update_metric<const N: usize, const R: usize, const F: bool>(
        params: &Params,
        f: &mut Field,
        xn: &[f64],
        temps: &mut [f64],
        started: &Started<N>,
        e: f64,
    ) {
        let n = dim::<N>(params.n_in);
        let st = stride(n);
        let r_n = dim::<R>(f.n_reg.min(n));
        let Started { w, q, e_cv, .. } = *started;
        let (_, _, dx_temp, s_new, inv_s2_temp) = split_temps(temps, n);
        let inv_s2 = if N > 0 {
            &started.inv_s2[..]
        } else {
            inv_s2_temp
        };
        // dx in an array of its own for N > 0: the general metric step is
        // not inlined, so what it is given lives in memory, and the other
        // temporaries stay in registers only if they do not share that.
        let mut dx_own = [0.0; N];
        let dx = if N > 0 { &mut dx_own[..] } else { dx_temp };
        let proj = &mut f.proj[..r_n * st];
        let e_cv2 = e_cv * e_cv;
        let sum_w = proj[SUM_W];
        // E: the last projection's error sum once it is trusted (n_data >
        // 2 n_in, as for prediction), else the one before (as the library).
        let trusted = r_n == 1 || proj[(r_n - 1) * st + N_DATA] > 2.0 * n as f64;
        let big_e = proj[(r_n - 1 - usize::from(!trusted)) * st + SUM_E_CV2];
        let transient = ((f.sum_e2 / (big_e + 1e-10)).powi(4)).min(1.0);
        // A projection's derivatives count once it has enough data, judged
        // with projection 1's forgetting factor (as the library).
        let one_m_lam0 = 1.0 - proj[LAMBDA];
        let mut lev = 0.0;
        let mut trace_terms = 0.0;
        let mut s_pse = 0.0;
        for r in 0..r_n {
            let sc = &proj[r * st..r * st + SCALARS];
            if sc[N_DATA] * one_m_lam0 > 0.1 {
                let ps = s_new[r] * inv_s2[r];
                lev += s_new[r] * ps;
                s_pse += s_new[r] * (e * ps);
                trace_terms += 2.0 * ps * (e * sc[H_TR] + ps * sc[R_TR]);
            }
        }
        let h = w * lev;
        let inv_w = 1.0 / sum_w;
        let dj1dw = (-big_e * inv_w + e_cv2 - trace_terms) * inv_w;
        // d2J1/dw2 for meta learning (the library's): (2 (e^2 h / w -
        // e_cv^2 / W) + E / W^2 + sum_r 4 (Pse_r / W + Ps_r sum_k s_k Pse_k)
        // H_r) / W, with the H_r before this update.
        let d2j1dw2 = if params.meta {
            let mut dd = 2.0 * (e * e * h / w - e_cv2 / sum_w) + big_e / (sum_w * sum_w);
            for r in 0..r_n {
                let sc = &proj[r * st..r * st + SCALARS];
                if sc[N_DATA] * one_m_lam0 > 0.1 {
                    let ps = s_new[r] * inv_s2[r];
                    dd += 4.0 * (e * ps / sum_w + ps * s_pse) * sc[H_TR];
                }
            }
            dd / sum_w
        } else {
            0.0
        };
        let (dwdq, d2wdq2) = derivatives(params.kernel, w, q);
        let c = &f.x[..n];
        for i in 0..n {
            dx[i] = xn[i] - c[i];
        }
        let step = MetricStep {
            dwdq,
            d2wdq2,
            dj1dw,
            d2j1dw2,
            w_over_sum_w: w * inv_w,
            penalty: params.penalty / n as f64,
            transient,
            meta: params.meta.then_some(params.meta_rate),
            safety: SafetyStyle::HalveAndSkip,
        };
        if N > 0 && F {
            f.metric.step_full::<N>(dx, &step);
        } else {
            f.metric.step(dx, &step);
        }
        // Leave-one-out traces after the step, which used the old ones.
        let inv_1mh = transient / (1.0 - h);
        let hk = w * e_cv * inv_1mh;
        let rk = w * w * e_cv2 * inv_1mh;
        for r in 0..r_n {
            let sc = &mut proj[r * st..r * st + SCALARS];
            if sc[N_DATA] * one_m_lam0 > 0.1 {
                let s = s_new[r];
                sc[H_TR] = sc[LAMBDA] * sc[H_TR] + hk * s;
                sc[R_TR] = sc[LAMBDA] * sc[R_TR] + rk * s * s;
            }
        }
    }

    /// `finish_field` of field k, then its metric's copy in the scan.
    /// `temps`: the ones its `start_field` had, for N = 0.
    #[inline(always)]
    fn finish_pending<const N: usize, const F: bool>(
        params: &Params,
        sub: &mut SubModel,
        xn: &[f64],
        temps: &mut [f64],
        k: usize,
        started: &Started<N>,
    ) {
        let mut stack = [[0.0; N]; TEMPS];
        let temps = if N > 0 {
            stack.as_flattened_mut()
        } else {
            temps
        };
        let f = &mut sub.fields[k];
        // n_reg is as start_field saw it: it changes only at the end.
        if N > 0 && f.n_reg == N {
            Self::finish_field::<N, N, F>(params, f, xn, temps, started);
        } else {
            Self::finish_field::<N, 0, F>(params, f, xn, temps, started);
        }
        if params.update_d {
            sub.sync_metric::<N>(k, params.n_in);
        }
    }

    /// Updates the fields of output `o` with (s.xn, y); returns the
    /// prediction before the update (normalised units), or None.
    ///
    /// F: the metric is full (used for N > 0 only). The full metric's step
    /// is inlined in the F paths alone, as in the others its code would cost
    /// the diagonal step registers (cross2d_c +250 instructions per update).
    fn update_output<const N: usize, const F: bool>(
        params: &Params,
        sub: &mut SubModel,
        o: usize,
        s: &mut Scratch,
        q_skip: f64,
    ) -> Option<f64> {
        let full = F || params.metric == MetricKind::Full;
        let n = dim::<N>(params.n_in);
        let y = s.yn[o];
        let count = sub.scan::<N>(
            &s.xn,
            full,
            q_limit(params.kernel, q_skip),
            &mut s.q,
            &mut s.active,
        );
        // Activations from the scan before any update, and each field's
        // 1 / (lw + w), all first: the exp calls, the divisions and the first
        // reads of each field's memory are independent, so they overlap
        // instead of each one delaying the start of its field's update.
        if s.acts.len() < count {
            s.acts.resize(count, Act::default());
        }
        for (a, &k) in s.acts.iter_mut().zip(&s.active[..count]) {
            let w = weight(params.kernel, s.q[k], BISQUARE_SUPPORT, q_skip);
            let proj = &sub.fields[k].proj;
            let lw = proj[LAMBDA] * proj[SUM_W];
            *a = Act {
                w,
                lw,
                inv: 1.0 / (lw + w),
            };
        }
        let mut best = (0.0_f64, usize::MAX);
        let mut second = (0.0_f64, usize::MAX);
        // The prediction before the update; the update of every field active
        // above the threshold. Two fields are in flight: the second half of
        // one's update runs after the first half of the next one's, so that
        // their chains of dependent divisions and square roots overlap. (The
        // fields are independent, and each one's operations keep their
        // order.) For N = 0 the two use the two halves of `s.temps`.
        let tn = TEMPS * n;
        let mut pending: Option<(usize, usize, Started<N>)> = None;
        let mut slot = 0;
        let (mut sw, mut swy) = (0.0, 0.0);
        for (&k, &a) in s.active[..count].iter().zip(&s.acts[..count]) {
            let (q, w) = (s.q[k], a.w);
            if w > second.0 {
                if w > best.0 {
                    second = best;
                    best = (w, k);
                } else {
                    second = (w, k);
                }
            }
            let counts = w > params.cutoff && sub.fields[k].trustworthy;
            let yk = if w > UPDATE_THRESHOLD {
                // For n_in <= 4 the temporaries are a local array, which the
                // compiler keeps in registers: no stores and reloads (a store
                // of two halves then a load of the whole cannot be forwarded
                // and stalls).
                let mut stack = [[0.0; N]; TEMPS];
                let (first, second) = s.temps[..2 * tn].split_at_mut(tn);
                let (mine, theirs) = if slot == 0 {
                    (first, second)
                } else {
                    (second, first)
                };
                let temps = if N > 0 {
                    stack.as_flattened_mut()
                } else {
                    mine
                };
                let f = &mut sub.fields[k];
                // Fields with all n projections (for n_in = 2, every field)
                // take a path where their number is a constant too.
                let (yk, started) = if N > 0 && f.n_reg == N {
                    Self::start_field::<N, N>(params, f, &s.xn, temps, y, a, q)
                } else {
                    Self::start_field::<N, 0>(params, f, &s.xn, temps, y, a, q)
                };
                if let Some((kp, _, sp)) = pending.take() {
                    Self::finish_pending::<N, F>(params, sub, &s.xn, theirs, kp, &sp);
                }
                pending = Some((k, slot, started));
                slot ^= 1;
                yk
            } else if counts {
                sub.fields[k].predict::<N>(&s.xn, &mut s.z).0
            } else {
                0.0
            };
            if counts {
                sw += w;
                swy += w * yk;
            }
        }
        if let Some((kp, sp_slot, sp)) = pending {
            let temps = &mut s.temps[sp_slot * tn..(sp_slot + 1) * tn];
            Self::finish_pending::<N, F>(params, sub, &s.xn, temps, kp, &sp);
        }
        let before = (sw > 0.0).then(|| swy / sw);
        let w_max = best.0;
        if w_max <= params.w_gen {
            // The new field gets no update from the sample that created it.
            if params.max_rfs.is_none_or(|cap| sub.fields.len() < cap) {
                let template = (w_max > 0.1 * params.w_gen)
                    .then(|| &sub.fields[best.1])
                    .filter(|f| f.trustworthy);
                let field = match template {
                    Some(t) => {
                        let mut metric = t.metric.clone();
                        // Rates copied, IDBD memory restarted (as the library).
                        for (b, a) in metric.b.iter_mut().zip(&metric.alpha) {
                            *b = (a + 1e-10).ln();
                        }
                        metric.h.iter_mut().for_each(|h| *h = 0.0);
                        Field::new(params, &s.xn, metric, t.beta0, t.n_reg)
                    }
                    None => Field::new(
                        params,
                        &s.xn,
                        Metric::new(&params.init_d, params.init_alpha, full),
                        y,
                        if n > 1 { 2 } else { 1 },
                    ),
                };
                sub.push(field, n);
            }
        } else if second.0 > params.w_prune {
            // Two fields overlap too much: remove the wider (smaller trace
            // D; of equal ones the second), the last field taking its place,
            // as the library's C code. (Its Matlab code and documentation
            // remove the narrower; the C source flags its choice as possibly
            // reversed. We follow the C code, which a trace reproduces.)
            let (a, b) = (best.1, second.1);
            let wider = if sub.fields[a].metric.trace() < sub.fields[b].metric.trace() {
                a
            } else {
                b
            };
            sub.remove(wider, n, full);
        }
        before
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
        self.check_x(x)?;
        check_sample("y", y, self.params.n_out)?;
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
        let q_skip = q_skip.0;
        let mut before = Some(Vec::with_capacity(params.n_out));
        for (o, sub) in subs.iter_mut().enumerate() {
            let yo = match n {
                1 if !full => Self::update_output::<1, false>(params, sub, o, s, q_skip),
                2 if !full => Self::update_output::<2, false>(params, sub, o, s, q_skip),
                3 if !full => Self::update_output::<3, false>(params, sub, o, s, q_skip),
                4 if !full => Self::update_output::<4, false>(params, sub, o, s, q_skip),
                1 => Self::update_output::<1, true>(params, sub, o, s, q_skip),
                2 => Self::update_output::<2, true>(params, sub, o, s, q_skip),
                3 => Self::update_output::<3, true>(params, sub, o, s, q_skip),
                4 => Self::update_output::<4, true>(params, sub, o, s, q_skip),
                _ => Self::update_output::<0, false>(params, sub, o, s, q_skip),
            };
            before = match (before, yo) {
                (Some(mut v), Some(yo)) => {
                    v.push(yo * params.norm_out[o]);
                    Some(v)
                }
                _ => None,
            };
        }
        self.n_updates += 1;
        Ok(before)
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
        Ok(self.with_query(x, |xn, z, q, active| {
            for ((sub, s), yo) in self.subs.iter().zip(&self.params.norm_out).zip(y) {
                let blended = match self.params.n_in {
                    1 => self.blend::<1>(sub, xn, z, (q, active), false),
                    2 => self.blend::<2>(sub, xn, z, (q, active), false),
                    3 => self.blend::<3>(sub, xn, z, (q, active), false),
                    4 => self.blend::<4>(sub, xn, z, (q, active), false),
                    _ => self.blend::<0>(sub, xn, z, (q, active), false),
                };
                match blended {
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

    fn rf_bytes(&self) -> usize {
        self.subs
            .iter()
            .flat_map(|s| &s.fields)
            .map(Field::heap_bytes)
            .sum()
    }
}

impl Persist for Lwpr {
    const LEARNER: &'static str = "lwpr";

    fn check(&self) -> std::result::Result<(), String> {
        self.params
            .validate_for("lwpr")
            .map_err(|e| e.to_string())?;
        let (n, m) = (self.params.n_in, self.params.n_out);
        if self.subs.len() != m {
            return Err(format!(
                "{} output sub-models, expected n_out {m}",
                self.subs.len()
            ));
        }
        let full = self.full();
        for (o, sub) in self.subs.iter().enumerate() {
            for (k, f) in sub.fields.iter().enumerate() {
                if !f.check(n, full) {
                    return Err(format!(
                        "receptive field {k} of output {o} does not match n_in {n} \
                         with {} projections",
                        f.n_reg
                    ));
                }
                f.check_values(&format!("receptive field {k} of output {o}"), n)?;
            }
            if sub.cap < sub.fields.len()
                || sub.scan.len() != sub.cap * SubModel::scan_stride(n, full)
            {
                return Err(format!("output {o}: inconsistent receptive fields"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::workloads;

    fn train(wl: &workloads::Workload, model: &mut Lwpr) {
        for (x, y) in &wl.train {
            model.update(x, y).expect("valid sample");
        }
    }

    fn nmse(model: &Lwpr, test: &[workloads::Sample]) -> f64 {
        let ys: Vec<f64> = test.iter().map(|(_, y)| y[0]).collect();
        let mean = ys.iter().sum::<f64>() / ys.len() as f64;
        let var = ys.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / ys.len() as f64;
        let mse = test
            .iter()
            .map(|(x, y)| {
                let p = model.predict(x).expect("valid x").map_or(0.0, |v| v[0]);
                (p - y[0]).powi(2)
            })
            .sum::<f64>()
            / test.len() as f64;
        mse / var
    }

    fn trained_cross(seed: u64) -> (Lwpr, workloads::Workload) {
        let wl = workloads::cross2d_c(seed);
        let mut model = Lwpr::new((wl.tune)(crate::LearnerKind::Lwpr, Params::lwpr(2, 1)))
            .expect("valid params");
        train(&wl, &mut model);
        (model, wl)
    }

    #[test]
    fn cross2d_c_accuracy() {
        // The reference C library reaches nMSE 0.023 with 56 fields on this
        // stream (median of 5 seeds); 0.03 leaves room for seed-to-seed
        // spread but fails on any real regression of the PLS or metric update.
        let (model, wl) = trained_cross(1);
        let e = nmse(&model, &wl.test);
        assert!(e <= 0.03, "nMSE {e}");
        let n = model.n_receptive_fields();
        assert!((30..=90).contains(&n), "{n} receptive fields");
    }

    #[test]
    fn learns_a_1d_function() {
        // With the library defaults (init_D 25, alpha 50, w_gen 0.1) the
        // fields stay wide for long (rms 0.045 here); the settings of the
        // cross benchmarks, with a narrower start, fit within a few percent.
        let p = Params {
            init_alpha: 250.0,
            w_gen: 0.2,
            ..Params::lwpr(1, 1).with_init_d(100.0)
        };
        let mut model = Lwpr::new(p).expect("valid params");
        let f = |x: f64| (3.0 * x).sin() + 0.5 * x;
        let mut rng = workloads::SplitMix64::new(7);
        for _ in 0..20_000 {
            let x = rng.range(-1.0, 1.0);
            model.update(&[x], &[f(x)]).expect("valid sample");
        }
        let (mut worst, mut sq) = (0.0_f64, 0.0);
        for i in 0..=40 {
            let x = -0.95 + 1.9 * i as f64 / 40.0;
            let y = model.predict(&[x]).expect("valid x").expect("trained")[0];
            worst = worst.max((y - f(x)).abs());
            sq += (y - f(x)).powi(2);
        }
        let rms = (sq / 41.0_f64).sqrt();
        // f varies by +-1.3 on the interval: rms 0.03 is an nMSE near 1e-3.
        assert!(rms < 0.03 && worst < 0.06, "rms {rms}, max error {worst}");
    }

    #[test]
    fn fresh_model_has_null_output() {
        let mut model = Lwpr::new(Params::lwpr(2, 3)).expect("valid params");
        assert_eq!(model.predict(&[0.1, 0.2]).expect("valid x"), None);
        assert_eq!(
            model.predict_with_jacobian(&[0.1, 0.2]).expect("valid x"),
            None
        );
        assert_eq!(
            model.predict_with_confidence(&[0.1, 0.2]).expect("valid x"),
            None
        );
        // One field per output, not yet trustworthy: still null, before and after.
        let before = model.update(&[0.1, 0.2], &[1.0, 2.0, 3.0]).expect("valid");
        assert_eq!(before, None);
        assert_eq!(model.n_receptive_fields(), 3);
        assert_eq!(model.n_receptive_fields_per_output(), vec![1, 1, 1]);
        assert_eq!(model.predict(&[0.1, 0.2]).expect("valid x"), None);
    }

    #[test]
    fn confidence_grows_away_from_the_data() {
        let mut model = Lwpr::new(Params::lwpr(1, 1)).expect("valid params");
        let mut rng = workloads::SplitMix64::new(3);
        // Dense data on [-0.5, 0.5], with noise.
        for _ in 0..5000 {
            let x = rng.range(-0.5, 0.5);
            let y = x * x + 0.05 * rng.normal();
            model.update(&[x], &[y]).expect("valid sample");
        }
        let conf = |x: f64| {
            model
                .predict_with_confidence(&[x])
                .expect("valid x")
                .map(|(_, c)| c[0])
        };
        let inside = [-0.3, 0.0, 0.3]
            .map(|x| conf(x).expect("dense region"))
            .into_iter()
            .fold(0.0_f64, f64::max);
        assert!(inside > 0.0, "conf {inside}");
        // Beyond the data, still inside the fields' support, it is wider.
        for x in [-1.0, 1.0] {
            let edge = conf(x).expect("still inside the support");
            assert!(edge > 3.0 * inside, "edge {edge} vs inside {inside}");
        }
        // Far away: no field qualifies.
        assert_eq!(conf(5.0), None);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let (model, _) = trained_cross(2);
        let scaled = {
            // Also through norm_in / norm_out, with two outputs.
            let wl = workloads::cross2d_c(3);
            let p = Params {
                norm_in: vec![2.0, 0.5],
                norm_out: vec![3.0, 0.25],
                ..(wl.tune)(crate::LearnerKind::Lwpr, Params::lwpr(2, 2))
            };
            let mut m = Lwpr::new(p).expect("valid params");
            for (x, y) in wl.train.iter().take(6000) {
                let x = [x[0] * 2.0, x[1] * 0.5];
                m.update(&x, &[y[0], x[0] * x[1]]).expect("valid sample");
            }
            m
        };
        let mut rng = workloads::SplitMix64::new(11);
        let mut checked = 0;
        for (model, scale) in [(&model, [1.0, 1.0]), (&scaled, [2.0, 0.5])] {
            for _ in 0..40 {
                let x = [
                    rng.range(-0.9, 0.9) * scale[0],
                    rng.range(-0.9, 0.9) * scale[1],
                ];
                let (y, jac) = model
                    .predict_with_jacobian(&x)
                    .expect("valid x")
                    .expect("trained region");
                assert_eq!(y, model.predict(&x).expect("valid").expect("trained"));
                for j in 0..2 {
                    let h = 1e-6 * scale[j];
                    let (mut xp, mut xm) = (x, x);
                    xp[j] += h;
                    xm[j] -= h;
                    let (Some(yp), Some(ym)) = (
                        model.predict(&xp).expect("valid"),
                        model.predict(&xm).expect("valid"),
                    ) else {
                        continue;
                    };
                    for o in 0..y.len() {
                        let fd = (yp[o] - ym[o]) / (2.0 * h);
                        let tol = 1e-5 * (1.0 + fd.abs().max(jac[(o, j)].abs()));
                        // A field crossing the cutoff between x - h and x + h
                        // makes the finite difference meaningless; that is rare.
                        if (fd - jac[(o, j)]).abs() > 1e-2 {
                            continue;
                        }
                        assert!(
                            (fd - jac[(o, j)]).abs() <= tol,
                            "x {x:?} out {o} in {j}: analytic {} vs fd {fd}",
                            jac[(o, j)]
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 200, "only {checked} derivatives checked");
    }

    #[test]
    fn clone_and_save_load_give_identical_predictions() {
        let wl = workloads::cross2d_m(1);
        let mut model = Lwpr::new((wl.tune)(crate::LearnerKind::Lwpr, Params::lwpr(2, 1)))
            .expect("valid params");
        for (x, y) in wl.train.iter().take(3000) {
            model.update(x, y).expect("valid sample");
        }
        let cloned = model.clone();
        let json = Lwpr::from_json(&model.to_json().expect("encode")).expect("decode json");
        let post =
            Lwpr::from_postcard(&model.to_postcard().expect("encode")).expect("decode postcard");
        for (x, _) in wl.test.iter().step_by(7) {
            let want = model.predict_with_confidence(x).expect("valid");
            for other in [&cloned, &json, &post] {
                assert_eq!(other.predict_with_confidence(x).expect("valid"), want);
            }
        }
        // Continued learning stays identical too.
        let (mut a, mut b) = (model, post);
        for (x, y) in wl.train.iter().skip(3000).take(500) {
            assert_eq!(
                a.update(x, y).expect("valid"),
                b.update(x, y).expect("valid")
            );
        }
        assert_eq!(a.n_receptive_fields(), b.n_receptive_fields());
    }

    #[test]
    fn update_returns_the_prediction_before_the_update() {
        // The update computes it from the projections it needs anyway; it
        // must equal what predict said just before, exactly.
        let wl = workloads::cross2d_c(4);
        let mut model = Lwpr::new((wl.tune)(crate::LearnerKind::Lwpr, Params::lwpr(2, 1)))
            .expect("valid params");
        let mut seen = 0;
        for (x, y) in wl.train.iter().take(5000) {
            let want = model.predict(x).expect("valid x");
            seen += usize::from(want.is_some());
            assert_eq!(model.update(x, y).expect("valid sample"), want);
        }
        assert!(seen > 4000, "{seen} predictions");
    }

    #[test]
    fn malformed_file_is_an_error_not_a_panic() {
        let (model, _) = trained_cross(1);
        let mut v: serde_json::Value =
            serde_json::from_str(&model.to_json().expect("encode")).expect("json");
        let field = &mut v["model"]["subs"][0]["fields"][0];
        field["n_reg"] = serde_json::json!(3);
        let e = Lwpr::from_json(&v.to_string()).expect_err("n_reg beyond n_in");
        assert!(e.to_string().contains("receptive field 0"), "{e}");
        let mut v: serde_json::Value =
            serde_json::from_str(&model.to_json().expect("encode")).expect("json");
        v["model"]["subs"][0]["fields"][1]["proj"] = serde_json::json!([1.0]);
        assert!(Lwpr::from_json(&v.to_string()).is_err());
    }

    #[test]
    fn bad_input_leaves_the_model_unchanged() {
        let (mut model, _) = trained_cross(1);
        let before = model.to_postcard().expect("encode");
        assert!(model.update(&[f64::NAN, 0.0], &[1.0]).is_err());
        assert!(model.update(&[0.0, 0.0], &[f64::INFINITY]).is_err());
        assert!(model.update(&[0.0], &[1.0]).is_err());
        assert!(model.update(&[0.0, 0.0], &[1.0, 2.0]).is_err());
        assert!(model.predict(&[0.0, 0.0, 0.0]).is_err());
        assert_eq!(model.to_postcard().expect("encode"), before);
    }

    #[test]
    fn max_rfs_caps_each_output() {
        let wl = workloads::cross2d_c(1);
        let p = Params {
            max_rfs: Some(10),
            ..(wl.tune)(crate::LearnerKind::Lwpr, Params::lwpr(2, 1))
        };
        let mut model = Lwpr::new(p).expect("valid params");
        for (x, y) in wl.train.iter().take(4000) {
            model.update(x, y).expect("valid sample");
        }
        assert_eq!(model.n_receptive_fields(), 10);
    }
}

/// The update against traces recorded from the reference LWPR library.
#[cfg(test)]
mod reference_trace {
    use super::*;
    use crate::workloads::SplitMix64;

    /// One trace row: update count, fields, projections summed over fields,
    /// the prediction at (0.1, -0.2, 0.3) (0 for none, as the library), and
    /// field 1's M_11, alpha_11, h_11 and M_22.
    type Row = [f64; 8];

    /// Feeds the 3-input stream (splitmix64 seed 42; per sample x_1, x_2,
    /// x_3 = range(-1, 1), then y = x_1 - x_2 x_3 + x_3 / 2 + 0.3 x_1^2 +
    /// 0.01 (uniform() - 1/2)) and records a row every `every` updates.
    fn run(params: Params, steps: usize, every: usize) -> Vec<Row> {
        let mut model = Lwpr::new(params).expect("valid params");
        let mut rng = SplitMix64::new(42);
        let mut rows = Vec::new();
        for t in 1..=steps {
            let x: Vec<f64> = (0..3).map(|_| rng.range(-1.0, 1.0)).collect();
            let y =
                x[0] - x[1] * x[2] + 0.5 * x[2] + 0.3 * x[0] * x[0] + 0.01 * (rng.uniform() - 0.5);
            model.update(&x, &[y]).expect("valid sample");
            if t % every != 0 {
                continue;
            }
            let sub = &model.subs[0];
            let pred = model
                .predict(&[0.1, -0.2, 0.3])
                .expect("valid x")
                .map_or(0.0, |v| v[0]);
            let m = &sub.fields[0].metric;
            let k22 = if m.full { m.n + 1 } else { 1 };
            rows.push([
                t as f64,
                sub.fields.len() as f64,
                sub.fields.iter().map(|f| f.n_reg).sum::<usize>() as f64,
                pred,
                m.m[0],
                m.alpha[0],
                m.h[0],
                m.m[k22],
            ]);
        }
        rows
    }

    fn parse(text: &str) -> Vec<Row> {
        text.lines()
            .filter(|l| !l.starts_with('#') && !l.is_empty())
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|s| s.parse().expect("a number")).collect();
                v.try_into().expect("8 columns")
            })
            .collect()
    }

    /// The first 8000 updates reproduce the library's trace: counts
    /// exactly, numbers within 1e-12 (relative above 1). The two differ
    /// only in floating-point rounding (summation order, 1/W products for
    /// divisions), measured at 2e-15 after 8000 updates. Measured before
    /// the rules were adopted: mean_x starting at the centre moved the
    /// prediction by 3e-11 after 300 updates, the meta-learning rules moved
    /// alpha and h by up to 3e-4, a wrong error sum and the other pruning
    /// rule changed the counts; so 1e-12 is far above rounding and below
    /// the smallest departure seen.
    fn check(params: Params, trace: &str) {
        let theirs = parse(trace);
        let ours = run(params, 8000, 50);
        assert_eq!(ours.len(), theirs.len());
        // The stream must exercise what the test is about.
        let last = theirs[theirs.len() - 1];
        assert!(last[2] > 2.0 * last[1], "no third projection was added");
        assert!(last[6] != 0.0, "meta learning did not run");
        for (a, b) in ours.iter().zip(&theirs) {
            assert_eq!(a[..3], b[..3], "update {}: counts", b[0]);
            for i in 3..8 {
                let tol = 1e-12 * b[i].abs().max(1.0);
                assert!(
                    (a[i] - b[i]).abs() <= tol,
                    "update {}, column {i}: {} vs the library's {}",
                    b[0],
                    a[i],
                    b[i]
                );
            }
        }
    }

    fn meta() -> Params {
        Params {
            meta: true,
            ..Params::lwpr(3, 1)
        }
    }

    #[test]
    fn diagonal_metric_with_meta_learning_follows_the_reference_library() {
        check(
            meta(),
            include_str!("../tests/data/lwpr_reference_meta_diagonal.csv"),
        );
    }

    #[test]
    fn full_metric_with_meta_learning_follows_the_reference_library() {
        let p = Params {
            metric: MetricKind::Full,
            ..meta()
        };
        check(
            p,
            include_str!("../tests/data/lwpr_reference_meta_full.csv"),
        );
    }

    #[test]
    fn pruning_follows_the_reference_library() {
        // w_prune 0.5 prunes 4 fields of 90 in this stream (the library's
        // field count 86 against 90 without pruning).
        let p = Params {
            w_prune: 0.5,
            ..meta()
        };
        check(
            p,
            include_str!("../tests/data/lwpr_reference_meta_prune.csv"),
        );
    }
}

#[cfg(test)]
mod file_values {
    use super::*;

    #[test]
    fn a_non_finite_number_in_a_file_is_an_error_naming_it() {
        let mut base = Lwpr::new(Params::lwpr(1, 1).with_init_d(10.0)).expect("params");
        for i in 0..400 {
            let x = (i % 100) as f64 / 50.0 - 1.0;
            base.update(&[x], &[x.sin()]).expect("sample");
        }
        // JSON cannot carry NaN; postcard can.
        for (item, set) in [
            ("c", (|f: &mut Field| f.x[0] = f64::NAN) as fn(&mut Field)),
            ("beta0", |f| f.beta0 = f64::INFINITY),
            ("alpha", |f| f.metric.alpha[0] = f64::NAN),
            ("statistics", |f| f.proj[BETA] = f64::NAN),
            ("ss_s2", |f| f.proj[SS_S2] = 0.0),
        ] {
            let mut m = base.clone();
            set(&mut m.subs[0].fields[0]);
            let bytes = m.to_postcard().expect("encode");
            let e = Lwpr::from_postcard(&bytes)
                .expect_err("bad number")
                .to_string();
            assert!(
                e.contains(item) && e.contains("receptive field 0"),
                "{item}: {e}"
            );
        }
    }
}
