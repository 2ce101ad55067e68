//! ISSGPR through the `OnlineRegressor` trait and `Persist`: accuracy, exact
//! gradients, honest variance, fixed size, forgetting, files, bad input.

use autoreach_learn::workloads::{self, SplitMix64};
use autoreach_learn::{
    Issgpr, IssgprParams, Learner, LearnerKind, OnlineRegressor, Params, Persist,
};

fn cross(x: &[f64]) -> f64 {
    let (a, b) = (x[0], x[1]);
    (-10.0 * a * a)
        .exp()
        .max((-50.0 * b * b).exp())
        .max(1.25 * (-5.0 * (a * a + b * b)).exp())
}

fn model(features: usize) -> Issgpr {
    Issgpr::new(IssgprParams {
        n_features: features,
        length_scale: vec![0.25; 2],
        ..IssgprParams::new(2, 1)
    })
    .expect("valid")
}

fn nmse(m: &Issgpr) -> f64 {
    let grid = workloads::cross_grid();
    let (mut se, mut ys) = (0.0, Vec::new());
    for (x, y) in &grid {
        let p = m.predict(x).expect("valid").map_or(0.0, |v| v[0]);
        se += (p - y[0]).powi(2);
        ys.push(y[0]);
    }
    let mean = ys.iter().sum::<f64>() / ys.len() as f64;
    let var = ys.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / ys.len() as f64;
    se / ys.len() as f64 / var
}

fn learn_cross(m: &mut Issgpr, n: usize, seed: u64) {
    let mut rng = SplitMix64::new(seed);
    for _ in 0..n {
        let x = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
        m.update(&x, &[cross(&x) + 0.05 * rng.normal()])
            .expect("valid");
    }
}

#[test]
fn learns_the_cross_function_to_the_accuracy_of_the_local_learners() {
    let mut m = model(200);
    learn_cross(&mut m, 5000, 1);
    // RFWR and LWPR reach nMSE 0.02-0.04 on this function (cross2d
    // workloads); a 400-feature sparse spectrum GP does as well
    let e = nmse(&m);
    assert!(e < 0.05, "nMSE {e}");
    // its size is the feature count, fixed whatever the data
    assert_eq!(m.n_receptive_fields(), 400);
}

#[test]
fn the_jacobian_is_the_exact_gradient_of_the_prediction() {
    let mut m = model(100);
    learn_cross(&mut m, 2000, 2);
    for x in [[0.1, -0.2], [0.5, 0.4], [-0.7, 0.05]] {
        let (y, j) = m
            .predict_with_jacobian(&x)
            .expect("valid")
            .expect("trusted");
        let y0 = m.predict(&x).expect("valid").expect("trusted");
        assert_eq!(y, y0, "the same prediction with and without the Jacobian");
        for k in 0..2 {
            let h = 1e-6;
            let (mut a, mut b) = (x, x);
            a[k] += h;
            b[k] -= h;
            let fd = (m.predict(&a).expect("valid").expect("trusted")[0]
                - m.predict(&b).expect("valid").expect("trusted")[0])
                / (2.0 * h);
            // central differences of a smooth function: error ~ h^2 f''' plus
            // rounding ~ 1e-16 / h, so 1e-6 absolute is far above both
            assert!(
                (j[(0, k)] - fd).abs() < 1e-6,
                "d/dx{k}: {} vs {fd}",
                j[(0, k)]
            );
        }
    }
}

#[test]
fn the_variance_is_small_where_the_data_are_and_null_far_away() {
    let mut m = Issgpr::new(IssgprParams {
        length_scale: vec![0.2],
        n_features: 100,
        ..IssgprParams::new(1, 1)
    })
    .expect("valid");
    // nothing learned: the null output
    assert_eq!(m.predict(&[0.0]).expect("valid"), None);
    let mut rng = SplitMix64::new(3);
    for _ in 0..500 {
        let x = rng.range(-1.0, 0.0);
        m.update(&[x], &[x.sin() + 0.1 * rng.normal()])
            .expect("valid");
    }
    let (_, sd_in) = m
        .predict_with_confidence(&[-0.5])
        .expect("valid")
        .expect("in the data");
    // with 500 samples of noise sd 0.1 the latent sd is a few hundredths;
    // the total, dominated by the noise model (sqrt 0.01), stays near 0.1
    assert!(sd_in[0] < 0.12, "sd {}", sd_in[0]);
    // five length scales away from every sample the model knows nothing
    assert_eq!(m.predict(&[1.5]).expect("valid"), None);
    assert_eq!(m.predict_with_confidence(&[1.5]).expect("valid"), None);
}

