//! Model files: every loaded number is checked, unknown keys are rejected,
//! JSON is recognised after a byte-order mark or whitespace, and the files
//! of `Rfwr`, `Lwpr` and `Learner` load through one another.

use std::path::PathBuf;

use autoreach_learn::{Learner, LearnerKind, Lwpr, OnlineRegressor, Persist, Rfwr};
use serde_json::{json, Value};

/// The learners made of receptive fields (ISSGPR has none: its file checks
/// are in the ISSGPR tests).
const LOCAL: [LearnerKind; 2] = [LearnerKind::Rfwr, LearnerKind::Lwpr];

/// A model of `kind` trained on 400 samples of sin on [-1, 1].
fn trained(kind: LearnerKind) -> Learner {
    let mut m = Learner::new(kind, kind.default_params(1, 1).with_init_d(10.0)).expect("params");
    for i in 0..400 {
        let x = (i % 100) as f64 / 50.0 - 1.0;
        m.update(&[x], &[x.sin()]).expect("sample");
    }
    assert!(m.n_receptive_fields() > 0);
    m
}

fn as_value(m: &Learner) -> Value {
    serde_json::from_str(&m.to_json().expect("encode")).expect("json")
}

/// Path of field 0's item in a saved model of `kind`: (object, key or
/// index). LWPR keeps a projection's scalars in `proj` (n_data at 7,
/// lambda at 8) and the centre at the head of `x`.
fn field0(v: &mut Value, kind: LearnerKind) -> &mut Value {
    match kind {
        LearnerKind::Rfwr => &mut v["model"]["fields"][0],
        LearnerKind::Lwpr => &mut v["model"]["subs"][0]["fields"][0],
        LearnerKind::Issgpr => unreachable!("no receptive fields"),
    }
}

fn set(v: &mut Value, kind: LearnerKind, item: &str, value: f64) {
    let f = field0(v, kind);
    match (kind, item) {
        (LearnerKind::Rfwr, "c") => f["c"][0] = json!(value),
        (LearnerKind::Rfwr, _) => f[item] = json!(value),
        (LearnerKind::Lwpr, "c") => f["x"][0] = json!(value),
        (LearnerKind::Lwpr, "n_data") => f["proj"][7] = json!(value),
        (LearnerKind::Lwpr, "lambda") => f["proj"][8] = json!(value),
        (LearnerKind::Lwpr, _) | (LearnerKind::Issgpr, _) => unreachable!("not used"),
    }
}

