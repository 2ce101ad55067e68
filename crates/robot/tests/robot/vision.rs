//! Render mode agrees with the oracle.

use super::common::{noiseless, scene};
use autoreach_robot::vision::project;
use autoreach_robot::{Body, Command, VisionMode};
use nalgebra::Vector3;

#[test]
fn render_detections_match_oracle_within_one_pixel() {
    let mut checked = 0;
    let mut worst = 0.0f64;
    for k in 0..8 {
        for (dy, dp) in [
            (0.0, 0.0),
            (0.15, 0.0),
            (-0.1, 0.12),
            (0.2, -0.15),
            (-0.25, -0.1),
        ] {
            let delta = Vector3::new(0.0, dy, dp);
            let mut oracle = scene(noiseless(VisionMode::Oracle), k, delta, 1);
            let mut render = scene(noiseless(VisionMode::Render), k, delta, 1);
            for _ in 0..14 {
                oracle.act(&Command::default()).expect("finite");
                render.act(&Command::default()).expect("finite");
            }
            let (o, r) = (
                oracle.sense().vision.expect("frame"),
                render.sense().vision.expect("frame"),
            );
            let body = oracle.description();
            let frames = oracle.head_frames().expect("fixating");
            let balls = [(oracle.hand_position(), body.marker_radius, o.hand, r.hand)];
            let target = oracle
                .target()
                .map(|t| (t, body.target_radius, o.target, r.target));
            for (centre, radius, od, rd) in balls.into_iter().chain(target) {
                for eye in 0..2 {
                    let cam = &body.cameras[eye];
                    let Some(uv) = project(cam, &frames.eyes[eye], &centre) else {
                        continue;
                    };
                    let pc = frames.eyes[eye]
                        .inverse_transform_point(&centre.into())
                        .coords;
                    let rad = cam.apparent_radius(radius, &pc) + 1.0;
                    let inside = uv.x > rad
                        && uv.y > rad
                        && uv.x < f64::from(cam.width) - rad
                        && uv.y < f64::from(cam.height) - rad;
                    // the discs must not touch, or the nearer ball occludes
                    let disc = |c: &Vector3<f64>, r: f64| {
                        let pc = frames.eyes[eye]
                            .inverse_transform_point(&(*c).into())
                            .coords;
                        Some((cam.project(&pc)?, cam.apparent_radius(r, &pc)))
                    };
                    let apart = match (
                        disc(&oracle.hand_position(), body.marker_radius),
                        oracle.target().and_then(|t| disc(&t, body.target_radius)),
                    ) {
                        (Some((a, ra)), Some((b, rb))) => (a - b).norm() > ra + rb + 2.0,
                        _ => true,
                    };
                    if !(inside && apart) {
                        continue;
                    }
                    let (od, rd) = if eye == 0 {
                        (od.left, rd.left)
                    } else {
                        (od.right, rd.right)
                    };
                    let (od, rd) = (od.expect("oracle sees it"), rd.expect("render sees it"));
                    assert!(
                        (od - rd).norm() < 1.0,
                        "oracle {od} render {rd} (config {k}, eye {eye})"
                    );
                    worst = worst.max((od - rd).norm());
                    checked += 1;
                }
            }
        }
    }
    // 144 of the 8 x 5 x 2 balls x 2 eyes are apart and fully inside today
    eprintln!("render vs oracle: {checked} detections, worst {worst:.3} px");
    assert!(checked >= 100, "only {checked} detections compared");
}
