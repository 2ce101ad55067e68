//! Timings with maps of 1200-trial size (a benchmark, not a test):
//! `cargo run --release -p autoreach-behavior --example bench_agent`.
//! Trains a seeded agent for 1200 trials on the default body, then times
//! (1) one inversion of the forward map (eqs. 4-5) to 500 random targets of
//! the reaching box, and (2) the agent's closed-loop tick (eq. 9 with both
//! maps queried, learning on) while servoing around the fixation point.

use std::time::Instant;

use autoreach_behavior::open_loop::Inverter;
use autoreach_behavior::{Agent, AgentConfig};
use autoreach_robot::ground_truth::{ReachOptions, Reacher};
use autoreach_robot::{Body, SimHumanoid};
use nalgebra::{Vector3, Vector4};
use rand::{Rng, SeedableRng};

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let trials: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1200);
    let mut sim = SimHumanoid::james(1);
    let mut agent = Agent::new(AgentConfig::default(), &sim.info(), 1).expect("agent");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let b = sim.description().task.reaching_box;
    let (lo, hi) = (b.min, b.max);
    let desc = sim.description().clone();
    let reacher = Reacher::new(&desc, ReachOptions::default());
    let draw = |rng: &mut rand_chacha::ChaCha8Rng| loop {
        let q = Vector3::from_fn(|i, _| lo[i] + (hi[i] - lo[i]) * rng.random::<f64>());
        if reacher.reach_head(&q).reachable {
            break q;
        }
    };
    let mut ticks = Vec::new();
    let wall = Instant::now();
    for _ in 0..trials {
        let q = draw(&mut rng);
        sim.set_target(desc.head.fixation_point(&desc.decode_head(&q)).ok());
        loop {
            let obs = sim.sense();
            let t0 = Instant::now();
            let c = agent.step(&obs);
            let _ = sim.act(&c);
            ticks.push(t0.elapsed().as_secs_f64() * 1e6);
            if agent.take_outcome().is_some() {
                break;
            }
        }
    }
    let wall = wall.elapsed().as_secs_f64();
    let s = agent.map_stats();
    println!(
        "{trials} trials in {wall:.2} s wall, {} ticks: tick p50 {:.2} us, p99 {:.2} us, max {:.0} us",
        ticks.len(),
        pct(&mut ticks, 0.5),
        pct(&mut ticks, 0.99),
        pct(&mut ticks, 1.0)
    );
    println!("maps {s:?}");

    // (1) inversions
    let info = sim.info();
    let alo = Vector4::from_fn(|i, _| info.arm_ranges[i].min());
    let ahi = Vector4::from_fn(|i, _| info.arm_ranges[i].max());
    let inv = Inverter::new(&agent.config().open_loop);
    let q_c = sim.sense().q_arm;
    let mut times = Vec::new();
    let mut exact = 0;
    for _ in 0..500 {
        let q = draw(&mut rng);
        let t0 = Instant::now();
        let r = inv.invert(agent.forward_map(), &q, &q_c, &alo, &ahi);
        times.push(t0.elapsed().as_secs_f64() * 1e6);
        if matches!(
            r.map(|r| r.status),
            Some(autoreach_behavior::open_loop::InversionStatus::Exact)
        ) {
            exact += 1;
        }
    }
    println!(
        "inversion: median {:.1} us, p99 {:.1} us, exact {exact}/500",
        pct(&mut times, 0.5),
        pct(&mut times, 0.99)
    );

    // (2) closed-loop ticks with full maps
    let mut cl = Vec::new();
    for g in [
        Vector3::new(0.0, 40.0, 0.0),
        Vector3::new(0.0, 0.0, 40.0),
        Vector3::zeros(),
    ] {
        for _ in 0..400 {
            let obs = sim.sense();
            let t0 = Instant::now();
            let (c, _) = agent.servo_step(&obs, &g, true);
            let _ = sim.act(&c);
            cl.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    println!(
        "closed-loop tick: p50 {:.2} us, p99 {:.2} us",
        pct(&mut cl, 0.5),
        pct(&mut cl, 0.99)
    );
}
