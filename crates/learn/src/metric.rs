//! The distance metric D = M^T M of a receptive field and its adaptation by
//! stochastic gradient descent on the penalised leave-one-out cost, with the
//! optional IDBD meta learning of the rates (Schaal & Atkeson 1998, eqs. 7-14;
//! Vijayakumar et al. 2005, section 3.2). Shared by RFWR and LWPR.

use serde::{Deserialize, Serialize};

use crate::persist::check_values;

/// `$f::<G.., R>(args)` for every row R < 20 of a triangle (rows past its
/// size return at once).
macro_rules! fixed_rows {
    ($f:ident, [$($g:ident),*], $args:tt) => {
        fixed_rows!(@ $f, [$($g),*], $args;
            0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19)
    };
    (@ $f:ident, $g:tt, $args:tt; $($r:literal)*) => {
        $(fixed_rows!(# $f, $g, $r, $args);)*
    };
    (# $f:ident, [$($g:ident),*], $r:literal, $args:tt) => {
        $f::<$($g,)* $r> $args
    };
}

pub(crate) use fixed_rows;

/// How an element whose step is too large is treated (the references differ).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SafetyStyle {
    /// `rfwr.m`: a step with |delta M| > 0.1 max|M| halves that rate and
    /// is still taken (halved).
    HalveAndStep,
    /// LWPR library: a step with delta M > 0.1 max|M| (one-sided: only a
    /// step that shrinks M) halves that rate and is skipped this time.
    HalveAndSkip,
}

impl SafetyStyle {
    /// Whether the step `delta` (M -= delta) is too large for `limit` =
    /// 0.1 max|M|.
    #[inline(always)]
    fn too_large(self, delta: f64, limit: f64) -> bool {
        match self {
            Self::HalveAndStep => delta.abs() > limit,
            Self::HalveAndSkip => delta > limit,
        }
    }
}

/// One gradient step's inputs, computed by the learner from its local
/// regression statistics.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MetricStep {
    /// Derivatives of the activation by q at the sample.
    pub dwdq: f64,
    pub d2wdq2: f64,
    /// dJ1/dw, the derivative of the leave-one-out cost by the activation.
    pub dj1dw: f64,
    /// d2J1/dw2, for the (dw/dM)^2 term of the meta learning's second
    /// derivative (the LWPR library's; 0 leaves the term out, as `rfwr.m`).
    pub d2j1dw2: f64,
    /// w / W, weight of the penalty term.
    pub w_over_sum_w: f64,
    /// penalty / n_in.
    pub penalty: f64,
    /// Transient multiplier (sum_e2 / sum_e_cv2)^4 (clipped or not by caller).
    pub transient: f64,
    pub meta: Option<f64>,
    pub safety: SafetyStyle,
}

impl MetricStep {
    /// When the IDBD memory h is updated, if at all: (before the safety
    /// rule, after it). The LWPR library updates h first, with the rate
    /// before any halving, and leaves b = ln(alpha) as it was, so that a
    /// halving lasts one step; RFWR halves first, sets b = ln(alpha) and
    /// updates h with the halved rate.
    #[inline(always)]
    fn h_update(&self) -> (bool, bool) {
        let meta = self.meta.is_some();
        match self.safety {
            SafetyStyle::HalveAndSkip => (meta, false),
            SafetyStyle::HalveAndStep => (false, meta),
        }
    }
}

/// Distance metric: M (upper triangular), D = M^T M, and per-element
/// learning rates alpha, with IDBD state (b = ln alpha, h).
///
/// Diagonal metrics store n elements. Full ones store M, alpha, b and h as
/// the upper triangle row by row ([`tri`] elements, (r, l) at
/// [`tri_at`]), which is all there is of them, and D as n*n row-major
/// (the gradient streams its rows whole).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, from = "MetricFile")]
pub(crate) struct Metric {
    pub full: bool,
    pub n: usize,
    pub m: Vec<f64>,
    pub d: Vec<f64>,
    pub alpha: Vec<f64>,
    pub b: Vec<f64>,
    pub h: Vec<f64>,
}

/// Elements of an n x n upper triangle.
#[inline(always)]
pub(crate) const fn tri(n: usize) -> usize {
    n * (n + 1) / 2
}

/// Where (r, l), l >= r, of an n x n upper triangle stored row by row is.
#[inline(always)]
pub(crate) const fn tri_at(n: usize, r: usize, l: usize) -> usize {
    r * (2 * n - r + 1) / 2 + l - r
}

/// A metric as files hold it. Files before format version 4 store a full
/// metric's M, alpha, b and h as n*n row-major, whose upper triangle is
/// taken (the rest was never read); shapes that fit neither layout are
/// kept as they are, for `is_consistent` to reject.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MetricFile {
    full: bool,
    n: usize,
    m: Vec<f64>,
    d: Vec<f64>,
    alpha: Vec<f64>,
    b: Vec<f64>,
    h: Vec<f64>,
}

impl From<MetricFile> for Metric {
    fn from(f: MetricFile) -> Self {
        let n = f.n;
        let square = |v: Vec<f64>| {
            if f.full && n > 1 && v.len() == n * n {
                (0..n)
                    .flat_map(|r| v[r * n + r..(r + 1) * n].to_vec())
                    .collect()
            } else {
                v
            }
        };
        Self {
            full: f.full,
            n,
            m: square(f.m),
            d: f.d,
            alpha: square(f.alpha),
            b: square(f.b),
            h: square(f.h),
        }
    }
}

