//! Reachability, head-space box fractions, Table 1 and visual error.

use super::common::{fixate_hand, noiseless, scene};
use autoreach_robot::ground_truth::{
    camera_triangulation_max_error, fixation_roundtrip_max_error, ReachOptions, Reacher,
};
use autoreach_robot::{BodyDescription, VisionMode};
use nalgebra::{Vector3, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn hand_positions_of_random_postures_are_reachable() {
    let body = BodyDescription::james_ideal();
    let reacher = Reacher::new(&body, ReachOptions::default());
    let r = body.arm_physical_ranges();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut found = 0;
    for _ in 0..200 {
        let m = Vector4::from_fn(|i, _| rng.random_range(r[i].min()..r[i].max()));
        let p = body.marker_position(&m);
        let res = reacher.reach(&p);
        // the solver's posture really puts the hand there
        let at = body.marker_position(&body.decode_arm(&res.q_arm));
        assert!(((at - p).norm() - res.residual).abs() < 1e-12);
        if res.residual < 1e-3 {
            found += 1;
        }
    }
    // 8 seeds find nearly every reachable point to 1 mm (a few fall just
    // short in the joint-box corners, still far inside the 1 cm tolerance)
    assert!(found >= 195, "{found} of 200");
}

#[test]
fn far_points_are_unreachable() {
    let body = BodyDescription::james_ideal();
    let reacher = Reacher::new(&body, ReachOptions::default());
    let s = body.arm.shoulder_centre();
    assert!(!reacher.reach(&(s + Vector3::new(-0.4, 0.0, 0.0))).reachable);
    assert!(!reacher.reach(&s).reachable);
    assert!(!reacher.reach(&Vector3::new(f64::NAN, 0.0, 0.0)).reachable);
}

#[test]
fn paper_boxes_are_mostly_reachable_and_table1_fully() {
    let body = BodyDescription::james_ideal();
    let reacher = Reacher::new(&body, ReachOptions::default());
    let (a, b) = (body.task.reaching_box.min, body.task.reaching_box.max);
    let f = reacher.box_fraction(&a, &b, [9, 21, 21]);
    // research: ~0.997 (the paper: all targets reachable but a few)
    assert!(f > 0.99, "reaching box {f}");
    let (a, b) = (
        body.task.reachable_space_box.min,
        body.task.reachable_space_box.max,
    );
    let f = reacher.box_fraction(&a, &b, [11, 41, 31]);
    // research: ~0.85; the experiment needs a real unreachable part
    assert!((0.8..0.9).contains(&f), "reachable-space box {f}");
    assert!(body
        .task
        .ballistic_probes
        .iter()
        .all(|q| reacher.reach_head(q).reachable));
}

#[test]
fn fixation_round_trip_is_exact() {
    // closed form both ways: only float rounding remains
    assert!(fixation_roundtrip_max_error(&BodyDescription::james_ideal(), 12) < 1e-9);
    // the simulator's cameras triangulate onto the closed-form point
    assert!(camera_triangulation_max_error(&BodyDescription::james_ideal(), 12) < 1e-9);
}

#[test]
fn visual_error_is_zero_at_fixation_and_defined_outside_the_image() {
    let mut sim = scene(noiseless(VisionMode::Oracle), 4, Vector3::zeros(), 0);
    fixate_hand(&mut sim);
    assert!(sim.hand_visual_state().expect("in front").norm() < 1e-6);
    // head turned 40 deg away: the hand leaves the image but x is still known
    let far = scene(
        noiseless(VisionMode::Oracle),
        4,
        Vector3::new(0.0, 40f64.to_radians(), 0.0),
        0,
    );
    let x = far.hand_visual_state().expect("in front");
    assert!(x[1].abs() > 160.0, "{x}");
}
