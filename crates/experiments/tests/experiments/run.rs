//! Evidence for the reaching behaviour on the simulated body, seeded: the
//! lifelong run learns to reach, is reproducible byte for byte, and the
//! closed loop re-adapts after a 45 degree visual rotation.

use autoreach_behavior::{Agent, AgentConfig};
use autoreach_experiments::probes::closed_loop_probe;
use autoreach_experiments::stats::{fraction, median};
use autoreach_robot::{Body, Perturbation, SimHumanoid};
use autoreach_runtime::lifelong::{self as run, RunSettings, Targets};

/// `james` in the ideal world (oracle vision, no latency, instant joints):
/// these tests pin the learning behaviour itself, with the thresholds it
/// has there; the realistic default has a test of its own below.
fn fresh(seed: u64) -> (SimHumanoid, Agent) {
    let sim = SimHumanoid::james_ideal(seed);
    let agent = Agent::new(AgentConfig::default(), &sim.info(), seed).expect("agent");
    (sim, agent)
}

fn settings(trials: u64) -> RunSettings {
    RunSettings {
        trials,
        // the target stream these thresholds were measured on (the xor
        // is an involution: the stream of this seed is 11)
        seed: run::target_stream(11),
        targets: Targets::Reaching,
        ..RunSettings::default()
    }
}

fn csv_bytes(rows: &[run::TrialRow]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).expect("row");
    }
    w.into_inner().expect("bytes")
}

#[test]
fn a_300_trial_run_learns_to_reach_and_is_reproducible() {
    let (mut sim, mut agent) = fresh(1);
    let (rows, summary) = run::run(&mut sim, &mut agent, &settings(300), |_, _| {}).expect("run");
    assert_eq!(rows.len(), 300);
    // The bar: success >= 0.95 over trials 100-300. The paper saw failures
    // only among the first 25 trials, so by trial 100 nearly every reach must
    // succeed; 0.95 allows a few failures (seeds 1-3 measured 0.98-1.0).
    let rate = fraction(&rows[100..], |r| r.success).expect("trials");
    assert!(rate >= 0.95, "success over trials 100-300: {rate}");
    // Ballistic error (ground truth at the planned posture): the first
    // block moves by the synergies (alpha ~ 0.95, ~40 px measured), the
    // last by the learned forward map (~5 px measured); ask for a halving.
    let b = &summary.ballistic_error_px_by_block;
    let (first, last) = (
        b[0].expect("first block"),
        b[b.len() - 1].expect("last block"),
    );
    assert!(
        last < 0.5 * first,
        "ballistic error first {first} px, last {last} px"
    );
    // The forward map is being learned from the first trials on.
    assert!(rows[299].fwd_samples >= 290, "{}", rows[299].fwd_samples);

    // Same seeds, same trials.csv, byte for byte.
    let (mut sim2, mut agent2) = fresh(1);
    let (rows2, _) = run::run(&mut sim2, &mut agent2, &settings(300), |_, _| {}).expect("run");
    assert_eq!(csv_bytes(&rows), csv_bytes(&rows2));
}

/// Median straightness of the movements: robust to the odd movement that
/// starts next to its goal (tiny straight distance).
fn median_straightness(m: &[autoreach_experiments::probes::ProbeMovement]) -> f64 {
    median(m.iter().map(|m| m.straightness).collect()).expect("movements")
}

#[test]
fn closed_loop_recovers_from_a_45_degree_visual_rotation() {
    // Sixteen seeds (about 0.4 s each): the recovery speed varies with the
    // state of the maps after 300 trials, and a seed's outcome flips with
    // any change to what the maps learned early. Measured over seeds 1-16:
    // 13-15 pass these thresholds (over variants of the initialization
    // map's fallback and of the inverse map's regressors); ask for 12
    // (three quarters).
    let failures: Vec<String> = (1..=16).filter_map(|s| rotation_case(s).err()).collect();
    assert!(
        failures.len() <= 4,
        "{} of 16 seeds failed: {failures:#?}",
        failures.len()
    );
}

