//! RFWR, Receptive Field Weighted Regression (Schaal & Atkeson 1998, "Constructive
//! incremental learning from only local information", the paper's ref. 53, the
//! learner the paper validates its behaviour with).
//!
//! Each receptive field holds a linear model over *all* outputs, fitted by
//! recursive weighted least squares with an annealed forgetting factor, and a
//! distance metric adapted on its penalised leave-one-out error. Follows
//! Schaal's `rfwr.m` (see docs/learners.md, section RFWR) except: the first
//! field's offset honours `norm_out` (a latent bug of the reference), and the
//! distance metric of a field adapts only once it has an effective sample
//! count above 0.1 / (1 - lambda), the guard of the LWPR library.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{check_sample, check_sample_len, LearnError, Result};
use crate::kernel::{activation, gaussian_q_for, weight};
use crate::metric::{Metric, MetricStep, SafetyStyle};
use crate::params::{Kernel, MetricKind, Params, UPDATE_THRESHOLD};
use crate::persist::{check_values, non_negative, unit_interval, Persist};
use crate::regressor::OnlineRegressor;

/// Dimensions up to which `predict_into_slice` and `jacobian_into_slice`
/// use stack scratch (no allocation).
const SMALL: usize = 16;

/// Scratch length of `Rfwr::jacobian_core`.
const fn jacobian_scratch(n: usize, m: usize) -> usize {
    4 * n + m + 2 * m * n
}

/// The inputs the local models regress on ([`Params::regress_on`]): the
/// k-th regressor is input `at(k)`.
#[derive(Debug, Clone, Copy)]
struct Regressors<'a> {
    subset: Option<&'a [usize]>,
    n_in: usize,
}

impl<'a> Regressors<'a> {
    fn of(params: &'a Params) -> Self {
        Self {
            subset: params.regress_on.as_deref(),
            n_in: params.n_in,
        }
    }

    fn len(&self) -> usize {
        self.subset.map_or(self.n_in, <[usize]>::len)
    }

    #[inline]
    fn at(&self, k: usize) -> usize {
        self.subset.map_or(k, |r| r[k])
    }
}

/// BiSquare support in RFWR: w = (1 - q/2)^2 for q < 2 (`rfwr.m`).
const BISQUARE_SUPPORT: f64 = 2.0;
/// A field is trustworthy once max(diag(P) var_x) is below this (`rfwr.m`).
const TRUST_VIF: f64 = 10.0;
/// The metric is left alone while every vif exceeds this (`rfwr.m`).
const SKIP_VIF: f64 = 5.0;

/// One receptive field of RFWR: centre c, metric D, weighted means, the
/// regression B (r x n_out, r the regressors: n_in unless
/// [`Params::regress_on`] names fewer), its inverse covariance P (r x r) and
/// the leave-one-out traces H and R of Schaal & Atkeson (1998), section 2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Field {
    c: Vec<f64>,
    metric: Metric,
    mean_x: Vec<f64>,
    var_x: Vec<f64>,
    b0: Vec<f64>,
    /// B, row-major r x n_out.
    beta: Vec<f64>,
    /// P, r x r.
    p: Vec<f64>,
    /// H trace, r x n_out.
    h: Vec<f64>,
    /// R trace, r x r.
    r: Vec<f64>,
    sum_w: f64,
    sum_e_cv2: f64,
    sum_e2: f64,
    n_data: f64,
    lambda: f64,
    trustworthy: bool,
    /// The model's update count when this field was last updated (or
    /// made): at the cap on fields the least recently updated one is
    /// replaced. 0 in files written before it existed.
    #[serde(default)]
    last_update: u64,
}

impl Field {
    /// Every number of a loaded field finite and in the range the update
    /// keeps it in.
    fn check_values(&self, at: &str) -> std::result::Result<(), String> {
        for (name, v) in [
            ("c", &self.c),
            ("mean_x", &self.mean_x),
            ("b0", &self.b0),
            ("beta", &self.beta),
            ("p", &self.p),
            ("h", &self.h),
            ("r", &self.r),
        ] {
            check_values(at, name, "finite", v, f64::is_finite)?;
        }
        check_values(at, "var_x", "finite and >= 0", &self.var_x, non_negative)?;
        for (name, v) in [
            ("sum_w", self.sum_w),
            ("sum_e_cv2", self.sum_e_cv2),
            ("sum_e2", self.sum_e2),
            ("n_data", self.n_data),
        ] {
            check_values(at, name, "finite and >= 0", &[v], non_negative)?;
        }
        check_values(at, "lambda", "in (0, 1]", &[self.lambda], unit_interval)?;
        self.metric.check_values(at)
    }