fn load_error(v: &Value) -> String {
    let text = serde_json::to_string(v).expect("encode");
    match Learner::from_json(&text) {
        Ok(_) => panic!("a bad file loaded"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn numbers_out_of_range_are_errors_naming_them() {
    for kind in LOCAL {
        let good = as_value(&trained(kind));
        for (item, value, shown) in [
            ("lambda", -5.0, "-5"),
            ("lambda", 1e300, "1000000"),
            ("lambda", 0.0, "got 0"),
            ("n_data", -1e300, "-1000000"),
        ] {
            let mut v = good.clone();
            set(&mut v, kind, item, value);
            let e = load_error(&v);
            assert!(
                e.contains(item) && e.contains(shown) && e.contains("receptive field 0"),
                "{kind} {item} = {value}: {e}"
            );
        }
        // The unchanged file loads.
        Learner::from_json(&serde_json::to_string(&good).expect("encode")).expect("good file");
    }
}

#[test]
fn unknown_keys_are_errors_naming_them() {
    for kind in LOCAL {
        let good = as_value(&trained(kind));
        let mut top = good.clone();
        top["comment"] = json!("hi");
        let mut model = good.clone();
        model["model"]["extra"] = json!(1);
        let mut field = good.clone();
        field0(&mut field, kind)["colour"] = json!(1);
        let mut params = good.clone();
        params["model"]["params"]["w_gne"] = json!(0.2);
        for (v, key) in [
            (top, "comment"),
            (model, "extra"),
            (field, "colour"),
            (params, "w_gne"),
        ] {
            let e = load_error(&v);
            assert!(e.contains(key), "{kind} `{key}`: {e}");
        }
    }
}

fn temp_file(name: &str, bytes: &[u8]) -> PathBuf {
    let path = std::env::temp_dir().join(format!("autoreach-learn-{}-{name}", std::process::id()));
    std::fs::write(&path, bytes).expect("write");
    path
}

#[test]
fn json_is_recognised_after_a_byte_order_mark_or_whitespace() {
    for kind in LearnerKind::ALL {
        let m = trained(kind);
        let json = m.to_json().expect("encode");
        let expected = m.predict(&[0.2]).expect("x");
        for (tag, prefix) in [
            ("bom", "\u{feff}"),
            ("ws", " \n\t\r\n"),
            ("bom-ws", "\u{feff}\n  "),
        ] {
            let path = temp_file(
                &format!("{kind}-{tag}.model"),
                format!("{prefix}{json}").as_bytes(),
            );
            let loaded = Learner::load(&path).unwrap_or_else(|e| panic!("{kind} {tag}: {e}"));
            assert_eq!(loaded.predict(&[0.2]).expect("x"), expected, "{kind} {tag}");
            let _ = std::fs::remove_file(path);
        }
    }
}

#[test]
fn files_of_each_learner_load_through_learner_and_back() {
    let x = [0.35];
    for ext in ["json", "bin"] {
        // Rfwr -> Learner, Learner -> Rfwr.
        let Learner::Rfwr(rfwr) = trained(LearnerKind::Rfwr) else {
            unreachable!("asked for RFWR")
        };
        let path = temp_file(&format!("r.{ext}"), b"");
        rfwr.save(&path).expect("save");
        let any = Learner::load(&path).expect("Learner loads an Rfwr file");
        assert_eq!(any.kind(), LearnerKind::Rfwr);
        assert_eq!(any.predict(&x).expect("x"), rfwr.predict(&x).expect("x"));
        any.save(&path).expect("save");
        let back = Rfwr::load(&path).expect("Rfwr loads a Learner file");
        assert_eq!(back.predict(&x).expect("x"), rfwr.predict(&x).expect("x"));
        // An RFWR file is not an LWPR model.
        assert!(Lwpr::load(&path).is_err());

        // Lwpr -> Learner, Learner -> Lwpr.
        let Learner::Lwpr(lwpr) = trained(LearnerKind::Lwpr) else {
            unreachable!("asked for LWPR")
        };
        lwpr.save(&path).expect("save");
        let any = Learner::load(&path).expect("Learner loads an Lwpr file");
        assert_eq!(any.kind(), LearnerKind::Lwpr);
        assert_eq!(any.predict(&x).expect("x"), lwpr.predict(&x).expect("x"));
        any.save(&path).expect("save");
        let back = Lwpr::load(&path).expect("Lwpr loads a Learner file");
        assert_eq!(back.predict(&x).expect("x"), lwpr.predict(&x).expect("x"));
        assert!(Rfwr::load(&path).is_err());
        let _ = std::fs::remove_file(path);
    }
}

#[test]
fn files_of_the_older_learner_layout_still_load() {
    // The layout before Learner saved as the learner it holds: header
    // `any`, the model the enum itself.
    let m = trained(LearnerKind::Lwpr);
    let old = json!({
        "format": "autoreach-learn",
        "version": 1,
        "learner": "any",
        "model": serde_json::to_value(&m).expect("enum"),
    });
    let loaded = Learner::from_json(&old.to_string()).expect("older file");
    assert_eq!(
        loaded.predict(&[0.1]).expect("x"),
        m.predict(&[0.1]).expect("x")
    );
}

#[path = "fuzz/models.rs"]
mod fuzz_models;
