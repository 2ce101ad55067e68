//! Body file format: the shipped default, and errors that name the field.

use autoreach_robot::{BodyDescription, BodyFileError, JAMES_IDEAL_TOML, JAMES_TOML};
use proptest::prelude::*;

#[test]
fn shipped_bodies_file_is_the_embedded_default() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../bodies/james.toml");
    let text = std::fs::read_to_string(root).expect("bodies/james.toml exists");
    assert_eq!(
        text, JAMES_TOML,
        "bodies/james.toml and crates/robot/bodies/james.toml differ"
    );
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../bodies/james-ideal.toml");
    let text = std::fs::read_to_string(root).expect("bodies/james-ideal.toml exists");
    assert_eq!(
        text, JAMES_IDEAL_TOML,
        "bodies/james-ideal.toml and crates/robot/bodies/james-ideal.toml differ"
    );
}

fn err_of(edit: impl Fn(&str) -> String) -> String {
    let text = edit(JAMES_TOML);
    assert_ne!(text, JAMES_TOML, "the edit must change the file");
    match BodyDescription::from_toml(&text) {
        Ok(_) => panic!("edited body should be rejected"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn inconsistent_range_names_field_and_values() {
    let e = err_of(|t| t.replacen("min_deg = -95.5", "min_deg = 10.0", 1));
    assert!(e.contains("shoulder_pitch") && e.contains("min_deg"), "{e}");
    assert!(e.contains("10") && e.contains("5"), "{e}");
}

#[test]
fn negative_focal_length_names_field_and_value() {
    let e = err_of(|t| t.replacen("fx = 257.34", "fx = -257.34", 1));
    assert!(
        e.contains("cameras.left.fx") && e.contains("-257.34") && e.contains("> 0"),
        "{e}"
    );
}

#[test]
fn unknown_key_and_missing_field_are_named() {
    let e = err_of(|t| t.replacen("radius = 0.02\n", "radius = 0.02\ncolour = \"green\"\n", 1));
    assert!(e.contains("colour"), "{e}");
    let e = err_of(|t| t.replacen("baseline = 0.068", "", 1));
    assert!(e.contains("baseline"), "{e}");
    let e = err_of(|t| t.replacen("head_sign = [1, -1, 1]", "head_sign = [1, 2, 1]", 1));
    assert!(
        e.contains("encoders.head_sign[1]") && e.contains('2'),
        "{e}"
    );
}

#[test]
fn vergence_range_must_stay_physical() {
    // encoder -25 deg with offset -20 is a physical vergence of -5 deg
    let e = err_of(|t| t.replacen("min_deg = -15.0", "min_deg = -25.0", 1));
    assert!(e.contains("head.vergence"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig {
        // the same cases on every run
        rng_seed: proptest::test_runner::RngSeed::Fixed(1),
        ..ProptestConfig::with_cases(200)
    })]
    /// Any single-line corruption gives Ok or a typed error, never a panic.
    #[test]
    fn corrupted_files_never_panic(line in 0usize..200, junk in prop::sample::select(vec![
        "", "x = 1", "min_deg = nan", "fx = inf", "[arm]", "max_deg = -1e308", "width = 0", "rate_hz = 0",
        "offset = [1, 2]", "mode = \"laser\"", "amplitude_deg = 90", "d = \"long\"",
    ])) {
        let mut lines: Vec<&str> = JAMES_TOML.lines().collect();
        let k = line % lines.len();
        lines[k] = junk;
        let text = lines.join("\n");
        match BodyDescription::from_toml(&text) {
            Ok(_) | Err(BodyFileError::Parse(_)) | Err(BodyFileError::Invalid { .. }) => {}
        }
    }
}

#[test]
fn a_toml_error_gives_the_position_not_the_offending_line() {
    // a 5000-character line (a minified or binary-ish file): the parser's
    // own message would quote it whole, twice (line and marker)
    let text = format!("name = \"x\"\n{}", "y".repeat(5000));
    let e = autoreach_robot::BodyDescription::from_toml(&text).expect_err("not TOML");
    let msg = e.to_string();
    assert!(msg.contains("line 2, column 5001"), "{msg}");
    // 300 characters hold the file's name, position and parser message
    assert!(msg.len() < 300 && !msg.contains("yyyy"), "{msg}");
    // control characters in a message are escaped, never printed raw
    let e = autoreach_robot::BodyDescription::from_toml("name = \"a\u{1b}[2J\"").expect_err("bad");
    assert!(!e.to_string().contains('\u{1b}'), "{e}");
}

/// Found by fuzzing (corpus file body/centred-box-clamp-ulp.toml): a head
/// range narrower than the derived reaching box (james-left has no box of
/// its own) made the box's centre clamp panic, its bounds crossed by one
/// ulp. Such a body now loads with the box inside the range, or is
/// refused with a typed error; never a panic.
#[test]
fn a_head_range_narrower_than_the_reaching_box_does_not_panic() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../bodies/james-left.toml");
    let left = std::fs::read_to_string(path).expect("bodies/james-left.toml");
    let text = left.replacen(
        "[head.pitch]\nmin_deg = -40.0\nmax_deg = 40.0",
        "[head.pitch]\nmin_deg = -40.0\nmax_deg = 1.5",
        1,
    );
    assert_ne!(text, left, "the edit must change the file");
    match BodyDescription::from_toml(&text) {
        Ok(b) => {
            let pitch = b.head_limits[2].range;
            let (lo, hi) = (b.task.reaching_box.min[2], b.task.reaching_box.max[2]);
            // the box stays inside the joint range (1e-12 rad: rounding)
            assert!(
                lo >= pitch.min() - 1e-12 && hi <= pitch.max() + 1e-12,
                "{lo} {hi} {pitch:?}"
            );
        }
        Err(e) => assert!(e.to_string().contains("head"), "{e}"),
    }
}
