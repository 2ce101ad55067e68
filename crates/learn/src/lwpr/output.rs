//! The receptive fields of one output (a sub-model), with the packed copy
//! of their centres and metrics that the activation scan reads.

use super::*;

/// The receptive fields of one output dimension (the library's
/// `LWPR_SubModel`): each output is learned independently.
///
/// `scan` holds each field's centre and metric (D's diagonal, or the upper
/// triangle of M row by row) for the activation scan, by component:
/// component j of field k is at j cap + k, so that the scan computes the q
/// of several fields at once (SIMD) reading memory in order. It is derived
/// state, rebuilt when a file is read.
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
            f.x.len() >= n && f.metric.n == n && f.metric.full == full && f.metric.is_consistent()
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
    /// Components per field in `scan`: the centre, then diag(D) or the
    /// n (n + 1) / 2 elements of M's upper triangle.
    #[inline]
    pub(super) fn scan_stride(n: usize, full: bool) -> usize {
        if full {
            n + n * (n + 1) / 2
        } else {
            2 * n
        }
    }

    /// The part of the metric the activation needs: diag(D), or M's upper
    /// triangle row by row (the order `q_full` reads it in, M's own).
    #[inline(always)]
    pub(super) fn scan_metric<const N: usize>(m: &Metric) -> &[f64] {
        let n = dim::<N>(m.n);
        if m.full {
            &m.m[..tri(n)]
        } else {
            &m.d[..n]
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
        let (scan, cap) = (&mut self.scan, self.cap);
        let m = &self.fields[k].metric;
        for (j, &v) in Self::scan_metric::<N>(m).iter().enumerate() {
            scan[(n + j) * cap + k] = v;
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
        let values = f
            .c(n)
            .iter()
            .copied()
            .chain(Self::scan_metric::<0>(&f.metric).iter().copied());
        for (j, v) in values.enumerate() {
            self.scan[j * self.cap + len] = v;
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
        bufs: &mut ScanBufs,
    ) -> usize {
        let ScanBufs { q, active, buf } = bufs;
        let n = dim::<N>(xn.len());
        let xn = &xn[..n];
        let len = self.fields.len();
        q.resize(len, 0.0);
        active.resize(len, 0);
        // Plain slices: the stores to q cannot then make the compiler reload
        // the `active` vector's pointer and length.
        let (q, act) = (&mut q[..], &mut active[..]);
        if full {
            self.q_full::<N>(xn, q, buf);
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

    /// q_k = |M_k (x - c_k)|^2 of every field, M upper triangular, one row
    /// of M at a time over all fields: the loops run over contiguous
    /// components and vectorise, where a field at a time would read its
    /// n (n + 1) / 2 elements from as many cache lines. Each q_k gets the
    /// terms of a sum per field in the same order, so the same bits:
    /// z_r = sum_{l >= r} M_rl dx_l in order l = r..n, q = sum_r z_r^2 in
    /// order r = 1..n. `buf` holds dx (n components) and z.
    #[inline(always)]
    pub(super) fn q_full<const N: usize>(&self, xn: &[f64], q: &mut [f64], buf: &mut Vec<f64>) {
        let n = dim::<N>(xn.len());
        let len = q.len();
        buf.resize((n + 1) * len, 0.0);
        let (z, dx) = buf.split_at_mut(len);
        for l in 0..n {
            for (d, c) in dx[l * len..(l + 1) * len].iter_mut().zip(self.component(l)) {
                *d = xn[l] - c;
            }
        }
        let mut at = n;
        for r in 0..n {
            let dx_r = &dx[r * len..(r + 1) * len];
            for ((z, m), d) in z.iter_mut().zip(self.component(at)).zip(dx_r) {
                *z = m * d;
            }
            for l in r + 1..n {
                let dx_l = &dx[l * len..(l + 1) * len];
                for ((z, m), d) in z.iter_mut().zip(self.component(at + l - r)).zip(dx_l) {
                    *z += m * d;
                }
            }
            at += n - r;
            if r == 0 {
                for (q, z) in q.iter_mut().zip(z.iter()) {
                    *q = z * z;
                }
            } else {
                for (q, z) in q.iter_mut().zip(z.iter()) {
                    *q += z * z;
                }
            }
        }
    }
}

/// The buffers of an activation scan, reused from call to call.
#[derive(Debug, Clone, Default)]
pub(super) struct ScanBufs {
    /// q of each field.
    pub(super) q: Vec<f64>,
    /// The fields that can be active (the first `count`).
    pub(super) active: Vec<usize>,
    /// Scratch of the full metric's q.
    pub(super) buf: Vec<f64>,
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
