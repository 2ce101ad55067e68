//! A short seeded run printing each trial: `cargo run --release -p autoreach-behavior --example quick_run -- 50`.

use autoreach_behavior::{Agent, AgentConfig};
use autoreach_robot::ground_truth::{ReachOptions, Reacher};
use autoreach_robot::{Body, SimHumanoid};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(50);
    let seed: u64 = std::env::var("SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let mut sim = SimHumanoid::james(seed);
    let mut agent = Agent::new(AgentConfig::default(), &sim.info(), seed).expect("agent");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed + 6);
    let b = sim.description().task.reaching_box;
    let (lo, hi) = (b.min, b.max);
    let mut ok = 0;
    for _ in 0..n {
        let q = loop {
            let q = Vector3::from_fn(|i, _| lo[i] + (hi[i] - lo[i]) * rng.random::<f64>());
            let desc = sim.description().clone();
            if Reacher::new(&desc, ReachOptions::default())
                .reach_head(&q)
                .reachable
            {
                break q;
            }
        };
        let d = sim.description().clone();
        sim.set_target(d.head.fixation_point(&d.decode_head(&q)).ok());
        let trace = std::env::var("TRACE").is_ok();
        let mut last_seq = u64::MAX;
        let o = loop {
            let obs = sim.sense();
            let c = agent.step(&obs);
            if trace {
                if let Some(f) = obs.vision {
                    if f.seq != last_seq {
                        last_seq = f.seq;
                        if let autoreach_behavior::Phase::ClosedLoop { .. } = agent.phase() {
                            if let Some(x) = f.hand.visual_state() {
                                println!(
                                    "   cl x [{:6.1} {:6.1} {:6.1}] |x| {:5.1} qdot {:?} q {:?}",
                                    x[0],
                                    x[1],
                                    x[2],
                                    x.norm(),
                                    c.qdot_arm
                                        .map(|v| (v.to_degrees() * 10.0).round() / 10.0)
                                        .as_slice(),
                                    obs.q_arm.map(|v| v.to_degrees().round()).as_slice()
                                );
                            }
                        }
                    }
                }
            }
            let _ = sim.act(&c);
            if let Some(o) = agent.take_outcome() {
                break o;
            }
        };
        ok += usize::from(o.success);
        println!(
            "{:4} {:16} {:5.2}s ho {:6.1?} alpha {:.2} fwd {:6.2?} cl {:?} maps f{}/{} i{}/{} j{}/{} {:?}",
            o.index,
            o.ending.name(),
            o.duration,
            o.ballistic_error_px,
            o.alpha,
            o.fwd_error_before_update_deg,
            o.closed_loop_ticks,
            o.maps.forward.samples,
            o.maps.forward.receptive_fields,
            o.maps.inverse.samples,
            o.maps.inverse.receptive_fields,
            o.maps.init.samples,
            o.maps.init.receptive_fields,
            o.inversion,
        );
    }
    println!("success {ok}/{n}");
}
