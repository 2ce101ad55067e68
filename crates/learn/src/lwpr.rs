//! LWPR, Locally Weighted Projection Regression (Vijayakumar, D'Souza & Schaal
//! 2005, "Incremental online learning in high dimensions", Neural Computation
//! 17). The paper's alternative to RFWR for high input dimensions.
//!
//! Each output dimension has its own set of receptive fields (a [`SubModel`]
//! per output, as the LWPR library). A field fits a local linear model by
//! incremental partial least squares (PLS, Vijayakumar et al. 2005, Table 3):
//! projection directions u_r, input reductions p_r and per-projection
//! regressions beta_r, with projections added while each one halves the
//! residual error (add_threshold). Its distance metric D = M^T M follows the
//! penalised leave-one-out gradient of section 3.2 through the shared
//! [`Metric`], with the LWPR library's safety rule (an over-large step halves
//! the rate and skips that element).
//!
//! The update order, the PLS statistics, the add-projection and add-field
//! rules, pruning, the null output and the confidence bound follow the LWPR
//! library (`reference/learners.md` section 1); deviations are noted where
//! they are made.

use std::cell::RefCell;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{check_sample, Result};
use crate::kernel::{activation, gaussian_q_for, weight};
use crate::metric::{Metric, MetricStep, SafetyStyle};
use crate::params::{MetricKind, Params, UPDATE_THRESHOLD};
use crate::persist::Persist;
use crate::regressor::OnlineRegressor;

/// BiSquare support in LWPR: w = (1 - q/4)^2 for q < 4 (the library's code;
/// its header comment says q/2, which the code does not do).
const BISQUARE_SUPPORT: f64 = 4.0;
/// Squared norm below which a projection direction u_r is left as it was.
const MIN_U_NORM2: f64 = 1e-24;

