//! Each perturbation changes what it says and nothing else (docs/design.md,
//! section Perturbations).

use super::common::{noiseless, scene};
use autoreach_robot::{Body, Command, Link, Observation, Perturbation, SimHumanoid, VisionMode};
use nalgebra::{Vector2, Vector3};

/// Everything observable or true about the scene after one more frame.
struct Snapshot {
    obs: Observation,
    hand: Vector3<f64>,
    hand_x: Vector3<f64>,
    target_x: Vector3<f64>,
    fixation: Vector3<f64>,
}

fn snapshot(sim: &mut SimHumanoid) -> Snapshot {
    for _ in 0..14 {
        sim.act(&Command::default()).expect("finite");
    }
    let obs = sim.sense();
    let v = obs.vision.expect("frame");
    Snapshot {
        obs,
        hand: sim.hand_position(),
        hand_x: v.hand.visual_state().expect("hand seen"),
        target_x: v.target.visual_state().expect("target seen"),
        fixation: sim.fixation_point().expect("fixating"),
    }
}

fn pair() -> (SimHumanoid, SimHumanoid) {
    // head slightly off the hand so the hand's visual state is not zero
    let d = Vector3::new(0.005, 0.08, -0.06);
    (
        scene(noiseless(VisionMode::Oracle), 3, d, 0),
        scene(noiseless(VisionMode::Oracle), 3, d, 0),
    )
}

const EPS: f64 = 1e-9;

#[test]
fn marker_shift_moves_only_the_hand() {
    let (mut a, mut b) = pair();
    // 6 cm sideways from the wrist (forearm frame z; the paper's trial 500)
    b.apply(Perturbation::MarkerShift(Vector3::new(0.0, 0.0, 0.06)))
        .expect("valid");
    let (sa, sb) = (snapshot(&mut a), snapshot(&mut b));
    assert!(((sb.hand - sa.hand).norm() - 0.06).abs() < 1e-9);
    assert!(
        (sb.hand_x - sa.hand_x).norm() > 10.0,
        "the hand must look elsewhere"
    );
    assert_eq!(sa.obs.q_arm, sb.obs.q_arm);
    assert_eq!(sa.obs.q_head, sb.obs.q_head);
    assert!((sa.target_x - sb.target_x).norm() < EPS);
    // setting zero restores
    b.apply(Perturbation::MarkerShift(Vector3::zeros()))
        .expect("valid");
    assert!((b.hand_position() - sa.hand).norm() < EPS);
}

#[test]
fn visual_rotation_rotates_x1_x2_only() {
    let (mut a, mut b) = pair();
    let ang = 45f64.to_radians();
    b.apply(Perturbation::VisualRotation(ang)).expect("valid");
    let (sa, sb) = (snapshot(&mut a), snapshot(&mut b));
    for (x, y) in [(sa.hand_x, sb.hand_x), (sa.target_x, sb.target_x)] {
        assert!((y[0] - x[0]).abs() < EPS, "disparity kept");
        let (c, s) = (ang.cos(), ang.sin());
        assert!((y[1] - (c * x[1] - s * x[2])).abs() < EPS);
        assert!((y[2] - (s * x[1] + c * x[2])).abs() < EPS);
    }
    assert!(x_norm(&sa.hand_x) > 5.0);
    assert_eq!((sa.obs.q_arm, sa.obs.q_head), (sb.obs.q_arm, sb.obs.q_head));
    assert_eq!(sa.hand, sb.hand);
}

fn x_norm(x: &Vector3<f64>) -> f64 {
    x.fixed_rows::<2>(1).norm()
}

#[test]
fn recalibration_changes_encoders_only() {
    let (mut a, mut b) = pair();
    let sigma = 1f64.to_radians();
    b.apply(Perturbation::Recalibration { seed: 800, sigma })
        .expect("valid");
    let (sa, sb) = (snapshot(&mut a), snapshot(&mut b));
    let (da, dh) = (sb.obs.q_arm - sa.obs.q_arm, sb.obs.q_head - sa.obs.q_head);
    assert!(
        da.iter()
            .chain(dh.iter())
            .all(|d| d.abs() > 1e-6 && d.abs() < 5.0 * sigma),
        "{da} {dh}"
    );
    assert_eq!(sa.hand, sb.hand);
    assert_eq!(sa.fixation, sb.fixation);
    assert!((sa.hand_x - sb.hand_x).norm() < EPS && (sa.target_x - sb.target_x).norm() < EPS);
    // the reported ranges move with the offsets: the mechanical limits stay
    let (ia, ib) = (a.info(), b.info());
    for i in 0..4 {
        assert!((ib.arm_ranges[i].min() - ia.arm_ranges[i].min() - da[i]).abs() < 1e-12);
    }
    // same seed, same offsets
    let (mut c, _) = pair();
    c.apply(Perturbation::Recalibration { seed: 800, sigma })
        .expect("valid");
    assert_eq!(c.sense().q_arm, b.sense().q_arm);
}

#[test]
fn link_length_changes_the_hand_only() {
    let (mut a, mut b) = pair();
    b.apply(Perturbation::LinkLength {
        link: Link::Forearm,
        length: 0.1973,
    })
    .expect("valid");
    let (sa, sb) = (snapshot(&mut a), snapshot(&mut b));
    // a 6 cm longer forearm moves the wrist centre by 6 cm along it
    assert!(((sb.hand - sa.hand).norm() - 0.06).abs() < 1e-9);
    assert_eq!((sa.obs.q_arm, sa.obs.q_head), (sb.obs.q_arm, sb.obs.q_head));
    assert!((sa.target_x - sb.target_x).norm() < EPS);
    b.apply(Perturbation::LinkLength {
        link: Link::UpperArm,
        length: 0.2,
    })
    .expect("valid");
    assert!((b.hand_position() - sb.hand).norm() > 0.01);
}

#[test]
fn camera_offset_shifts_detections_only() {
    let (mut a, mut b) = pair();
    let (l, r) = (Vector2::new(3.0, -2.0), Vector2::new(-1.0, 4.0));
    b.apply(Perturbation::CameraOffset { left: l, right: r })
        .expect("valid");
    let (sa, sb) = (snapshot(&mut a), snapshot(&mut b));
    let (va, vb) = (sa.obs.vision.expect("frame"), sb.obs.vision.expect("frame"));
    for (pa, pb) in [(va.hand, vb.hand), (va.target, vb.target)] {
        assert!((pb.left.expect("seen") - pa.left.expect("seen") - l).norm() < EPS);
        assert!((pb.right.expect("seen") - pa.right.expect("seen") - r).norm() < EPS);
    }
    assert_eq!(
        (sa.obs.q_arm, sa.obs.q_head, sa.hand),
        (sb.obs.q_arm, sb.obs.q_head, sb.hand)
    );
}

#[test]
fn invalid_perturbations_are_refused() {
    let (_, mut b) = pair();
    assert!(b
        .apply(Perturbation::LinkLength {
            link: Link::Forearm,
            length: -0.1
        })
        .is_err());
    assert!(b.apply(Perturbation::VisualRotation(f64::NAN)).is_err());
    assert!(b
        .apply(Perturbation::MarkerShift(Vector3::new(
            f64::INFINITY,
            0.0,
            0.0
        )))
        .is_err());
}
