//! Shared scene set-up.

use autoreach_robot::ground_truth::{ReachOptions, Reacher};
use autoreach_robot::{BodyDescription, SimHumanoid, VisionMode};
use nalgebra::Vector3;

/// James with noiseless vision in `mode`.
pub fn noiseless(mode: VisionMode) -> BodyDescription {
    let mut b = BodyDescription::james_ideal();
    b.pixel_noise = 0.0;
    b.vision_mode = mode;
    b
}

/// A simulator with the arm reaching Table 1 configuration `k`, the head
/// fixating `head_delta` (encoder rad) away from it, a target in view.
pub fn scene(body: BodyDescription, k: usize, head_delta: Vector3<f64>, seed: u64) -> SimHumanoid {
    let q_head = body.task.ballistic_probes[k];
    let r = Reacher::new(&body, ReachOptions::default()).reach_head(&q_head);
    assert!(r.reachable, "Table 1 configuration {k} must be reachable");
    let target = body
        .head
        .fixation_point(&body.decode_head(&(q_head + Vector3::new(0.0, 0.2, 0.1))))
        .ok();
    let mut sim = SimHumanoid::new(body, seed);
    sim.set_arm(&r.q_arm);
    sim.set_head(&(q_head + head_delta));
    sim.set_target(target);
    sim
}

/// Point the head exactly at the hand (teleport).
pub fn fixate_hand(sim: &mut SimHumanoid) {
    let b = sim.description();
    let h = b.head.fixate(&sim.hand_position()).expect("hand fixatable");
    let q = b.encode_head(&h);
    sim.set_head(&q);
}
