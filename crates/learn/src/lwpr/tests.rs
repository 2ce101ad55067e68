//! LWPR's own properties: one field set per output, the confidence bound,
//! the prediction its update returns, its file checks. The properties every
//! learner shares are the integration suite's (`tests/learn/main.rs`).

use super::*;
use crate::workloads;

fn train(wl: &workloads::Workload, model: &mut Lwpr) {
    for (x, y) in &wl.train {
        model.update(x, y).expect("valid sample");
    }
}

fn trained_cross(seed: u64) -> (Lwpr, workloads::Workload) {
    let wl = workloads::cross2d_c(seed);
    let mut model =
        Lwpr::new((wl.tune)(crate::LearnerKind::Lwpr, Params::lwpr(2, 1))).expect("valid params");
    train(&wl, &mut model);
    (model, wl)
}

#[test]
fn fresh_model_has_null_output() {
    let mut model = Lwpr::new(Params::lwpr(2, 3)).expect("valid params");
    assert_eq!(model.predict(&[0.1, 0.2]).expect("valid x"), None);
    assert_eq!(
        model.predict_with_jacobian(&[0.1, 0.2]).expect("valid x"),
        None
    );
    assert_eq!(
        model.predict_with_confidence(&[0.1, 0.2]).expect("valid x"),
        None
    );
    // One field per output, not yet trustworthy: still null, before and after.
    let before = model.update(&[0.1, 0.2], &[1.0, 2.0, 3.0]).expect("valid");
    assert_eq!(before, None);
    assert_eq!(model.n_receptive_fields(), 3);
    assert_eq!(model.n_receptive_fields_per_output(), vec![1, 1, 1]);
    assert_eq!(model.predict(&[0.1, 0.2]).expect("valid x"), None);
}

#[test]
fn confidence_grows_away_from_the_data() {
    let mut model = Lwpr::new(Params::lwpr(1, 1)).expect("valid params");
    let mut rng = workloads::SplitMix64::new(3);
    // Dense data on [-0.5, 0.5], with noise.
    for _ in 0..5000 {
        let x = rng.range(-0.5, 0.5);
        let y = x * x + 0.05 * rng.normal();
        model.update(&[x], &[y]).expect("valid sample");
    }
    let conf = |x: f64| {
        model
            .predict_with_confidence(&[x])
            .expect("valid x")
            .map(|(_, c)| c[0])
    };
    let inside = [-0.3, 0.0, 0.3]
        .map(|x| conf(x).expect("dense region"))
        .into_iter()
        .fold(0.0_f64, f64::max);
    assert!(inside > 0.0, "conf {inside}");
    // Beyond the data, still inside the fields' support, it is wider.
    for x in [-1.0, 1.0] {
        let edge = conf(x).expect("still inside the support");
        assert!(edge > 3.0 * inside, "edge {edge} vs inside {inside}");
    }
    // Far away: no field qualifies.
    assert_eq!(conf(5.0), None);
}

#[test]
fn update_returns_the_prediction_before_the_update() {
    // The update computes it from the projections it needs anyway; it
    // must equal what predict said just before, exactly.
    let wl = workloads::cross2d_c(4);
    let mut model =
        Lwpr::new((wl.tune)(crate::LearnerKind::Lwpr, Params::lwpr(2, 1))).expect("valid params");
    let mut seen = 0;
    for (x, y) in wl.train.iter().take(5000) {
        let want = model.predict(x).expect("valid x");
        seen += usize::from(want.is_some());
        assert_eq!(model.update(x, y).expect("valid sample"), want);
    }
    assert!(seen > 4000, "{seen} predictions");
}

#[test]
fn malformed_file_is_an_error_not_a_panic() {
    let (model, _) = trained_cross(1);
    let mut v: serde_json::Value =
        serde_json::from_str(&model.to_json().expect("encode")).expect("json");
    let field = &mut v["model"]["subs"][0]["fields"][0];
    field["n_reg"] = serde_json::json!(3);
    let e = Lwpr::from_json(&v.to_string()).expect_err("n_reg beyond n_in");
    assert!(e.to_string().contains("receptive field 0"), "{e}");
    let mut v: serde_json::Value =
        serde_json::from_str(&model.to_json().expect("encode")).expect("json");
    v["model"]["subs"][0]["fields"][1]["proj"] = serde_json::json!([1.0]);
    assert!(Lwpr::from_json(&v.to_string()).is_err());
}

#[test]
fn a_version_3_json_file_with_square_metric_arrays_loads() {
    // Before version 4 a full metric's M, alpha, b and h were n*n
    // row-major; only their upper triangles were ever read.
    let wl = workloads::cross2d_m(2);
    let mut model =
        Lwpr::new((wl.tune)(crate::LearnerKind::Lwpr, Params::lwpr(2, 1))).expect("valid params");
    assert_eq!(model.params.metric, MetricKind::Full);
    let (first, rest) = wl.train.split_at(2000);
    for (x, y) in first {
        model.update(x, y).expect("valid sample");
    }
    let mut v: serde_json::Value =
        serde_json::from_str(&model.to_json().expect("encode")).expect("json");
    v["version"] = 3.into();
    for f in v["model"]["subs"][0]["fields"]
        .as_array_mut()
        .expect("fields")
    {
        for key in ["m", "alpha", "b", "h"] {
            let t = f["metric"][key].as_array().expect("packed").clone();
            // (0,0) (0,1) (1,1) -> [[00, 01], [junk, 11]]
            f["metric"][key] = serde_json::json!([t[0], t[1], 7.5, t[2]]);
        }
    }
    let mut old = Lwpr::from_json(&v.to_string()).expect("a version 3 file");
    assert_eq!(old.subs[0].fields, model.subs[0].fields);
    for (x, y) in rest.iter().take(2000) {
        assert_eq!(old.update(x, y).expect("x"), model.update(x, y).expect("x"));
    }
}
