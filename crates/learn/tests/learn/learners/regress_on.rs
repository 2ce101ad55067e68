//! RFWR's `regress_on`: local models that regress on a subset of the
//! inputs while all of them place the receptive fields.

use autoreach_learn::workloads::SplitMix64;
use autoreach_learn::{LearnError, Lwpr, OnlineRegressor, Params, Persist, Rfwr};

/// The inverse map's situation in two inputs: y = 2 x1, with x1 seen through
/// noise while x0 = -x1 exactly (a posture that is a noise-free proxy of the
/// displacement, as on movements converging on the fixation point). Returns
/// the learned slope dy/dx1 at x0 = 0: `x1` varied by +-0.2 off the
/// training line.
fn slope_off_the_line(regress_on: Option<Vec<usize>>) -> f64 {
    let p = Params {
        regress_on,
        ..Params::rfwr(2, 1).with_init_d(2.0)
    };
    let mut m = Rfwr::new(p).expect("params");
    let mut rng = SplitMix64::new(3);
    for _ in 0..4000 {
        let x1 = rng.range(-0.5, 0.5);
        let seen = x1 + 0.1 * rng.normal();
        m.update(&[-x1, seen], &[2.0 * x1]).expect("sample");
    }
    let at = |x1: f64| m.predict(&[0.0, x1]).expect("input").expect("trained")[0];
    (at(0.2) - at(-0.2)) / 0.4
}

#[test]
fn a_noise_free_proxy_does_not_take_the_slope_of_the_regressor() {
    // Regressing on x1 alone, the slope is 2 attenuated by the noise in
    // x1: 2 v / (v + 0.01), v the spread of x1 within a field's window
    // (about 0.03 at this width, so about 1.5); ask for 1.3. With both
    // inputs the proxy explains y without noise and takes all of it: the
    // slope on x1 is near 0 (ask for below 0.5). That gap is what bent the
    // closed loop's paths.
    let subset = slope_off_the_line(Some(vec![1]));
    let all = slope_off_the_line(None);
    assert!(subset >= 1.3, "regress_on [1]: slope {subset}");
    assert!(all < 0.5, "all inputs: slope {all}");
}

#[test]
fn regress_on_all_inputs_in_order_is_the_default_rule() {
    // Naming every input is the reference's rule: identical predictions.
    let mut a = Rfwr::new(Params::rfwr(2, 1)).expect("params");
    let mut b = Rfwr::new(Params {
        regress_on: Some(vec![0, 1]),
        ..Params::rfwr(2, 1)
    })
    .expect("params");
    let mut rng = SplitMix64::new(5);
    for _ in 0..500 {
        let x = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
        let y = [x[0] * x[1] + x[0]];
        assert_eq!(a.update(&x, &y).expect("a"), b.update(&x, &y).expect("b"));
    }
    assert_eq!(a.predict(&[0.3, -0.2]).ok(), b.predict(&[0.3, -0.2]).ok());
}

#[test]
fn a_bad_regress_on_is_an_error_naming_it() {
    let with = |r: Vec<usize>| {
        Rfwr::new(Params {
            regress_on: Some(r),
            ..Params::rfwr(3, 1)
        })
        .expect_err("rejected")
        .to_string()
    };
    assert!(with(vec![]).contains("regress_on"), "{}", with(vec![]));
    let e = with(vec![0, 3]);
    assert!(e.contains("regress_on") && e.contains('3'), "{e}");
    let e = with(vec![2, 1]);
    assert!(
        e.contains("regress_on") && e.contains("above the one before"),
        "{e}"
    );
    // LWPR regresses on all inputs: the field is not silently ignored
    let e = Lwpr::new(Params {
        regress_on: Some(vec![1]),
        ..Params::lwpr(3, 1)
    })
    .expect_err("lwpr has no regress_on");
    assert!(
        matches!(
            e,
            LearnError::UnusedParameter {
                name: "regress_on",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn a_model_with_regress_on_saves_and_loads() {
    let mut m = Rfwr::new(Params {
        regress_on: Some(vec![1]),
        ..Params::rfwr(2, 1).with_init_d(2.0)
    })
    .expect("params");
    let mut rng = SplitMix64::new(9);
    for _ in 0..300 {
        let x = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
        m.update(&x, &[x[1]]).expect("sample");
    }
    for back in [
        Rfwr::from_json(&m.to_json().expect("json")).expect("from json"),
        Rfwr::from_postcard(&m.to_postcard().expect("postcard")).expect("from postcard"),
    ] {
        assert_eq!(back.params().regress_on, Some(vec![1]));
        assert_eq!(back.predict(&[0.1, 0.4]).ok(), m.predict(&[0.1, 0.4]).ok());
    }
}
