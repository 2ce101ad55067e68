//! `predict_into` / `jacobian_into` (fixed-size, no allocation for RFWR)
//! give the numbers of `predict` / `predict_with_jacobian` bit for bit, and
//! `update_into_slice` those of `update`.

use autoreach_learn::workloads::SplitMix64;
use autoreach_learn::{Learner, LearnerKind, OnlineRegressor, Params};
use nalgebra::{SMatrix, SVector};

/// A model of `kind` with I inputs and O outputs trained on 3000 samples of
/// smooth functions on [-1, 1]^I.
fn trained<const I: usize, const O: usize>(kind: LearnerKind) -> Learner {
    let p = match kind {
        // no receptive fields to create
        LearnerKind::Issgpr => kind.default_params(I, O).with_init_d(4.0),
        _ => Params {
            w_gen: 0.2,
            ..kind.default_params(I, O).with_init_d(4.0)
        },
    };
    let mut m = Learner::new(kind, p).expect("params");
    let mut rng = SplitMix64::new(5);
    for _ in 0..3000 {
        let x: Vec<f64> = (0..I).map(|_| rng.range(-1.0, 1.0)).collect();
        let y: Vec<f64> = (0..O)
            .map(|o| (x.iter().sum::<f64>() * (o + 1) as f64).sin() + x[0] * x[I - 1])
            .collect();
        m.update(&x, &y).expect("sample");
    }
    m
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn check<const I: usize, const O: usize>(kind: LearnerKind) {
    let m = trained::<I, O>(kind);
    let mut rng = SplitMix64::new(9);
    let (mut some, mut none) = (0, 0);
    // Probes inside the trained region and far outside it (null output).
    for k in 0..300 {
        let scale = if k % 5 == 0 { 30.0 } else { 1.0 };
        let x = SVector::<f64, I>::from_fn(|_, _| scale * rng.range(-1.0, 1.0));
        let mut y = SVector::<f64, O>::zeros();
        let mut jac = SMatrix::<f64, O, I>::zeros();
        let got = m.predict_into(&x, &mut y).expect("valid x");
        let want = m.predict(x.as_slice()).expect("valid x");
        assert_eq!(got, want.is_some(), "{kind} null output at {x:?}");
        if let Some(w) = &want {
            assert_eq!(bits(y.as_slice()), bits(w), "{kind} predict_into at {x:?}");
        }
        let mut y2 = SVector::<f64, O>::zeros();
        let got = m.jacobian_into(&x, &mut y2, &mut jac).expect("valid x");
        let want = m.predict_with_jacobian(x.as_slice()).expect("valid x");
        assert_eq!(got, want.is_some(), "{kind} null output at {x:?}");
        match want {
            Some((w, j)) => {
                some += 1;
                assert_eq!(
                    bits(y2.as_slice()),
                    bits(&w),
                    "{kind} jacobian_into y at {x:?}"
                );
                assert_eq!(
                    bits(jac.as_slice()),
                    bits(j.as_slice()),
                    "{kind} jacobian at {x:?}"
                );
            }
            None => none += 1,
        }
    }
    // Both cases were exercised.
    assert!(
        some > 100 && none > 10,
        "{kind}: {some} predictions, {none} null outputs"
    );
}

#[test]
fn fixed_size_predictions_equal_the_allocating_ones_bit_for_bit() {
    for kind in LearnerKind::ALL {
        check::<2, 1>(kind);
        check::<3, 2>(kind);
        check::<1, 3>(kind);
    }
}

#[test]
fn a_fixed_size_of_the_wrong_dimension_is_an_error() {
    let m = trained::<2, 1>(LearnerKind::Rfwr);
    let mut y = SVector::<f64, 1>::zeros();
    assert!(m.predict_into(&SVector::<f64, 3>::zeros(), &mut y).is_err());
    let mut y2 = SVector::<f64, 2>::zeros();
    assert!(m
        .predict_into(&SVector::<f64, 2>::zeros(), &mut y2)
        .is_err());
    let mut jac = SMatrix::<f64, 1, 3>::zeros();
    assert!(m
        .jacobian_into(&SVector::<f64, 3>::zeros(), &mut y, &mut jac)
        .is_err());
    // A non-finite input is an error too.
    let x = SVector::<f64, 2>::new(f64::NAN, 0.0);
    assert!(m.predict_into(&x, &mut y).is_err());
}

#[test]
fn update_into_a_slice_learns_and_answers_as_update_bit_for_bit() {
    for kind in LearnerKind::ALL {
        let (mut a, mut b) = (trained::<3, 2>(kind), trained::<3, 2>(kind));
        let mut rng = SplitMix64::new(11);
        let (mut some, mut none) = (0, 0);
        for k in 0..400 {
            // now and then far outside the trained region: no prediction
            // before the update, a new field for the local learners
            let scale = if k % 7 == 0 { 30.0 } else { 1.0 };
            let x: Vec<f64> = (0..3).map(|_| scale * rng.range(-1.0, 1.0)).collect();
            let y = [x[0].sin(), x[1] * x[2]];
            let want = a.update(&x, &y).expect("sample");
            let mut before = [f64::NAN; 2];
            let got = b.update_into_slice(&x, &y, &mut before).expect("sample");
            assert_eq!(got, want.is_some(), "{kind} prediction before, sample {k}");
            match want {
                Some(w) => {
                    some += 1;
                    assert_eq!(bits(&before), bits(&w), "{kind} sample {k}");
                }
                None => none += 1,
            }
        }
        assert!(some > 100, "{kind}: {some} predictions, {none} none");
        // the models are the same afterwards
        let x = [0.3, -0.2, 0.1];
        let (pa, pb) = (a.predict(&x).expect("x"), b.predict(&x).expect("x"));
        assert_eq!(pa.map(|v| bits(&v)), pb.map(|v| bits(&v)), "{kind}");
        assert_eq!(a.n_receptive_fields(), b.n_receptive_fields(), "{kind}");
        assert_eq!(a.n_updates(), b.n_updates(), "{kind}");
    }
}

#[test]
fn update_into_a_slice_of_the_wrong_length_is_an_error_and_learns_nothing() {
    for kind in LearnerKind::ALL {
        let mut m = trained::<2, 1>(kind);
        let n = m.n_updates();
        let mut before = [0.0; 2];
        let e = m
            .update_into_slice(&[0.1, 0.2], &[0.3], &mut before)
            .expect_err("2 values for 1 output");
        assert!(e.to_string().contains("before"), "{kind}: {e}");
        assert_eq!(m.n_updates(), n, "{kind}");
        // so is a non-finite sample
        let mut before = [0.0; 1];
        assert!(m
            .update_into_slice(&[f64::NAN, 0.2], &[0.3], &mut before)
            .is_err());
        assert_eq!(m.n_updates(), n, "{kind}");
    }
}
