//! Benchmark workloads with an exact, documented data stream
//! (docs/learners.md, section Benchmark workloads), so that any
//! implementation, the reference LWPR library included, can be run on the
//! same samples in the same order.
//!
//! - [`SplitMix64`]: the generator; uniform = (next >> 11) 2^-53; normal by
//!   Box-Muller with u1 drawn first; shuffles by Fisher-Yates from the top.
//! - [`cross2d_m`], [`cross2d_c`]: the LWPR library's `cross` examples.
//! - [`robot_stream`]: a 10-input, 4-output stream shaped like the visuo-arm
//!   inverse map of the paper (eq. 7), to be learned prequentially;
//!   [`robot_stream_full`] the same with a full metric and meta learning,
//!   [`robot_stream_20`] a 20-input variant with a full metric.

use crate::params::{MetricKind, Params};
use crate::LearnerKind;

/// The splitmix64 generator (Steele, Lea & Flood 2014).
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator whose first output is splitmix64(seed + golden gamma).
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal: sqrt(-2 ln(1 - u1)) cos(2 pi u2), u1 drawn first.
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform();
        let u2 = self.uniform();
        (-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Fisher-Yates from the top: for i = n-1 down to 1, swap i with
    /// j = floor(uniform (i + 1)).
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = ((self.uniform() * (i + 1) as f64) as usize).min(i);
            v.swap(i, j);
        }
    }
}

/// The LWPR library's test function:
/// max(exp(-10 x1^2), exp(-50 x2^2), 1.25 exp(-5 (x1^2 + x2^2))).
pub fn cross(x1: f64, x2: f64) -> f64 {
    (-10.0 * x1 * x1)
        .exp()
        .max((-50.0 * x2 * x2).exp())
        .max(1.25 * (-5.0 * (x1 * x1 + x2 * x2)).exp())
}

/// One input-output pair.
pub type Sample = (Vec<f64>, Vec<f64>);

/// A training stream, a test set and the learner settings it was run with.
#[derive(Debug, Clone)]
pub struct Workload {
    /// Name (`cross2d_m`, `cross2d_c`, `robot10x4`, `robot10x4_full`,
    /// `robot20x4`).
    pub name: &'static str,
    /// Training samples in presentation order.
    pub train: Vec<Sample>,
    /// Test samples; empty for a prequential workload, scored on `train`.
    pub test: Vec<Sample>,
    /// Parameter changes from each learner's defaults (the learner and its
    /// default parameters in, the workload's parameters out).
    pub tune: fn(LearnerKind, Params) -> Params,
}

impl Workload {
    /// True when the workload is scored on its own stream, predict then update.
    pub fn is_prequential(&self) -> bool {
        self.test.is_empty()
    }
}

/// The noiseless 41 x 41 grid on [-1, 1]^2 (step 0.05) of the cross function.
pub fn cross_grid() -> Vec<Sample> {
    let mut out = Vec::with_capacity(41 * 41);
    for i in 0..41 {
        for j in 0..41 {
            let x1 = -1.0 + 0.05 * i as f64;
            let x2 = -1.0 + 0.05 * j as f64;
            out.push((vec![x1, x2], vec![cross(x1, x2)]));
        }
    }
    out
}

/// `cross2d_m`: 500 fixed points x ~ U[-1, 1]^2 (x1, x2, then the noise),
/// y = cross + 0.1 N(0, 1); 20 epochs, each a fresh Fisher-Yates shuffle of
/// the 500 indices; full metric, meta learning on (rate 250), init_D = 25 I,
/// init_alpha = 250, w_gen = 0.2.
pub fn cross2d_m(seed: u64) -> Workload {
    let mut rng = SplitMix64::new(seed);
    let points: Vec<Sample> = (0..500)
        .map(|_| {
            let x1 = rng.range(-1.0, 1.0);
            let x2 = rng.range(-1.0, 1.0);
            let y = cross(x1, x2) + 0.1 * rng.normal();
            (vec![x1, x2], vec![y])
        })
        .collect();
    let mut train = Vec::with_capacity(20 * 500);
    for _ in 0..20 {
        let mut idx: Vec<usize> = (0..500).collect();
        rng.shuffle(&mut idx);
        train.extend(idx.iter().map(|&i| points[i].clone()));
    }
    Workload {
        name: "cross2d_m",
        train,
        test: cross_grid(),
        tune: |kind, p| match kind {
            // the kernel's length scale about the cross's ridge width
            LearnerKind::Issgpr => p.with_init_d(16.0),
            _ => Params {
                init_alpha: 250.0,
                w_gen: 0.2,
                metric: MetricKind::Full,
                meta: true,
                meta_rate: 250.0,
                ..p.with_init_d(25.0)
            },
        },
    }
}

/// `cross2d_c`: 20 epochs of 1000 fresh samples each (x1, x2, then noise
/// U(-0.05, 0.05)); diagonal metric, meta off, init_D = 50 I,
/// init_alpha = 250, w_gen = 0.2.
pub fn cross2d_c(seed: u64) -> Workload {
    let mut rng = SplitMix64::new(seed);
    let train = (0..20 * 1000)
        .map(|_| {
            let x1 = rng.range(-1.0, 1.0);
            let x2 = rng.range(-1.0, 1.0);
            let y = cross(x1, x2) + rng.range(-0.05, 0.05);
            (vec![x1, x2], vec![y])
        })
        .collect();
    Workload {
        name: "cross2d_c",
        train,
        test: cross_grid(),
        tune: |kind, p| match kind {
            LearnerKind::Issgpr => p.with_init_d(16.0),
            _ => Params {
                init_alpha: 250.0,
                w_gen: 0.2,
                metric: MetricKind::Diagonal,
                meta: false,
                ..p.with_init_d(50.0)
            },
        },
    }
}

