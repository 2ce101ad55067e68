//! Integration tests of `autoreach-learn`, one test binary: every learner
//! through the `OnlineRegressor` trait and `Persist`, on properties a user
//! relies on (the shared suite below, run for RFWR and LWPR; ISSGPR's own
//! in `learners/issgpr.rs`), the fixed-size predictions (`into`), model
//! files (`model_files`) and the fuzzing of CSV data and model files.

use autoreach_learn::workloads::{self, SplitMix64, Workload};
use autoreach_learn::{Kernel, LearnError, MetricKind, OnlineRegressor, Params, Persist};

/// nMSE of a trained model on a workload's test set; a null prediction
/// counts as 0, as in the reference library.
fn test_nmse<L: OnlineRegressor>(model: &L, wl: &Workload) -> f64 {
    let (mut se, mut ys) = (0.0, Vec::new());
    for (x, y) in &wl.test {
        let p = model.predict(x).expect("valid input").unwrap_or(vec![0.0]);
        se += (p[0] - y[0]).powi(2);
        ys.push(y[0]);
    }
    let mean = ys.iter().sum::<f64>() / ys.len() as f64;
    let var = ys.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / ys.len() as f64;
    se / ys.len() as f64 / var
}

fn train<L: OnlineRegressor>(model: &mut L, samples: &[(Vec<f64>, Vec<f64>)]) {
    for (x, y) in samples {
        model.update(x, y).expect("valid sample");
    }
}

/// Windowed mean absolute prequential error of a 1-D stream whose target
/// changes at sample `change` (the paper's marker shift, at learner level).
fn adaptation_curve<L: OnlineRegressor>(model: &mut L, change: usize, total: usize) -> Vec<f64> {
    let mut rng = SplitMix64::new(7);
    let (mut win, mut out) = (Vec::new(), Vec::new());
    for k in 0..total {
        let x = rng.range(-1.0, 1.0);
        let shift = if k < change { 0.0 } else { 0.5 * x };
        let y = (2.0 * x).sin() + shift;
        let p = model
            .update(&[x], &[y])
            .expect("valid")
            .map_or(0.0, |v| v[0]);
        win.push((p - y).abs());
        if win.len() == 250 {
            out.push(win.iter().sum::<f64>() / 250.0);
            win.clear();
        }
    }
    out
}

fn trained_1d<L: OnlineRegressor>(mut model: L, offset: f64) -> L {
    let mut rng = SplitMix64::new(3);
    for _ in 0..3000 {
        let x = rng.range(-1.0, 1.0);
        model
            .update(&[x], &[(3.0 * x).sin() + offset])
            .expect("valid");
    }
    model
}

/// Max error of a model of sin(3x) on [-0.9, 0.9] below `tol`.
fn assert_fits_sin3x<L: OnlineRegressor>(m: &L, tol: f64) {
    for i in 0..=36 {
        let x = -0.9 + 0.05 * i as f64;
        let y = m.predict(&[x]).expect("valid").expect("trained region");
        assert!((y[0] - (3.0 * x).sin()).abs() < tol, "x {x}: {y:?}");
    }
}

/// Randomly drops or duplicates array elements and replaces numbers in a
/// saved model: the shapes a truncated or hand-edited file takes.
fn mutate(v: &mut serde_json::Value, rng: &mut SplitMix64, p: f64) {
    use serde_json::Value;
    match v {
        Value::Array(a) => {
            if rng.uniform() < p && !a.is_empty() {
                a.pop();
            } else if rng.uniform() < p {
                if let Some(c) = a.first().cloned() {
                    a.push(c);
                }
            }
            a.iter_mut().for_each(|x| mutate(x, rng, p));
        }
        Value::Object(o) => o.values_mut().for_each(|x| mutate(x, rng, p)),
        Value::Number(_) if rng.uniform() < p => {
            *v = serde_json::json!(if rng.uniform() < 0.5 { 0 } else { 3 });
        }
        _ => {}
    }
}

fn trained_2d<L: OnlineRegressor>(mut model: L) -> L {
    train(&mut model, &workloads::cross2d_c(1).train[..6000]);
    model
}

