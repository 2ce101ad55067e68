//! ISSGPR: Incremental Sparse Spectrum Gaussian Process Regression
//! (Gijsberts & Metta, "Real-time model learning using Incremental Sparse
//! Spectrum Gaussian Process Regression", Neural Networks 41, 2013;
//! docs/learners.md, section ISSGPR).
//!
//! A Gaussian process with the squared-exponential kernel
//! `k(x, x') = sf2 exp(-sum_j (x_j - x'_j)^2 / (2 l_j^2))` approximated by
//! `D` random Fourier features: `phi(x) = sqrt(sf2 / D) [cos(W x); sin(W x)]`
//! with the rows of `W` drawn from `N(0, diag(1 / l^2))` (Rahimi & Recht), so
//! that `phi(x)^T phi(x') ~ k(x, x')`. Bayesian linear regression on those
//! `2D` features: with `A = sn2 I + sum phi phi^T = R^T R` (upper-triangular
//! `R`) and `b = sum phi y^T`, the weights are `w = A^-1 b`, the prediction
//! `phi(x)^T w`, and the latent variance `sn2 phi^T A^-1 phi`. Each sample
//! costs one rank-1 Cholesky update of `R` and two triangular solves:
//! `O(D^2)`, fixed, whatever the number of samples. Forgetting scales `R`
//! by `sqrt(lambda)` and `b` by `lambda` before each update.
//!
//! The null output (shared with RFWR and LWPR, "no trustworthy prediction
//! here"): where the latent variance is above `null_variance` times the
//! prior `sf2`, i.e. where the data have not yet told the model much.

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{check_sample, LearnError, Result};
use crate::params::Params;
use crate::persist::Persist;
use crate::regressor::OnlineRegressor;

/// Parameters of [`Issgpr`]; build with [`IssgprParams::new`] for the
/// defaults, change fields, and [`Issgpr::new`] validates them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IssgprParams {
    /// Input dimension, >= 1.
    pub n_in: usize,
    /// Output dimension, >= 1.
    pub n_out: usize,
    /// Per-input scale: the model sees x / norm_in. Default ones; each > 0.
    pub norm_in: Vec<f64>,
    /// Per-output scale: the model fits y / norm_out. Default ones; each > 0.
    pub norm_out: Vec<f64>,
    /// Kernel length scale `l` per input, in normalised input units, each
    /// positive. Default 0.2 (the width of a receptive field of RFWR's and
    /// LWPR's default `init_d` 25).
    pub length_scale: Vec<f64>,
    /// Number of random frequencies `D` (the feature vector has `2D`
    /// entries); in [1, 4096]. Default 200: the update costs O(D^2).
    pub n_features: usize,
    /// Signal variance `sf2` (prior variance of the normalised outputs),
    /// positive. Default 1.
    pub signal_var: f64,
    /// Noise variance `sn2` (normalised outputs), > 0; also the ridge that
    /// keeps `A` invertible. Default 0.01.
    pub noise_var: f64,
    /// Forgetting factor lambda per update, in (0, 1]; 1 (the default)
    /// forgets nothing, 0.999 remembers about 1000 samples.
    pub forgetting: f64,
    /// Null output where the latent variance exceeds this fraction of
    /// `signal_var`; in (0, 1]; 1 never gives a null output once a sample
    /// is learned. Default 0.1 (docs/learners.md, section ISSGPR).
    pub null_variance: f64,
    /// Seed of the random frequencies. Default 0.
    pub seed: u64,
}

impl IssgprParams {
    /// The defaults for `n_in` inputs and `n_out` outputs.
    pub fn new(n_in: usize, n_out: usize) -> Self {
        Self {
            n_in,
            n_out,
            norm_in: vec![1.0; n_in],
            norm_out: vec![1.0; n_out],
            length_scale: vec![0.2; n_in],
            n_features: 200,
            signal_var: 1.0,
            noise_var: 0.01,
            forgetting: 1.0,
            null_variance: 0.1,
            seed: 0,
        }
    }

