//! [`ChangeDetector`]: did the function a learner tracks change? A
//! one-sided CUSUM (Page 1954) on a learner's own prediction errors, each
//! made before the sample is learned and divided by the errors' running
//! scale, so that the same parameters serve any map and any noise level.
//!
//! Per sample with error magnitude e (> 0, any unit) and a weight in [0, 1]
//! (how far the sample counts: 0 for a sample the model had no data for):
//!
//! ```text
//! u  = min(e / s, cap)                          score, s the running scale
//! g  <- clamp(g + weight (u - allowance), 0, 2 threshold)
//! alarm on when g > threshold, off again when g is back at 0
//! s  <- s + rate weight (min(e, allowance s) - s)
//! ```
//!
//! Under no change the scale is about the mean error, so u has mean about 1
//! and g drifts down by about allowance - 1 per sample; a change that
//! multiplies the errors by r > allowance drives g up by r - allowance per
//! sample (at most cap - allowance, so that one outlier cannot raise an
//! alarm alone). The scale learns only from errors clipped at the
//! allowance: a robust running mean that a change raises slowly (by
//! `rate (allowance - 1)` of itself per sample), so a persistent new error
//! level is accepted after a while instead of alarming for ever. The first
//! `warmup` samples only set the scale (their mean). Deterministic, no
//! randomness; docs/learners.md, section Change-aware forgetting.

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};

/// Parameters of a [`ChangeDetector`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChangeParams {
    /// Samples (summed weights) that only set the initial scale, in
    /// [1, 10000]. Default 20.
    pub warmup: f64,
    /// Rate of the running scale per unit of weight, in (0, 1). Default
    /// 0.02: a memory of about 50 samples.
    pub rate: f64,
    /// CUSUM allowance k, in units of the scale, in [1, 100]. Default 1.5:
    /// errors must grow by half on average before evidence accumulates.
    pub allowance: f64,
    /// CUSUM threshold h, in (0, 10000]. Default 8.
    pub threshold: f64,
    /// Largest score of one sample, in (allowance, 1000]. Default 5: one
    /// sample adds at most cap - allowance = 3.5 to g, so an alarm needs
    /// at least 3 surprising samples.
    pub cap: f64,
}

impl Default for ChangeParams {
    fn default() -> Self {
        Self {
            warmup: 20.0,
            rate: 0.02,
            allowance: 1.5,
            threshold: 8.0,
            cap: 5.0,
        }
    }
}

fn range(name: &'static str, value: f64, ok: bool, range: &'static str) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(LearnError::OutOfRange { name, range, value })
    }
}

impl ChangeParams {
    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<()> {
        let p = self;
        range(
            "warmup",
            p.warmup,
            (1.0..=1e4).contains(&p.warmup),
            "[1, 10000]",
        )?;
        range("rate", p.rate, p.rate > 0.0 && p.rate < 1.0, "(0, 1)")?;
        range(
            "allowance",
            p.allowance,
            (1.0..=100.0).contains(&p.allowance),
            "[1, 100]",
        )?;
        range(
            "threshold",
            p.threshold,
            p.threshold > 0.0 && p.threshold <= 1e4,
            "(0, 10000]",
        )?;
        range(
            "cap",
            p.cap,
            p.cap > p.allowance && p.cap <= 1e3,
            "(allowance, 1000]",
        )
    }
}

/// What one sample told the detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// The sample's score e / scale (capped); 0 during the warm-up.
    pub score: f64,
    /// The sample is surprising: its score exceeds the allowance.
    pub surprising: bool,
    /// The detector is in alarm after this sample.
    pub alarm: bool,
    /// This sample raised the alarm (it was off before).
    pub raised: bool,
}

/// A one-sided CUSUM on normalised prediction errors (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChangeDetector {
    params: ChangeParams,
    /// Running scale of the errors; 0 until the warm-up ends.
    scale: f64,
    /// Weight and weighted sum of errors seen during the warm-up.
    warm: (f64, f64),
    /// The CUSUM statistic g.
    g: f64,
    alarm: bool,
    /// Alarms raised so far.
    alarms: u64,
}

