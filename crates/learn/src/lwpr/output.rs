//! The receptive fields of one output (a sub-model), with the packed copy
//! of their centres and metrics that the activation scan reads.

use super::*;
use crate::metric::{fixed_rows, tri_at};

/// The receptive fields of one output dimension (the library's
/// `LWPR_SubModel`): each output is learned independently.
///
/// `scan` holds each field's centre and metric (D's diagonal, or the upper
/// triangle of M row by row) for the activation scan, in blocks of
/// [`LANES`] fields by component: component j of field k is at
/// (k / LANES) comps LANES + j LANES + k % LANES (comps per field,
/// [`SubModel::scan_stride`]), so that the scan computes the q of a block's
/// fields at once (SIMD) with their partial sums in registers, reading
/// memory in order, and a field's components are in one block. It is
/// derived state, rebuilt when a file is read.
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

/// Fields per block of [`SubModel::scan`].
pub(super) const LANES: usize = 2;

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

    /// Where component j of field k is in `scan` (comps per field).
    #[inline(always)]
    fn at(k: usize, j: usize, comps: usize) -> usize {
        (k / LANES) * comps * LANES + j * LANES + k % LANES
    }

    /// Refreshes field k's metric in `scan` after its metric changed
    /// (`full`: the sub-model's metric kind, for the call sites where it is
    /// a constant).
    #[inline(always)]
    pub(super) fn sync_metric<const N: usize>(&mut self, k: usize, n: usize, full: bool) {
        let n = dim::<N>(n);
        let comps = Self::scan_stride(n, full);
        let m = &self.fields[k].metric;
        // With N and `full` constants, of constant length, and so are the
        // offsets in the block.
        let m = if full { &m.m[..tri(n)] } else { &m.d[..n] };
        let b = k / LANES;
        let (blk, lane) = (
            &mut self.scan[b * comps * LANES..(b + 1) * comps * LANES],
            k % LANES,
        );
        for (j, &v) in m.iter().enumerate() {
            blk[(n + j) * LANES + lane] = v;
        }
    }

    pub(super) fn push(&mut self, f: Field, n: usize) {
        let (len, comps) = (self.fields.len(), Self::scan_stride(n, f.metric.full));
        if len == self.cap {
            // Double the room (whole blocks: the fields stay where they are).
            let cap = (2 * self.cap).max(16);
            self.scan.resize(comps * cap, 0.0);
            self.cap = cap;
        }
        let values = f
            .c(n)
            .iter()
            .copied()
            .chain(Self::scan_metric::<0>(&f.metric).iter().copied());
        for (j, v) in values.enumerate() {
            self.scan[Self::at(len, j, comps)] = v;
        }
        self.fields.push(f);
    }

    /// Removes field k; the last field takes its place (as the library).
    pub(super) fn remove(&mut self, k: usize, n: usize, full: bool) {
        let (last, comps) = (self.fields.len() - 1, Self::scan_stride(n, full));
        for j in 0..comps {
            self.scan[Self::at(k, j, comps)] = self.scan[Self::at(last, j, comps)];
        }
        self.fields.swap_remove(k);
    }

    /// Fills `q` with every field's q and the front of `active` with the
    /// indices of those below `q_lim`, in order; returns their number.
    /// Branch-free over all fields, so that only the few active ones take
    /// the unpredictable branches and the `exp`. (`active` keeps the length
    /// of `q`, so that it need not be refilled each time.) With `want_z`
    /// and a full metric, `bufs.z` gets each field's z_r = (M (x - c))_r,
    /// r = 1..n, in blocks as `scan` ([`ScanBufs::rows_z`]).
    #[inline(always)]
    pub(super) fn scan<const N: usize>(
        &self,
        xn: &[f64],
        full: bool,
        want_z: bool,
        q_lim: f64,
        bufs: &mut ScanBufs,
    ) -> usize {
        let ScanBufs { q, active, buf, z } = bufs;
        let n = dim::<N>(xn.len());
        let xn = &xn[..n];
        let len = self.fields.len();
        // q of whole blocks (the lanes past the last field are not used).
        let blocks = len.div_ceil(LANES);
        q.resize(blocks * LANES, 0.0);
        active.resize(len, 0);
        // Plain slices: the stores to q cannot then make the compiler reload
        // the `active` vector's pointer and length.
        let (q, act) = (&mut q[..], &mut active[..]);
        if full && want_z {
            z.resize(blocks * LANES * n, 0.0);
            self.q_full::<N, true>(xn, q, buf, z);
        } else if full {
            self.q_full::<N, false>(xn, q, buf, z);
        } else {
            self.q_diagonal::<N>(xn, q);
        }
        let mut count = 0;
        for (k, &v) in q[..len].iter().enumerate() {
            act[count] = k;
            count += usize::from(v < q_lim);
        }
        count
    }

    /// q_k = sum_i D_k,ii (x_i - c_k,i)^2 of every field, a block of fields
    /// at a time (loops the compiler vectorises). Each q_k gets its terms
    /// in the order i = 1..n, as a sum per field would.
    #[inline(always)]
    pub(super) fn q_diagonal<const N: usize>(&self, xn: &[f64], q: &mut [f64]) {
        let n = dim::<N>(xn.len());
        let xn = &xn[..n];
        let term = |x: f64, c: f64, d: f64| {
            let v = x - c;
            d * v * v
        };
        let blocks = self.scan.chunks_exact(2 * n * LANES);
        for (blk, q) in blocks.zip(q.chunks_exact_mut(LANES)) {
            let (c, d) = blk.split_at(n * LANES);
            let mut acc = [0.0; LANES];
            for t in 0..LANES {
                acc[t] = term(xn[0], c[t], d[t]);
            }
            for i in 1..n {
                for t in 0..LANES {
                    acc[t] += term(xn[i], c[i * LANES + t], d[i * LANES + t]);
                }
            }
            q.copy_from_slice(&acc);
        }
    }

    /// q_k = |M_k (x - c_k)|^2 of every field, M upper triangular, a block
    /// of fields at a time: the block's components are contiguous, the
    /// loops over its lanes vectorise and the lanes' sums stay in
    /// registers, where a field at a time would be one long chain of
    /// dependent additions. Each q_k gets the terms of a sum per field in
    /// the same order, so the same bits: z_r = sum_{l >= r} M_rl dx_l in
    /// order l = r..n, q = sum_r z_r^2 in order r = 1..n. `buf` holds a
    /// block's dx; with Z, `zs` gets the z_r (`scan`).
    #[inline(always)]
    pub(super) fn q_full<const N: usize, const Z: bool>(
        &self,
        xn: &[f64],
        q: &mut [f64],
        buf: &mut Vec<f64>,
        zs: &mut [f64],
    ) {
        let n = dim::<N>(xn.len());
        let xn = &xn[..n];
        let comps = Self::scan_stride(n, true);
        buf.resize(n * LANES, 0.0);
        let dx = &mut buf[..n * LANES];
        let blocks = self.scan.chunks_exact(comps * LANES);
        for (b, (blk, q)) in blocks.zip(q.chunks_exact_mut(LANES)).enumerate() {
            let blk = &blk[..comps * LANES];
            for l in 0..n {
                for t in 0..LANES {
                    dx[l * LANES + t] = xn[l] - blk[l * LANES + t];
                }
            }
            let mut acc = [0.0; LANES];
            let zb: &mut [f64] = if Z {
                &mut zs[b * LANES * n..(b + 1) * LANES * n]
            } else {
                &mut []
            };
            if N > 0 {
                // Each row in code of its own, all offsets constants; the
                // z_r stored once the block's dx have all been read (stored
                // as they come, they would make the compiler reload dx).
                let mut z = [[0.0; LANES]; N];
                fixed_rows!(q_row, [N, Z], (blk, dx, &mut acc, &mut z));
                if Z {
                    zb.copy_from_slice(z.as_flattened());
                }
                q.copy_from_slice(&acc);
                continue;
            }
            let mut at = n;
            for r in 0..n {
                // Row r of the block's M against dx_r..dx_n, lane by lane.
                let row = blk[at * LANES..(at + n - r) * LANES].chunks_exact(LANES);
                let mut terms = row.zip(dx[r * LANES..].chunks_exact(LANES));
                let mut z = [0.0; LANES];
                if let Some((m, d)) = terms.next() {
                    for t in 0..LANES {
                        z[t] = m[t] * d[t];
                    }
                }
                for (m, d) in terms {
                    for t in 0..LANES {
                        z[t] += m[t] * d[t];
                    }
                }
                at += n - r;
                add_squares(&mut acc, &z, r == 0);
                if Z {
                    zb[r * LANES..(r + 1) * LANES].copy_from_slice(&z);
                }
            }
            q.copy_from_slice(&acc);
        }
    }
}