/// The same test suite for every learner. `$cross_c` and `$cross_m` bound
/// the test nMSE on seed 1 of the two cross workloads; `$adapt` bounds the
/// number of samples the learner needs to get back to its earlier error
/// after the target changes.
macro_rules! learner_tests {
    ($module:ident, $ty:ty, $defaults:path, cross_c: $cross_c:expr, cross_m: $cross_m:expr, adapt: $adapt:expr) => {
        mod $module {
            use super::*;
            use proptest::prelude::*;

            /// This module's learner.
            fn kind() -> autoreach_learn::LearnerKind {
                stringify!($module).parse().expect("a learner name")
            }

            fn build(p: Params) -> $ty {
                <$ty>::new(p).expect("valid parameters")
            }

            fn bytes(m: &$ty) -> Vec<u8> {
                m.to_postcard().expect("serialisable")
            }

            #[test]
            fn cross2d_c_accuracy() {
                let wl = workloads::cross2d_c(1);
                let mut m = build((wl.tune)(kind(), $defaults(2, 1)));
                train(&mut m, &wl.train);
                let nmse = test_nmse(&m, &wl);
                assert!(nmse <= $cross_c, "cross2d_c nMSE {nmse} > {}", $cross_c);
            }

            #[test]
            fn cross2d_m_accuracy() {
                let wl = workloads::cross2d_m(1);
                let mut m = build((wl.tune)(kind(), $defaults(2, 1)));
                train(&mut m, &wl.train);
                let nmse = test_nmse(&m, &wl);
                assert!(nmse <= $cross_m, "cross2d_m nMSE {nmse} > {}", $cross_m);
            }

            #[test]
            fn one_dimensional_function() {
                // The reference test scripts' overlap (w_gen 0.2) and fields of
                // width 0.1, a twentieth of sin(3x)'s wavelength.
                let p = Params {
                    w_gen: 0.2,
                    ..$defaults(1, 1).with_init_d(100.0)
                };
                // sin(3x) has amplitude 1: an error under 0.04 everywhere in the
                // trained interval means the local models cover it.
                assert_fits_sin3x(&trained_1d(build(p), 0.0), 0.04);
            }

            #[test]
            fn bisquare_kernel_learns_too() {
                // Compact support needs a narrower start than the Gaussian
                // (the rfwr.m test script's comment suggests 7 I against 25 I
                // at its scale); the bound is the Gaussian test's, relaxed 1.5x.
                let p = Params {
                    kernel: Kernel::BiSquare,
                    w_gen: 0.2,
                    ..$defaults(1, 1).with_init_d(100.0)
                };
                assert_fits_sin3x(&trained_1d(build(p), 0.0), 0.06);
            }

            #[test]
            fn receptive_field_cap_is_respected() {
                let p = Params {
                    max_rfs: Some(7),
                    ..$defaults(1, 1)
                };
                let m = trained_1d(build(p), 0.0);
                let per_output = m.n_receptive_fields() / m.n_out();
                assert!(per_output <= 7, "{per_output} fields, cap 7");
                assert!(m.predict(&[0.0]).expect("valid").is_some());
            }

            #[test]
            fn input_scaling_is_undone_by_norm_in() {
                // Learning x * 100 with norm_in = 100 must be the same model as
                // learning x: normalisation makes the learner unit-free.
                let a = trained_1d(build($defaults(1, 1)), 0.0);
                let mut b = build(Params {
                    norm_in: vec![100.0],
                    ..$defaults(1, 1)
                });
                let mut rng = SplitMix64::new(3);
                for _ in 0..3000 {
                    let x = rng.range(-1.0, 1.0);
                    b.update(&[100.0 * x], &[(3.0 * x).sin()]).expect("valid");
                }
                for i in 0..=20 {
                    let x = -1.0 + 0.1 * i as f64;
                    let ya = a.predict(&[x]).expect("valid").expect("trained");
                    let yb = b.predict(&[100.0 * x]).expect("valid").expect("trained");
                    assert!((ya[0] - yb[0]).abs() < 1e-9, "x {x}: {ya:?} vs {yb:?}");
                }
            }

            #[test]
            fn models_are_clone_send_sync() {
                fn check<T: Clone + Send + Sync + 'static>() {}
                check::<$ty>();
            }

            #[test]
            fn adapts_after_the_target_changes() {
                let mut m = build($defaults(1, 1));
                let curve = adaptation_curve(&mut m, 10_000, 22_000);
                let before = curve[36..40].iter().sum::<f64>() / 4.0;
                let jump = curve[40];
                assert!(
                    jump > 3.0 * before,
                    "the change must show: {jump} vs {before}"
                );
                let back = curve[40..]
                    .iter()
                    .position(|&e| e <= 1.25 * before)
                    .map(|w| (w + 1) * 250);
                assert!(
                    back.is_some_and(|n| n <= $adapt),
                    "back to 1.25x the earlier error after {back:?} samples, bound {}",
                    $adapt
                );
            }

            #[test]
            fn output_offset_invariance() {
                let a = trained_1d(build($defaults(1, 1)), 0.0);
                let b = trained_1d(build($defaults(1, 1)), 10.0);
                assert_eq!(a.n_receptive_fields(), b.n_receptive_fields());
                for i in 0..=20 {
                    let x = -1.0 + 0.1 * i as f64;
                    let ya = a.predict(&[x]).expect("valid").expect("trained");
                    let yb = b.predict(&[x]).expect("valid").expect("trained");
                    // Only rounding may differ: the offset is absorbed by the means.
                    assert!(
                        (yb[0] - ya[0] - 10.0).abs() < 1e-6,
                        "x {x}: {ya:?} vs {yb:?}"
                    );
                }
            }

            #[test]
            fn null_output_until_a_field_is_trustworthy() {
                let mut m = build($defaults(2, 1));
                assert_eq!(m.predict(&[0.1, 0.2]).expect("valid"), None);
                assert_eq!(m.update(&[0.1, 0.2], &[1.0]).expect("valid"), None);
                // Trust needs more than 2 n_in samples in a field.
                for _ in 0..4 {
                    m.update(&[0.1, 0.2], &[1.0]).expect("valid");
                }
                assert_eq!(m.predict(&[0.1, 0.2]).expect("valid"), None);
                for _ in 0..20 {
                    m.update(&[0.1, 0.2], &[1.0]).expect("valid");
                }
                assert!(m.predict(&[0.1, 0.2]).expect("valid").is_some());
                // Far from every field: null again.
                assert_eq!(m.predict(&[5.0, -5.0]).expect("valid"), None);
            }

            #[test]
            fn save_load_roundtrip_keeps_predictions_and_learning() {
                let m = trained_2d(build((workloads::cross2d_c(1).tune)(
                    kind(),
                    $defaults(2, 1),
                )));
                let from_json = <$ty>::from_json(&m.to_json().expect("json")).expect("load json");
                let from_pc = <$ty>::from_postcard(&bytes(&m)).expect("load postcard");
                for mut other in [from_json, from_pc] {
                    let mut orig = m.clone();
                    for (x, y) in &workloads::cross2d_c(2).train[..500] {
                        assert_eq!(orig.update(x, y), other.update(x, y));
                    }
                    assert_eq!(bytes(&orig), bytes(&other));
                }
            }

            #[test]
            fn same_data_gives_identical_models() {
                let a = trained_2d(build($defaults(2, 1)));
                let b = trained_2d(build($defaults(2, 1)));
                assert_eq!(bytes(&a), bytes(&b));
            }

            #[test]
            fn bad_input_is_an_error_and_leaves_the_model_unchanged() {
                let mut m = trained_2d(build($defaults(2, 1)));
                let before = bytes(&m);
                let cases: [(&[f64], &[f64]); 5] = [
                    (&[f64::NAN, 0.0], &[1.0]),
                    (&[0.0, 0.0], &[f64::INFINITY]),
                    (&[0.0], &[1.0]),
                    (&[0.0, 0.0, 0.0], &[1.0]),
                    (&[0.0, 0.0], &[1.0, 2.0]),
                ];
                for (x, y) in cases {
                    assert!(m.update(x, y).is_err(), "update({x:?}, {y:?})");
                }
                assert_eq!(
                    m.predict(&[0.0, f64::NAN]).expect_err("NaN").to_string(),
                    "x[1] must be finite, got NaN"
                );
                assert_eq!(
                    m.predict_with_jacobian(&[0.0]).expect_err("short x"),
                    LearnError::Dimension {
                        name: "x",
                        expected: 2,
                        got: 1
                    }
                );
                assert_eq!(bytes(&m), before, "a rejected call changed the model");
            }

            #[test]
            fn bad_parameters_are_named() {
                let e = <$ty>::new(Params {
                    w_gen: 1.5,
                    ..$defaults(2, 1)
                })
                .expect_err("w_gen");
                assert_eq!(e.to_string(), "w_gen must be in (0, 1), got 1.5");
                let e = <$ty>::new(Params {
                    init_d: vec![25.0],
                    ..$defaults(2, 1)
                })
                .expect_err("init_d");
                assert_eq!(e.to_string(), "init_d must have length 2, got 1");
            }

            #[test]
            fn foreign_and_corrupt_files_are_typed_errors() {
                let m = trained_2d(build($defaults(2, 1)));
                let json = m.to_json().expect("json");
                let this_version = format!("\"version\": {}", autoreach_learn::FORMAT_VERSION);
                let other_version = json.replacen(&this_version, "\"version\": 99", 1);
                assert_eq!(
                    <$ty>::from_json(&other_version).expect_err("version"),
                    LearnError::Version {
                        found: 99,
                        expected: autoreach_learn::FORMAT_VERSION
                    }
                );
                let learner = <$ty as Persist>::LEARNER;
                let foreign = json.replacen(
                    &format!("\"learner\": \"{learner}\""),
                    "\"learner\": \"gp\"",
                    1,
                );
                assert!(matches!(
                    <$ty>::from_json(&foreign),
                    Err(LearnError::WrongLearner { .. })
                ));
                assert!(matches!(
                    <$ty>::from_json("{ nonsense"),
                    Err(LearnError::Malformed { .. })
                ));
                let pc = bytes(&m);
                for cut in [0, 3, pc.len() / 2, pc.len() - 1] {
                    assert!(
                        <$ty>::from_postcard(&pc[..cut]).is_err(),
                        "truncated at {cut}"
                    );
                }
                assert!(<$ty>::from_postcard(&[0xff; 64]).is_err());
                // Structurally wrong content decodes but fails the check.
                let shrunk = json.replacen("\"n_in\": 2", "\"n_in\": 3", 1);
                assert!(<$ty>::from_json(&shrunk).is_err());
            }

            #[test]
            fn mutated_files_never_panic() {
                let m = trained_2d(build($defaults(2, 1)));
                let base: serde_json::Value =
                    serde_json::from_str(&m.to_json().expect("json")).expect("parse");
                let mut rng = SplitMix64::new(9);
                let mut loaded = 0;
                for _ in 0..300 {
                    let mut v = base.clone();
                    mutate(&mut v["model"], &mut rng, 0.001);
                    // Either a typed error, or a model that answers every call.
                    if let Ok(mut l) = <$ty>::from_json(&v.to_string()) {
                        loaded += 1;
                        let _ = l.predict(&[0.1, 0.2]);
                        let _ = l.predict_with_jacobian(&[0.1, 0.2]);
                        let _ = l.predict_with_confidence(&[0.1, 0.2]);
                        let _ = l.update(&[0.1, 0.2], &[0.3]);
                    }
                }
                // Some mutations keep the file valid (a changed number):
                // those models must have been exercised too.
                assert!(loaded > 0 && loaded < 300, "{loaded} of 300 loaded");
            }

            proptest! {
                #![proptest_config(ProptestConfig {
                    // the same cases on every run, as every other test
                    rng_seed: proptest::test_runner::RngSeed::Fixed(1),
                    ..ProptestConfig::with_cases(48)
                })]
                #[test]
                fn jacobian_matches_finite_differences(
                    x1 in -0.9f64..0.9,
                    x2 in -0.9f64..0.9,
                    full in proptest::bool::ANY,
                ) {
                    // Two outputs, a full or diagonal metric and non-unit scales
                    // exercise every term of the analytic Jacobian.
                    let p = Params {
                        metric: if full { MetricKind::Full } else { MetricKind::Diagonal },
                        norm_in: vec![2.0, 0.5],
                        norm_out: vec![1.0, 3.0],
                        w_gen: 0.2,
                        ..$defaults(2, 2)
                    };
                    let mut m = build(p);
                    for (x, y) in &workloads::cross2d_c(1).train[..4000] {
                        m.update(x, &[y[0], (2.0 * x[0]).sin() * x[1]]).expect("valid");
                    }
                    let (y, j) = m
                        .predict_with_jacobian(&[x1, x2])
                        .expect("valid")
                        .expect("the whole square is trained");
                    {
                        let p = m.predict(&[x1, x2]).expect("valid").expect("same support");
                        prop_assert!((p[0] - y[0]).abs() < 1e-12 && (p[1] - y[1]).abs() < 1e-12);
                        let h = 1e-6;
                        for k in 0..2 {
                            let mut a = [x1, x2];
                            let mut b = [x1, x2];
                            a[k] += h;
                            b[k] -= h;
                            let (Some(ya), Some(yb)) =
                                (m.predict(&a).expect("valid"), m.predict(&b).expect("valid"))
                            else {
                                continue;
                            };
                            for o in 0..2 {
                                let fd = (ya[o] - yb[o]) / (2.0 * h);
                                // A field's activation crossing the cutoff within
                                // the window is a jump of about cutoff x (its
                                // answer - the blend), which no derivative
                                // describes: there the one-sided differences
                                // disagree by jump / h (smooth: by h y'' ~ 1e-6).
                                let (fwd, bwd) = ((ya[o] - p[o]) / h, (p[o] - yb[o]) / h);
                                if (fwd - bwd).abs() > 1e-2 * (1.0 + fd.abs()) {
                                    continue;
                                }
                                // Central differences: O(h^2) truncation plus about
                                // 1e-10 / h rounding.
                                prop_assert!(
                                    (fd - j[(o, k)]).abs() < 1e-4 * (1.0 + fd.abs()),
                                    "d y{o} / d x{k}: analytic {} vs fd {fd}", j[(o, k)]
                                );
                            }
                        }
                    }
                }
            }
        }
    };
}