#[test]
fn forgetting_follows_a_changed_function() {
    let run = |forgetting: f64| {
        let mut m = Issgpr::new(IssgprParams {
            length_scale: vec![0.3],
            n_features: 50,
            forgetting,
            ..IssgprParams::new(1, 1)
        })
        .expect("valid");
        let mut rng = SplitMix64::new(4);
        for i in 0..4000 {
            let x = rng.range(-1.0, 1.0);
            let shift = if i < 2000 { 0.0 } else { 0.5 };
            m.update(&[x], &[x + shift]).expect("valid");
        }
        (m.predict(&[0.0]).expect("valid").expect("trusted")[0] - 0.5).abs()
    };
    // without forgetting the fit averages the two functions (error ~0.25);
    // lambda 0.99 remembers ~100 samples, so 2000 after the change the old
    // function has weight 0.99^2000 ~ 2e-9
    let (kept, forgot) = (run(1.0), run(0.99));
    assert!(kept > 0.2, "without forgetting: {kept}");
    assert!(forgot < 0.01, "with forgetting: {forgot}");
}

#[test]
fn files_round_trip_bit_for_bit_and_load_as_any_learner() {
    let mut m = model(60);
    learn_cross(&mut m, 300, 5);
    let dir = std::env::temp_dir().join("autoreach-issgpr-files");
    std::fs::create_dir_all(&dir).expect("dir");
    let x = [0.3, -0.1];
    let y = m.predict(&x).expect("ok");
    for name in ["m.json", "m.bin"] {
        let p = dir.join(name);
        m.save(&p).expect("save");
        assert_eq!(Issgpr::load(&p).expect("load").predict(&x).expect("ok"), y);
        let any = Learner::load(&p).expect("as any learner");
        assert_eq!(any.kind(), LearnerKind::Issgpr);
        assert_eq!(any.predict(&x).expect("ok"), y);
    }
    // and a learner built by kind saves as the model it holds
    let l = Learner::new(LearnerKind::Issgpr, Params::issgpr(2, 1)).expect("by kind");
    let p = dir.join("k.json");
    l.save(&p).expect("save");
    Issgpr::load(&p).expect("an issgpr file");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_same_seed_gives_the_same_model() {
    let (mut a, mut b) = (model(40), model(40));
    learn_cross(&mut a, 200, 6);
    learn_cross(&mut b, 200, 6);
    assert_eq!(a.to_postcard().expect("ok"), b.to_postcard().expect("ok"));
}

#[test]
fn bad_input_is_refused_with_its_name_and_leaves_the_model_unchanged() {
    let mut m = model(20);
    learn_cross(&mut m, 50, 7);
    let before = m.to_postcard().expect("ok");
    let e = m.update(&[0.0, f64::NAN], &[1.0]).expect_err("NaN");
    assert_eq!(e.to_string(), "x[1] must be finite, got NaN");
    let e = m.update(&[0.0], &[1.0]).expect_err("short x");
    assert_eq!(e.to_string(), "x must have length 2, got 1");
    m.predict(&[0.0, 1.0, 2.0]).expect_err("long x");
    assert_eq!(m.to_postcard().expect("ok"), before);
    let e = Issgpr::new(IssgprParams {
        forgetting: 1.5,
        ..IssgprParams::new(2, 1)
    })
    .expect_err("forgetting 1.5");
    assert_eq!(e.to_string(), "forgetting must be in (0, 1], got 1.5");
    // a locally weighted field ISSGPR would silently ignore is refused
    let e = Learner::new(
        LearnerKind::Issgpr,
        Params {
            w_gen: 0.3,
            ..Params::issgpr(2, 1)
        },
    )
    .expect_err("w_gen is not an ISSGPR parameter");
    assert!(e.to_string().contains("w_gen is not used by issgpr"), "{e}");
}
