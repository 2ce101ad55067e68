//! The simulator through the `Body` trait: limits, determinism, vision
//! timing and noise, visibility, elasticity.

use super::common::{fixate_hand, noiseless, scene};
use autoreach_robot::{Body, BodyDescription, Command, SimHumanoid, VisionMode};
use nalgebra::{Vector3, Vector4};
use proptest::prelude::*;

fn velocity() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -20.0f64..20.0,
        1 => Just(f64::NAN),
        1 => prop::sample::select(vec![f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300]),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig {
        // the same cases on every run
        rng_seed: proptest::test_runner::RngSeed::Fixed(1),
        ..ProptestConfig::with_cases(64)
    })]
    /// Commands (including huge and non-finite ones) never move a joint
    /// outside its range or faster than its velocity limit.
    #[test]
    fn joints_never_exceed_ranges_or_velocity_limits(
        cmds in prop::collection::vec(prop::collection::vec(velocity(), 7), 1..300),
    ) {
        let mut sim = SimHumanoid::james_ideal(3);
        let info = sim.info();
        let mut prev = sim.sense();
        for c in &cmds {
            let cmd = Command {
                qdot_arm: Vector4::new(c[0], c[1], c[2], c[3]),
                qdot_head: Vector3::new(c[4], c[5], c[6]),
            };
            let finite = c.iter().all(|v| v.is_finite());
            prop_assert_eq!(sim.act(&cmd).is_ok(), finite);
            let o = sim.sense();
            for i in 0..4 {
                prop_assert!(info.arm_ranges[i].contains(o.q_arm[i]), "arm {} = {}", i, o.q_arm[i]);
                // 1e-12 rad: float rounding of one integration step
                let dq = (o.q_arm[i] - prev.q_arm[i]).abs();
                prop_assert!(dq <= info.arm_max_velocity[i] * info.control_dt + 1e-12);
                if !finite { prop_assert_eq!(dq, 0.0); }
            }
            for i in 0..3 {
                prop_assert!(info.head_ranges[i].contains(o.q_head[i]), "head {} = {}", i, o.q_head[i]);
                let dq = (o.q_head[i] - prev.q_head[i]).abs();
                prop_assert!(dq <= info.head_max_velocity[i] * info.control_dt + 1e-12);
            }
            prev = o;
        }
    }
}

fn run(seed: u64, mode: VisionMode) -> Vec<autoreach_robot::Observation> {
    let mut body = BodyDescription::james_ideal();
    body.vision_mode = mode;
    let mut sim = scene(body, 3, Vector3::new(0.0, 0.03, -0.02), seed);
    (0..200)
        .map(|k| {
            let s = (f64::from(k) * 0.05).sin();
            let cmd = Command {
                qdot_arm: Vector4::new(0.3 * s, -0.2 * s, 0.1, 0.2 * s),
                qdot_head: Vector3::new(0.01, 0.05 * s, 0.0),
            };
            sim.act(&cmd).expect("finite");
            sim.sense()
        })
        .collect()
}

#[test]
fn same_seed_same_observations_other_seed_other_noise() {
    for mode in [VisionMode::Oracle, VisionMode::Render] {
        let a = run(11, mode);
        assert_eq!(a, run(11, mode));
        assert_ne!(a, run(12, mode), "noise must depend on the seed");
    }
}

#[test]
fn frames_come_at_the_vision_rate_with_the_configured_noise() {
    let mut body = BodyDescription::james_ideal();
    body.pixel_noise = 2.0;
    let mut sim = scene(body, 2, Vector3::zeros(), 5);
    fixate_hand(&mut sim);
    let first = sim.sense().vision.expect("frame at t = 0");
    let mut seqs = std::collections::BTreeSet::from([first.seq]);
    let mut err2 = Vec::new();
    let still = Command::default();
    for _ in 0..(200 * 20) {
        sim.act(&still).expect("finite");
        let f = sim.sense().vision.expect("frame");
        if seqs.insert(f.seq) {
            assert!(
                (sim.time() - f.time).abs() < 1e-12,
                "a frame carries its capture time"
            );
            let x = sim.hand_visual_state().expect("visible");
            let l = f.hand.left.expect("hand in view");
            // hand at the fixation point: noiseless x is ~0, so l is noise
            assert!(x.norm() < 1e-6, "{x}");
            err2.push(l.x * l.x);
            err2.push(l.y * l.y);
        }
    }
    // 20 s at 15 Hz is 300 frames (+-1 for the start)
    assert!((299..=301).contains(&seqs.len()), "{} frames", seqs.len());
    let sd = (err2.iter().sum::<f64>() / err2.len() as f64).sqrt();
    // 600 samples: the s.d. estimate is within ~6% of 2 px (3 sigma 9%)
    assert!((sd - 2.0).abs() < 0.2, "measured s.d. {sd}");
}