    fn new(params: &Params, c: &[f64], metric: Metric, b0: Vec<f64>, now: u64) -> Self {
        let (n, m) = (params.n_in, params.n_out);
        let nr = Regressors::of(params).len();
        let mut p = vec![0.0; nr * nr];
        for i in 0..nr {
            p[i * nr + i] = params.init_p;
        }
        Self {
            c: c.to_vec(),
            metric,
            mean_x: c.to_vec(),
            var_x: vec![0.0; n],
            b0,
            beta: vec![0.0; nr * m],
            p,
            h: vec![0.0; nr * m],
            r: vec![0.0; nr * nr],
            sum_w: 0.0,
            sum_e_cv2: 0.0,
            sum_e2: 0.0,
            n_data: 0.0,
            lambda: params.init_lambda,
            trustworthy: false,
            last_update: now,
        }
    }

    /// Local prediction b0 + B^T (x - mean_x) over the regressors,
    /// normalised units, added to `out` with weight w.
    #[inline]
    fn accumulate(&self, reg: Regressors, xn: &[f64], w: f64, n_out: usize, out: &mut [f64]) {
        for (o, acc) in out.iter_mut().enumerate() {
            let mut y = self.b0[o];
            // the default (all inputs) keeps the plain loop of every
            // prediction's hot path, with no index lookup per element
            match reg.subset {
                None => {
                    for (i, (x, mx)) in xn.iter().zip(&self.mean_x).enumerate() {
                        y += self.beta[i * n_out + o] * (x - mx);
                    }
                }
                Some(r) => {
                    for (k, &i) in r.iter().enumerate() {
                        y += self.beta[k * n_out + o] * (xn[i] - self.mean_x[i]);
                    }
                }
            }
            *acc += w * y;
        }
    }

    fn heap_bytes(&self) -> usize {
        let m = &self.metric;
        8 * (self.c.len()
            + m.m.len()
            + m.d.len()
            + m.alpha.len()
            + m.b.len()
            + m.h.len()
            + self.mean_x.len()
            + self.var_x.len()
            + self.b0.len()
            + self.beta.len()
            + self.p.len()
            + self.h.len()
            + self.r.len())
            + std::mem::size_of::<Self>()
    }
}

/// Reusable buffers of one update, so the hot path does not allocate.
#[derive(Debug, Clone, Default)]
struct Scratch {
    xn: Vec<f64>,
    yn: Vec<f64>,
    w: Vec<f64>,
    xt: Vec<f64>,
    px: Vec<f64>,
    e_cv: Vec<f64>,
    e: Vec<f64>,
    dx: Vec<f64>,
}

/// Receptive Field Weighted Regression (Schaal & Atkeson 1998).
///
/// ```
/// use autoreach_learn::{OnlineRegressor, Params, Rfwr};
/// let mut model = Rfwr::new(Params::rfwr(1, 1)).unwrap();
/// for i in 0..2000 {
///     let x = (i % 200) as f64 / 100.0 - 1.0;
///     model.update(&[x], &[x.sin()]).unwrap();
/// }
/// let y = model.predict(&[0.3]).unwrap().expect("trained region");
/// assert!((y[0] - 0.3_f64.sin()).abs() < 0.02);
/// ```
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rfwr {
    params: Params,
    fields: Vec<Field>,
    n_updates: u64,
    #[serde(skip)]
    scratch: Scratch,
}

impl Rfwr {
    /// A model with no receptive fields, after validating `params`.
    pub fn new(params: Params) -> Result<Self> {
        params.validate_for("rfwr")?;
        Ok(Self {
            params,
            fields: Vec::new(),
            n_updates: 0,
            scratch: Scratch::default(),
        })
    }

    /// The checked parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Centres of the receptive fields, in user units.
    pub fn centers(&self) -> Vec<Vec<f64>> {
        self.fields
            .iter()
            .map(|f| {
                f.c.iter()
                    .zip(&self.params.norm_in)
                    .map(|(c, s)| c * s)
                    .collect()
            })
            .collect()
    }

