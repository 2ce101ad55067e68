//! Fuzzing of learner model files, JSON and postcard, RFWR and LWPR: small
//! models trained by the real code are saved, mutated (bytes, varints and
//! f64s for postcard; tokens, numbers and whole JSON values for JSON) and
//! loaded through `Learner`, `Rfwr` and `Lwpr`; a model that loads is
//! queried, updated and saved again. No input may panic, take longer than
//! the harness's time bound or hold more than its heap bound
//! (autoreach_fuzzing::MAX_LIVE_BYTES, MAX_INPUT_TIME). The long mode:
//! `AUTOREACH_FUZZ_SECS=600 cargo test --release -p autoreach-learn --test learn fuzz_model_files -- --nocapture`.

use std::path::Path;

use autoreach_fuzzing as fuzz;
use autoreach_learn::{Learner, LearnerKind, Lwpr, OnlineRegressor, Persist, Rfwr};
use rand::Rng;

/// A model of `kind`, 2 inputs and 2 outputs, trained on 300 samples: a few
/// receptive fields (LWPR with more than one projection), a file of a few KB.
fn small(kind: LearnerKind) -> Learner {
    let mut m = Learner::new(kind, kind.default_params(2, 2).with_init_d(8.0)).expect("params");
    for i in 0..300 {
        let a = (i % 17) as f64 / 8.5 - 1.0;
        let b = (i % 11) as f64 / 5.5 - 1.0;
        m.update(&[a, b], &[(a + b).sin(), a * b]).expect("sample");
    }
    m
}

fn seeds() -> Vec<Vec<u8>> {
    let mut g = Vec::new();
    for kind in [LearnerKind::Rfwr, LearnerKind::Lwpr] {
        let m = small(kind);
        assert!(m.n_receptive_fields() > 1, "{kind:?}");
        g.push(m.to_json().expect("json").into_bytes());
        g.push(m.to_postcard().expect("postcard"));
        // an untrained model too: empty field lists
        let e = Learner::new(kind, kind.default_params(1, 1)).expect("params");
        g.push(e.to_json().expect("json").into_bytes());
        g.push(e.to_postcard().expect("postcard"));
    }
    fuzz::corpus(
        g,
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-corpus/models"),
    )
}

/// A loaded model answers queries, learns a sample and saves again without
/// panicking (its `check` is what makes that safe).
fn exercise<M: OnlineRegressor + Persist>(mut m: M) {
    let (n_in, n_out) = (m.n_in(), m.n_out());
    for x in [vec![0.0; n_in], vec![0.5; n_in], vec![-3.0; n_in]] {
        let _ = m.predict(&x);
        let _ = m.predict_with_jacobian(&x);
        let _ = m.predict_with_confidence(&x);
    }
    let _ = m.update(&vec![0.25; n_in], &vec![0.1; n_out]);
    let _ = m.rf_bytes();
    let _ = m.to_json();
    let _ = m.to_postcard();
}

fn exec(bytes: &[u8]) -> bool {
    let mut ok = false;
    if bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{') {
        let Ok(text) = std::str::from_utf8(bytes) else {
            return false;
        };
        if let Ok(m) = Learner::from_json(text) {
            exercise(m);
            ok = true;
        }
        if let Ok(m) = Rfwr::from_json(text) {
            exercise(m);
        }
        if let Ok(m) = Lwpr::from_json(text) {
            exercise(m);
        }
    } else {
        if let Ok(m) = Learner::from_postcard(bytes) {
            exercise(m);
            ok = true;
        }
        if let Ok(m) = Rfwr::from_postcard(bytes) {
            exercise(m);
        }
        if let Ok(m) = Lwpr::from_postcard(bytes) {
            exercise(m);
        }
    }
    ok
}

fn mutate(rng: &mut fuzz::FuzzRng, seed: &[u8]) -> Vec<u8> {
    if seed.first() == Some(&b'{') {
        if rng.random_bool(0.6) {
            fuzz::mutate_json(rng, seed)
        } else {
            fuzz::mutate_text(rng, seed)
        }
    } else {
        fuzz::mutate_bytes(rng, seed)
    }
}

#[test]
fn fuzz_model_files() {
    let settings = fuzz::Settings::from_env(4000);
    let report = fuzz::run("models", settings, &seeds(), mutate, exec);
    // the saved models themselves load
    assert!(report.accepted >= 8, "{report:?}");
    fuzz::assert_clean(&report);
}