#[test]
fn points_behind_or_outside_the_image_are_not_detected() {
    let mut sim = scene(noiseless(VisionMode::Oracle), 2, Vector3::zeros(), 0);
    let frames = sim.head_frames().expect("fixating");
    // behind the head
    sim.set_target(Some(frames.cyclopean - 0.5 * frames.gaze));
    let still = Command::default();
    for _ in 0..14 {
        sim.act(&still).expect("finite");
    }
    let t = sim.sense().vision.expect("frame").target;
    assert!(t.left.is_none() && t.right.is_none());
    // in front but 60 deg to the side: outside the 64 deg-wide image
    let side = frames.eyes[0].rotation * Vector3::x();
    sim.set_target(Some(frames.cyclopean + 0.3 * frames.gaze + 0.6 * side));
    for _ in 0..14 {
        sim.act(&still).expect("finite");
    }
    let t = sim.sense().vision.expect("frame").target;
    assert!(t.left.is_none() && t.right.is_none());
    assert!(sim
        .sense()
        .vision
        .expect("frame")
        .hand
        .visual_state()
        .is_some());
}

#[test]
fn elasticity_deflects_links_by_one_to_two_degrees_smoothly() {
    let mut body = BodyDescription::james_ideal();
    body.elasticity = Some(1.5f64.to_radians());
    let r = body.arm_physical_ranges();
    let mut max_dev = 0.0f64;
    let mut max_jump = 0.0f64;
    let n = 40;
    for k in 0..=n {
        let t = f64::from(k) / f64::from(n);
        let m = Vector4::from_fn(|i, _| r[i].min() + t * r[i].span());
        let d = body.arm_link_angles(&m) - m;
        max_dev = max_dev.max(d.amax());
        let m2 = m + Vector4::repeat(1e-3);
        let d2 = body.arm_link_angles(&m2) - m2;
        max_jump = max_jump.max((d2 - d).amax());
    }
    // bounded by the amplitude and clearly present (> 0.5 deg somewhere)
    assert!(
        max_dev <= 1.5f64.to_radians() && max_dev > 0.5f64.to_radians(),
        "{}",
        max_dev.to_degrees()
    );
    // smooth: a 1 mrad step changes the deflection by far less than 1 mrad
    assert!(max_jump < 2e-4, "{max_jump}");
    // the hand moves by millimetres to a centimetre: a nominal model is wrong
    let m = Vector4::from_fn(|i, _| r[i].mid());
    let rigid = BodyDescription::james_ideal().marker_position(&m);
    let shift = (body.marker_position(&m) - rigid).norm();
    assert!(shift > 1e-3 && shift < 0.02, "{shift}");
}

#[test]
fn an_edited_state_that_still_decodes_is_refused_not_used() {
    let mut sim = SimHumanoid::james(3);
    let saved = sim.save_state().expect("the simulator saves its state");
    // what an uninterrupted restore gives back
    let mut other = SimHumanoid::james(9);
    other.load_state(&saved).expect("its own state");
    assert_eq!(other.sense(), sim.sense());
    // a control rate of 0.1 Hz: decodes, but no body can run at it
    let mut edited: SimHumanoid = postcard::from_bytes(&saved).expect("decode");
    let mut v = serde_json::to_value(&edited).expect("as JSON");
    v["nominal"]["control_dt"] = serde_json::json!(10.0);
    edited = serde_json::from_value(v).expect("still a simulator");
    let bytes = postcard::to_allocvec(&edited).expect("encode");
    let before = sim.sense();
    let e = sim.load_state(&bytes).expect_err("an unworkable body");
    assert!(e.to_string().contains("control.rate_hz"), "{e}");
    // and the body is unchanged by the refused restore
    assert_eq!(sim.sense(), before);
}