    /// Forgets faster where x is: every receptive field active at x (above
    /// the update threshold, 0.001) discounts its past by `factor^w`, w its
    /// activation. This is the forgetting one recursive-least-squares step
    /// with lambda = factor^w would apply, without a sample: the sums of
    /// weights, of errors and the leave-one-out traces are multiplied by
    /// it and the inverse covariance P divided by it, so that the next
    /// samples move the field's offset, slope and means as much as if the
    /// field had seen that much less data; its estimates themselves are
    /// unchanged (they are the prior the new data corrects). A field never
    /// becomes more uncertain than a new one: the factor is limited so that
    /// no diagonal element of P exceeds `init_p`. `factor` = 1 changes
    /// nothing. Returns the number of fields touched.
    ///
    /// For change-aware forgetting (docs/learners.md, section RFWR): a
    /// caller that detects from the prediction errors that the function
    /// changed calls it at the surprising samples.
    ///
    /// Errors (model unchanged): `x` of the wrong length or not finite,
    /// `factor` outside (0, 1].
    pub fn forget_active(&mut self, x: &[f64], factor: f64) -> Result<usize> {
        self.check_x(x)?;
        if !(factor > 0.0 && factor <= 1.0) {
            return Err(LearnError::OutOfRange {
                name: "factor",
                range: "(0, 1]",
                value: factor,
            });
        }
        let n = self.params.n_in;
        let mut xn = Vec::with_capacity(n);
        self.normalise(x, &mut xn);
        let mut dx = vec![0.0; n];
        let q_skip = gaussian_q_for(UPDATE_THRESHOLD);
        let init_p = self.params.init_p;
        let nr = Regressors::of(&self.params).len();
        let mut touched = 0;
        for k in 0..self.fields.len() {
            let w = self.weight_at(&self.fields[k], &xn, &mut dx, q_skip);
            if w <= UPDATE_THRESHOLD || factor == 1.0 {
                continue;
            }
            let f = &mut self.fields[k];
            let max_p = (0..nr).map(|i| f.p[i * nr + i]).fold(0.0, f64::max);
            // P / phi must stay within init_p on the diagonal
            let phi = factor.powf(w).max(max_p / init_p).min(1.0);
            if phi >= 1.0 {
                continue;
            }
            for v in [&mut f.sum_w, &mut f.n_data, &mut f.sum_e_cv2, &mut f.sum_e2] {
                *v *= phi;
            }
            f.h.iter_mut().chain(f.r.iter_mut()).for_each(|v| *v *= phi);
            f.p.iter_mut().for_each(|v| *v /= phi);
            touched += 1;
        }
        Ok(touched)
    }

    /// The largest activation at x of a trustworthy receptive field, 0 when
    /// none is active: how well the data behind a prediction at x cover it
    /// (near 1 at a field's centre; the prediction is null at 0). Errors:
    /// `x` of the wrong length or not finite.
    pub fn support(&self, x: &[f64]) -> Result<f64> {
        self.check_x(x)?;
        let n = self.params.n_in;
        let mut xn = Vec::with_capacity(n);
        self.normalise(x, &mut xn);
        let mut dx = vec![0.0; n];
        let q_skip = gaussian_q_for(self.params.cutoff);
        Ok(self
            .fields
            .iter()
            .filter(|f| f.trustworthy)
            .map(|f| self.weight_at(f, &xn, &mut dx, q_skip))
            .filter(|&w| w > self.params.cutoff)
            .fold(0.0, f64::max))
    }

    /// Activations below this q cannot matter to any rule.
    fn q_skip(&self) -> f64 {
        let p = &self.params;
        gaussian_q_for(
            p.cutoff
                .min(UPDATE_THRESHOLD)
                .min(0.1 * p.w_gen)
                .min(p.w_prune),
        )
    }

    fn normalise(&self, x: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend(x.iter().zip(&self.params.norm_in).map(|(x, s)| x / s));
    }

    fn dx(c: &[f64], xn: &[f64], out: &mut [f64]) {
        for ((o, x), c) in out.iter_mut().zip(xn).zip(c) {
            *o = x - c;
        }
    }

    /// Weighted mean of trustworthy fields above the cutoff, normalised
    /// units. `weights` gives each field's activation.
    fn blend(&self, xn: &[f64], weights: impl Iterator<Item = f64>) -> Option<Vec<f64>> {
        let m = self.params.n_out;
        let reg = Regressors::of(&self.params);
        let mut acc = vec![0.0; m];
        let mut sum_w = 0.0;
        for (f, w) in self.fields.iter().zip(weights) {
            if w > self.params.cutoff && f.trustworthy {
                f.accumulate(reg, xn, w, m, &mut acc);
                sum_w += w;
            }
        }
        (sum_w > 0.0).then(|| {
            acc.iter()
                .zip(&self.params.norm_out)
                .map(|(a, s)| a / sum_w * s)
                .collect()
        })
    }

    /// The prediction at x (checked) into y (n_out), false for the null
    /// output; `buf`: 2 n_in scratch. The weighted mean of the trustworthy
    /// fields above the cutoff.
    fn predict_core(&self, x: &[f64], buf: &mut [f64], y: &mut [f64]) -> bool {
        let n = self.params.n_in;
        let (xn, dx) = buf.split_at_mut(n);
        for ((o, x), s) in xn.iter_mut().zip(x).zip(&self.params.norm_in) {
            *o = x / s;
        }
        let q_skip = gaussian_q_for(self.params.cutoff);
        let m = self.params.n_out;
        let reg = Regressors::of(&self.params);
        y.fill(0.0);
        let mut sum_w = 0.0;
        for f in self.fields.iter().filter(|f| f.trustworthy) {
            let w = self.weight_at(f, xn, dx, q_skip);
            if w > self.params.cutoff {
                f.accumulate(reg, xn, w, m, y);
                sum_w += w;
            }
        }
        if sum_w > 0.0 {
            for (a, s) in y.iter_mut().zip(&self.params.norm_out) {
                *a = *a / sum_w * s;
            }
        }
        sum_w > 0.0
    }