/// Number of samples in [`robot_stream`].
pub const ROBOT_SAMPLES: usize = 15_000;

/// `robot10x4`: a stream shaped like the paper's visuo-arm inverse map
/// (eq. 7), input [q_arm (4), q_head (3), dx (3)], output dq_arm (4).
///
/// The 7 joints follow minimum-jerk paths, 400 samples each, between
/// postures drawn uniformly in [-1, 1] rad; at every sample a displacement
/// command dx is drawn uniformly in [-1, 1]^3. The target is
/// dq = A(q) dx + 0.01 N(0, 1), with A_ij(q) = c_ij + 0.5 sin(a_ij . q + p_ij),
/// a smooth configuration-dependent linear map whose constants are drawn once
/// from the same generator: c_ij and a_ij,k uniform in [-1, 1] and [-0.5, 0.5]
/// (an arm's Jacobian changes over about a radian, not faster), p_ij in [-pi, pi]. Scored prequentially: each sample is
/// predicted, then learned.
pub fn robot_stream(seed: u64) -> Workload {
    Workload {
        name: "robot10x4",
        train: robot_samples(seed, 7),
        test: Vec::new(),
        tune: |kind, p| match kind {
            // smooth in the joints, linear in dx: one long length scale
            LearnerKind::Issgpr => p.with_init_d(0.5),
            _ => Params {
                w_gen: 0.2,
                metric: MetricKind::Diagonal,
                // A ridge prior for RFWR's least squares (LWPR has none):
                // with 10 correlated inputs the reference 1e10 lets a young
                // field extrapolate wildly once it passes the 2 n_in trust
                // count.
                init_p: match kind {
                    LearnerKind::Rfwr => 1e3,
                    _ => p.init_p,
                },
                ..p.with_init_d(0.5)
            },
        },
    }
}

/// `robot10x4_full`: the samples of [`robot_stream`] with a full distance
/// metric and meta learning (rate 250), the setting whose O(n^2) metric the
/// diagonal one avoids; otherwise as `robot10x4`.
pub fn robot_stream_full(seed: u64) -> Workload {
    Workload {
        name: "robot10x4_full",
        tune: |kind, p| match kind {
            LearnerKind::Issgpr => p.with_init_d(0.5),
            _ => full_metric(kind, p),
        },
        ..robot_stream(seed)
    }
}

/// `robot20x4`: as [`robot_stream_full`] with 17 joints instead of 7
/// (input [q (17), dx (3)], 20 in all, output 4), a full metric without
/// meta learning.
pub fn robot_stream_20(seed: u64) -> Workload {
    Workload {
        name: "robot20x4",
        train: robot_samples(seed, 17),
        test: Vec::new(),
        tune: |kind, p| match kind {
            LearnerKind::Issgpr => p.with_init_d(0.5),
            _ => Params {
                meta: false,
                ..full_metric(kind, p)
            },
        },
    }
}

/// The robot streams' settings with a full metric and meta learning.
fn full_metric(kind: LearnerKind, p: Params) -> Params {
    Params {
        w_gen: 0.2,
        metric: MetricKind::Full,
        meta: true,
        meta_rate: 250.0,
        init_p: match kind {
            LearnerKind::Rfwr => 1e3,
            _ => p.init_p,
        },
        ..p.with_init_d(0.5)
    }
}

/// The samples of the robot streams with `joints` joints: input [q, dx (3)],
/// output dq (4); for 7 joints, `robot10x4`'s.
fn robot_samples(seed: u64, joints: usize) -> Vec<Sample> {
    const SEGMENT: usize = 400;
    let mut rng = SplitMix64::new(seed);
    let mut coef = Vec::with_capacity(12);
    for _ in 0..12 {
        let c = rng.range(-1.0, 1.0);
        let a: Vec<f64> = (0..joints).map(|_| rng.range(-0.5, 0.5)).collect();
        let p = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
        coef.push((c, a, p));
    }
    let mut from: Vec<f64> = (0..joints).map(|_| rng.range(-1.0, 1.0)).collect();
    let mut to: Vec<f64> = (0..joints).map(|_| rng.range(-1.0, 1.0)).collect();
    let mut train = Vec::with_capacity(ROBOT_SAMPLES);
    for k in 0..ROBOT_SAMPLES {
        let step = k % SEGMENT;
        if step == 0 && k > 0 {
            from = std::mem::take(&mut to);
            to = (0..joints).map(|_| rng.range(-1.0, 1.0)).collect();
        }
        let t = step as f64 / SEGMENT as f64;
        let s = t * t * t * (10.0 - 15.0 * t + 6.0 * t * t);
        let q: Vec<f64> = from.iter().zip(&to).map(|(a, b)| a + (b - a) * s).collect();
        let dx: Vec<f64> = (0..3).map(|_| rng.range(-1.0, 1.0)).collect();
        let y: Vec<f64> = (0..4)
            .map(|i| {
                let mut v = 0.0;
                for (j, d) in dx.iter().enumerate() {
                    let (c, a, p) = &coef[i * 3 + j];
                    let phase: f64 = a.iter().zip(&q).map(|(a, q)| a * q).sum::<f64>() + p;
                    v += (c + 0.5 * phase.sin()) * d;
                }
                v + 0.01 * rng.normal()
            })
            .collect();
        let mut x = q;
        x.extend(dx);
        train.push((x, y));
    }
    train
}

/// All built-in workloads for `seed`.
pub fn all(seed: u64) -> Vec<Workload> {
    vec![
        cross2d_m(seed),
        cross2d_c(seed),
        robot_stream(seed),
        robot_stream_full(seed),
        robot_stream_20(seed),
    ]
}