    /// The ISSGPR counterpart of locally weighted parameters (what a map
    /// configured for RFWR or LWPR gets when it switches to ISSGPR): the
    /// same scales, the length scale of the initial receptive field
    /// (`l_j = 1 / sqrt(init_d_j)`: the width of a Gaussian field of metric
    /// `init_d`), the other fields at their defaults. The locally weighted
    /// fields ISSGPR has no use for must keep the defaults of
    /// [`Params::issgpr`], else it is an error (not silently ignored).
    pub fn from_params(p: &Params) -> Result<Self> {
        p.validate_for(Issgpr::LEARNER)?;
        Ok(Self {
            norm_in: p.norm_in.clone(),
            norm_out: p.norm_out.clone(),
            length_scale: p.init_d.iter().map(|d| 1.0 / d.sqrt()).collect(),
            ..Self::new(p.n_in, p.n_out)
        })
    }

    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<()> {
        let range = |name, range, value: f64, ok: bool| {
            if ok {
                Ok(())
            } else {
                Err(LearnError::OutOfRange { name, range, value })
            }
        };
        range("n_in", ">= 1", self.n_in as f64, self.n_in >= 1)?;
        range("n_out", ">= 1", self.n_out as f64, self.n_out >= 1)?;
        positive_vec("norm_in", &self.norm_in, self.n_in)?;
        positive_vec("norm_out", &self.norm_out, self.n_out)?;
        positive_vec("length_scale", &self.length_scale, self.n_in)?;
        range(
            "n_features",
            "[1, 4096]",
            self.n_features as f64,
            (1..=4096).contains(&self.n_features),
        )?;
        let pos = |v: f64| v > 0.0 && v.is_finite();
        range(
            "signal_var",
            "(0, inf)",
            self.signal_var,
            pos(self.signal_var),
        )?;
        range("noise_var", "(0, inf)", self.noise_var, pos(self.noise_var))?;
        range(
            "forgetting",
            "(0, 1]",
            self.forgetting,
            self.forgetting > 0.0 && self.forgetting <= 1.0,
        )?;
        range(
            "null_variance",
            "(0, 1]",
            self.null_variance,
            self.null_variance > 0.0 && self.null_variance <= 1.0,
        )
    }
}

fn positive_vec(name: &'static str, v: &[f64], expected: usize) -> Result<()> {
    if v.len() != expected {
        return Err(LearnError::Dimension {
            name,
            expected,
            got: v.len(),
        });
    }
    match v.iter().position(|x| !(*x > 0.0 && x.is_finite())) {
        Some(index) => Err(LearnError::ElementOutOfRange {
            name,
            index,
            range: "in (0, inf)",
            value: v[index],
        }),
        None => Ok(()),
    }
}

/// The ISSGPR model (module docs).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Issgpr {
    params: IssgprParams,
    /// Frequencies `W` (D x n_in, row-major), for normalised inputs.
    freq: Vec<f64>,
    /// `R`, upper triangular m x m (m = 2D), packed by rows: row k holds
    /// the m - k entries R[k][k..].
    r: Vec<f64>,
    /// `b` (m x n_out, row-major).
    b: Vec<f64>,
    /// `w = A^-1 b` (m x n_out, row-major), kept current.
    w: Vec<f64>,
    n_updates: u64,
}

impl Issgpr {
    /// Learner name in files and messages.
    pub const LEARNER: &'static str = "issgpr";

    /// A model with no data, its frequencies drawn from `params.seed`.
    pub fn new(params: IssgprParams) -> Result<Self> {
        params.validate()?;
        let (d, n) = (params.n_features, params.n_in);
        let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
        let mut freq = Vec::with_capacity(d * n);
        for _ in 0..d {
            for j in 0..n {
                let z: f64 = StandardNormal.sample(&mut rng);
                freq.push(z / params.length_scale[j]);
            }
        }
        let m = 2 * d;
        let mut r = vec![0.0; m * (m + 1) / 2];
        let sn = params.noise_var.sqrt();
        for k in 0..m {
            r[Self::at(k, k, m)] = sn;
        }
        let o = params.n_out;
        Ok(Self {
            params,
            freq,
            r,
            b: vec![0.0; m * o],
            w: vec![0.0; m * o],
            n_updates: 0,
        })
    }

    /// Index of R[k][j] (j >= k) in the packed storage: rows 0..k hold
    /// m + (m - 1) + ... + (m - k + 1) entries.
    #[inline]
    fn at(k: usize, j: usize, m: usize) -> usize {
        k * m - (k * k.saturating_sub(1)) / 2 + (j - k)
    }

    /// Its parameters.
    pub fn params(&self) -> &IssgprParams {
        &self.params
    }

    /// The number of random frequencies `D`.
    pub fn n_features(&self) -> usize {
        self.params.n_features
    }

    fn m(&self) -> usize {
        2 * self.params.n_features
    }