impl ChangeDetector {
    /// A detector with no data, after validating `params`.
    pub fn new(params: ChangeParams) -> Result<Self> {
        params.validate()?;
        Ok(Self {
            params,
            scale: 0.0,
            warm: (0.0, 0.0),
            g: 0.0,
            alarm: false,
            alarms: 0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ChangeParams {
        &self.params
    }

    /// Alarms raised so far.
    pub fn alarms(&self) -> u64 {
        self.alarms
    }

    /// In alarm now.
    pub fn in_alarm(&self) -> bool {
        self.alarm
    }

    /// The running scale of the errors (0 during the warm-up).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The CUSUM statistic g.
    pub fn statistic(&self) -> f64 {
        self.g
    }

    /// Takes one prediction error magnitude `error` (>= 0, finite) with
    /// `weight` in [0, 1]. Errors (state unchanged): either out of range.
    pub fn observe(&mut self, error: f64, weight: f64) -> Result<Verdict> {
        range(
            "error",
            error,
            error >= 0.0 && error.is_finite(),
            "[0, inf)",
        )?;
        range("weight", weight, (0.0..=1.0).contains(&weight), "[0, 1]")?;
        let p = self.params;
        let quiet = Verdict {
            score: 0.0,
            surprising: false,
            alarm: self.alarm,
            raised: false,
        };
        if weight == 0.0 {
            return Ok(quiet);
        }
        if self.scale <= 0.0 {
            self.warm.0 += weight;
            self.warm.1 += weight * error;
            if self.warm.0 >= p.warmup && self.warm.1 > 0.0 {
                self.scale = self.warm.1 / self.warm.0;
            }
            return Ok(quiet);
        }
        let score = (error / self.scale).min(p.cap);
        self.g = (self.g + weight * (score - p.allowance)).clamp(0.0, 2.0 * p.threshold);
        let was = self.alarm;
        if self.g > p.threshold {
            self.alarm = true;
        } else if self.g == 0.0 {
            self.alarm = false;
        }
        let raised = self.alarm && !was;
        self.alarms += u64::from(raised);
        let clipped = error.min(p.allowance * self.scale);
        self.scale += p.rate * weight * (clipped - self.scale);
        Ok(Verdict {
            score,
            surprising: score > p.allowance,
            alarm: self.alarm,
            raised,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// |e| of a 3-D Gaussian error of s.d. `sd` per axis.
    fn gaussian_norm(rng: &mut ChaCha8Rng, sd: f64) -> f64 {
        let mut s = 0.0;
        for _ in 0..3 {
            // Box-Muller
            let (a, b): (f64, f64) = (rng.random(), rng.random());
            let z = (-2.0 * (1.0 - a).ln()).sqrt() * (std::f64::consts::TAU * b).cos();
            s += z * z;
        }
        sd * s.sqrt()
    }

    #[test]
    fn stationary_noise_raises_no_alarm_and_a_step_is_found_within_a_few_samples() {
        // 100 streams of 10 000 samples of 3-D Gaussian noise: with the
        // defaults g drifts down by about 0.5 per sample and needs 8 to alarm;
        // a false alarm in 1e6 samples would be a bug of the statistic (the
        // forward map sees 1200, the inverse map about 10 000 per run).
        let mut alarms = 0;
        let mut delays = Vec::new();
        for seed in 0..100 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut d = ChangeDetector::new(ChangeParams::default()).expect("defaults");
            for _ in 0..10_000 {
                d.observe(gaussian_norm(&mut rng, 0.01), 1.0)
                    .expect("sample");
            }
            alarms += d.alarms();
            // then the errors triple (a recalibration of the forward map
            // doubles them, a marker shift multiplies them by about 10)
            let mut delay = None;
            for k in 1..=200 {
                if d.observe(gaussian_norm(&mut rng, 0.03), 1.0)
                    .expect("sample")
                    .raised
                {
                    delay = Some(k);
                    break;
                }
            }
            delays.push(delay.expect("a tripled error is detected"));
        }
        assert_eq!(alarms, 0, "false alarms on stationary noise");
        delays.sort_unstable();
        // the drift is about 3 - 1.5 = 1.5 per sample, less what the cap
        // and the scale's slow rise take: a median near 8 / 1.5 samples
        let median = delays[delays.len() / 2];
        assert!((4..=10).contains(&median), "median delay {median}");
        assert!(delays[delays.len() - 1] <= 25, "delays {delays:?}");
    }

    #[test]
    fn one_outlier_does_not_alarm_and_the_alarm_ends_when_errors_settle() {
        let mut d = ChangeDetector::new(ChangeParams::default()).expect("defaults");
        for _ in 0..50 {
            d.observe(1.0, 1.0).expect("sample");
        }
        // one huge error adds at most cap - allowance = 3.5 < 8
        let v = d.observe(1e6, 1.0).expect("sample");
        assert!(v.surprising && !v.alarm && v.score == 5.0);
        for _ in 0..10 {
            d.observe(1.0, 1.0).expect("sample");
        }
        assert_eq!(d.statistic(), 0.0);
        // three in a row do
        let raised: Vec<bool> = (0..3)
            .map(|_| d.observe(1e6, 1.0).expect("sample").raised)
            .collect();
        assert_eq!(raised, [false, false, true]);
        assert_eq!(d.alarms(), 1);
        // errors back at their level: g falls by 0.5 per sample from at most
        // 2 h = 16, so the alarm is off within 32 samples
        let off = (1..=40).find(|_| !d.observe(1.0, 1.0).expect("sample").alarm);
        assert!(off.is_some_and(|k| k <= 32), "{off:?}");
        // samples of weight 0 teach nothing
        let before = d.clone();
        d.observe(1e6, 0.0).expect("sample");
        assert_eq!(d, before);
    }

    #[test]
    fn bad_parameters_and_samples_are_typed_errors_leaving_state_unchanged() {
        let e = ChangeDetector::new(ChangeParams {
            cap: 1.0,
            ..ChangeParams::default()
        })
        .expect_err("cap below allowance");
        assert_eq!(e.to_string(), "cap must be in (allowance, 1000], got 1");
        let e = ChangeParams {
            rate: 1.0,
            ..ChangeParams::default()
        }
        .validate()
        .expect_err("rate 1");
        assert_eq!(e.to_string(), "rate must be in (0, 1), got 1");
        let mut d = ChangeDetector::new(ChangeParams::default()).expect("defaults");
        let before = d.clone();
        assert!(d.observe(f64::NAN, 1.0).is_err());
        assert!(d.observe(1.0, 1.5).is_err());
        assert_eq!(d, before);
    }
}
