//! The `robot check` report: james passes, a reaching box out of the arm's
//! reach fails with the reason, and the JSON holds the measured numbers only.

use autoreach_robot::check::{check, CheckFailure, MIN_REACHING_FRACTION};
use autoreach_robot::BodyDescription;
use nalgebra::Vector3;

#[test]
fn james_passes_the_check_and_its_report_prints_and_serializes() {
    let report = check(&BodyDescription::james());
    assert_eq!(report.verdict(), Ok(()));
    // measured 0.9985 (design.md, section The simulated robot)
    assert!(report.reaching_box_reachable_fraction > 0.99);
    assert_eq!(report.ballistic_probes_reachable, vec![true; 8]);
    let text = report.to_string();
    assert!(text.starts_with("body james\n"), "{text}");
    assert!(text.contains("reaching box reachable fraction:        0.99"));
    let json = serde_json::to_value(&report).expect("json");
    let keys: Vec<&str> = json
        .as_object()
        .expect("an object")
        .keys()
        .map(String::as_str)
        .collect();
    assert!(keys.contains(&"fixation_roundtrip_max_error"));
    // the text-only summary is not part of the JSON
    assert!(!keys.contains(&"cameras") && !keys.contains(&"control_hz"));
}

#[test]
fn a_reaching_box_out_of_reach_fails_the_check() {
    let mut body = BodyDescription::james();
    // to the robot's left, away from james's right arm
    let d = |v: [f64; 3]| Vector3::from_fn(|i, _| v[i].to_radians());
    body.task.reaching_box.min = d([-2.0, -55.0, -20.0]);
    body.task.reaching_box.max = d([2.0, -35.0, 20.0]);
    let report = check(&body);
    let err = report.verdict().expect_err("the box is out of reach");
    assert!(
        matches!(err, CheckFailure::ReachingBox { fraction, .. } if fraction < MIN_REACHING_FRACTION),
        "{err:?}"
    );
    assert!(
        err.to_string()
            .contains("of the reaching box is reachable (needs >= 0.5)"),
        "{err}"
    );
}
