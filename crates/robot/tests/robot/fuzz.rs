//! Fuzzing of body files: `BodyDescription::from_toml` on mutants of the
//! repository's bodies (bytes, tokens, numbers, whole TOML values: NaN,
//! inf, huge, negative, huge arrays), and on whatever it accepts, a
//! simulator built and run for a few ticks, as `autoreach run --robot`
//! does. No input may panic, take longer than the harness's time bound or
//! hold more than its heap bound (autoreach_fuzzing::MAX_LIVE_BYTES,
//! MAX_INPUT_TIME). CI runs a fixed number of inputs; the long mode:
//! `AUTOREACH_FUZZ_SECS=600 cargo test --release -p autoreach-robot --test robot fuzz -- --nocapture`.

use std::path::Path;

use autoreach_fuzzing as fuzz;
use autoreach_robot::{Body, BodyDescription, Command, SimHumanoid};
use nalgebra::{Vector3, Vector4};
use rand::Rng;

fn seeds() -> Vec<Vec<u8>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let generated = ["james.toml", "james-left.toml", "james-ideal.toml"]
        .iter()
        .map(|f| std::fs::read(root.join("bodies").join(f)).expect("repository body file"))
        .collect();
    fuzz::corpus(
        generated,
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-corpus/body"),
    )
}

/// Parses `bytes` as a body file; an accepted body drives a simulator for
/// a few ticks (so a body that validates but breaks the simulator is found).
fn exec(bytes: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return false;
    };
    let Ok(body) = BodyDescription::from_toml(text) else {
        return false;
    };
    let mut sim = SimHumanoid::new(body, 1);
    let _ = sim.info();
    let cmd = Command {
        qdot_arm: Vector4::new(0.5, -0.5, 0.3, 0.2),
        qdot_head: Vector3::new(0.1, 0.2, -0.1),
    };
    for _ in 0..5 {
        let _ = sim.sense();
        let _ = sim.act(&cmd);
    }
    true
}

fn mutate(rng: &mut fuzz::FuzzRng, seed: &[u8]) -> Vec<u8> {
    if rng.random_bool(0.5) {
        fuzz::mutate_toml(rng, seed)
    } else {
        fuzz::mutate_text(rng, seed)
    }
}

#[test]
fn fuzz_body_files() {
    let settings = fuzz::Settings::from_env(1500);
    let report = fuzz::run("body", settings, &seeds(), mutate, exec);
    // the repository's own bodies must be among the accepted inputs
    assert!(report.accepted >= 3, "{report:?}");
    fuzz::assert_clean(&report);
}