impl Metric {
    /// A metric with diagonal `init_d` and all rates `init_alpha`.
    pub fn new(init_d: &[f64], init_alpha: f64, full: bool) -> Self {
        let n = init_d.len();
        let (len, d_len) = if full { (tri(n), n * n) } else { (n, n) };
        let mut m = vec![0.0; len];
        let mut d = vec![0.0; d_len];
        for (i, &di) in init_d.iter().enumerate() {
            let (k, kd) = if full {
                (tri_at(n, i, i), i * n + i)
            } else {
                (i, i)
            };
            m[k] = di.sqrt();
            d[kd] = di;
        }
        let b0 = (init_alpha + 1e-10).ln();
        Self {
            full,
            n,
            m,
            d,
            alpha: vec![init_alpha; len],
            b: vec![b0; len],
            h: vec![0.0; len],
        }
    }

    /// Number of stored elements of M, alpha, b and h.
    pub fn len(&self) -> usize {
        if self.full {
            tri(self.n)
        } else {
            self.n
        }
    }

    /// Number of stored elements of D.
    fn d_len(&self) -> usize {
        if self.full {
            self.n * self.n
        } else {
            self.n
        }
    }

    /// True when all arrays have the length the shape asks for (the
    /// values: `check_values`).
    pub fn is_consistent(&self) -> bool {
        let len = self.len();
        self.d.len() == self.d_len()
            && [&self.m, &self.alpha, &self.b, &self.h]
                .iter()
                .all(|v| v.len() == len)
    }

    /// M_rl (l >= r for a full metric; r = l for a diagonal one).
    #[cfg(test)]
    pub fn m_at(&self, r: usize, l: usize) -> f64 {
        if self.full {
            self.m[tri_at(self.n, r, l)]
        } else {
            self.m[r]
        }
    }

    /// The numbers of a loaded metric (of consistent shape): all finite,
    /// the rates > 0, D's diagonal >= 0 (D = M^T M).
    pub fn check_values(&self, at: &str) -> std::result::Result<(), String> {
        for (name, v) in [
            ("m", &self.m),
            ("d", &self.d),
            ("b", &self.b),
            ("h", &self.h),
        ] {
            check_values(at, name, "finite", v, f64::is_finite)?;
        }
        check_values(at, "alpha", "in (0, inf)", &self.alpha, |v| {
            v > 0.0 && v.is_finite()
        })?;
        let diag: Vec<f64> = (0..self.n)
            .map(|i| self.d[if self.full { i * self.n + i } else { i }])
            .collect();
        check_values(
            at,
            "diagonal of d",
            "finite and >= 0",
            &diag,
            crate::persist::non_negative,
        )
    }

    /// q = dx^T D dx. O(n) for a diagonal metric.
    #[inline]
    pub fn q(&self, dx: &[f64]) -> f64 {
        if self.full {
            // no bound: the sum runs to the end
            self.full_q_within(dx, f64::INFINITY)
                .unwrap_or(f64::INFINITY)
        } else {
            self.d.iter().zip(dx).map(|(d, x)| d * x * x).sum()
        }
    }

    /// q = (x - c)^T D (x - c), or None as soon as a partial sum exceeds
    /// `limit` (every term is >= 0, so q would too): far fields cost a few
    /// dimensions instead of n. Where it returns Some, the value equals
    /// [`Metric::q`] of `x - c` to the bit (same terms, same order).
    /// `dx`: scratch of length n (a full metric needs x - c whole).
    #[inline]
    pub fn q_within(&self, x: &[f64], c: &[f64], dx: &mut [f64], limit: f64) -> Option<f64> {
        if self.full {
            for ((o, x), c) in dx.iter_mut().zip(x).zip(c) {
                *o = x - c;
            }
            self.full_q_within(dx, limit)
        } else {
            // Two terms between tests: half the branches, and the partial
            // sums stay the same (the test is exact at any stride).
            let n = self.d.len().min(x.len()).min(c.len());
            let term = |i: usize| {
                let v = x[i] - c[i];
                self.d[i] * v * v
            };
            let mut q = 0.0;
            let mut i = 0;
            while i + 1 < n {
                q += term(i);
                q += term(i + 1);
                if q > limit {
                    return None;
                }
                i += 2;
            }
            if i < n {
                q += term(i);
                if q > limit {
                    return None;
                }
            }
            Some(q)
        }
    }

    /// q = |M dx|^2 row by row (M upper triangular), None once a partial
    /// sum exceeds `limit`.
    #[inline]
    fn full_q_within(&self, dx: &[f64], limit: f64) -> Option<f64> {
        let n = self.n;
        let mut q = 0.0;
        for r in 0..n {
            let at = tri_at(n, r, r);
            let row = &self.m[at..at + n - r];
            let z: f64 = row.iter().zip(&dx[r..n]).map(|(m, x)| m * x).sum();
            q += z * z;
            if q > limit {
                return None;
            }
        }
        Some(q)
    }

    /// out = D dx (for the Jacobian of the activation).
    pub fn d_times(&self, dx: &[f64], out: &mut [f64]) {
        if self.full {
            let n = self.n;
            for (i, o) in out.iter_mut().enumerate() {
                *o = self.d[i * n..(i + 1) * n]
                    .iter()
                    .zip(dx)
                    .map(|(a, b)| a * b)
                    .sum();
            }
        } else {
            for ((o, d), x) in out.iter_mut().zip(&self.d).zip(dx) {
                *o = d * x;
            }
        }
    }

    /// trace(D): larger means a narrower receptive field.
    pub fn trace(&self) -> f64 {
        if self.full {
            (0..self.n).map(|i| self.d[i * self.n + i]).sum()
        } else {
            self.d.iter().sum()
        }
    }

    /// One gradient step on M, then D = M^T M. `dx` = x - c (normalised).
    #[inline]
    pub fn step(&mut self, dx: &[f64], s: &MetricStep) {
        if self.full {
            // No allocation up to n = 16.
            let mut stack = [0.0; Self::full_scratch(16)];
            let mut heap = Vec::new();
            let len = Self::full_scratch(self.n);
            let buf: &mut [f64] = if len <= stack.len() {
                &mut stack[..len]
            } else {
                heap.resize(len, 0.0);
                &mut heap
            };
            self.step_full_any::<0>(dx, None, s, buf);
        } else if s.meta.is_none() {
            self.step_diagonal(dx, s);
        } else {
            self.step_diagonal_meta(dx, s);
        }
    }

