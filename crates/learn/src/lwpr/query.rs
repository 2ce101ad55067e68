//! Predictions: the blend of the active fields, the analytic Jacobian and
//! the confidence bound, with per-thread query buffers.

use super::*;

/// Buffers of the `&self` queries.
pub(super) struct Query {
    /// Normalised x, then the residual input z.
    pub(super) xz: Vec<f64>,
    pub(super) scan: ScanBufs,
}

thread_local! {
    static QUERY: RefCell<Query> = const {
        RefCell::new(Query {
            xz: Vec::new(),
            scan: ScanBufs {
                q: Vec::new(),
                active: Vec::new(),
                buf: Vec::new(),
                z: Vec::new(),
            },
        })
    };
}

impl Lwpr {
    /// Runs `body` with the normalised input and the query buffers.
    pub(super) fn with_query<T>(
        &self,
        x: &[f64],
        body: impl FnOnce(&[f64], &mut [f64], &mut ScanBufs) -> T,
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
            body(xn, z, &mut buf.scan)
        })
    }

    /// [`Self::blend`] with `n_in` a compile-time constant where the
    /// learner has one (1-4 and 10 inputs).
    pub(super) fn blend_dispatch(
        &self,
        sub: &SubModel,
        xn: &[f64],
        z: &mut [f64],
        bufs: &mut ScanBufs,
        want_conf: bool,
    ) -> Option<(f64, f64)> {
        match self.params.n_in {
            1 => self.blend::<1>(sub, xn, z, bufs, want_conf),
            2 => self.blend::<2>(sub, xn, z, bufs, want_conf),
            3 => self.blend::<3>(sub, xn, z, bufs, want_conf),
            4 => self.blend::<4>(sub, xn, z, bufs, want_conf),
            10 => self.blend::<10>(sub, xn, z, bufs, want_conf),
            _ => self.blend::<0>(sub, xn, z, bufs, want_conf),
        }
    }

    /// Weighted mean of the trustworthy fields of one output above the
    /// cutoff, normalised units, and the confidence bound when asked for:
    /// conf = sqrt|sum w sigma^2 + sum w y_k^2 - sum w yhat^2| / sum w, with
    /// sigma^2 = sum_e_cv2_R / (sum_w_R - SSp) (1 + w sum s_r^2 / SSs2_r).
    /// None when no field qualifies.
    pub(super) fn blend<const N: usize>(
        &self,
        sub: &SubModel,
        xn: &[f64],
        z: &mut [f64],
        bufs: &mut ScanBufs,
        want_conf: bool,
    ) -> Option<(f64, f64)> {
        let p = &self.params;
        let (n, full) = (dim::<N>(p.n_in), self.full());
        let q_skip = self.q_skip.1;
        let count = sub.scan::<N>(xn, full, false, q_limit(p.kernel, q_skip), bufs);
        let (mut sw, mut swy, mut swyy, mut swsig) = (0.0, 0.0, 0.0, 0.0);
        for &k in &bufs.active[..count] {
            let f = &sub.fields[k];
            let w = weight(p.kernel, bufs.q[k], BISQUARE_SUPPORT, q_skip);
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
    pub(super) fn jacobian_core(
        &self,
        x: &[f64],
        buf: &mut [f64],
        y: &mut [f64],
        jac: &mut [f64],
    ) -> bool {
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
    pub(super) fn predict_all(&self, x: &[f64], want_conf: bool) -> Option<(Vec<f64>, Vec<f64>)> {
        self.with_query(x, |xn, z, bufs| {
            let m = self.params.n_out;
            let mut y = Vec::with_capacity(m);
            let mut conf = Vec::with_capacity(if want_conf { m } else { 0 });
            for (sub, s) in self.subs.iter().zip(&self.params.norm_out) {
                let (yo, co) = self.blend_dispatch(sub, xn, z, bufs, want_conf)?;
                y.push(yo * s);
                if want_conf {
                    conf.push(co * s);
                }
            }
            Some((y, conf))
        })
    }
}
