//! Render mode agrees with the oracle.

use super::common::{noiseless, scene};
use autoreach_robot::vision::{draw_ball, project, BallColour, Segmenter};
use autoreach_robot::{Body, Command, VisionMode};
use nalgebra::{Vector2, Vector3};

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

/// A textured background frame of the james cameras.
fn background() -> autoreach_robot::vision::RgbImage {
    let body = autoreach_robot::BodyDescription::james_ideal();
    autoreach_robot::vision::StereoRenderer::new(&body.cameras).frames()[0].clone()
}

/// Fraction of a disc of radius `r` covered by a disc of radius `ro` whose
/// centre is `d` away (lens area over the disc's area).
fn covered(d: f64, r: f64, ro: f64) -> f64 {
    if d >= r + ro {
        return 0.0;
    }
    let a = r * r * ((d * d + r * r - ro * ro) / (2.0 * d * r)).acos()
        + ro * ro * ((d * d + ro * ro - r * r) / (2.0 * d * ro)).acos()
        - 0.5 * ((-d + r + ro) * (d + r - ro) * (d - r + ro) * (d + r + ro)).sqrt();
    a / (std::f64::consts::PI * r * r)
}

/// Worst centre error (px) of the ball of colour `hidden` drawn behind a
/// ball of the other colour covering about `fraction` of it, over radii,
/// directions and sub-pixel positions; also the worst for the front ball.
fn worst_occluded_error(hidden: BallColour, fraction: f64) -> (f64, f64, usize) {
    let bg = background();
    let mut seg = Segmenter::new();
    let (mut worst_hidden, mut worst_front, mut cases) = (0.0f64, 0.0f64, 0);
    // balls within reach appear 15-35 px in radius; the nearer (front)
    // ball looks up to ~10% larger
    for r in [10.0, 15.0, 22.0, 30.0] {
        let ro = 1.05 * r;
        // the centre distance that covers `fraction` (bisection on d)
        let (mut lo, mut hi) = (0.0, r + ro);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if covered(mid, r, ro) > fraction {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        for k in 0..16 {
            let ang = f64::from(k) * std::f64::consts::TAU / 16.0 + 0.05;
            let c = Vector2::new(
                150.0 + 0.37 * f64::from(k % 5),
                118.0 + 0.29 * f64::from(k % 7),
            );
            let o = c + hi * Vector2::new(ang.cos(), ang.sin());
            let front = match hidden {
                BallColour::Green => BallColour::Red,
                BallColour::Red => BallColour::Green,
            };
            let mut img = bg.clone();
            draw_ball(&mut img, c, r, hidden);
            draw_ball(&mut img, o, ro, front);
            let det = seg.detect(&img);
            let (ih, ifr) = if hidden == BallColour::Green {
                (0, 1)
            } else {
                (1, 0)
            };
            let e = det[ih].map_or(f64::INFINITY, |b| (b.centre - c).norm());
            let ef = det[ifr].map_or(f64::INFINITY, |b| (b.centre - o).norm());
            worst_hidden = worst_hidden.max(e);
            worst_front = worst_front.max(ef);
            cases += 1;
        }
    }
    (worst_hidden, worst_front, cases)
}

/// Bound on the centre error of a ball up to half hidden by the other:
/// the rim points are pixel-edge midpoints, off the true rim by up to
/// 0.5 px, and the fit averages ~r of them (measured worst ~0.2 px). 0.5 px
/// is the simulated detector's noise s.d. and a sixth of the closed loop's
/// 3 px success tolerance: occlusion adds less error than the noise.
const OCCLUSION_BOUND_PX: f64 = 0.5;

#[test]
fn target_half_hidden_by_the_hand_is_located_within_half_a_pixel() {
    for fraction in [0.1, 0.3, 0.5] {
        let (hidden, front, cases) = worst_occluded_error(BallColour::Red, fraction);
        assert!(cases >= 64);
        assert!(
            hidden <= OCCLUSION_BOUND_PX && front <= OCCLUSION_BOUND_PX,
            "{:.0}% hidden: target error {hidden:.2} px, hand error {front:.2} px",
            fraction * 100.0
        );
    }
}

#[test]
fn hand_half_hidden_by_the_target_is_located_within_half_a_pixel() {
    for fraction in [0.1, 0.3, 0.5] {
        let (hidden, front, _) = worst_occluded_error(BallColour::Green, fraction);
        assert!(
            hidden <= OCCLUSION_BOUND_PX && front <= OCCLUSION_BOUND_PX,
            "{:.0}% hidden: hand error {hidden:.2} px, target error {front:.2} px",
            fraction * 100.0
        );
    }
}

#[test]
fn a_ball_cut_by_the_image_edge_is_seen_only_with_its_centre_inside() {
    let bg = background();
    let mut seg = Segmenter::new();
    // centre 5 px inside the right edge: more than half the rim is visible
    let mut img = bg.clone();
    let c = Vector2::new(314.6, 100.3);
    draw_ball(&mut img, c, 20.0, BallColour::Green);
    let d = seg.detect(&img)[0].expect("centre in the image: seen");
    assert!((d.centre - c).norm() <= OCCLUSION_BOUND_PX, "{}", d.centre);
    // centre 6 px beyond the bottom edge: not seen, as in oracle mode
    let mut img = bg.clone();
    draw_ball(&mut img, Vector2::new(100.0, 246.0), 20.0, BallColour::Red);
    assert!(seg.detect(&img)[1].is_none());
    // the background alone has no ball
    assert_eq!(seg.detect(&bg), [None, None]);
}

#[test]
fn the_hand_pushes_the_target_and_the_balls_never_interpenetrate() {
    for mode in [VisionMode::Render, VisionMode::Oracle] {
        let mut sim = scene(noiseless(mode), 2, Vector3::zeros(), 1);
        let hand = sim.hand_position();
        // a target 1 cm from the hand centre, i.e. inside the hand ball
        let placed = hand + Vector3::new(-0.006, 0.008, 0.0);
        sim.set_target(Some(placed));
        for _ in 0..14 {
            sim.act(&Command::default()).expect("finite");
        }
        let b = sim.description();
        let (rh, rt) = (b.marker_radius, b.target_radius);
        let t = sim.target().expect("a target");
        match mode {
            VisionMode::Render => {
                // pushed along the line of centres until the balls touch
                assert!(((t - hand).norm() - (rh + rt)).abs() < 1e-12);
                assert!(((t - hand).normalize() - (placed - hand).normalize()).norm() < 1e-12);
            }
            // oracle balls are points: nothing moves
            VisionMode::Oracle => assert_eq!(t, placed),
        }
    }
}

#[test]
fn a_target_hidden_by_or_touching_the_hand_is_not_in_clear_view() {
    let in_view = |sim: &autoreach_robot::SimHumanoid, p: &Vector3<f64>| {
        let b = sim.description();
        let q = b.encode_head(&b.head.fixate(p).expect("fixatable"));
        sim.world().expect("a simulator world").in_clear_view(&q)
    };
    for mode in [VisionMode::Render, VisionMode::Oracle] {
        let mut sim = scene(noiseless(mode), 2, Vector3::zeros(), 1);
        let hand = sim.hand_position();
        let eyes = sim.head_frames().expect("head frames").cyclopean;
        let away = (hand - eyes).normalize();
        // 6 cm behind the hand on the line of sight: hidden from both eyes;
        // 3 cm beside it: touching the hand marker (radii 2 + 2 cm)
        let behind = hand + away * 0.06;
        let touching = hand + away.cross(&Vector3::z()).normalize() * 0.03;
        // 8 cm to the side at the same depth: clear, and both in both images
        let beside = hand + away.cross(&Vector3::z()).normalize() * 0.08;
        let render = mode == VisionMode::Render;
        assert_eq!(in_view(&sim, &behind), !render, "{mode:?} behind");
        assert_eq!(in_view(&sim, &touching), !render, "{mode:?} touching");
        assert!(in_view(&sim, &beside), "{mode:?} beside");
        if render {
            // what the geometry calls clear, the segmenter sees in both eyes
            let b = sim.description();
            let q = b.encode_head(&b.head.fixate(&beside).expect("fixatable"));
            sim.set_head(&q);
            sim.set_target(Some(beside));
            for _ in 0..14 {
                sim.act(&Command::default()).expect("finite");
            }
            let f = sim.sense().vision.expect("a frame");
            assert!(f.target.left.is_some() && f.target.right.is_some());
            assert!(f.hand.left.is_some() && f.hand.right.is_some());
        }
    }
}

#[test]
fn painting_only_the_rows_the_segmenter_reads_changes_no_detection() {
    use autoreach_robot::vision::{Ball, StereoRenderer};
    let body = noiseless(VisionMode::Render);
    let pp = [Vector2::zeros(); 2];
    let (mut full, mut rows) = (
        StereoRenderer::new(&body.cameras),
        StereoRenderer::new(&body.cameras),
    );
    let mut compared = 0;
    for k in 0..body.task.ballistic_probes.len() {
        let sim = scene(body.clone(), k, Vector3::zeros(), 1);
        let frames = sim.head_frames().expect("head frames");
        let hand = Ball {
            centre: sim.hand_position(),
            radius: body.marker_radius,
        };
        // the target beside, touching, half in front of and behind the hand
        for d in [
            Vector3::new(0.0, 0.08, 0.0),
            Vector3::new(0.0, 0.04, 0.0),
            Vector3::new(-0.02, 0.02, 0.01),
            Vector3::new(0.03, 0.01, -0.02),
        ] {
            let target = Ball {
                centre: hand.centre + d,
                radius: body.target_radius,
            };
            full.render(&body.cameras, &frames, &hand, Some(&target));
            let want = full.segment(&pp);
            let got = rows.render_and_segment(&body.cameras, &frames, &hand, Some(&target), &pp);
            assert_eq!(got, want, "probe {k}, target offset {d:?}");
            compared += 1;
        }
    }
    assert!(compared >= 32);
}

/// Scanning only where balls were painted is an optimisation, not a
/// different detector: over random pairs of balls (overlapping, touching,
/// cut by the edge, off the image; seeded) it gives exactly the full
/// scan's answer.
#[test]
fn scanning_only_the_painted_regions_gives_the_full_scans_answer() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let bg = background();
    let mut seg = Segmenter::new();
    let mut seen = [0; 2];
    for _ in 0..2000 {
        let mut ball = |colour| {
            let c = Vector2::new(
                rng.random_range(-30.0..350.0),
                rng.random_range(-30.0..270.0),
            );
            (c, rng.random_range(3.0..40.0), colour)
        };
        let mut order = [ball(BallColour::Green), ball(BallColour::Red)];
        if rng.random_bool(0.5) {
            order.swap(0, 1);
        }
        // half the time the second ball touches or overlaps the first
        if rng.random_bool(0.5) {
            let dir = Vector2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let d = (order[0].1 + order[1].1) * rng.random_range(0.3..1.05);
            order[1].0 = order[0].0 + dir.normalize() * d;
        }
        let mut img = bg.clone();
        let regions: Vec<_> = order
            .iter()
            .filter_map(|&(c, r, colour)| draw_ball(&mut img, c, r, colour))
            .collect();
        let full = seg.detect(&img);
        assert_eq!(seg.detect_in(&img, &regions), full, "balls {order:?}");
        for (n, d) in seen.iter_mut().zip(&full) {
            *n += usize::from(d.is_some());
        }
    }
    // the comparison covers detections, not just empty images
    assert!(seen.iter().all(|&n| n > 1000), "detections {seen:?}");
}