/// Row R of [`SubModel::q_full`] for a constant N (rows past N return at
/// once): z_R of the block's lanes, its square into `acc` (and z_R into
/// `zr` with Z). `blk` and `dx` as there.
#[inline(always)]
fn q_row<const N: usize, const Z: bool, const R: usize>(
    blk: &[f64],
    dx: &[f64],
    acc: &mut [f64; LANES],
    zr: &mut [[f64; LANES]; N],
) {
    if R >= N {
        return;
    }
    let at = N + tri_at(N, R, R);
    let mut z = [0.0; LANES];
    for t in 0..LANES {
        z[t] = blk[at * LANES + t] * dx[R * LANES + t];
    }
    for l in R + 1..N {
        for t in 0..LANES {
            z[t] += blk[(at + l - R) * LANES + t] * dx[l * LANES + t];
        }
    }
    add_squares(acc, &z, R == 0);
    if Z {
        zr[R] = z;
    }
}

/// q's running sum over rows: `acc` = z^2 lane by lane for the first row,
/// `acc` += z^2 after.
#[inline(always)]
fn add_squares(acc: &mut [f64; LANES], z: &[f64; LANES], first: bool) {
    for t in 0..LANES {
        if first {
            acc[t] = z[t] * z[t];
        } else {
            acc[t] += z[t] * z[t];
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
    /// The fields' z_r of a full metric, for its step (`SubModel::scan`):
    /// z_r of field k at (k / LANES) n LANES + r LANES + k % LANES.
    pub(super) z: Vec<f64>,
}

impl ScanBufs {
    /// Field k's z_r, r = 1..n, into `out` (n long); false if the scan
    /// did not store them for as many fields.
    #[inline(always)]
    pub(super) fn rows_z(&self, k: usize, out: &mut [f64]) -> bool {
        let n = out.len();
        let (b, lane) = (k / LANES, k % LANES);
        let Some(blk) = self.z.get(b * n * LANES..(b + 1) * n * LANES) else {
            return false;
        };
        for (o, z) in out.iter_mut().zip(blk.chunks_exact(LANES)) {
            *o = z[lane];
        }
        true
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