    /// `phi(x)` of a raw input (validated by the caller).
    fn features(&self, x: &[f64], phi: &mut Vec<f64>) {
        let (d, n) = (self.params.n_features, self.params.n_in);
        let a = (self.params.signal_var / d as f64).sqrt();
        phi.clear();
        phi.resize(2 * d, 0.0);
        for i in 0..d {
            let f = &self.freq[i * n..(i + 1) * n];
            let mut t = 0.0;
            for j in 0..n {
                t += f[j] * x[j] / self.params.norm_in[j];
            }
            let (s, c) = t.sin_cos();
            phi[i] = a * c;
            phi[d + i] = a * s;
        }
    }

    /// Solves `R^T z = v` in place (forward substitution, row-wise).
    fn solve_rt(&self, v: &mut [f64]) {
        let m = self.m();
        for k in 0..m {
            let base = Self::at(k, k, m);
            v[k] /= self.r[base];
            let zk = v[k];
            if zk != 0.0 {
                let rowk = &self.r[base + 1..base + (m - k)];
                for (vj, rkj) in v[k + 1..].iter_mut().zip(rowk) {
                    *vj -= rkj * zk;
                }
            }
        }
    }

    /// Recomputes `w = R^-1 R^-T b`.
    fn solve_weights(&mut self) {
        let (m, o) = (self.m(), self.params.n_out);
        let mut z = vec![0.0; m];
        for out in 0..o {
            for k in 0..m {
                z[k] = self.b[k * o + out];
            }
            self.solve_rt(&mut z);
            // back substitution R w = z
            for k in (0..m).rev() {
                let base = Self::at(k, k, m);
                let rowk = &self.r[base + 1..base + (m - k)];
                let mut s = z[k];
                for (j, rkj) in rowk.iter().enumerate() {
                    s -= rkj * self.w[(k + 1 + j) * o + out];
                }
                self.w[k * o + out] = s / self.r[base];
            }
        }
    }

    /// The latent variance `sn2 |R^-T phi|^2` at features `phi`.
    fn latent_var(&self, phi: &[f64]) -> f64 {
        let mut z = phi.to_vec();
        self.solve_rt(&mut z);
        self.params.noise_var * z.iter().map(|v| v * v).sum::<f64>()
    }

    fn trusted(&self, phi: &[f64]) -> bool {
        self.trusted_var(self.latent_var(phi))
    }

    /// The null-output rule on a latent variance already computed.
    fn trusted_var(&self, var: f64) -> bool {
        self.n_updates > 0 && var <= self.params.null_variance * self.params.signal_var
    }

    /// Prediction (raw units) at features `phi`.
    fn mean(&self, phi: &[f64]) -> Vec<f64> {
        let o = self.params.n_out;
        let mut y = vec![0.0; o];
        for (k, p) in phi.iter().enumerate() {
            for out in 0..o {
                y[out] += p * self.w[k * o + out];
            }
        }
        for out in 0..o {
            y[out] *= self.params.norm_out[out];
        }
        y
    }
}