// Bounds: the reference library reaches nMSE 0.023 (cross2d_c) and 0.042
// (cross2d_m, median of 5 seeds); seed 1 must stay within 30% and 20% of that.
// Adaptation: RFWR anneals its forgetting factor towards 0.9999 and LWPR
// towards 0.99999, so LWPR is allowed more samples to forget the old target.
learner_tests!(rfwr, autoreach_learn::Rfwr, Params::rfwr, cross_c: 0.03, cross_m: 0.05, adapt: 6000);
learner_tests!(lwpr, autoreach_learn::Lwpr, Params::lwpr, cross_c: 0.03, cross_m: 0.05, adapt: 10000);

mod any_learner {
    use super::*;
    use autoreach_learn::{Learner, LearnerKind};

    #[test]
    fn kinds_parse_build_learn_and_roundtrip() {
        for kind in LearnerKind::ALL {
            let parsed: LearnerKind = kind.name().parse().expect("own name parses");
            assert_eq!(parsed, kind);
            let m = Learner::new(kind, kind.default_params(1, 1)).expect("defaults");
            assert_eq!(m.kind(), kind);
            let m = trained_1d(m, 0.0);
            let back = Learner::from_postcard(&m.to_postcard().expect("save")).expect("load");
            assert_eq!(back.kind(), kind);
            assert_eq!(
                back.predict(&[0.2]).expect("valid"),
                m.predict(&[0.2]).expect("valid")
            );
        }
        let e = "gp".parse::<LearnerKind>().expect_err("unknown");
        assert_eq!(e, "learner must be one of rfwr, lwpr, issgpr, got `gp`");
    }

    #[test]
    fn confidence_where_the_method_has_one() {
        let rfwr = trained_1d(
            Learner::new(LearnerKind::Rfwr, Params::rfwr(1, 1)).expect("ok"),
            0.0,
        );
        assert_eq!(
            rfwr.predict_with_confidence(&[0.0])
                .expect_err("RFWR has none")
                .to_string(),
            "rfwr does not provide confidence bounds"
        );
        let lwpr = trained_1d(
            Learner::new(LearnerKind::Lwpr, Params::lwpr(1, 1)).expect("ok"),
            0.0,
        );
        let (y, conf) = lwpr
            .predict_with_confidence(&[0.0])
            .expect("valid")
            .expect("trained region");
        assert_eq!(Some(y), lwpr.predict(&[0.0]).expect("valid"));
        assert!(conf[0].is_finite() && conf[0] > 0.0, "{conf:?}");
    }
}

#[path = "fuzz/csv.rs"]
mod fuzz_csv;

#[path = "learners/issgpr.rs"]
mod issgpr;
#[path = "learners/regress_on.rs"]
mod regress_on;

mod into;
mod model_files;