    /// The prediction and its Jacobian (column-major n_out x n_in) at x
    /// (checked), false for the null output; `buf`: jacobian_scratch(n_in,
    /// n_out). Differentiates the normalised weighted mean: each field's
    /// local slope and the derivative of its activation.
    fn jacobian_core(&self, x: &[f64], buf: &mut [f64], y: &mut [f64], jac: &mut [f64]) -> bool {
        let (n, m) = (self.params.n_in, self.params.n_out);
        buf.fill(0.0);
        let (xn, buf) = buf.split_at_mut(n);
        let (dx, buf) = buf.split_at_mut(n);
        let (ddx, buf) = buf.split_at_mut(n);
        let (sum_dw, buf) = buf.split_at_mut(n);
        let (y_local, buf) = buf.split_at_mut(m);
        let (sum_dw_y, sum_w_b) = buf.split_at_mut(m * n);
        for ((o, x), s) in xn.iter_mut().zip(x).zip(&self.params.norm_in) {
            *o = x / s;
        }
        // y accumulates sum w y_local; the (o, j) element of an m x n
        // matrix is at j m + o.
        let sum_wy = y;
        sum_wy.fill(0.0);
        let reg = Regressors::of(&self.params);
        let mut sum_w = 0.0;
        for f in &self.fields {
            if !f.trustworthy {
                continue;
            }
            Self::dx(&f.c, xn, dx);
            let a = activation(self.params.kernel, f.metric.q(dx), BISQUARE_SUPPORT);
            if a.w <= self.params.cutoff {
                continue;
            }
            // dw/dx = dw/dq * 2 D (x - c).
            f.metric.d_times(dx, ddx);
            y_local.iter_mut().for_each(|v| *v = 0.0);
            f.accumulate(reg, xn, 1.0, m, y_local);
            sum_w += a.w;
            for o in 0..m {
                sum_wy[o] += a.w * y_local[o];
                for j in 0..n {
                    let dw = 2.0 * a.dwdq * ddx[j];
                    sum_dw_y[j * m + o] += dw * y_local[o];
                }
                for k in 0..reg.len() {
                    sum_w_b[reg.at(k) * m + o] += a.w * f.beta[k * m + o];
                }
            }
            for j in 0..n {
                sum_dw[j] += 2.0 * a.dwdq * ddx[j];
            }
        }
        if sum_w <= 0.0 {
            return false;
        }
        for v in sum_wy.iter_mut() {
            *v /= sum_w;
        }
        let yhat = sum_wy;
        for o in 0..m {
            for j in 0..n {
                let k = j * m + o;
                let jn = (sum_dw_y[k] - yhat[o] * sum_dw[j] + sum_w_b[k]) / sum_w;
                jac[k] = jn * self.params.norm_out[o] / self.params.norm_in[j];
            }
        }
        for (v, s) in yhat.iter_mut().zip(&self.params.norm_out) {
            *v *= s;
        }
        true
    }

    /// The activation of `f` at xn, 0 beyond q_skip (Gaussian) or the
    /// support (bi-square). Stops summing q once it is past that bound, which
    /// gives the same weight: the scan over far fields is most of a lifelong
    /// run's cost. `dx` is scratch.
    fn weight_at(&self, f: &Field, xn: &[f64], dx: &mut [f64], q_skip: f64) -> f64 {
        let limit = match self.params.kernel {
            Kernel::Gaussian => q_skip,
            // weight() is 0 for q >= support; stopping above it is exact.
            Kernel::BiSquare => BISQUARE_SUPPORT,
        };
        match f.metric.q_within(xn, &f.c, dx, limit) {
            Some(q) => weight(self.params.kernel, q, BISQUARE_SUPPORT, q_skip),
            None => 0.0,
        }
    }