    /// Scratch length of [`Metric::step_full_any`] for n inputs.
    pub const fn full_scratch(n: usize) -> usize {
        2 * tri(n) + 2 * n + n * n
    }

    /// `step` of a full metric, `buf` scratch of [`Metric::full_scratch`],
    /// with n = N where N > 0 (loops of constant length) or any n for
    /// N = 0: the order of `step_full` (all gradients, then the meta
    /// updates, then their `exp`s, then the steps), over slices.
    ///
    /// Speed: (M D)_rl = sum_j M_rj D_jl (row j of D, D symmetric) and
    /// D_ij = sum_k M_ki M_kj (row k of M) are sums of scaled rows
    /// ([`sum_scaled_rows`]: blocks of elements in registers, no long
    /// chain of dependent additions). Each element's sum keeps its terms and
    /// their order (from -0.0, as `Iterator::sum`), so the bits are those of
    /// `step_reference`. The per-element updates run over the packed
    /// triangle in one loop.
    ///
    /// `z`: z_r = (M dx)_r, r = 1..n, where the caller has them (LWPR's
    /// activation scan computes them, with the same terms in the same
    /// order: the same bits), else computed here.
    #[inline(always)]
    pub fn step_full_any<const N: usize>(
        &mut self,
        dx: &[f64],
        z: Option<&[f64]>,
        s: &MetricStep,
        buf: &mut [f64],
    ) {
        let n = if N > 0 { N } else { self.n };
        // The sizes of the visuo-arm map (10) and of the 20-input stream.
        match n {
            10 => return self.step_full_fixed::<10, 55, 100>(dx, z, s, buf),
            20 => return self.step_full_fixed::<20, 210, 400>(dx, z, s, buf),
            _ => {}
        }
        debug_assert!(self.full && self.n == n);
        let (t, nn) = (tri(n), n * n);
        let dx = &dx[..n];
        let (dj, rest) = buf[..Self::full_scratch(n)].split_at_mut(t);
        let (d2j, rest) = rest.split_at_mut(t);
        let (md, rest) = rest.split_at_mut(n);
        let (diag, square) = rest.split_at_mut(n);
        let (m, d) = (&mut self.m[..t], &mut self.d[..nn]);
        let (alpha, b, h) = (&mut self.alpha[..t], &mut self.b[..t], &mut self.h[..t]);
        let limit = 0.1 * m.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        for i in 0..n {
            diag[i] = d[i * n + i];
        }
        let k_pen = 4.0 * s.penalty;
        for r in 0..n {
            // Row r of M's upper triangle and what goes with it, len long.
            let len = n - r;
            let at = tri_at(n, r, r);
            let row = &m[at..at + len];
            let dxr = &dx[r..r + len];
            let z = match z {
                Some(z) => z[r],
                None => {
                    let mut z = -0.0;
                    for l in 0..len {
                        z += row[l] * dxr[l];
                    }
                    z
                }
            };
            let mut row_sq = -0.0;
            for l in 0..len {
                row_sq += row[l].powi(2);
            }
            // md_l = (M D)_r,r+l, j ascending; D symmetric: row r + j of D.
            let md = &mut md[..len];
            let d_rows = d[(r * n)..].chunks_exact(n).map(|c| &c[r..]);
            sum_scaled_rows(md, row.iter().copied().zip(d_rows));
            let (dj, d2j, diag) = (&mut dj[at..at + len], &mut d2j[at..at + len], &diag[r..]);
            if s.meta.is_none() {
                // Only IDBD reads the second derivatives.
                for l in 0..len {
                    let dq = 2.0 * z * dxr[l];
                    dj[l] = s.dwdq * dq * s.dj1dw + s.w_over_sum_w * (k_pen * md[l]);
                }
                continue;
            }
            for l in 0..len {
                let x = dxr[l];
                let dq = 2.0 * z * x;
                let d2q = 2.0 * x * x;
                let dj2 = k_pen * md[l];
                let d2j2 = k_pen * (diag[l] + row[l].powi(2) + row_sq);
                (dj[l], d2j[l]) = grad(s, dq, d2q, dj2, d2j2);
            }
        }
        meta_steps(s, &dj[..t], &h[..t], &mut b[..t], &mut alpha[..t]);
        apply_steps(
            s,
            (&mut m[..], &mut alpha[..], &mut b[..], &mut h[..]),
            (&dj[..], &d2j[..]),
            limit,
        );
        // D = M^T M: D_ij = sum_{k <= i} M_ki M_kj (j >= i), k ascending,
        // from rows of M in n x n (`square`, upper triangle only), where
        // row k from column i starts at k n + i.
        let square = &mut square[..nn];
        for r in 0..n {
            let at = tri_at(n, r, r);
            square[r * n + r..(r + 1) * n].copy_from_slice(&m[at..at + n - r]);
        }
        for i in 0..n {
            let d_i = &mut d[i * n + i..(i + 1) * n];
            let m_rows = square.chunks_exact(n).take(i + 1).map(|c| (c[i], &c[i..]));
            sum_scaled_rows(d_i, m_rows);
        }
        mirror_upper(d, n);
    }

