//! How the four default motor synergies (paper section 5.2) were chosen, once,
//! offline, from the simulator's ground truth: for the centre of each quadrant
//! of the reaching box (vergence 0, yaw 30 / 50 deg, pitch -10 / 10 deg) take
//! the ground-truth IK posture, rounded to whole degrees, and check that with
//! the head at every corner of that quadrant the hand is in both images.
//! A body file without synergies gets them the same way
//! (`autoreach_robot::task::derive_synergies`).
//!
//! `cargo run --release -p autoreach-behavior --example choose_synergies`

use autoreach_robot::ground_truth::{ReachOptions, Reacher};
use autoreach_robot::{Body, SimHumanoid};
use nalgebra::{Vector3, Vector4};

fn main() {
    let sim = SimHumanoid::james(0);
    let body = sim.description().clone();
    let reacher = Reacher::new(&body, ReachOptions::default());
    let b = body.task.reaching_box;
    let (lo, hi) = (b.min, b.max);
    for (yaw, pitch) in [(30.0, -10.0), (50.0, -10.0), (30.0, 10.0), (50.0, 10.0)] {
        let key = Vector3::new(0.0f64, f64::to_radians(yaw), f64::to_radians(pitch));
        let r = reacher.reach_head(&key);
        let deg = r.q_arm.map(|v| v.to_degrees().round());
        let q = deg.map(f64::to_radians);
        // corners of the quadrant
        let mid = 0.5 * (lo + hi);
        let mut worst = 0.0f64;
        let mut visible = 0;
        let mut n = 0;
        for v in [lo[0], hi[0]] {
            for y in [
                key[1] - 0.5 * (mid[1] - lo[1]),
                key[1] + 0.5 * (mid[1] - lo[1]),
                key[1],
            ] {
                for p in [
                    key[2] - 0.5 * (mid[2] - lo[2]),
                    key[2] + 0.5 * (mid[2] - lo[2]),
                    key[2],
                ] {
                    let mut s = sim.clone();
                    s.set_head(&Vector3::new(v, y, p));
                    s.set_arm(&q);
                    n += 1;
                    if let Some(x) = s.hand_visual_state() {
                        worst = worst.max(x.norm());
                    }
                    let mut s2 = s.clone();
                    for _ in 0..20 {
                        let _ = s2.act(&Default::default());
                    }
                    let o = s2.sense();
                    if o.vision.and_then(|f| f.hand.visual_state()).is_some() {
                        visible += 1;
                    }
                }
            }
        }
        let _ = Vector4::<f64>::zeros();
        println!(
            "key [0, {yaw}, {pitch}] deg -> q_arm {:?} deg (residual {:.4} m); hand visible {visible}/{n}, worst |x| {worst:.0} px",
            deg.as_slice(),
            r.residual
        );
    }
}
