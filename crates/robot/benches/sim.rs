//! Speed of the simulator against its targets: an oracle-mode control tick
//! including a vision frame (<= 5 us) and a render-mode stereo frame pair
//! plus segmentation (<= 2 ms).

use autoreach_robot::ground_truth::{ReachOptions, Reacher};
use autoreach_robot::{Body, BodyDescription, Command, SimHumanoid, VisionMode};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Vector3, Vector4};
use std::hint::black_box;

/// A simulator with the arm at a Table 1 posture, the head fixating it and a
/// target in view, in the given vision mode, with a frame due every tick.
fn scene(mode: VisionMode) -> SimHumanoid {
    let mut body = BodyDescription::james();
    body.vision_mode = mode;
    // one vision frame per control tick, so each measured tick includes one
    body.vision_rate_hz = 1.0 / body.control_dt;
    let q_head = body.task.ballistic_probes[2];
    let q_arm = Reacher::new(&body, ReachOptions::default())
        .reach_head(&q_head)
        .q_arm;
    let target = body
        .head
        .fixation_point(&body.decode_head(&(q_head + Vector3::new(0.0, 0.1, 0.0))))
        .ok();
    let mut sim = SimHumanoid::new(body, 1);
    sim.set_arm(&q_arm);
    sim.set_head(&q_head);
    sim.set_target(target);
    sim
}

fn bench(c: &mut Criterion) {
    // alternate small motions so the state really changes tick to tick
    let cmds = [
        Command {
            qdot_arm: Vector4::new(0.1, -0.1, 0.05, 0.1),
            qdot_head: Vector3::new(0.01, 0.02, -0.02),
        },
        Command {
            qdot_arm: Vector4::new(-0.1, 0.1, -0.05, -0.1),
            qdot_head: Vector3::new(-0.01, -0.02, 0.02),
        },
    ];
    let mut sim = scene(VisionMode::Oracle);
    let mut k = 0usize;
    c.bench_function("oracle_tick_with_vision_frame", |b| {
        b.iter(|| {
            k ^= 1;
            sim.act(black_box(&cmds[k])).ok();
            black_box(sim.sense())
        })
    });
    let mut sim = scene(VisionMode::Render);
    c.bench_function("render_tick_stereo_pair_and_segmentation", |b| {
        b.iter(|| {
            k ^= 1;
            sim.act(black_box(&cmds[k])).ok();
            black_box(sim.sense())
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
