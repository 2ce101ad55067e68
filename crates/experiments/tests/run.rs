//! Evidence for the behaviour issue on the simulated body, seeded: the
//! lifelong run learns to reach, is reproducible byte for byte, and the
//! closed loop re-adapts after a 45 degree visual rotation.

use autoreach_behavior::{Agent, AgentConfig};
use autoreach_experiments::run::{self, closed_loop_probe, RunSettings, Targets};
use autoreach_robot::{Body, Perturbation, SimHumanoid};

fn fresh(seed: u64) -> (SimHumanoid, Agent) {
    let sim = SimHumanoid::james(seed);
    let agent = Agent::new(AgentConfig::default(), &sim.info(), seed).expect("agent");
    (sim, agent)
}

fn settings(trials: u64) -> RunSettings {
    RunSettings {
        trials,
        seed: 11,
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
    // The bar: success >= 0.95 over trials 100-300 (the paper saw
    // failures only among the first 25 trials; seeds 1-3 measured 0.98-1.0).
    let late = &rows[100..];
    let rate = late.iter().filter(|r| r.success).count() as f64 / late.len() as f64;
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
fn mean_straightness(m: &[run::ProbeMovement]) -> f64 {
    let mut v: Vec<f64> = m.iter().map(|m| m.straightness).collect();
    v.sort_by(f64::total_cmp);
    0.5 * (v[(v.len() - 1) / 2] + v[v.len() / 2])
}

#[test]
fn closed_loop_recovers_from_a_45_degree_visual_rotation() {
    let (mut sim, mut agent) = fresh(2);
    run::run(&mut sim, &mut agent, &settings(300), |_, _| {}).expect("training run");
    // the trial ended with the hand fixated: probe around the fixation point
    let before = closed_loop_probe(&mut sim, &mut agent, true).expect("probe before");
    let s0 = mean_straightness(&before);
    let ok0 = before.iter().filter(|m| m.reached).count();
    sim.apply(Perturbation::VisualRotation(45f64.to_radians()))
        .expect("rotation");
    let mut s = Vec::new();
    let mut ok = Vec::new();
    for _ in 0..12 {
        let it = closed_loop_probe(&mut sim, &mut agent, true).expect("probe after");
        ok.push(it.iter().filter(|m| m.reached).count());
        s.push(mean_straightness(&it));
    }
    eprintln!(
        "median straightness before {s0:.3} ({ok0}/16 reached), after the rotation by iteration {s:.3?}, reached {ok:?}"
    );
    // Closed-loop reaching still succeeds: at least 12 of the 16 movements
    // of every iteration reach their goal within 4 s (before the rotation
    // 13/16 did on this seed: the misses are slow diagonal moves far from
    // the fixation point, where the map has seen little data).
    assert!(ok.iter().all(|&n| n >= 12), "reached per iteration {ok:?}");
    // The first iteration after the rotation is curved (measured median
    // 1.49 against 1.08 before); with learning on, iterations 8-12 (the
    // paper: good again after about 8) must have removed at least half of
    // the excess (measured: back to about 1.02).
    let late = s[7..].iter().sum::<f64>() / 5.0;
    assert!(
        s[0] > s0 + 0.2,
        "rotation did not bend the paths: {s0} -> {}",
        s[0]
    );
    assert!(
        late - s0 < 0.5 * (s[0] - s0),
        "not straightened: before {s0}, first {}, late {late}",
        s[0]
    );
}
