//! The update: per output, the mean and PLS update of each active field,
//! its distance metric, new fields and pruning.

use super::*;

/// Reusable buffers of one update, so the hot path does not allocate.
#[derive(Debug, Clone, Default)]
pub(super) struct Scratch {
    pub(super) xn: Vec<f64>,
    pub(super) yn: Vec<f64>,
    /// The activation scan of the current output.
    pub(super) scan: ScanBufs,
    /// The activations of the fields in `active`, and their mean updates'
    /// weights.
    pub(super) acts: Vec<Act>,
    /// Residual input for `Field::predict`.
    pub(super) z: Vec<f64>,
    /// The temporaries of one field update (see `split_temps`) for n_in > 4;
    /// smaller inputs keep them on the stack.
    pub(super) temps: Vec<f64>,
    /// Scratch of the full metric's step (`Metric::full_scratch`).
    pub(super) metric_buf: Vec<f64>,
}

/// An active field's activation w, and the weights of its mean update:
/// lw = lambda_0 sum_w_0 and inv = 1 / (lw + w).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Act {
    pub(super) w: f64,
    pub(super) lw: f64,
    pub(super) inv: f64,
}

/// What the second half of a field update (`finish_field`) needs from the
/// first (`start_field`). z_1 and 1 / SSs2_r are here for N > 0 and in the
/// field's temporaries otherwise.
#[derive(Debug, Clone, Copy)]
pub(super) struct Started<const N: usize> {
    pub(super) w: f64,
    pub(super) q: f64,
    /// y - beta_0 after the mean update.
    pub(super) y0: f64,
    /// The leave-one-out error of the last projection used for prediction.
    pub(super) e_cv: f64,
    /// lambda of the last projection.
    pub(super) lam_last: f64,
    /// Projections used for prediction.
    pub(super) used: usize,
    /// Whether the field has enough data for the error sums and the metric.
    pub(super) ready: bool,
    pub(super) z1: [f64; N],
    pub(super) inv_s2: [f64; N],
}

/// Number of n_in-long temporaries of one field update.
pub(super) const TEMPS: usize = 5;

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
pub(super) fn split_temps(
    buf: &mut [f64],
    n: usize,
) -> (&mut [f64], &mut [f64], &mut [f64], &mut [f64], &mut [f64]) {
    let (z, rest) = buf[..TEMPS * n].split_at_mut(n);
    let (z1, rest) = rest.split_at_mut(n);
    let (dx, rest) = rest.split_at_mut(n);
    let (s_new, inv_s2) = rest.split_at_mut(n);
    (z, z1, dx, s_new, inv_s2)
}

impl Lwpr {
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
    pub(super) fn start_field<const N: usize, const R: usize>(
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
    pub(super) fn finish_field<const N: usize, const R: usize, const F: bool>(
        params: &Params,
        f: &mut Field,
        xn: &[f64],
        temps: &mut [f64],
        (metric_buf, z_rows): (&mut [f64], (usize, &ScanBufs)),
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
            let bufs = (temps, metric_buf, z_rows);
            Self::update_metric::<N, R, F>(params, f, xn, bufs, started, e);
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
    pub(super) fn update_metric<const N: usize, const R: usize, const F: bool>(
        params: &Params,
        f: &mut Field,
        xn: &[f64],
        (temps, metric_buf, (k, scan)): (&mut [f64], &mut [f64], (usize, &ScanBufs)),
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
        if N > 0 && N <= 4 && F {
            f.metric.step_full::<N>(dx, &step);
        } else if f.metric.full {
            // z_r from the scan, which stores them for N > 4 (for N = 0 the
            // step computes them).
            let mut z = [0.0; N];
            let z = (N > 4 && scan.rows_z(k, &mut z)).then_some(&z[..]);
            f.metric.step_full_any::<N>(dx, z, &step, metric_buf);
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
    pub(super) fn finish_pending<const N: usize, const F: bool>(
        params: &Params,
        sub: &mut SubModel,
        xn: &[f64],
        temps: &mut [f64],
        metric_buf: &mut [f64],
        (k, scan): (usize, &ScanBufs),
        started: &Started<N>,
    ) {
        let mut stack = [[0.0; N]; TEMPS];
        let temps = if N > 0 {
            stack.as_flattened_mut()
        } else {
            temps
        };
        let f = &mut sub.fields[k];
        let bufs = (metric_buf, (k, scan));
        // n_reg is as start_field saw it: it changes only at the end.
        if N > 0 && f.n_reg == N {
            Self::finish_field::<N, N, F>(params, f, xn, temps, bufs, started);
        } else {
            Self::finish_field::<N, 0, F>(params, f, xn, temps, bufs, started);
        }
        if params.update_d {
            let full = F || sub.fields[k].metric.full;
            sub.sync_metric::<N>(k, params.n_in, full);
        }
    }

    /// Updates the fields of output `o` with (s.xn, y); returns the
    /// prediction before the update (normalised units), or None.
    ///
    /// F: the metric is full (used for N > 0 only). The full metric's step
    /// is inlined in the F paths alone, as in the others its code would cost
    /// the diagonal step registers (cross2d_c +250 instructions per update).
    pub(super) fn update_output<const N: usize, const F: bool>(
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
            N > 4,
            q_limit(params.kernel, q_skip),
            &mut s.scan,
        );
        // Activations from the scan before any update, and each field's
        // 1 / (lw + w), all first: the exp calls, the divisions and the first
        // reads of each field's memory are independent, so they overlap
        // instead of each one delaying the start of its field's update.
        if s.acts.len() < count {
            s.acts.resize(count, Act::default());
        }
        for (a, &k) in s.acts.iter_mut().zip(&s.scan.active[..count]) {
            let w = weight(params.kernel, s.scan.q[k], BISQUARE_SUPPORT, q_skip);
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
        for (&k, &a) in s.scan.active[..count].iter().zip(&s.acts[..count]) {
            let (q, w) = (s.scan.q[k], a.w);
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
                // For a constant n_in the temporaries are a local array, which the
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
                    Self::finish_pending::<N, F>(
                        params,
                        sub,
                        &s.xn,
                        theirs,
                        &mut s.metric_buf,
                        (kp, &s.scan),
                        &sp,
                    );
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
            let (buf, z) = (&mut s.metric_buf, &s.scan);
            Self::finish_pending::<N, F>(params, sub, &s.xn, temps, buf, (kp, z), &sp);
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