    /// The recursive-least-squares and metric update of one field
    /// (Schaal & Atkeson 1998, eqs. 4-14).
    fn update_field(params: &Params, f: &mut Field, s: &mut Scratch, w: f64) {
        let m = params.n_out;
        let reg = Regressors::of(params);
        // the regression's dimension: P, B, H and R are over the regressors
        let n = reg.len();
        let lambda = f.lambda;
        let lw = lambda * f.sum_w;
        let denom = lw + w;
        for i in 0..params.n_in {
            f.mean_x[i] = (lw * f.mean_x[i] + w * s.xn[i]) / denom;
            let d = s.xn[i] - f.mean_x[i];
            f.var_x[i] = (lw * f.var_x[i] + w * d * d) / denom;
            if reg.subset.is_none() {
                s.xt[i] = d;
            }
        }
        if let Some(r) = reg.subset {
            for (t, &i) in s.xt.iter_mut().zip(r) {
                *t = s.xn[i] - f.mean_x[i];
            }
        }
        for o in 0..m {
            f.b0[o] = (lw * f.b0[o] + w * s.yn[o]) / denom;
        }
        // e_cv = (y - b0) - B^T x~ with the old B.
        for o in 0..m {
            let mut pred = 0.0;
            for i in 0..n {
                pred += f.beta[i * m + o] * s.xt[i];
            }
            s.e_cv[o] = s.yn[o] - f.b0[o] - pred;
        }
        // P <- (P - P x x^T P / (lambda / w + x^T P x)) / lambda.
        for i in 0..n {
            s.px[i] = (0..n).map(|j| f.p[i * n + j] * s.xt[j]).sum();
        }
        let xpx: f64 = s.xt.iter().zip(&s.px).map(|(a, b)| a * b).sum();
        let k = 1.0 / (lambda / w + xpx);
        for i in 0..n {
            for j in 0..n {
                f.p[i * n + j] = (f.p[i * n + j] - s.px[i] * s.px[j] * k) / lambda;
            }
        }
        // B <- B + w P x e_cv^T with the new P.
        for i in 0..n {
            s.px[i] = (0..n).map(|j| f.p[i * n + j] * s.xt[j]).sum();
        }
        for i in 0..n {
            for o in 0..m {
                f.beta[i * m + o] += w * s.px[i] * s.e_cv[o];
            }
        }
        for o in 0..m {
            let pred: f64 = (0..n).map(|i| f.beta[i * m + o] * s.xt[i]).sum();
            s.e[o] = s.yn[o] - f.b0[o] - pred;
        }
        let (mut max_vif, mut min_vif) = (f64::NEG_INFINITY, f64::INFINITY);
        for k in 0..n {
            let vif = f.p[k * n + k] * f.var_x[reg.at(k)];
            max_vif = max_vif.max(vif);
            min_vif = min_vif.min(vif);
        }
        if max_vif < TRUST_VIF && f.n_data > 2.0 * n as f64 {
            f.trustworthy = true;
        }
        // The metric waits for an effective sample count of 0.1 / (1 - lambda)
        // (about 100 samples at lambda 0.999), as the LWPR library does;
        // rfwr.m starts at once, when P is still near init_p and the first
        // gradients are noise (cross2d_m median nMSE 0.063 -> 0.039).
        if params.update_d && min_vif <= SKIP_VIF && f.n_data * (1.0 - lambda) > 0.1 {
            Self::update_metric(params, f, s, w);
        }
        f.sum_w = lambda * f.sum_w + w;
        f.n_data = lambda * f.n_data + 1.0;
        f.lambda = params.tau_lambda * lambda + params.final_lambda * (1.0 - params.tau_lambda);
    }

    /// Gradient step on the penalised leave-one-out cost (`rfwr.m`
    /// `update_distance_metric`); s.px holds P x~ with the new P.
    fn update_metric(params: &Params, f: &mut Field, s: &mut Scratch, w: f64) {
        let m = params.n_out;
        // traces over the regressors; the metric over all inputs
        let n = Regressors::of(params).len();
        let lambda = f.lambda;
        let h = w * s.xt.iter().zip(&s.px).map(|(a, b)| a * b).sum::<f64>();
        let sum_w = lambda * f.sum_w + w;
        let e_cv2: f64 = s.e_cv.iter().map(|e| e * e).sum();
        let e2: f64 = s.e.iter().map(|e| e * e).sum();
        f.sum_e_cv2 = lambda * f.sum_e_cv2 + w * e_cv2;
        f.sum_e2 = lambda * f.sum_e2 + w * e2;
        let transient = (f.sum_e2 / (f.sum_e_cv2 + 1e-10)).powi(4);
        // sum(2 P x e^T o H) and sum(2 P x x^T P o R).
        let mut peh = 0.0;
        for i in 0..n {
            for o in 0..m {
                peh += s.px[i] * s.e[o] * f.h[i * m + o];
            }
        }
        let mut pxrpx = 0.0;
        for i in 0..n {
            for j in 0..n {
                pxrpx += s.px[i] * f.r[i * n + j] * s.px[j];
            }
        }
        let dj1dw = -f.sum_e_cv2 / (sum_w * sum_w) + (e_cv2 - 2.0 * peh - 2.0 * pxrpx) / sum_w;
        Self::dx(&f.c, &s.xn, &mut s.dx);
        let q = f.metric.q(&s.dx);
        let a = activation(params.kernel, q, BISQUARE_SUPPORT);
        let step = MetricStep {
            dwdq: a.dwdq,
            d2wdq2: a.d2wdq2,
            dj1dw: dj1dw / m as f64,
            // rfwr.m's second derivative has no (dw/dM)^2 term.
            d2j1dw2: 0.0,
            w_over_sum_w: w / sum_w,
            penalty: params.penalty / params.n_in as f64,
            transient,
            meta: params.meta.then_some(params.meta_rate),
            safety: SafetyStyle::HalveAndStep,
        };
        f.metric.step(&s.dx, &step);
        // Leave-one-out traces, with the old ones used above.
        let one_minus_h = 1.0 - h;
        let hk = w / one_minus_h * transient;
        let rk = w * w * e_cv2 / one_minus_h * transient;
        for i in 0..n {
            for o in 0..m {
                f.h[i * m + o] = lambda * f.h[i * m + o] + hk * s.xt[i] * s.e_cv[o];
            }
            for j in 0..n {
                f.r[i * n + j] = lambda * f.r[i * n + j] + rk * s.xt[i] * s.xt[j];
            }
        }
    }