fn rotation_case(seed: u64) -> Result<(), String> {
    let (mut sim, mut agent) = fresh(seed);
    run::run(&mut sim, &mut agent, &settings(300), |_, _| {}).expect("training run");
    // where the last target stood: each iteration's reach goes back to it
    let home = sim.target();
    // the trial ended with the hand fixated: probe around the fixation point
    let before = closed_loop_probe(&mut sim, &mut agent, true).expect("probe before");
    let s0 = median_straightness(&before);
    sim.apply(Perturbation::VisualRotation(45f64.to_radians()))
        .expect("rotation");
    // what the rotation does to the maps learned before it: the probe on
    // copies, learning off (with learning on, the first re-reach below
    // already corrects much of it)
    let (mut sim_c, mut agent_c) = (sim.clone(), agent.clone());
    let bent = median_straightness(
        &closed_loop_probe(&mut sim_c, &mut agent_c, false).expect("probe rotated"),
    );
    let mut s = Vec::new();
    for _ in 0..12 {
        // each iteration starts from the hand at the fixation point: one
        // reaching trial to the target put back where it stood (it brings
        // the hand back if the previous iteration lost it, and learns as
        // usual; the hand may have pushed the target away)
        sim.set_target(home);
        run::run_trial(&mut sim, &mut agent, 60.0, &mut Default::default()).expect("re-reach");
        let it = closed_loop_probe(&mut sim, &mut agent, true).expect("probe after");
        s.push(median_straightness(&it));
    }
    // Closed-loop reaching still succeeds: 100 more reaching trials with
    // the rotation on (the paper: the perturbed robot goes on reaching).
    let rotated = RunSettings {
        seed: run::target_stream(100 + seed),
        ..settings(100)
    };
    let (rows, _) = run::run(&mut sim, &mut agent, &rotated, |_, _| {}).expect("rotated run");
    let rate = fraction(&rows, |r| r.success).expect("trials");
    eprintln!(
        "seed {seed}: median straightness before {s0:.3}, rotated without learning {bent:.3}, by iteration {s:.3?}; reaching success with the rotation {rate:.2}"
    );
    // Measured 0.93-1.0 on seeds 1-16 (without rotation about 0.99).
    if rate < 0.9 {
        return Err(format!("seed {seed}: success with the rotation {rate}"));
    }
    // Without learning the rotated paths are curved (a 45 degree error in
    // the direction of every correction): measured +0.33..+1.09 over the
    // median straightness before on 14 of the 16 seeds (two barely bend).
    // With learning on, iterations 8-12 (the paper: good again after about
    // 8) must have removed at least half of the excess: measured, nearly
    // all of it. Their median, since single iterations can blip.
    let late = median(s[7..].to_vec()).expect("5 iterations");
    if bent <= s0 + 0.15 {
        return Err(format!(
            "seed {seed}: rotation did not bend the paths: {s0} -> {bent}"
        ));
    }
    if late - s0 >= 0.5 * (bent - s0) {
        return Err(format!(
            "seed {seed}: not straightened: before {s0}, rotated {bent}, late {late}"
        ));
    }
    Ok(())
}

#[test]
fn straightness_is_one_for_a_straight_path_and_above_for_a_detour() {
    use autoreach_experiments::probes::straightness;
    // collinear points, unevenly spaced: exactly 1
    let line = [[0.0, 0.0], [3.0, 4.0], [4.5, 6.0], [6.0, 8.0]];
    assert!((straightness(&line) - 1.0).abs() < 1e-12);
    // an L of legs 30 and 40: length 70 over a chord of 50
    let l = [[0.0, 0.0], [30.0, 0.0], [30.0, 40.0]];
    assert!((straightness(&l) - 1.4).abs() < 1e-12);
    // triangle inequality: never below 1, whatever the path
    let zigzag: Vec<[f64; 2]> = (0..20)
        .map(|i| [f64::from(i) * 2.5, if i % 2 == 0 { 0.0 } else { 1.5 }])
        .collect();
    assert!(straightness(&zigzag) > 1.0);
    // no motion: 1, not NaN
    assert_eq!(straightness(&[[1.0, 2.0]]), 1.0);
    assert_eq!(straightness(&[]), 1.0);
}

/// Success over trials 100-300 of a 300-trial run of `body` with the
/// default agent configuration (no agent file: signs, synergies and search
/// come from the body).
fn late_success(body: autoreach_robot::BodyDescription, seed: u64) -> (f64, Vec<String>) {
    let mut sim = SimHumanoid::new(body, seed);
    let mut agent = Agent::new(AgentConfig::default(), &sim.info(), seed).expect("agent");
    let (rows, _) = run::run(&mut sim, &mut agent, &settings(300), |_, _| {}).expect("run");
    let late = &rows[100..];
    let failures = late
        .iter()
        .filter(|r| !r.success)
        .map(|r| format!("{} {}", r.index, r.outcome))
        .collect();
    let rate = fraction(late, |r| r.success).expect("trials");
    (rate, failures)
}