    /// `step_full_any` for n = N a constant (T = tri(N), NN = N N), with
    /// the same operations in the same order: each row of the triangle in
    /// code of its own with the row a constant, so that every loop has a
    /// constant length and every index is a constant (no bounds checks, no
    /// loop counters; in `step_full_any` these were a third of the step).
    /// Not inlined: in the learner's update the unrolled rows would bloat
    /// its code past what the compiler optimises well.
    #[inline(never)]
    fn step_full_fixed<const N: usize, const T: usize, const NN: usize>(
        &mut self,
        dx: &[f64],
        z: Option<&[f64]>,
        s: &MetricStep,
        buf: &mut [f64],
    ) {
        const { assert!(T == tri(N) && NN == N * N) };
        debug_assert!(self.full && self.n == N);
        let fixed = "a full metric of N inputs";
        let dx: &[f64; N] = dx[..N].try_into().expect(fixed);
        let m: &mut [f64; T] = (&mut self.m[..T]).try_into().expect(fixed);
        let d: &mut [f64; NN] = (&mut self.d[..NN]).try_into().expect(fixed);
        let alpha: &mut [f64; T] = (&mut self.alpha[..T]).try_into().expect(fixed);
        let b: &mut [f64; T] = (&mut self.b[..T]).try_into().expect(fixed);
        let h: &mut [f64; T] = (&mut self.h[..T]).try_into().expect(fixed);
        let limit = 0.1 * max_abs(m);
        let z: [f64; N] = match z {
            Some(z) => z[..N].try_into().expect(fixed),
            None => {
                let mut z = [0.0; N];
                fixed_rows!(fixed_z_row, [N, T], (m, dx, &mut z));
                z
            }
        };
        // The gradients in the caller's scratch: local arrays would be
        // zeroed first, each step.
        let (dj, rest) = buf[..Self::full_scratch(N)].split_at_mut(T);
        let dj: &mut [f64; T] = dj.try_into().expect(fixed);
        let d2j: &mut [f64; T] = (&mut rest[..T]).try_into().expect(fixed);
        fixed_rows!(
            fixed_grad_row,
            [N, T, NN],
            (m, d, dx, &z, s, (&mut *dj, &mut *d2j))
        );
        meta_steps(s, &dj[..], &h[..], &mut b[..], &mut alpha[..]);
        apply_steps(s, (m, alpha, b, h), (dj, d2j), limit);
        fixed_rows!(fixed_d_row, [N, T, NN], (m, d));
    }

    /// `step` of a full metric with n = N > 0 a constant (the learners'
    /// small-input paths): `step_reference` with the loops unrolled and no
    /// bounds checks. Sums start from -0.0 as `Iterator::sum` does.
    ///
    /// Every element's gradient depends only on the old M and D (a row's
    /// steps change only that row, whose gradients come first), so all are
    /// taken first; then the meta updates of all elements, then their
    /// `exp`s, then the steps. Each element sees the operations of `apply`
    /// in their order, so the results are the same, but the `exp` calls
    /// follow one another and the state between them is in local arrays.
    #[inline(always)]
    pub fn step_full<const N: usize>(&mut self, dx: &[f64], s: &MetricStep) {
        debug_assert!(self.full && self.n == N && dx.len() == N);
        let (t, nn) = (tri(N), N * N);
        let dx: [f64; N] = std::array::from_fn(|i| dx[i]);
        // The packed triangles into square arrays (0 below the diagonal).
        let load = |v: &[f64]| -> [[f64; N]; N] {
            let v = &v[..t];
            std::array::from_fn(|r| {
                std::array::from_fn(|l| if l >= r { v[tri_at(N, r, l)] } else { 0.0 })
            })
        };
        let d: [[f64; N]; N] = {
            let v = &self.d[..nn];
            std::array::from_fn(|r| std::array::from_fn(|l| v[r * N + l]))
        };
        let mut m = load(&self.m);
        let (mut alpha, mut b, mut h) = (load(&self.alpha), load(&self.b), load(&self.h));
        let limit = 0.1 * m.iter().flatten().fold(0.0_f64, |a, v| a.max(v.abs()));
        let mut g = [[(0.0, 0.0); N]; N];
        for r in 0..N {
            let mut z = -0.0;
            for l in r..N {
                z += m[r][l] * dx[l];
            }
            let mut row_sq = -0.0;
            for j in r..N {
                row_sq += m[r][j].powi(2);
            }
            for l in r..N {
                let mut md = -0.0;
                for j in r..N {
                    md += m[r][j] * d[j][l];
                }
                let dq = 2.0 * z * dx[l];
                let d2q = 2.0 * dx[l] * dx[l];
                let dj2 = 4.0 * s.penalty * md;
                let d2j2 = 4.0 * s.penalty * (d[l][l] + m[r][l].powi(2) + row_sq);
                g[r][l] = grad(s, dq, d2q, dj2, d2j2);
            }
        }
        let tm = s.transient;
        if let Some(rate) = s.meta {
            for r in 0..N {
                for l in r..N {
                    let step = (rate * tm * g[r][l].0 * h[r][l]).clamp(-0.1, 0.1);
                    b[r][l] = (b[r][l] - step).clamp(-10.0, 10.0);
                }
            }
            for r in 0..N {
                for l in r..N {
                    alpha[r][l] = exp_meta(b[r][l]);
                }
            }
        }
        let (h_first, h_last) = s.h_update();
        for r in 0..N {
            for l in r..N {
                let (djdm, d2jdm2) = g[r][l];
                let a = &mut alpha[r][l];
                if h_first {
                    h[r][l] = h[r][l] * (1.0 - *a * d2jdm2 * tm).max(0.0) - *a * djdm * tm;
                }
                let mut delta = *a * tm * djdm;
                if s.safety.too_large(delta, limit) {
                    *a *= 0.5;
                    if h_last {
                        b[r][l] = a.ln();
                    }
                    delta = match s.safety {
                        SafetyStyle::HalveAndStep => *a * tm * djdm,
                        SafetyStyle::HalveAndSkip => 0.0,
                    };
                }
                m[r][l] -= delta;
                if h_last {
                    h[r][l] = h[r][l] * (1.0 - *a * d2jdm2 * tm).max(0.0) - *a * djdm * tm;
                }
            }
        }
        let store = |v: &mut [f64], a: &[[f64; N]; N]| {
            let v = &mut v[..t];
            for r in 0..N {
                v[tri_at(N, r, r)..tri_at(N, r, r) + N - r].copy_from_slice(&a[r][r..]);
            }
        };
        store(&mut self.m, &m);
        store(&mut self.alpha, &alpha);
        store(&mut self.b, &b);
        store(&mut self.h, &h);
        let d = &mut self.d[..nn];
        for i in 0..N {
            for j in i..N {
                let mut v = -0.0;
                for k in 0..=i {
                    v += m[k][i] * m[k][j];
                }
                d[i * N + j] = v;
                d[j * N + i] = v;
            }
        }
    }