    fn check_x(&self, x: &[f64]) -> Result<()> {
        check_sample("x", x, self.params.n_in)
    }
}

impl OnlineRegressor for Rfwr {
    fn name(&self) -> &'static str {
        "rfwr"
    }

    fn n_in(&self) -> usize {
        self.params.n_in
    }

    fn n_out(&self) -> usize {
        self.params.n_out
    }

    fn n_receptive_fields(&self) -> usize {
        self.fields.len()
    }

    fn n_updates(&self) -> u64 {
        self.n_updates
    }

    fn update(&mut self, x: &[f64], y: &[f64]) -> Result<Option<Vec<f64>>> {
        self.check_x(x)?;
        check_sample("y", y, self.params.n_out)?;
        let mut s = std::mem::take(&mut self.scratch);
        let (n, m) = (self.params.n_in, self.params.n_out);
        self.normalise(x, &mut s.xn);
        s.yn.clear();
        s.yn.extend(y.iter().zip(&self.params.norm_out).map(|(y, s)| y / s));
        let nr = Regressors::of(&self.params).len();
        for v in [&mut s.xt, &mut s.px] {
            v.resize(nr, 0.0);
        }
        s.dx.resize(n, 0.0);
        for v in [&mut s.e_cv, &mut s.e] {
            v.resize(m, 0.0);
        }
        // Activations of all fields, with the two largest.
        let q_skip = self.q_skip();
        s.w.clear();
        let mut best = (f64::NEG_INFINITY, usize::MAX);
        let mut second = (f64::NEG_INFINITY, usize::MAX);
        for (k, f) in self.fields.iter().enumerate() {
            let w = self.weight_at(f, &s.xn, &mut s.dx, q_skip);
            s.w.push(w);
            if w > best.0 {
                second = best;
                best = (w, k);
            } else if w > second.0 {
                second = (w, k);
            }
        }
        let before = self.blend(&s.xn, s.w.iter().copied());
        let params = &self.params;
        let weights = std::mem::take(&mut s.w);
        let now = self.n_updates;
        for (f, &w) in self.fields.iter_mut().zip(&weights) {
            if w > UPDATE_THRESHOLD {
                Self::update_field(params, f, &mut s, w);
                f.last_update = now;
            }
        }
        s.w = weights;
        let w_max = best.0.max(0.0);
        if w_max <= params.w_gen {
            let template = (w_max > 0.1 * params.w_gen)
                .then(|| &self.fields[best.1])
                .filter(|f| f.trustworthy);
            let field = match template {
                Some(t) => Field::new(params, &s.xn, t.metric.clone(), t.b0.clone(), now),
                None => Field::new(
                    params,
                    &s.xn,
                    Metric::new(
                        &params.init_d,
                        params.init_alpha,
                        params.metric == MetricKind::Full,
                    ),
                    s.yn.clone(),
                    now,
                ),
            };
            match params.max_rfs {
                Some(cap) if self.fields.len() >= cap => {
                    // At the cap the new region takes the place of the field
                    // updated longest ago (the first of equals): memory and
                    // cost stay bounded in a lifelong run, and what is lost
                    // is what the robot has not needed for the longest time.
                    let oldest = (0..self.fields.len())
                        .min_by_key(|&k| self.fields[k].last_update)
                        .unwrap_or(0);
                    if let Some(slot) = self.fields.get_mut(oldest) {
                        *slot = field;
                    }
                }
                _ => self.fields.push(field),
            }
        } else if second.0 > params.w_prune {
            // Two fields overlap too much: remove the narrower (larger trace D).
            let (a, b) = (best.1, second.1);
            let narrower = if self.fields[a].metric.trace() > self.fields[b].metric.trace() {
                a
            } else {
                b
            };
            self.fields.remove(narrower);
        }
        self.n_updates += 1;
        self.scratch = s;
        Ok(before)
    }

    fn predict(&self, x: &[f64]) -> Result<Option<Vec<f64>>> {
        self.check_x(x)?;
        let n = self.params.n_in;
        let mut buf = vec![0.0; 2 * n];
        let mut y = vec![0.0; self.params.n_out];
        Ok(self.predict_core(x, &mut buf, &mut y).then_some(y))
    }

    fn predict_with_jacobian(&self, x: &[f64]) -> Result<Option<(Vec<f64>, DMatrix<f64>)>> {
        self.check_x(x)?;
        let (n, m) = (self.params.n_in, self.params.n_out);
        let mut buf = vec![0.0; jacobian_scratch(n, m)];
        let mut y = vec![0.0; m];
        let mut jac = DMatrix::<f64>::zeros(m, n);
        Ok(self
            .jacobian_core(x, &mut buf, &mut y, jac.as_mut_slice())
            .then_some((y, jac)))
    }

    fn predict_into_slice(&self, x: &[f64], y: &mut [f64]) -> Result<bool> {
        self.check_x(x)?;
        check_sample_len("y", y.len(), self.params.n_out)?;
        let n = self.params.n_in;
        let mut stack = [0.0; 2 * SMALL];
        let mut heap = Vec::new();
        let buf = if n <= SMALL {
            &mut stack[..2 * n]
        } else {
            heap.resize(2 * n, 0.0);
            &mut heap[..]
        };
        Ok(self.predict_core(x, buf, y))
    }

    fn jacobian_into_slice(&self, x: &[f64], y: &mut [f64], jac: &mut [f64]) -> Result<bool> {
        self.check_x(x)?;
        let (n, m) = (self.params.n_in, self.params.n_out);
        check_sample_len("y", y.len(), m)?;
        check_sample_len("jacobian", jac.len(), m * n)?;
        let len = jacobian_scratch(n, m);
        let mut stack = [0.0; jacobian_scratch(SMALL, SMALL)];
        let mut heap = Vec::new();
        let buf = if n <= SMALL && m <= SMALL {
            &mut stack[..len]
        } else {
            heap.resize(len, 0.0);
            &mut heap[..]
        };
        Ok(self.jacobian_core(x, buf, y, jac))
    }

    fn rf_bytes(&self) -> usize {
        self.fields.iter().map(Field::heap_bytes).sum()
    }
}