impl OnlineRegressor for Issgpr {
    fn name(&self) -> &'static str {
        Self::LEARNER
    }

    fn n_in(&self) -> usize {
        self.params.n_in
    }

    fn n_out(&self) -> usize {
        self.params.n_out
    }

    /// The feature count `2D` stands where the local learners count
    /// receptive fields: the model's size.
    fn n_receptive_fields(&self) -> usize {
        self.m()
    }

    fn n_updates(&self) -> u64 {
        self.n_updates
    }

    fn update(&mut self, x: &[f64], y: &[f64]) -> Result<Option<Vec<f64>>> {
        check_sample("x", x, self.params.n_in)?;
        check_sample("y", y, self.params.n_out)?;
        let mut phi = Vec::new();
        self.features(x, &mut phi);
        let before = self.trusted(&phi).then(|| self.mean(&phi));
        let (m, o) = (self.m(), self.params.n_out);
        let lambda = self.params.forgetting;
        if lambda < 1.0 {
            let s = lambda.sqrt();
            self.r.iter_mut().for_each(|v| *v *= s);
            self.b.iter_mut().for_each(|v| *v *= lambda);
        }
        for k in 0..m {
            for out in 0..o {
                self.b[k * o + out] += phi[k] * y[out] / self.params.norm_out[out];
            }
        }
        // rank-1 update R^T R + phi phi^T by Givens rotations, row by row
        let mut v = phi;
        for k in 0..m {
            let base = Self::at(k, k, m);
            let rkk = self.r[base];
            let vk = v[k];
            if vk == 0.0 {
                continue;
            }
            let nr = rkk.hypot(vk);
            let (c, s) = (nr / rkk, vk / rkk);
            self.r[base] = nr;
            let rowk = &mut self.r[base + 1..base + (m - k)];
            for (rkj, vj) in rowk.iter_mut().zip(v[k + 1..].iter_mut()) {
                *rkj = (*rkj + s * *vj) / c;
                *vj = c * *vj - s * *rkj;
            }
        }
        self.solve_weights();
        self.n_updates += 1;
        Ok(before)
    }

    fn predict(&self, x: &[f64]) -> Result<Option<Vec<f64>>> {
        check_sample("x", x, self.params.n_in)?;
        let mut phi = Vec::new();
        self.features(x, &mut phi);
        Ok(self.trusted(&phi).then(|| self.mean(&phi)))
    }

    fn predict_with_jacobian(&self, x: &[f64]) -> Result<Option<(Vec<f64>, DMatrix<f64>)>> {
        check_sample("x", x, self.params.n_in)?;
        let mut phi = Vec::new();
        self.features(x, &mut phi);
        if !self.trusted(&phi) {
            return Ok(None);
        }
        let y = self.mean(&phi);
        let (d, n, o) = (self.params.n_features, self.params.n_in, self.params.n_out);
        // d phi_i / d x_j: cos part -a sin(t) W_ij, sin part a cos(t) W_ij,
        // with a sin(t), a cos(t) the sin and cos features themselves
        let mut jac = DMatrix::zeros(o, n);
        for i in 0..d {
            let (fc, fs) = (phi[i], phi[d + i]);
            let f = &self.freq[i * n..(i + 1) * n];
            for out in 0..o {
                let g = -fs * self.w[i * o + out] + fc * self.w[(d + i) * o + out];
                if g == 0.0 {
                    continue;
                }
                for j in 0..n {
                    jac[(out, j)] += g * f[j];
                }
            }
        }
        for out in 0..o {
            for j in 0..n {
                jac[(out, j)] *= self.params.norm_out[out] / self.params.norm_in[j];
            }
        }
        Ok(Some((y, jac)))
    }

    /// One standard deviation of the prediction: `sqrt(sn2 (1 + phi^T
    /// A^-1 phi))` times each output's scale (latent and noise variance).
    fn predict_with_confidence(&self, x: &[f64]) -> Result<Option<(Vec<f64>, Vec<f64>)>> {
        check_sample("x", x, self.params.n_in)?;
        let mut phi = Vec::new();
        self.features(x, &mut phi);
        let var = self.latent_var(&phi);
        if !self.trusted_var(var) {
            return Ok(None);
        }
        let sd = (var + self.params.noise_var).sqrt();
        let conf = self.params.norm_out.iter().map(|s| s * sd).collect();
        Ok(Some((self.mean(&phi), conf)))
    }

    fn rf_bytes(&self) -> usize {
        8 * (self.freq.len() + self.r.len() + self.b.len() + self.w.len())
    }
}

impl Persist for Issgpr {
    const LEARNER: &'static str = Issgpr::LEARNER;

    fn check(&self) -> std::result::Result<(), String> {
        self.params.validate().map_err(|e| e.to_string())?;
        let (d, n, o) = (self.params.n_features, self.params.n_in, self.params.n_out);
        let m = 2 * d;
        let lens = [
            ("freq", self.freq.len(), d * n),
            ("r", self.r.len(), m * (m + 1) / 2),
            ("b", self.b.len(), m * o),
            ("w", self.w.len(), m * o),
        ];
        if let Some((name, got, want)) = lens.iter().find(|(_, g, w)| g != w) {
            return Err(format!("{name} has {got} values, {want} expected"));
        }
        let all = self
            .freq
            .iter()
            .chain(&self.r)
            .chain(&self.b)
            .chain(&self.w);
        if let Some(v) = all.clone().find(|v| !v.is_finite()) {
            return Err(format!("a value is not finite: {v}"));
        }
        // the Cholesky factor's diagonal must be positive (A positive definite)
        if let Some(k) = (0..m).find(|&k| self.r[Self::at(k, k, m)] <= 0.0) {
            return Err(format!("r[{k}][{k}] must be > 0"));
        }
        Ok(())
    }
}