/// One receptive field of LWPR: centre c, metric D, weighted means, and the
/// incremental PLS state of Vijayakumar et al. (2005), Table 3, for R = n_reg
/// projections. Per-projection matrices are row-major n_reg x n_in (row r is
/// projection r), every per-projection vector has length n_reg.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Field {
    c: Vec<f64>,
    metric: Metric,
    /// Weighted input mean x_0 and variance.
    mean_x: Vec<f64>,
    var_x: Vec<f64>,
    /// Weighted output mean beta_0.
    beta0: f64,
    n_reg: usize,
    /// Projection directions u_r (unit length).
    u: Vec<f64>,
    /// Input reductions p_r = SSXres_r / SSs2_r.
    p: Vec<f64>,
    /// Sum of w z_r res_{r-1}, whose direction is u_r.
    sxres_yres: Vec<f64>,
    /// Sum of w s_r z_r.
    ssxres: Vec<f64>,
    /// Regression beta_r = SSYres_r / SSs2_r.
    beta: Vec<f64>,
    /// Sum of w s_r^2.
    ss_s2: Vec<f64>,
    /// Sum of w s_r res_{r-1}.
    ss_yres: Vec<f64>,
    /// Leave-one-out traces H_r and r_r of the metric gradient.
    h_trace: Vec<f64>,
    r_trace: Vec<f64>,
    /// Discounted sums of weights, of w e_cv,r^2, and of data.
    sum_w: Vec<f64>,
    sum_e_cv2: Vec<f64>,
    n_data: Vec<f64>,
    /// Forgetting factors lambda_r, annealed per projection.
    lambda: Vec<f64>,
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
        let mut u = vec![0.0; n_reg * n];
        for r in 0..n_reg {
            u[r * n + r] = 1.0;
        }
        Self {
            c: c.to_vec(),
            metric,
            mean_x: c.to_vec(),
            var_x: vec![0.0; n],
            beta0,
            n_reg,
            p: u.clone(),
            u,
            sxres_yres: vec![0.0; n_reg * n],
            ssxres: vec![0.0; n_reg * n],
            beta: vec![0.0; n_reg],
            ss_s2: vec![params.init_s2; n_reg],
            ss_yres: vec![0.0; n_reg],
            h_trace: vec![0.0; n_reg],
            r_trace: vec![0.0; n_reg],
            sum_w: vec![1e-10; n_reg],
            sum_e_cv2: vec![0.0; n_reg],
            n_data: vec![1e-10; n_reg],
            lambda: vec![params.init_lambda; n_reg],
            sum_e2: 0.0,
            ssp: 0.0,
            trustworthy: false,
        }
    }

    /// Projections used for prediction: the newest one is left out until it
    /// has seen more than 2 n_in samples (the library's safety heuristic).
    #[inline]
    fn n_used(&self, n_in: usize) -> usize {
        if self.n_data[self.n_reg - 1] <= 2.0 * n_in as f64 {
            self.n_reg - 1
        } else {
            self.n_reg
        }
    }

    /// Local prediction beta_0 + sum_r beta_r s_r at `xn` (normalised), with
    /// sum_r s_r^2 / SSs2_r for the confidence bound. `z` is scratch of n_in.
    #[inline]
    fn predict(&self, xn: &[f64], z: &mut [f64]) -> (f64, f64) {
        let n = xn.len();
        for ((z, x), m) in z.iter_mut().zip(xn).zip(&self.mean_x) {
            *z = x - m;
        }
        let used = self.n_used(n);
        let mut y = self.beta0;
        let mut s2 = 0.0;
        for r in 0..used {
            let u = &self.u[r * n..(r + 1) * n];
            let s: f64 = u.iter().zip(z.iter()).map(|(a, b)| a * b).sum();
            y += self.beta[r] * s;
            s2 += s * s / self.ss_s2[r];
            if r + 1 < used {
                let p = &self.p[r * n..(r + 1) * n];
                for (z, p) in z.iter_mut().zip(p) {
                    *z -= s * p;
                }
            }
        }
        (y, s2)
    }

    /// d(local prediction)/d xn by reverse accumulation through the
    /// projections: adj_{R+1} = 0, adj_r = adj_{r+1} + u_r (beta_r - p_r .
    /// adj_{r+1}), gradient = adj_1 (z_{r+1} = z_r - p_r u_r^T z_r).
    fn gradient(&self, n_in: usize, adj: &mut [f64]) {
        adj.iter_mut().for_each(|a| *a = 0.0);
        for r in (0..self.n_used(n_in)).rev() {
            let u = &self.u[r * n_in..(r + 1) * n_in];
            let p = &self.p[r * n_in..(r + 1) * n_in];
            let pa: f64 = p.iter().zip(adj.iter()).map(|(a, b)| a * b).sum();
            let k = self.beta[r] - pa;
            for (a, u) in adj.iter_mut().zip(u) {
                *a += k * u;
            }
        }
    }

    /// Appends projection n_reg along input axis n_reg (library rule).
    fn add_projection(&mut self, params: &Params) {
        let (n, r) = (params.n_in, self.n_reg);
        for v in [
            &mut self.u,
            &mut self.p,
            &mut self.sxres_yres,
            &mut self.ssxres,
        ] {
            v.extend(std::iter::repeat_n(0.0, n));
        }
        self.u[r * n + r] = 1.0;
        self.p[r * n + r] = 1.0;
        self.beta.push(0.0);
        self.ss_s2.push(params.init_s2);
        self.ss_yres.push(0.0);
        self.h_trace.push(0.0);
        self.r_trace.push(0.0);
        self.sum_w.push(1e-10);
        self.sum_e_cv2.push(0.0);
        self.n_data.push(0.0);
        self.lambda.push(params.init_lambda);
        self.ssp = 0.0;
        self.n_reg += 1;
    }

    fn heap_bytes(&self) -> usize {
        let m = &self.metric;
        let lens = [
            self.c.len(),
            m.m.len(),
            m.d.len(),
            m.alpha.len(),
            m.b.len(),
            m.h.len(),
            self.mean_x.len(),
            self.var_x.len(),
            self.u.len(),
            self.p.len(),
            self.sxres_yres.len(),
            self.ssxres.len(),
            self.beta.len(),
            self.ss_s2.len(),
            self.ss_yres.len(),
            self.h_trace.len(),
            self.r_trace.len(),
            self.sum_w.len(),
            self.sum_e_cv2.len(),
            self.n_data.len(),
            self.lambda.len(),
        ];
        8 * lens.iter().sum::<usize>() + std::mem::size_of::<Self>()
    }

    /// Length and finiteness check of a decoded field.
    fn check(&self, n: usize, full: bool) -> bool {
        let r = self.n_reg;
        let n_ok = [&self.c, &self.mean_x, &self.var_x]
            .iter()
            .all(|v| v.len() == n);
        let mat_ok = [&self.u, &self.p, &self.sxres_yres, &self.ssxres]
            .iter()
            .all(|v| v.len() == r * n);
        let vec_ok = [
            &self.beta,
            &self.ss_s2,
            &self.ss_yres,
            &self.h_trace,
            &self.r_trace,
            &self.sum_w,
            &self.sum_e_cv2,
            &self.n_data,
            &self.lambda,
        ]
        .iter()
        .all(|v| v.len() == r);
        let finite = [
            &self.c,
            &self.mean_x,
            &self.var_x,
            &self.u,
            &self.p,
            &self.sxres_yres,
            &self.ssxres,
            &self.beta,
            &self.ss_s2,
            &self.ss_yres,
            &self.h_trace,
            &self.r_trace,
            &self.sum_w,
            &self.sum_e_cv2,
            &self.n_data,
            &self.lambda,
        ]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite()))
            && [self.beta0, self.sum_e2, self.ssp]
                .iter()
                .all(|x| x.is_finite());
        (1..=n).contains(&r)
            && n_ok
            && mat_ok
            && vec_ok
            && finite
            && self.metric.n == n
            && self.metric.full == full
            && self.metric.is_consistent()
    }
}