impl Persist for Rfwr {
    const LEARNER: &'static str = "rfwr";

    fn check(&self) -> std::result::Result<(), String> {
        self.params
            .validate_for("rfwr")
            .map_err(|e| e.to_string())?;
        let (n, m) = (self.params.n_in, self.params.n_out);
        let nr = Regressors::of(&self.params).len();
        let full = self.params.metric == MetricKind::Full;
        for (k, f) in self.fields.iter().enumerate() {
            let lens = [
                (f.c.len(), n),
                (f.mean_x.len(), n),
                (f.var_x.len(), n),
                (f.b0.len(), m),
                (f.beta.len(), nr * m),
                (f.p.len(), nr * nr),
                (f.h.len(), nr * m),
                (f.r.len(), nr * nr),
            ];
            if lens.iter().any(|(a, b)| a != b)
                || f.metric.n != n
                || f.metric.full != full
                || !f.metric.is_consistent()
            {
                return Err(format!(
                    "receptive field {k} does not match n_in {n}, n_out {m}"
                ));
            }
            f.check_values(&format!("receptive field {k}"))?;
            if f.last_update > self.n_updates {
                return Err(format!(
                    "receptive field {k}: last_update must be <= the model's update count {}, got {}",
                    self.n_updates, f.last_update
                ));
            }
        }
        if let Some(cap) = self.params.max_rfs {
            if self.fields.len() > cap {
                return Err(format!(
                    "{} receptive fields, more than max_rfs {cap}",
                    self.fields.len()
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::persist::{FORMAT_TAG, FORMAT_VERSION};

    fn trained() -> Rfwr {
        let mut m = Rfwr::new(Params::rfwr(1, 1).with_init_d(10.0)).expect("params");
        for i in 0..400 {
            let x = (i % 100) as f64 / 50.0 - 1.0;
            m.update(&[x], &[x.sin()]).expect("sample");
        }
        m
    }

    #[test]
    fn forget_active_lets_the_fields_at_x_relearn_a_changed_function_fast() {
        // 4000 samples of sin(x) on [-1, 1], then the function jumps by 0.5
        // (a changed body) and 30 samples of the new one arrive; with the
        // annealed lambda of about 0.999 the old 4000 still weigh most.
        let train = |forget: bool| {
            let mut m = Rfwr::new(Params::rfwr(1, 1).with_init_d(10.0)).expect("params");
            for i in 0..4000 {
                let x = (i % 100) as f64 / 50.0 - 1.0;
                m.update(&[x], &[x.sin()]).expect("sample");
            }
            for i in 0..30 {
                let x = (i % 10) as f64 / 4.5 - 1.0;
                if forget {
                    m.forget_active(&[x], 0.2).expect("forget");
                }
                m.update(&[x], &[x.sin() + 0.5]).expect("sample");
            }
            let err = (0..=20)
                .map(|k| {
                    let x = k as f64 / 10.0 - 1.0;
                    let y = m.predict(&[x]).expect("x").expect("trained")[0];
                    (y - x.sin() - 0.5).abs()
                })
                .fold(0.0, f64::max);
            (m, err)
        };
        let (_, slow) = train(false);
        let (m, fast) = train(true);
        // without forgetting most of the 0.5 jump is still missing; with it
        // the fields have relearnt it to a few per cent
        assert!(slow > 0.3, "slow {slow}");
        assert!(fast < 0.05, "fast {fast} slow {slow}");
        // no field became more uncertain than a new one
        assert!(m
            .fields
            .iter()
            .all(|f| f.p.iter().all(|&p| p <= m.params.init_p)));
        // factor 1, or a point where no field is active, changes nothing
        let mut same = trained();
        let before = same.clone();
        assert_eq!(same.forget_active(&[0.0], 1.0).expect("factor 1"), 0);
        assert_eq!(same.forget_active(&[50.0], 0.1).expect("far away"), 0);
        assert_eq!(same.fields, before.fields);
        // bad input: a typed error, the model unchanged
        let e = same.forget_active(&[0.0], 0.0).expect_err("factor 0");
        assert_eq!(e.to_string(), "factor must be in (0, 1], got 0");
        assert!(same.forget_active(&[f64::NAN], 0.5).is_err());
        assert_eq!(same.fields, before.fields);
        // support: near 1 at the data, 0 far from it
        assert!(same.support(&[0.0]).expect("x") > 0.5);
        assert_eq!(same.support(&[50.0]).expect("x"), 0.0);
    }

    #[test]
    fn at_the_cap_a_new_region_replaces_the_field_updated_longest_ago() {
        // Four regions far apart (fields of width ~0.3 never reach across
        // 10), visited in the order 0, 10, 20, 0, 30 with max_rfs 3: region
        // 30 must take the place of region 10's field, the one updated
        // longest ago, while 0 (revisited) and 20 keep theirs.
        let mut m = Rfwr::new(Params {
            max_rfs: Some(3),
            init_p: 1e3,
            ..Params::rfwr(1, 1).with_init_d(10.0)
        })
        .expect("params");
        let visit = |m: &mut Rfwr, at: f64| {
            for i in 0..200 {
                let x = at + (i % 20) as f64 / 100.0 - 0.1;
                m.update(&[x], &[at + x]).expect("sample");
                assert!(m.fields.len() <= 3, "{} fields", m.fields.len());
            }
        };
        for at in [0.0, 10.0, 20.0, 0.0, 30.0] {
            visit(&mut m, at);
        }
        let at = |x: f64| m.predict(&[x]).expect("x");
        assert!(at(10.0).is_none(), "region 10 was replaced");
        for x in [0.0, 20.0, 30.0] {
            // each region's own field fits y = at + x to a few per cent
            let y = at(x).expect("kept or new")[0];
            assert!((y - 2.0 * x).abs() < 0.05, "at {x}: {y}");
        }
        // a file whose fields exceed its cap, or claim a future update, is refused
        let mut bad = m.clone();
        bad.fields[0].last_update = bad.n_updates + 1;
        let e = Rfwr::from_json(&bad.to_json().expect("json")).expect_err("future");
        assert!(e.to_string().contains("last_update"), "{e}");
        let mut bad = m.clone();
        bad.params.max_rfs = Some(2);
        let e = Rfwr::from_json(&bad.to_json().expect("json")).expect_err("over cap");
        assert!(e.to_string().contains("max_rfs 2"), "{e}");
    }

    #[test]
    fn a_version_1_json_file_loads_and_a_version_1_postcard_file_is_refused() {
        let m = trained();
        let mut v: serde_json::Value =
            serde_json::from_str(&m.to_json().expect("json")).expect("v");
        v["version"] = 1.into();
        for f in v["model"]["fields"].as_array_mut().expect("fields") {
            f.as_object_mut().expect("field").remove("last_update");
        }
        let old = Rfwr::from_json(&v.to_string()).expect("a version 1 JSON file");
        assert_eq!(
            old.predict(&[0.3]).expect("x"),
            m.predict(&[0.3]).expect("x")
        );
        assert!(old.fields.iter().all(|f| f.last_update == 0));
        // postcard is not self-describing: an older layout cannot be read
        let mut pc = m.to_postcard().expect("postcard");
        let at = 1 + FORMAT_TAG.len();
        assert_eq!(pc[at], FORMAT_VERSION as u8);
        pc[at] = 1;
        assert_eq!(
            Rfwr::from_postcard(&pc).expect_err("v1 postcard"),
            LearnError::Version {
                found: 1,
                expected: FORMAT_VERSION
            }
        );
    }

    #[test]
    fn a_non_finite_number_in_a_file_is_an_error_naming_it() {
        // JSON cannot carry NaN; postcard can.
        for (item, set) in [
            ("c", (|f: &mut Field| f.c[0] = f64::NAN) as fn(&mut Field)),
            ("beta", |f| f.beta[0] = f64::INFINITY),
            ("alpha", |f| f.metric.alpha[0] = f64::NAN),
            ("var_x", |f| f.var_x[0] = -1.0),
        ] {
            let mut m = trained();
            set(&mut m.fields[0]);
            let bytes = m.to_postcard().expect("encode");
            let e = Rfwr::from_postcard(&bytes)
                .expect_err("bad number")
                .to_string();
            assert!(
                e.contains(item) && e.contains("receptive field 0"),
                "{item}: {e}"
            );
        }
    }
}