#[test]
fn the_mirrored_left_arm_body_learns_with_no_agent_config() {
    let text = include_str!("../../../../bodies/james-left.toml");
    let mut body = autoreach_robot::BodyDescription::from_toml(text).expect("james-left");
    // in the ideal world, like the james tests above: james's bar (0.95);
    // 1200-trial runs of seeds 1-3 measured 0.996-1.0 over trials 100-1200
    body.sensing = None;
    body.actuators = None;
    body.vision_mode = autoreach_robot::VisionMode::Oracle;
    let (rate, failed) = late_success(body, 1);
    assert!(
        rate >= 0.95,
        "james-left, success over trials 100-300: {rate}, failed {failed:?}"
    );
}

#[test]
fn james_with_the_yaw_encoder_flipped_learns_with_no_agent_config() {
    // encoder yaw = +psi instead of -psi, its range mirrored to match
    let text = autoreach_robot::JAMES_TOML
        .replacen("head_sign = [1, -1, 1]", "head_sign = [1, 1, 1]", 1)
        .replacen(
            "min_deg = -55.0\nmax_deg = 90.0",
            "min_deg = -90.0\nmax_deg = 55.0",
            1,
        );
    let text = &text[..text.find("\n[task]").expect("james has [task]")];
    let mut body = autoreach_robot::BodyDescription::from_toml(text).expect("flipped james");
    // james's task in the new encoder frame (yaw negated), so that only
    // the encoder differs from james
    let flip = |q: &nalgebra::Vector3<f64>| nalgebra::Vector3::new(q[0], -q[1], q[2]);
    let james = autoreach_robot::BodyDescription::james().task;
    let flip_box = |b: &autoreach_robot::HeadBox| autoreach_robot::HeadBox {
        min: flip(&b.min).inf(&flip(&b.max)),
        max: flip(&b.min).sup(&flip(&b.max)),
    };
    body.task = autoreach_robot::TaskGeometry {
        reaching_box: flip_box(&james.reaching_box),
        reachable_space_box: flip_box(&james.reachable_space_box),
        ballistic_probes: james.ballistic_probes.iter().map(flip).collect(),
        synergies: james
            .synergies
            .iter()
            .map(|s| autoreach_robot::Synergy {
                q_head: flip(&s.q_head),
                q_arm: s.q_arm,
            })
            .collect(),
        search_points: james
            .search_points
            .iter()
            .map(|p| nalgebra::Vector2::new(-p[0], p[1]))
            .collect(),
    };
    // before the gaze signs came from the body this scored 0 of 1200
    let (rate, failed) = late_success(body, 1);
    assert!(
        rate >= 0.95,
        "flipped yaw, success over trials 100-300: {rate}, failed {failed:?}"
    );
}

#[test]
fn the_realistic_default_world_learns_to_reach() {
    // rendered frames and colour segmentation, 75 ms sensing latency,
    // actuator dynamics: the default james. Measured over trials 100-300 on
    // this target stream: 0.935 (seed 1), 0.965 and 0.98 on other streams;
    // the ideal world's 0.95 bar is not yet met everywhere here (the hand
    // hidden behind the target it pushed), so this guards 0.9.
    let (rate, failed) = late_success(autoreach_robot::BodyDescription::james(), 1);
    assert!(
        rate >= 0.9,
        "james, success over trials 100-300: {rate}, failed {failed:?}"
    );
}

#[test]
fn fig3_the_online_initialization_map_reaches_the_goal_and_the_fixed_one_does_not() {
    use autoreach_experiments::probes_init_map::{run_init_map, InitMapSettings};
    // the realistic default world; seed 1 is one of the 9 of seeds 1-10 on
    // which the online movement reaches (docs/design.md, init-map)
    let r = run_init_map(&InitMapSettings::default(), 1).expect("init-map runs");
    let (fixed, online) = (
        r.fixed.expect("hand in view"),
        r.online.expect("hand in view"),
    );
    assert!(
        !fixed.reached,
        "the all-ones matrix stalls short of the goal"
    );
    assert!(
        online.reached,
        "the online update takes the hand to the goal"
    );
    // the fixed movement stalls far out (about 70 px): not a near miss
    let end = fixed.path.last().expect("a path");
    assert!(end[0].hypot(end[1]) > 30.0, "fixed ends at {end:?}");
}