    /// The common case (diagonal, no meta) without the second derivatives
    /// that only IDBD needs: the hot path of every update. Inlined, so that
    /// for a constant n (the learners' small-input paths) the loops unroll
    /// and dx stays in registers.
    #[inline(always)]
    fn step_diagonal(&mut self, dx: &[f64], s: &MetricStep) {
        let n = dx.len();
        debug_assert_eq!(self.m.len(), n);
        let (m, d, alpha) = (&mut self.m[..n], &mut self.d[..n], &mut self.alpha[..n]);
        let limit = 0.1 * m.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let tm = s.transient;
        let k_w = s.dwdq * s.dj1dw * 2.0;
        let k_pen = s.w_over_sum_w * 4.0 * s.penalty;
        for i in 0..n {
            let (mk, x) = (m[i], dx[i]);
            let djdm = k_w * mk * x * x + k_pen * mk * d[i];
            let mut delta = alpha[i] * tm * djdm;
            if s.safety.too_large(delta, limit) {
                alpha[i] *= 0.5;
                delta = match s.safety {
                    SafetyStyle::HalveAndStep => alpha[i] * tm * djdm,
                    SafetyStyle::HalveAndSkip => 0.0,
                };
            }
            m[i] = mk - delta;
            d[i] = m[i] * m[i];
        }
    }

    /// Diagonal metrics with meta learning.
    fn step_diagonal_meta(&mut self, dx: &[f64], s: &MetricStep) {
        let n = self.n;
        let limit = 0.1 * self.m.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        for k in 0..n {
            let mk = self.m[k];
            let dq = 2.0 * mk * dx[k] * dx[k];
            let d2q = 2.0 * dx[k] * dx[k];
            let dj2 = 4.0 * s.penalty * mk * self.d[k];
            let d2j2 = 12.0 * s.penalty * mk * mk;
            let g = grad(s, dq, d2q, dj2, d2j2);
            self.apply(k, g, limit, s);
        }
        self.recompute_d();
    }

    /// The plain form of a full metric's step, element by element (the
    /// fast ones are checked against it): a row's gradients (from the old
    /// M and D), then its steps, then D = M^T M.
    #[cfg(test)]
    fn step_reference(&mut self, dx: &[f64], s: &MetricStep) {
        let n = self.n;
        let limit = 0.1 * self.m.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let mut row_grads = vec![(0.0, 0.0); n];
        let at = |r, l| tri_at(n, r, l);
        for r in 0..n {
            let z: f64 = (r..n).map(|l| self.m[at(r, l)] * dx[l]).sum();
            let row_sq: f64 = (r..n).map(|j| self.m[at(r, j)].powi(2)).sum();
            for l in r..n {
                let md: f64 = (r..n).map(|j| self.m[at(r, j)] * self.d[j * n + l]).sum();
                let dq = 2.0 * z * dx[l];
                let d2q = 2.0 * dx[l] * dx[l];
                let dj2 = 4.0 * s.penalty * md;
                let d2j2 =
                    4.0 * s.penalty * (self.d[l * n + l] + self.m[at(r, l)].powi(2) + row_sq);
                row_grads[l] = grad(s, dq, d2q, dj2, d2j2);
            }
            for l in r..n {
                self.apply(at(r, l), row_grads[l], limit, s);
            }
        }
        self.recompute_d();
    }

    /// Applies one element's step with the meta update and the safety rule.
    #[inline]
    fn apply(&mut self, k: usize, g: (f64, f64), limit: f64, s: &MetricStep) {
        let e = Elem {
            m: &mut self.m[k],
            alpha: &mut self.alpha[k],
            b: &mut self.b[k],
            h: &mut self.h[k],
        };
        apply_elem(e, g, limit, s);
    }

    fn recompute_d(&mut self) {
        let n = self.n;
        if self.full {
            for i in 0..n {
                for j in i..n {
                    // D_ij = sum_k M_ki M_kj, M upper triangular: k <= min(i, j) = i.
                    let v: f64 = (0..=i)
                        .map(|k| self.m[tri_at(n, k, i)] * self.m[tri_at(n, k, j)])
                        .sum();
                    self.d[i * n + j] = v;
                    self.d[j * n + i] = v;
                }
            }
        } else {
            for (d, m) in self.d.iter_mut().zip(&self.m) {
                *d = m * m;
            }
        }
    }
}

/// D's lower triangle from its upper one (n x n row-major).
#[inline(always)]
fn mirror_upper(d: &mut [f64], n: usize) {
    for i in 1..n {
        let (above, row) = d[..(i + 1) * n].split_at_mut(i * n);
        for (j, v) in row[..i].iter_mut().enumerate() {
            *v = above[j * n + i];
        }
    }
}

