//! Closed-form fixation against the full iCub v1 DH eye chains plus stereo
//! triangulation (docs/design.md, section Head).

use autoreach_robot::head::triangulate;
use autoreach_robot::kinematics::DhLink;
use autoreach_robot::{BodyDescription, HeadAngles};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::FRAC_PI_2;

/// iKin iCubEye v1 (links 3-7 after the torso), eye chain of one side.
fn dh_eye(h: &HeadAngles, left: bool) -> Isometry3<f64> {
    let base = Isometry3::from_parts(
        Translation3::new(-0.00781, 0.0, 0.2253),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::new(
            -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0,
        ))),
    );
    let tilt_d = if left { -0.034 } else { 0.034 };
    let links = [
        (
            DhLink {
                a: 0.033,
                d: 0.0,
                alpha: FRAC_PI_2,
                offset: FRAC_PI_2,
            },
            h.pitch,
        ),
        (
            DhLink {
                a: 0.0,
                d: 0.001,
                alpha: -FRAC_PI_2,
                offset: -FRAC_PI_2,
            },
            0.0,
        ),
        (
            DhLink {
                a: -0.054,
                d: 0.0825,
                alpha: -FRAC_PI_2,
                offset: FRAC_PI_2,
            },
            h.yaw,
        ),
        (
            DhLink {
                a: 0.0,
                d: tilt_d,
                alpha: -FRAC_PI_2,
                offset: 0.0,
            },
            0.0,
        ),
        (
            DhLink {
                a: 0.0,
                d: 0.0,
                alpha: FRAC_PI_2,
                offset: -FRAC_PI_2,
            },
            if left {
                0.5 * h.vergence
            } else {
                -0.5 * h.vergence
            },
        ),
    ];
    links.iter().fold(base, |t, (l, q)| t * l.transform(*q))
}

fn random_head(rng: &mut ChaCha8Rng, body: &BodyDescription) -> HeadAngles {
    let r = body.head_physical_ranges();
    HeadAngles {
        vergence: rng.random_range(r[0].min()..r[0].max()),
        yaw: rng.random_range(r[1].min()..r[1].max()),
        pitch: rng.random_range(r[2].min()..r[2].max()),
    }
}

#[test]
fn closed_form_matches_dh_chains_and_triangulation() {
    let body = BodyDescription::james_ideal();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut worst = [0.0f64; 4];
    for _ in 0..500 {
        let h = random_head(&mut rng, &body);
        let frames = body.head.frames(&h).expect("valid vergence");
        let (l, r) = (dh_eye(&h, true), dh_eye(&h, false));
        // camera frames of the simulator = iKin eye frames
        for (mine, dh) in frames.eyes.iter().zip([l, r]) {
            worst[0] = worst[0].max((mine.translation.vector - dh.translation.vector).norm());
            worst[1] = worst[1].max(mine.rotation.angle_to(&dh.rotation));
        }
        let z = |t: &Isometry3<f64>| t.rotation * Vector3::z();
        let fp = triangulate(&l.translation.vector, &z(&l), &r.translation.vector, &z(&r))
            .expect("axes meet");
        worst[2] = worst[2].max((fp - frames.fixation).norm());
        let back = body.head.fixate(&fp).expect("fixatable");
        let e = (back.vergence - h.vergence)
            .abs()
            .max((back.yaw - h.yaw).abs())
            .max((back.pitch - h.pitch).abs());
        worst[3] = worst[3].max(e);
    }
    // closed form vs DH + triangulation to 1e-9 (m and rad): the closed form
    // is exact, so only rounding (about 1e-13 measured) separates the two
    assert!(worst.iter().all(|&w| w < 1e-9), "worst errors {worst:?}");
}

#[test]
fn fixation_rejects_impossible_points_without_panic() {
    let body = BodyDescription::james_ideal();
    let g = &body.head;
    assert!(g.fixate(&Vector3::new(f64::NAN, 0.0, 0.0)).is_err());
    // on the pitch axis
    assert!(g.fixate(&g.pitch_axis_point).is_err());
    assert!(g
        .fixation_point(&HeadAngles {
            vergence: 0.0,
            yaw: 0.0,
            pitch: 0.0
        })
        .is_err());
    assert!(g
        .fixation_point(&HeadAngles {
            vergence: -0.1,
            yaw: 0.0,
            pitch: 0.0
        })
        .is_err());
}

#[test]
fn james_encoding_signs() {
    // docs/design.md, section Encodings: q_head = [v - 20 deg, -psi, theta + 30 deg]
    let body = BodyDescription::james_ideal();
    let h = HeadAngles {
        vergence: 25f64.to_radians(),
        yaw: -40f64.to_radians(),
        pitch: -20f64.to_radians(),
    };
    let q = body.encode_head(&h);
    let want = Vector3::new(5.0, 40.0, 10.0).map(f64::to_radians);
    assert!((q - want).norm() < 1e-12, "{q}");
    let back = body.decode_head(&q);
    assert!(
        (back.vergence - h.vergence).abs()
            + (back.yaw - h.yaw).abs()
            + (back.pitch - h.pitch).abs()
            < 1e-12
    );
}
