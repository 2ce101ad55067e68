//! One receptive field: centre, metric, weighted means and the incremental
//! PLS state of its projections, and its prediction.

use super::*;

/// One receptive field of LWPR: centre c, metric D, weighted means, and the
/// incremental PLS state of Vijayakumar et al. (2005), Table 3, for
/// R = n_reg projections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Field {
    /// Centre c, weighted input mean x_0 and weighted input variance, n_in each.
    pub(super) x: Vec<f64>,
    pub(super) metric: Metric,
    /// Weighted output mean beta_0.
    pub(super) beta0: f64,
    pub(super) n_reg: usize,
    /// n_reg projection records (see the layout constants above).
    pub(super) proj: Vec<f64>,
    /// Discounted sum of w e^2 (the fitted, not cross-validated, error).
    pub(super) sum_e2: f64,
    /// Sufficient statistic of the confidence bound.
    pub(super) ssp: f64,
    pub(super) trustworthy: bool,
}

impl Field {
    /// A fresh field at `c` with `n_reg` projections along the first input
    /// axes (U = P = the first n_reg columns of I).
    pub(super) fn new(
        params: &Params,
        c: &[f64],
        metric: Metric,
        beta0: f64,
        n_reg: usize,
    ) -> Self {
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
    pub(super) fn c(&self, n: usize) -> &[f64] {
        &self.x[..n]
    }

    #[inline]
    pub(super) fn rec(&self, r: usize, n: usize) -> &[f64] {
        &self.proj[r * stride(n)..(r + 1) * stride(n)]
    }

    #[inline]
    pub(super) fn get(&self, r: usize, n: usize, k: usize) -> f64 {
        self.proj[r * stride(n) + k]
    }

    /// Projections used for prediction: the newest one is left out until it
    /// has seen more than 2 n_in samples (the library's safety heuristic).
    #[inline]
    pub(super) fn n_used(&self, n: usize) -> usize {
        if self.get(self.n_reg - 1, n, N_DATA) <= 2.0 * n as f64 {
            self.n_reg - 1
        } else {
            self.n_reg
        }
    }

    /// Local prediction beta_0 + sum_r beta_r s_r at `xn` (normalised), with
    /// sum_r s_r^2 / SSs2_r for the confidence bound. `z` is scratch of n_in.
    #[inline(always)]
    pub(super) fn predict<const N: usize>(&self, xn: &[f64], z: &mut [f64]) -> (f64, f64) {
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
    pub(super) fn gradient(&self, n: usize, adj: &mut [f64]) {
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
    pub(super) fn push_projection(&mut self, params: &Params, n_data: f64) {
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

    pub(super) fn heap_bytes(&self) -> usize {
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
}