/// out_t = sum_j a_j row_j[t] over the terms (a_j, row_j), each sum from
/// -0.0 in the terms' order (as `Iterator::sum`), so the same bits as a
/// sum per element; in blocks of 8, 4, then 3, 2 or 1 outputs, whose
/// partial sums stay in registers while the rows stream by (the terms walk
/// their slices, no index arithmetic per term). Each row_j is at least as
/// long as `out`.
#[inline(always)]
fn sum_scaled_rows<'a>(out: &mut [f64], terms: impl Iterator<Item = (f64, &'a [f64])> + Clone) {
    let len = out.len();
    let mut t0 = 0;
    while t0 + 8 <= len {
        scaled_rows_block::<8>(out, t0, terms.clone());
        t0 += 8;
    }
    if t0 + 4 <= len {
        scaled_rows_block::<4>(out, t0, terms.clone());
        t0 += 4;
    }
    match len - t0 {
        3 => scaled_rows_block::<3>(out, t0, terms),
        2 => scaled_rows_block::<2>(out, t0, terms),
        1 => scaled_rows_block::<1>(out, t0, terms),
        _ => {}
    }
}

/// Outputs t0..t0 + W of [`sum_scaled_rows`].
#[inline(always)]
fn scaled_rows_block<'a, const W: usize>(
    out: &mut [f64],
    t0: usize,
    terms: impl Iterator<Item = (f64, &'a [f64])>,
) {
    let mut acc = [-0.0; W];
    for (a, row) in terms {
        let row = &row[t0..t0 + W];
        for t in 0..W {
            acc[t] += a * row[t];
        }
    }
    out[t0..t0 + W].copy_from_slice(&acc);
}

/// The largest |v| (0 for none; NaNs ignored, as `f64::max`), in four
/// independent chains: a maximum is the same in any order.
#[inline(always)]
fn max_abs(v: &[f64]) -> f64 {
    let mut acc = [0.0_f64; 4];
    let mut chunks = v.chunks_exact(4);
    // As a select, which is one instruction (a.max(x) tests for NaN too).
    let max = |a: f64, x: f64| if x > a { x } else { a };
    for c in &mut chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a = max(*a, x.abs());
        }
    }
    for x in chunks.remainder() {
        acc[0] = max(acc[0], x.abs());
    }
    max(max(acc[0], acc[1]), max(acc[2], acc[3]))
}

/// z_R = (M dx)_R for [`Metric::step_full_fixed`] (from -0.0, l
/// ascending, as `Iterator::sum`).
#[inline(always)]
fn fixed_z_row<const N: usize, const T: usize, const R: usize>(
    m: &[f64; T],
    dx: &[f64; N],
    z: &mut [f64; N],
) {
    if R >= N {
        return;
    }
    let at = tri_at(N, R, R);
    let mut v = -0.0;
    for l in R..N {
        v += m[at + l - R] * dx[l];
    }
    z[R] = v;
}

/// Row R of the gradients of [`Metric::step_full_fixed`]: the row's
/// squares and (M D)_Rl from whole rows of D, then dJ/dM_Rl (and
/// d2J/dM_Rl^2 with meta learning) from z_R, as `step_full_any` computes
/// them.
#[inline(always)]
fn fixed_grad_row<const N: usize, const T: usize, const NN: usize, const R: usize>(
    m: &[f64; T],
    d: &[f64; NN],
    dx: &[f64; N],
    z: &[f64; N],
    s: &MetricStep,
    (dj, d2j): (&mut [f64; T], &mut [f64; T]),
) {
    if R >= N {
        return;
    }
    let at = tri_at(N, R, R);
    let z = z[R];
    let mut row_sq = -0.0;
    for l in R..N {
        row_sq += m[at + l - R].powi(2);
    }
    let mut md = [-0.0; N];
    for j in R..N {
        let a = m[at + j - R];
        for l in R..N {
            md[l] += a * d[j * N + l];
        }
    }
    let k_pen = 4.0 * s.penalty;
    if s.meta.is_none() {
        for l in R..N {
            let dq = 2.0 * z * dx[l];
            dj[at + l - R] = s.dwdq * dq * s.dj1dw + s.w_over_sum_w * (k_pen * md[l]);
        }
    } else {
        for l in R..N {
            let x = dx[l];
            let dq = 2.0 * z * x;
            let d2q = 2.0 * x * x;
            let dj2 = k_pen * md[l];
            let d2j2 = k_pen * (d[l * N + l] + m[at + l - R].powi(2) + row_sq);
            (dj[at + l - R], d2j[at + l - R]) = grad(s, dq, d2q, dj2, d2j2);
        }
    }
}

/// Row I of D = M^T M for [`Metric::step_full_fixed`], D_Ij = sum_{k <=
/// I} M_kI M_kj (k ascending, from -0.0), stored with its mirror D_jI.
#[inline(always)]
fn fixed_d_row<const N: usize, const T: usize, const NN: usize, const I: usize>(
    m: &[f64; T],
    d: &mut [f64; NN],
) {
    if I >= N {
        return;
    }
    let mut acc = [-0.0; N];
    // The terms k as constants too: as a loop, the compiler left the last
    // rows' terms rolled, with their index arithmetic.
    fixed_rows!(fixed_d_term, [N, T, I], (m, &mut acc));
    for t in I..N {
        d[I * N + t] = acc[t];
        d[t * N + I] = acc[t];
    }
}

/// Term K of row I of [`fixed_d_row`]: acc_t += M_KI M_Kt for t >= I.
#[inline(always)]
fn fixed_d_term<const N: usize, const T: usize, const I: usize, const K: usize>(
    m: &[f64; T],
    acc: &mut [f64; N],
) {
    if K > I || I >= N {
        return;
    }
    let at = tri_at(N, K, I);
    let a = m[at];
    for t in I..N {
        acc[t] += a * m[at + t - I];
    }
}

