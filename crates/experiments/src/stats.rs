//! The statistics behind the experiments' metrics, figures and report, one
//! copy each: mean and sample s.d. over seeds, median and RMS (the
//! runtime's, which its probes need too), fractions, ROC AUC, calibration
//! tables and their expected calibration error, and the seeds of derived
//! random streams. Sums run in slice order, so a value is bit-identical
//! wherever it is computed.

pub use autoreach_runtime::probes::{median, rms};
use serde::{Deserialize, Serialize};

/// Mean of `v`; `None` if empty.
pub fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Mean and sample standard deviation (0 for one value); `None` if empty.
pub fn mean_sd(v: &[f64]) -> Option<(f64, f64)> {
    let m = mean(v)?;
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() as f64 - 1.0)).sqrt()
    } else {
        0.0
    };
    Some((m, sd))
}

/// Fraction of `items` for which `f` holds; `None` if empty.
pub fn fraction<T>(items: &[T], f: impl Fn(&T) -> bool) -> Option<f64> {
    (!items.is_empty()).then(|| items.iter().filter(|x| f(x)).count() as f64 / items.len() as f64)
}

/// ROC AUC of scores against labels (Mann-Whitney U, ties count half);
/// `None` if either class is absent.
pub fn roc_auc(scored: &[(f64, bool)]) -> Option<f64> {
    let mut v: Vec<(f64, bool)> = scored.to_vec();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let pos = v.iter().filter(|x| x.1).count();
    let neg = v.len() - pos;
    if pos == 0 || neg == 0 {
        return None;
    }
    // average ranks (1-based) over ties
    let mut rank_sum = 0.0;
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1].0 == v[i].0 {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        rank_sum += avg * v[i..=j].iter().filter(|x| x.1).count() as f64;
        i = j + 1;
    }
    let u = rank_sum - (pos * (pos + 1)) as f64 / 2.0;
    Some(u / (pos as f64 * neg as f64))
}

/// One bin of a calibration table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibrationBin {
    /// Lower edge of predicted probability.
    pub p_lo: f64,
    /// Upper edge.
    pub p_hi: f64,
    /// Points in the bin.
    pub count: usize,
    /// Mean predicted probability (None if empty).
    pub mean_predicted: Option<f64>,
    /// Fraction of the bin's points whose label is true (None if empty).
    pub observed_reachable: Option<f64>,
}

/// Calibration table of (predicted probability, label) pairs with `bins`
/// equal bins of predicted probability (the last bin includes 1).
pub fn calibration(scored: &[(f64, bool)], bins: usize) -> Vec<CalibrationBin> {
    let b = bins.max(1);
    let mut sums = vec![(0usize, 0.0f64, 0usize); b];
    for &(p, label) in scored {
        let k = ((p * b as f64).floor() as usize).min(b - 1);
        sums[k].0 += 1;
        sums[k].1 += p;
        sums[k].2 += usize::from(label);
    }
    sums.iter()
        .enumerate()
        .map(|(k, &(count, sp, sr))| CalibrationBin {
            p_lo: k as f64 / b as f64,
            p_hi: (k + 1) as f64 / b as f64,
            count,
            mean_predicted: (count > 0).then(|| sp / count as f64),
            observed_reachable: (count > 0).then(|| sr as f64 / count as f64),
        })
        .collect()
}

/// Expected calibration error of a table: count-weighted |mean predicted -
/// observed| over its bins (0 for an empty table).
pub fn calibration_error(table: &[CalibrationBin]) -> f64 {
    let total: usize = table.iter().map(|b| b.count).sum();
    table
        .iter()
        .filter_map(|b| Some(b.count as f64 * (b.mean_predicted? - b.observed_reachable?).abs()))
        .sum::<f64>()
        / total.max(1) as f64
}

/// The seed of a random stream derived from `seed` and named `tag` (at
/// most 8 bytes): `seed` xor the tag's bytes read as a big-endian number,
/// apart from the streams that take `seed` itself. The runtime's target
/// stream is `tag` `target` ([`autoreach_runtime::lifelong::target_stream`]).
pub const fn stream_seed(seed: u64, tag: &[u8]) -> u64 {
    let mut x = 0u64;
    let mut i = 0;
    while i < tag.len() && i < 8 {
        x = (x << 8) | tag[i] as u64;
        i += 1;
    }
    seed ^ x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_sd_of_known_values() {
        let (m, s) = mean_sd(&[1.0, 2.0, 3.0]).expect("values");
        assert!((m - 2.0).abs() < 1e-12 && (s - 1.0).abs() < 1e-12);
        assert_eq!(mean_sd(&[4.0]), Some((4.0, 0.0)));
        assert!(mean_sd(&[]).is_none());
        assert_eq!(mean(&[1.0, 2.0]), Some(1.5));
    }

    #[test]
    fn fractions_and_expected_calibration_error() {
        assert_eq!(fraction(&[1, 2, 3, 4], |&x| x > 1), Some(0.75));
        assert_eq!(fraction(&[] as &[u8], |_| true), None);
        // bins [0, 0.5): 0.2 (false) and 0.4 (true); [0.5, 1]: 0.9, 1.0 (true)
        let t = calibration(&[(0.2, false), (0.4, true), (0.9, true), (1.0, true)], 2);
        assert_eq!(t[0].count, 2);
        assert_eq!(t[1].count, 2);
        // |0.3 - 0.5| * 2 + |0.95 - 1| * 2, over 4
        assert!((calibration_error(&t) - 0.125).abs() < 1e-12);
        assert_eq!(calibration_error(&[]), 0.0);
    }

    #[test]
    fn derived_stream_seeds_are_the_tags_bytes() {
        for s in [0, 1, 11, u64::MAX] {
            assert_eq!(
                stream_seed(s, b"target"),
                autoreach_runtime::lifelong::target_stream(s)
            );
        }
        assert_eq!(stream_seed(0, b"babble"), 0x6261_6262_6c65);
    }
}