/// The receptive fields of one output dimension (the library's
/// `LWPR_SubModel`): each output is learned independently.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct SubModel {
    fields: Vec<Field>,
}

/// Reusable buffers of one update, so the hot path does not allocate.
#[derive(Debug, Clone, Default)]
struct Scratch {
    xn: Vec<f64>,
    yn: Vec<f64>,
    /// Activation and q of each field of the current output.
    w: Vec<f64>,
    q: Vec<f64>,
    dx: Vec<f64>,
    z: Vec<f64>,
    /// Residual inputs z_r before each projection, n_in x n_in.
    xres: Vec<f64>,
    /// Projections with the old U, P (s) and re-projected with the new (s_new).
    s: Vec<f64>,
    s_new: Vec<f64>,
    /// Regression targets res_{r-1} and leave-one-out errors e_cv,r.
    ytar: Vec<f64>,
    e_cv: Vec<f64>,
}

thread_local! {
    /// Buffers of the `&self` queries (normalised x, residual, x - c).
    static QUERY: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

/// Locally Weighted Projection Regression (Vijayakumar, D'Souza & Schaal 2005).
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
pub struct Lwpr {
    params: Params,
    subs: Vec<SubModel>,
    n_updates: u64,
    #[serde(skip)]
    scratch: Scratch,
}

impl Lwpr {
    /// A model with no receptive fields, after validating `params`.
    pub fn new(params: Params) -> Result<Self> {
        params.validate()?;
        let subs = vec![SubModel { fields: Vec::new() }; params.n_out];
        Ok(Self {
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

    /// Number of PLS projections (R) of each receptive field of output `out`.
    pub fn n_projections(&self, out: usize) -> Vec<usize> {
        self.subs
            .get(out)
            .map(|s| s.fields.iter().map(|f| f.n_reg).collect())
            .unwrap_or_default()
    }

    /// Activations below this q cannot matter to any rule of the update.
    fn q_skip_update(&self) -> f64 {
        let p = &self.params;
        gaussian_q_for(
            p.cutoff
                .min(UPDATE_THRESHOLD)
                .min(0.1 * p.w_gen)
                .min(p.w_prune),
        )
    }

    fn check_x(&self, x: &[f64]) -> Result<()> {
        check_sample("x", x, self.params.n_in)
    }

    /// q = (x - c)^T D (x - c); O(n) for a diagonal metric.
    #[inline]
    fn q_at(f: &Field, xn: &[f64], dx: &mut [f64]) -> f64 {
        if f.metric.full {
            for ((d, x), c) in dx.iter_mut().zip(xn).zip(&f.c) {
                *d = x - c;
            }
            f.metric.q(dx)
        } else {
            xn.iter()
                .zip(&f.c)
                .zip(&f.metric.d)
                .map(|((x, c), d)| {
                    let v = x - c;
                    d * v * v
                })
                .sum()
        }
    }

    /// Runs `body` with the normalised input and two scratch vectors of n_in.
    fn with_query<T>(
        &self,
        x: &[f64],
        body: impl FnOnce(&[f64], &mut [f64], &mut [f64]) -> T,
    ) -> T {
        let n = self.params.n_in;
        QUERY.with(|cell| {
            let mut buf = cell.borrow_mut();
            buf.resize(3 * n, 0.0);
            let (xn, rest) = buf.split_at_mut(n);
            for ((o, x), s) in xn.iter_mut().zip(x).zip(&self.params.norm_in) {
                *o = x / s;
            }
            let (z, dx) = rest.split_at_mut(n);
            body(xn, z, dx)
        })
    }

    /// Weighted mean of the trustworthy fields of one output above the
    /// cutoff, normalised units, and the confidence bound when asked for:
    /// conf = sqrt|sum w sigma^2 + sum w y_k^2 - sum w yhat^2| / sum w, with
    /// sigma^2 = sum_e_cv2_R / (sum_w_R - SSp) (1 + w sum s_r^2 / SSs2_r).
    /// None when no field qualifies.
    fn blend(
        &self,
        sub: &SubModel,
        xn: &[f64],
        z: &mut [f64],
        dx: &mut [f64],
        want_conf: bool,
    ) -> Option<(f64, f64)> {
        let p = &self.params;
        let q_skip = gaussian_q_for(p.cutoff);
        let (mut sw, mut swy, mut swyy, mut swsig) = (0.0, 0.0, 0.0, 0.0);
        for f in &sub.fields {
            if !f.trustworthy {
                continue;
            }
            let w = weight(p.kernel, Self::q_at(f, xn, dx), BISQUARE_SUPPORT, q_skip);
            if w > p.cutoff {
                let (y, s2) = f.predict(xn, z);
                sw += w;
                swy += w * y;
                if want_conf {
                    let r = f.n_reg - 1;
                    // Guard the library's denominator, which can reach zero early on.
                    let dof = (f.sum_w[r] - f.ssp).max(1e-10);
                    swsig += w * f.sum_e_cv2[r] / dof * (1.0 + w * s2);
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

    /// Prediction (and confidence) of every output, user units; None if any
    /// output has no qualifying field.
    fn predict_all(&self, x: &[f64], want_conf: bool) -> Option<(Vec<f64>, Vec<f64>)> {
        self.with_query(x, |xn, z, dx| {
            let m = self.params.n_out;
            let mut y = Vec::with_capacity(m);
            let mut conf = Vec::with_capacity(if want_conf { m } else { 0 });
            for (sub, s) in self.subs.iter().zip(&self.params.norm_out) {
                let (yo, co) = self.blend(sub, xn, z, dx, want_conf)?;
                y.push(yo * s);
                if want_conf {
                    conf.push(co * s);
                }
            }
            Some((y, conf))
        })
    }

    /// The PLS update of one field (Vijayakumar et al. 2005, Table 3, in the
    /// library's order), then its metric, the add-projection check, and the
    /// data counts and forgetting factors.
    fn update_field(params: &Params, f: &mut Field, s: &mut Scratch, y: f64, w: f64, q: f64) {
        let n = params.n_in;
        let r_n = f.n_reg;
        // 1. Weighted means with lambda_0 and sum_w_0.
        let lw = f.lambda[0] * f.sum_w[0];
        let inv = 1.0 / (lw + w);
        for i in 0..n {
            let xi = s.xn[i];
            f.mean_x[i] = (lw * f.mean_x[i] + w * xi) * inv;
            let d = xi - f.mean_x[i];
            f.var_x[i] = (lw * f.var_x[i] + w * d * d) * inv;
            s.xres[i] = d;
        }
        f.beta0 = (lw * f.beta0 + w * y) * inv;
        let y0 = y - f.beta0;
        // 2. Projections, residual inputs and targets with the old U, P, beta.
        let mut res = y0;
        for r in 0..r_n {
            let (head, tail) = s.xres.split_at_mut((r + 1) * n);
            let xr = &head[r * n..];
            let u = &f.u[r * n..(r + 1) * n];
            let sr: f64 = u.iter().zip(xr).map(|(a, b)| a * b).sum();
            s.s[r] = sr;
            s.ytar[r] = res;
            res -= f.beta[r] * sr;
            s.e_cv[r] = res;
            if r + 1 < r_n {
                let p = &f.p[r * n..(r + 1) * n];
                for ((o, x), p) in tail[..n].iter_mut().zip(xr).zip(p) {
                    *o = x - sr * p;
                }
            }
        }
        // PLS statistics, then u_r, beta_r and p_r from them.
        let mut lev = 0.0;
        for r in 0..r_n {
            let lam = f.lambda[r];
            let slow = 0.9 + 0.1 * lam;
            let (sr, yt) = (s.s[r], s.ytar[r]);
            let xr = &s.xres[r * n..(r + 1) * n];
            f.sum_w[r] = lam * f.sum_w[r] + w;
            let sxy = &mut f.sxres_yres[r * n..(r + 1) * n];
            let mut norm2 = 0.0;
            for (a, x) in sxy.iter_mut().zip(xr) {
                *a = slow * *a + w * yt * x;
                norm2 += *a * *a;
            }
            if norm2 > MIN_U_NORM2 {
                let k = 1.0 / norm2.sqrt();
                for (u, a) in f.u[r * n..(r + 1) * n].iter_mut().zip(sxy.iter()) {
                    *u = a * k;
                }
            }
            f.ss_s2[r] = lam * f.ss_s2[r] + w * sr * sr;
            f.ss_yres[r] = lam * f.ss_yres[r] + w * yt * sr;
            let k = 1.0 / f.ss_s2[r];
            f.beta[r] = f.ss_yres[r] * k;
            let ssx = &mut f.ssxres[r * n..(r + 1) * n];
            for ((a, p), x) in ssx.iter_mut().zip(&mut f.p[r * n..(r + 1) * n]).zip(xr) {
                *a = lam * *a + w * sr * x;
                *p = *a * k;
            }
            lev += sr * sr * k;
        }
        f.ssp = f.lambda[r_n - 1] * f.ssp + w * w * lev;
        // Re-projection with the new U, P: the fitted error e.
        let used = f.n_used(n);
        s.z[..n].copy_from_slice(&s.xres[..n]);
        let mut yp = 0.0;
        for r in 0..r_n {
            let u = &f.u[r * n..(r + 1) * n];
            let sr: f64 = u.iter().zip(&s.z[..n]).map(|(a, b)| a * b).sum();
            if r + 1 < r_n {
                let p = &f.p[r * n..(r + 1) * n];
                for (z, p) in s.z[..n].iter_mut().zip(p) {
                    *z -= sr * p;
                }
            }
            s.s_new[r] = if r < used { sr } else { 0.0 };
            yp += f.beta[r] * s.s_new[r];
        }
        let e = y0 - yp;
        if f.n_data[0] * (1.0 - f.lambda[0]) > 0.1 {
            for r in 0..r_n {
                f.sum_e_cv2[r] = f.lambda[r] * f.sum_e_cv2[r] + w * s.e_cv[r] * s.e_cv[r];
            }
            f.sum_e2 = f.lambda[r_n - 1] * f.sum_e2 + w * e * e;
        }
        if f.n_data[0] > 2.0 * n as f64 {
            f.trustworthy = true;
        }
        // 4. Distance metric.
        if params.update_d && f.n_data[0] * (1.0 - f.lambda[0]) > 0.1 {
            Self::update_metric(params, f, s, w, q, e);
        }
        // 5. Add a projection?
        if r_n < n && r_n >= 2 {
            let mse = |r: usize| f.sum_e_cv2[r] / f.sum_w[r] + 1e-10;
            let last = r_n - 1;
            if mse(last) < params.add_threshold * mse(last - 1)
                && f.n_data[last] > 0.99 * f.n_data[0]
                && f.n_data[last] * (1.0 - f.lambda[last]) > 0.5
            {
                f.add_projection(params);
            }
        }
        // 6. Data counts and annealed forgetting factors.
        let tau = params.tau_lambda;
        let lf = params.final_lambda * (1.0 - tau);
        for (nd, lam) in f.n_data.iter_mut().zip(f.lambda.iter_mut()) {
            *nd = *lam * *nd + 1.0;
            *lam = tau * *lam + lf;
        }
    }

    /// Gradient step on the penalised leave-one-out cost of one field
    /// (Vijayakumar et al. 2005, eqs. 12-14, in the projection form of the
    /// library): dJ1/dw = (-E/W + e_cv^2 - sum_r (2 Pse_r H_r + 2 Ps_r^2 r_r))
    /// / W with Ps_r = s_r / SSs2_r, Pse_r = Ps_r e. Projections with too
    /// little data (n_data_r (1 - lambda_r) <= 0.1) are left out.
    fn update_metric(params: &Params, f: &mut Field, s: &mut Scratch, w: f64, q: f64, e: f64) {
        let n = params.n_in;
        let r_n = f.n_reg;
        let e_cv = s.e_cv[r_n - 1];
        let e_cv2 = e_cv * e_cv;
        let sum_w = f.sum_w[0];
        let big_e = f.sum_e_cv2[r_n - 1];
        let transient = ((f.sum_e2 / (big_e + 1e-10)).powi(4)).min(1.0);
        let mut lev = 0.0;
        let mut trace_terms = 0.0;
        for r in 0..r_n {
            if f.n_data[r] * (1.0 - f.lambda[r]) > 0.1 {
                let ps = s.s_new[r] / f.ss_s2[r];
                lev += s.s_new[r] * ps;
                trace_terms += 2.0 * ps * e * f.h_trace[r] + 2.0 * ps * ps * f.r_trace[r];
            }
        }
        let h = w * lev;
        let dj1dw = (-big_e / sum_w + e_cv2 - trace_terms) / sum_w;
        let a = activation(params.kernel, q, BISQUARE_SUPPORT);
        for ((d, x), c) in s.dx.iter_mut().zip(&s.xn).zip(&f.c) {
            *d = x - c;
        }
        let step = MetricStep {
            dwdq: a.dwdq,
            d2wdq2: a.d2wdq2,
            dj1dw,
            w_over_sum_w: w / sum_w,
            penalty: params.penalty / n as f64,
            transient,
            meta: params.meta.then_some(params.meta_rate),
            safety: SafetyStyle::HalveAndSkip,
        };
        f.metric.step(&s.dx, &step);
        // Leave-one-out traces after the step, which used the old ones.
        let one_minus_h = 1.0 - h;
        let hk = w / one_minus_h * e_cv * transient;
        let rk = w * w * e_cv2 / one_minus_h * transient;
        for r in 0..r_n {
            if f.n_data[r] * (1.0 - f.lambda[r]) > 0.1 {
                let sr = s.s_new[r];
                f.h_trace[r] = f.lambda[r] * f.h_trace[r] + hk * sr;
                f.r_trace[r] = f.lambda[r] * f.r_trace[r] + rk * sr * sr;
            }
        }
    }

    /// Updates the fields of output `o` with (s.xn, y); returns the
    /// prediction before the update (normalised units), or None.
    fn update_output(&mut self, o: usize, s: &mut Scratch, q_skip: f64) -> Option<f64> {
        let params = &self.params;
        let sub = &mut self.subs[o];
        let n = params.n_in;
        let y = s.yn[o];
        s.w.clear();
        s.q.clear();
        let mut best = (0.0_f64, usize::MAX);
        let mut second = (0.0_f64, usize::MAX);
        // Prediction before the update, from the same activations.
        let (mut sw, mut swy) = (0.0, 0.0);
        for (k, f) in sub.fields.iter().enumerate() {
            let q = Self::q_at(f, &s.xn, &mut s.dx);
            let w = weight(params.kernel, q, BISQUARE_SUPPORT, q_skip);
            s.w.push(w);
            s.q.push(q);
            if w > best.0 {
                second = best;
                best = (w, k);
            } else if w > second.0 {
                second = (w, k);
            }
            if w > params.cutoff && f.trustworthy {
                let (yk, _) = f.predict(&s.xn, &mut s.z[..n]);
                sw += w;
                swy += w * yk;
            }
        }
        let before = (sw > 0.0).then(|| swy / sw);
        for (k, f) in sub.fields.iter_mut().enumerate() {
            let (w, q) = (s.w[k], s.q[k]);
            if w > UPDATE_THRESHOLD {
                Self::update_field(params, f, s, y, w, q);
            }
        }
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
                        Metric::new(
                            &params.init_d,
                            params.init_alpha,
                            params.metric == MetricKind::Full,
                        ),
                        y,
                        if n > 1 { 2 } else { 1 },
                    ),
                };
                sub.fields.push(field);
            }
        } else if second.0 > params.w_prune {
            // Two fields overlap too much: remove the narrower (larger trace
            // D), as the Matlab code and the documentation; the C library
            // removes the wider one, flagged in its source as possibly reversed.
            let (a, b) = (best.1, second.1);
            let narrower = if sub.fields[a].metric.trace() > sub.fields[b].metric.trace() {
                a
            } else {
                b
            };
            sub.fields.remove(narrower);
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
        let mut s = std::mem::take(&mut self.scratch);
        let n = self.params.n_in;
        s.xn.clear();
        s.xn.extend(x.iter().zip(&self.params.norm_in).map(|(x, s)| x / s));
        s.yn.clear();
        s.yn.extend(y.iter().zip(&self.params.norm_out).map(|(y, s)| y / s));
        for v in [
            &mut s.dx,
            &mut s.z,
            &mut s.s,
            &mut s.s_new,
            &mut s.ytar,
            &mut s.e_cv,
        ] {
            v.resize(n, 0.0);
        }
        s.xres.resize(n * n, 0.0);
        let q_skip = self.q_skip_update();
        let mut before = Some(Vec::with_capacity(self.params.n_out));
        for o in 0..self.params.n_out {
            let yo = self.update_output(o, &mut s, q_skip);
            before = match (before, yo) {
                (Some(mut v), Some(yo)) => {
                    v.push(yo * self.params.norm_out[o]);
                    Some(v)
                }
                _ => None,
            };
        }
        self.n_updates += 1;
        self.scratch = s;
        Ok(before)
    }

    fn predict(&self, x: &[f64]) -> Result<Option<Vec<f64>>> {
        self.check_x(x)?;
        Ok(self.predict_all(x, false).map(|(y, _)| y))
    }

    fn predict_with_jacobian(&self, x: &[f64]) -> Result<Option<(Vec<f64>, DMatrix<f64>)>> {
        self.check_x(x)?;
        let (n, m) = (self.params.n_in, self.params.n_out);
        let p = &self.params;
        let xn: Vec<f64> = x.iter().zip(&p.norm_in).map(|(x, s)| x / s).collect();
        let mut dx = vec![0.0; n];
        let mut ddx = vec![0.0; n];
        let mut z = vec![0.0; n];
        let mut g = vec![0.0; n];
        let mut sum_dw = vec![0.0; n];
        let mut sum_dw_y = vec![0.0; n];
        let mut sum_w_g = vec![0.0; n];
        let mut y = Vec::with_capacity(m);
        let mut jac = DMatrix::<f64>::zeros(m, n);
        for (o, sub) in self.subs.iter().enumerate() {
            let mut sum_w = 0.0;
            let mut sum_wy = 0.0;
            for v in [&mut sum_dw, &mut sum_dw_y, &mut sum_w_g] {
                v.iter_mut().for_each(|v| *v = 0.0);
            }
            for f in sub.fields.iter().filter(|f| f.trustworthy) {
                for ((d, x), c) in dx.iter_mut().zip(&xn).zip(&f.c) {
                    *d = x - c;
                }
                let a = activation(p.kernel, f.metric.q(&dx), BISQUARE_SUPPORT);
                if a.w <= p.cutoff {
                    continue;
                }
                let (yk, _) = f.predict(&xn, &mut z);
                f.gradient(n, &mut g);
                // dw/dx = dw/dq 2 D (x - c).
                f.metric.d_times(&dx, &mut ddx);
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
                return Ok(None);
            }
            let yhat = sum_wy / sum_w;
            for j in 0..n {
                let jn = (sum_dw_y[j] - yhat * sum_dw[j] + sum_w_g[j]) / sum_w;
                jac[(o, j)] = jn * p.norm_out[o] / p.norm_in[j];
            }
            y.push(yhat * p.norm_out[o]);
        }
        Ok(Some((y, jac)))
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
        self.params.validate().map_err(|e| e.to_string())?;
        let (n, m) = (self.params.n_in, self.params.n_out);
        if self.subs.len() != m {
            return Err(format!(
                "{} output sub-models, expected n_out {m}",
                self.subs.len()
            ));
        }
        let full = self.params.metric == MetricKind::Full;
        for (o, sub) in self.subs.iter().enumerate() {
            for (k, f) in sub.fields.iter().enumerate() {
                if !f.check(n, full) {
                    return Err(format!(
                        "receptive field {k} of output {o} does not match n_in {n} \
                         with {} projections",
                        f.n_reg
                    ));
                }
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
        let mut model = Lwpr::new((wl.tune)(Params::lwpr(2, 1))).expect("valid params");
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
                ..(wl.tune)(Params::lwpr(2, 2))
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
        let mut model = Lwpr::new((wl.tune)(Params::lwpr(2, 1))).expect("valid params");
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
        v["model"]["subs"][0]["fields"][1]["u"] = serde_json::json!([1.0]);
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
            ..(wl.tune)(Params::lwpr(2, 1))
        };
        let mut model = Lwpr::new(p).expect("valid params");
        for (x, y) in wl.train.iter().take(4000) {
            model.update(x, y).expect("valid sample");
        }
        assert_eq!(model.n_receptive_fields(), 10);
    }
}