/// `e^b` for the meta-learning log-rates b, which the update clamps to
/// [-10, 10]: within 2 ulp of the correctly rounded value there (the
/// tests check a dense grid), NaN for NaN. Cody-Waite reduction
/// `b = k ln 2 + r`, |r| <= ln 2 / 2, then the Taylor polynomial of degree
/// 13 (truncation below 1e-17) by Estrin's scheme, scaled by 2^k through
/// the exponent bits. Branch-free and call-free, so the loop over a
/// metric's 55 elements (10 inputs) vectorises: about 1.8x faster per
/// element than the system's `exp` here, where the `exp`s were about 40%
/// of a meta-learning update.
#[inline(always)]
pub(crate) fn exp_meta(b: f64) -> f64 {
    // 1.5 * 2^52: adding it rounds to an integer, which then sits in the
    // low bits of the sum's mantissa
    const ROUND: f64 = 6_755_399_441_055_744.0;
    // ln 2 split so that k * LN2_HI is exact for |k| < 2^11 (its low 21
    // mantissa bits are zero), LN2_LO the rest
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    const C: [f64; 14] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40_320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
        1.0 / 6_227_020_800.0,
    ];
    let t = b * std::f64::consts::LOG2_E + ROUND;
    let k = t - ROUND;
    let r = (b - k * LN2_HI) - k * LN2_LO;
    let r2 = r * r;
    let r4 = r2 * r2;
    let q0 = (C[0] + C[1] * r) + (C[2] + C[3] * r) * r2;
    let q1 = (C[4] + C[5] * r) + (C[6] + C[7] * r) * r2;
    let q2 = (C[8] + C[9] * r) + (C[10] + C[11] * r) * r2;
    let q3 = C[12] + C[13] * r;
    let p = (q0 + q1 * r4) + (q2 + q3 * r4) * (r4 * r4);
    // 2^k from k in the low bits of t (|k| <= 15 here)
    p * f64::from_bits(t.to_bits().wrapping_add(1023) << 52)
}

/// The meta update of a packed triangle's elements (IDBD, before the
/// steps): b <- clamp(b - clamp(rate t dJ/dM h)), alpha = exp(b). Inlined,
/// so the constant-row step keeps its constant lengths.
#[inline(always)]
fn meta_steps(s: &MetricStep, dj: &[f64], h: &[f64], b: &mut [f64], alpha: &mut [f64]) {
    let tm = s.transient;
    if let Some(rate) = s.meta {
        for ((b, &dj), &h) in b.iter_mut().zip(dj).zip(h) {
            let step = (rate * tm * dj * h).clamp(-0.1, 0.1);
            *b = (*b - step).clamp(-10.0, 10.0);
        }
        for (a, &b) in alpha.iter_mut().zip(b.iter()) {
            *a = exp_meta(b);
        }
    }
}

/// The steps of all elements of a metric (`apply_elem` without the meta
/// update, which came before): one loop per combination of the rules, so
/// that the rules' tests leave the loop and LWPR's safety rule is a
/// select, not a branch.
#[inline(always)]
fn apply_steps(
    s: &MetricStep,
    arrays: (&mut [f64], &mut [f64], &mut [f64], &mut [f64]),
    grads: (&[f64], &[f64]),
    limit: f64,
) {
    let tm = s.transient;
    match (s.safety, s.h_update()) {
        (SafetyStyle::HalveAndSkip, (true, _)) => {
            apply_steps_as::<true, false, true>(arrays, grads, tm, limit)
        }
        (SafetyStyle::HalveAndSkip, (false, _)) => {
            apply_steps_as::<false, false, true>(arrays, grads, tm, limit)
        }
        (SafetyStyle::HalveAndStep, (_, true)) => {
            apply_steps_as::<false, true, false>(arrays, grads, tm, limit)
        }
        (SafetyStyle::HalveAndStep, (_, false)) => {
            apply_steps_as::<false, false, false>(arrays, grads, tm, limit)
        }
    }
}

/// [`apply_steps`] for one combination: h updated before the safety rule
/// (H_FIRST) or after it (H_LAST), the rule halving and skipping (SKIP) or
/// halving and stepping.
#[inline(always)]
fn apply_steps_as<const H_FIRST: bool, const H_LAST: bool, const SKIP: bool>(
    (m, alpha, b, h): (&mut [f64], &mut [f64], &mut [f64], &mut [f64]),
    (dj, d2j): (&[f64], &[f64]),
    tm: f64,
    limit: f64,
) {
    let len = m.len();
    let (alpha, b, h, dj, d2j) = (
        &mut alpha[..len],
        &mut b[..len],
        &mut h[..len],
        &dj[..len],
        &d2j[..len],
    );
    for k in 0..len {
        let (djdm, d2jdm2) = (dj[k], d2j[k]);
        let a0 = alpha[k];
        // (1 - x).max(0.0) as a select: 1 - x is never -0.0, and a NaN
        // gives 0 either way.
        let keep = |a: f64| {
            let v = 1.0 - a * d2jdm2 * tm;
            if v > 0.0 {
                v
            } else {
                0.0
            }
        };
        if H_FIRST {
            h[k] = h[k] * keep(a0) - a0 * djdm * tm;
        }
        let delta = a0 * tm * djdm;
        let big = if SKIP {
            delta > limit
        } else {
            delta.abs() > limit
        };
        let a = if big { a0 * 0.5 } else { a0 };
        alpha[k] = a;
        if H_LAST && big {
            b[k] = a.ln();
        }
        m[k] -= match (big, SKIP) {
            (false, _) => delta,
            (true, true) => 0.0,
            (true, false) => a * tm * djdm,
        };
        if H_LAST {
            h[k] = h[k] * keep(a) - a * djdm * tm;
        }
    }
}

/// One element of a metric's arrays.
struct Elem<'a> {
    m: &'a mut f64,
    alpha: &'a mut f64,
    b: &'a mut f64,
    h: &'a mut f64,
}

