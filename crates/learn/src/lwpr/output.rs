//! The receptive fields of one output (a sub-model), with the packed copy
//! of their centres and metrics that the activation scan reads.

use super::*;

/// The receptive fields of one output dimension (the library's
/// `LWPR_SubModel`): each output is learned independently.
///
/// `scan` holds each field's centre and metric (D's diagonal, or the full M)
/// for the activation scan, by component: component j of field k is at
/// j cap + k, so that the scan computes the q of several fields at once
/// (SIMD). It is derived state, rebuilt when a file is read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "SubModelFile")]
pub(super) struct SubModel {
    pub(super) fields: Vec<Field>,
    #[serde(skip)]
    pub(super) scan: Vec<f64>,
    /// Number of fields `scan` has room for.
    #[serde(skip)]
    pub(super) cap: usize,
}

/// What a sub-model file holds.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SubModelFile {
    pub(super) fields: Vec<Field>,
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
    pub(super) fn scan_stride(n: usize, full: bool) -> usize {
        if full {
            n + n * n
        } else {
            2 * n
        }
    }

    /// The part of the metric the activation needs: diag(D), or M.
    #[inline]
    pub(super) fn scan_metric(m: &Metric) -> &[f64] {
        if m.full {
            &m.m
        } else {
            &m.d
        }
    }

    /// Component j of every field (a slice of the field count).
    #[inline(always)]
    pub(super) fn component(&self, j: usize) -> &[f64] {
        &self.scan[j * self.cap..j * self.cap + self.fields.len()]
    }

    /// Refreshes field k's metric in `scan` after its metric changed.
    #[inline]
    pub(super) fn sync_metric<const N: usize>(&mut self, k: usize, n: usize) {
        let n = dim::<N>(n);
        let m = &self.fields[k].metric;
        let src = if m.full { &m.m[..n * n] } else { &m.d[..n] };
        for (j, v) in src.iter().enumerate() {
            self.scan[(n + j) * self.cap + k] = *v;
        }
    }

    pub(super) fn push(&mut self, f: Field, n: usize) {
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
    pub(super) fn remove(&mut self, k: usize, n: usize, full: bool) {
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
    pub(super) fn scan<const N: usize>(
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
    pub(super) fn q_diagonal<const N: usize>(&self, xn: &[f64], q: &mut [f64]) {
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
    pub(super) fn q_full<const N: usize>(&self, xn: &[f64], q: &mut [f64]) {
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
pub(super) fn q_limit(kernel: Kernel, q_skip: f64) -> f64 {
    match kernel {
        Kernel::Gaussian => q_skip,
        Kernel::BiSquare => BISQUARE_SUPPORT,
    }
}

/// dw/dq and d2w/dq2 from w and q, without a second `exp`.
#[inline]
pub(super) fn derivatives(kernel: Kernel, w: f64, q: f64) -> (f64, f64) {
    match kernel {
        Kernel::Gaussian => (-0.5 * w, 0.25 * w),
        Kernel::BiSquare => {
            let a = activation(kernel, q, BISQUARE_SUPPORT);
            (a.dwdq, a.d2wdq2)
        }
    }
}