/// One element's step (dJ/dM, d2J/dM2) with the meta update and the
/// safety rule.
#[inline(always)]
fn apply_elem(e: Elem<'_>, (djdm, d2jdm2): (f64, f64), limit: f64, s: &MetricStep) {
    let tm = s.transient;
    let (h_first, h_last) = s.h_update();
    if let Some(rate) = s.meta {
        let step = (rate * tm * djdm * *e.h).clamp(-0.1, 0.1);
        *e.b = (*e.b - step).clamp(-10.0, 10.0);
        *e.alpha = exp_meta(*e.b);
    }
    if h_first {
        *e.h = *e.h * (1.0 - *e.alpha * d2jdm2 * tm).max(0.0) - *e.alpha * djdm * tm;
    }
    let mut delta = *e.alpha * tm * djdm;
    if s.safety.too_large(delta, limit) {
        *e.alpha *= 0.5;
        if h_last {
            *e.b = e.alpha.ln();
        }
        delta = match s.safety {
            SafetyStyle::HalveAndStep => *e.alpha * tm * djdm,
            SafetyStyle::HalveAndSkip => 0.0,
        };
    }
    *e.m -= delta;
    if h_last {
        *e.h = *e.h * (1.0 - *e.alpha * d2jdm2 * tm).max(0.0) - *e.alpha * djdm * tm;
    }
}

/// dJ/dM and its diagonal second derivative for one element, from
/// dq/dM, d2q/dM2 and the penalty term's derivatives: d2J/dM2 = (w/W)
/// d2J2/dM2 + d2w/dM2 dJ1/dw + (dw/dM)^2 d2J1/dw2.
#[inline]
fn grad(s: &MetricStep, dq: f64, d2q: f64, dj2: f64, d2j2: f64) -> (f64, f64) {
    let dwdm = s.dwdq * dq;
    let d2wdm2 = s.d2wdq2 * dq * dq + s.dwdq * d2q;
    (
        dwdm * s.dj1dw + s.w_over_sum_w * dj2,
        s.w_over_sum_w * d2j2 + d2wdm2 * s.dj1dw + dwdm * dwdm * s.d2j1dw2,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_meta_rates_exp_is_within_2_ulp_on_the_clamped_range() {
        // a dense grid of [-10, 10] and its ends: the system's exp is within
        // 1 ulp of the correctly rounded value, so 3 ulp of it bounds ours
        // at 2 (measured: at most 2, 40% of points differ by 1)
        let n = 2_000_000;
        let mut worst = 0.0_f64;
        for i in 0..=n {
            let b = -10.0 + 20.0 * f64::from(i) / f64::from(n);
            let (ours, libm) = (exp_meta(b), b.exp());
            worst = worst.max(((ours - libm) / libm).abs());
        }
        assert!(worst <= 3.0 * f64::EPSILON, "relative error {worst:e}");
        assert_eq!(exp_meta(0.0), 1.0);
        assert!(exp_meta(f64::NAN).is_nan());
    }

    /// A deterministic full metric of size n, its M upper triangular, with
    /// non-trivial rates and IDBD memory.
    fn metric(n: usize, seed: &mut u64) -> Metric {
        let mut next = || {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (*seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut m = Metric::new(&vec![25.0; n], 250.0, true);
        for r in 0..n {
            for l in r..n {
                let k = tri_at(n, r, l);
                m.m[k] += next();
                m.alpha[k] *= 1.0 + next();
                m.b[k] += next();
                m.h[k] = next() * 1e-3;
            }
        }
        m.recompute_d();
        m
    }

    /// The plain step against `step` (any n) and, for N > 0, the step for
    /// a constant n (`step_full`, or `step_full_any` past 4), bit for bit,
    /// on n = max(N, n) inputs.
    fn check<const N: usize>(n: usize) {
        let n = n.max(N);
        let mut seed = 7 + n as u64;
        for case in 0..200 {
            let mut a = metric(n, &mut seed);
            let (mut b, mut c) = (a.clone(), a.clone());
            let dx: Vec<f64> = (0..n)
                .map(|i| 0.1 * (i as f64 + 1.0) - 0.013 * case as f64)
                .collect();
            let s = MetricStep {
                dwdq: -0.3 - 1e-3 * case as f64,
                d2wdq2: 0.15,
                dj1dw: 0.02 * (case as f64 - 100.0),
                d2j1dw2: 0.003 * (case % 7) as f64,
                w_over_sum_w: 0.01,
                penalty: 1e-6 / n as f64,
                transient: 0.9,
                meta: (case % 3 != 0).then_some(250.0),
                safety: if case % 2 == 0 {
                    SafetyStyle::HalveAndSkip
                } else {
                    SafetyStyle::HalveAndStep
                },
            };
            a.step_reference(&dx, &s);
            b.step(&dx, &s);
            let bits = |m: &Metric| {
                [&m.m, &m.d, &m.alpha, &m.b, &m.h]
                    .iter()
                    .flat_map(|v| v.iter().map(|x| x.to_bits()))
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&a), bits(&b), "step, n = {n}, case {case}");
            if N > 0 {
                if N <= 4 {
                    c.step_full::<N>(&dx, &s);
                } else {
                    let mut buf = vec![0.0; Metric::full_scratch(N)];
                    c.step_full_any::<N>(&dx, None, &s, &mut buf);
                }
                assert_eq!(bits(&a), bits(&c), "constant n = {N}, case {case}");
            }
        }
    }

    #[test]
    fn fast_full_steps_are_bit_identical_to_the_plain_one() {
        check::<1>(1);
        check::<2>(2);
        check::<3>(3);
        check::<4>(4);
        check::<10>(10);
        // the general step alone, for the robot streams' sizes and past
        // the 16 inputs of its stack scratch
        for n in [5, 10, 17, 20] {
            check::<0>(n);
        }
    }
}
