//! The agent on the simulated body: gaze signs, determinism, checkpoints.

use autoreach_behavior::config::GazeConfig;
use autoreach_behavior::gaze::{GazeController, Sight};
use autoreach_behavior::{Agent, AgentConfig, Phase, TrialOutcome};
use autoreach_robot::{Body, SimHumanoid};
use nalgebra::Vector3;

/// James's ballistic probe configurations (the paper's Table 1).
fn table1() -> Vec<Vector3<f64>> {
    SimHumanoid::james(0)
        .description()
        .task
        .ballistic_probes
        .clone()
}

fn place(sim: &mut SimHumanoid, q_head: &Vector3<f64>) {
    let d = sim.description().clone();
    sim.set_target(d.head.fixation_point(&d.decode_head(q_head)).ok());
}

/// The target's visual state after a fresh frame.
fn target_x(sim: &mut SimHumanoid) -> Vector3<f64> {
    for _ in 0..20 {
        sim.act(&Default::default()).expect("still");
    }
    sim.sense()
        .vision
        .and_then(|f| f.target.visual_state())
        .expect("target in view")
}

#[test]
fn gaze_signs_reduce_each_component_of_x_on_the_simulator() {
    let g = GazeController::new(&GazeConfig::default(), &SimHumanoid::james_ideal(0).info());
    let target = table1()[2];
    // displace the head by 3 deg along one axis at a time: the command on
    // that axis must point back towards the target configuration
    for axis in 0..3 {
        let mut sim = SimHumanoid::james_ideal(0);
        place(&mut sim, &target);
        let mut q = target;
        q[axis] += 3f64.to_radians();
        sim.set_head(&q);
        let x = target_x(&mut sim);
        let v = g.velocity_for(&Sight::Stereo(x)).expect("stereo");
        assert!(v[axis] < 0.0, "axis {axis}: x {x:?} -> qdot {v:?}");
    }
}

fn run_trials(sim: &mut SimHumanoid, agent: &mut Agent, n: usize) -> Vec<TrialOutcome> {
    let targets = table1();
    let mut out = Vec::new();
    for k in 0..n {
        place(sim, &targets[k % targets.len()]);
        loop {
            let obs = sim.sense();
            let c = agent.step(&obs);
            sim.act(&c).expect("finite command");
            if let Some(o) = agent.take_outcome() {
                out.push(o);
                break;
            }
        }
    }
    out
}

/// What 24 trials over the Table 1 targets must show, in either world:
/// the gaze finds each target where it was placed (fixation tolerance 2 px
/// ~ 0.5 deg, plus noise: 0.6 deg), and the paper's failures only among
/// the first trials: over trials 16-24 the closed loop (inverse map by
/// then) reaches every Table 1 target but the 8th, which is 3.4 mm beyond
/// the folded arm, so 7 of 8; and the maps have learned.
fn assert_fixates_and_learns(out: &[TrialOutcome], agent: &Agent) {
    for (k, o) in out.iter().enumerate() {
        let q = o.target_q_head.expect("fixated");
        let err = (q - table1()[k % 8]).amax().to_degrees();
        assert!(err < 0.6, "trial {k}: gaze off by {err} deg");
    }
    let late = out[16..].iter().filter(|o| o.success).count();
    assert!(late >= 7, "late successes {late}/8: {out:#?}");
    let s = agent.map_stats();
    assert!(s.forward.samples >= 20 && s.inverse.samples > 100 && s.init.samples > 50);
}

#[test]
fn the_agent_fixates_reaches_and_learns_from_the_first_trials() {
    let mut sim = SimHumanoid::james_ideal(3);
    let mut agent = Agent::new(AgentConfig::default(), &sim.info(), 3).expect("agent");
    assert!(matches!(agent.phase(), Phase::Attend { .. }));
    let out = run_trials(&mut sim, &mut agent, 24);
    // each trial ends with the target fixated and a ballistic motion
    assert!(out.iter().all(|o| o.target_q_head.is_some()));
    assert_fixates_and_learns(&out, &agent);
    let s = agent.map_stats();
    assert_eq!(
        s.reachable.samples,
        out.iter()
            .map(|o| u64::from(o.hand_fixated) + u64::from(!o.success))
            .sum::<u64>()
    );
}

/// The default `james` with sensing latency and actuator dynamics, seeing
/// through the oracle: in render mode the hand pushes a target it touches,
/// so the target would not stay where `place` put it.
fn realistic_sim(seed: u64) -> SimHumanoid {
    let mut b = autoreach_robot::BodyDescription::james();
    b.vision_mode = autoreach_robot::VisionMode::Oracle;
    SimHumanoid::new(b, seed)
}

#[test]
fn the_agent_copes_with_latency_and_actuator_dynamics() {
    let mut sim = realistic_sim(3);
    let mut agent = Agent::new(AgentConfig::default(), &sim.info(), 3).expect("agent");
    let out = run_trials(&mut sim, &mut agent, 24);
    // the target's head configuration is the one at the exposure of the
    // fixating frame: as accurate as in the ideal world, although the frame
    // is 75 ms old when it arrives and the encoders a tick late; and it
    // learns to reach as in the ideal world
    assert_fixates_and_learns(&out, &agent);
    // deterministic: the same seed gives the same trials
    let mut sim2 = realistic_sim(3);
    let mut agent2 = Agent::new(AgentConfig::default(), &sim2.info(), 3).expect("agent");
    assert_eq!(run_trials(&mut sim2, &mut agent2, 24), out);
}

#[test]
fn the_analytic_agent_is_exact_on_the_nominal_body_and_blind_to_a_shift() {
    use autoreach_behavior::analytic::NominalModel;
    use autoreach_robot::Perturbation;
    let mut sim = SimHumanoid::james(4);
    let model = NominalModel::new(sim.nominal().clone());
    let mut agent = Agent::analytic(AgentConfig::default(), &sim.info(), model, 4).expect("agent");
    // the visual error of the planned posture, on a clone of the body
    let planned_error = |sim: &SimHumanoid, o: &TrialOutcome| {
        let mut c = sim.clone();
        c.set_head(&o.target_q_head.expect("fixated"));
        c.set_arm(&o.ballistic_target.expect("planned"));
        c.hand_visual_state().expect("in front").norm()
    };
    let out = run_trials(&mut sim, &mut agent, 7);
    // the nominal model is the body: from the very first trial the planned
    // posture puts the hand on the target to within the gaze's fixation
    // tolerance (2 px) plus detection noise (0.5 px): ask 3 px; and every
    // reachable Table 1 target is reached (the 8th is 3.4 mm out of reach,
    // so only the first 7 are tried)
    for (k, o) in out.iter().enumerate() {
        let e = planned_error(&sim, o);
        assert!(e < 3.0 && o.success, "trial {k}: planned {e} px, {o:?}");
        assert_eq!(o.alpha, 0.0, "no synergies");
    }
    // no learning at all
    let s = agent.map_stats();
    assert_eq!(
        (
            s.forward.samples,
            s.inverse.samples,
            s.init.samples,
            s.reachable.samples
        ),
        (0, 0, 0, 0)
    );
    // a 6 cm marker shift: the model does not know, the ballistic error
    // jumps (a 6 cm offset at about 0.3 m is tens of px) and stays
    sim.apply(Perturbation::MarkerShift(Vector3::new(0.0, 0.0, 0.06)))
        .expect("valid");
    let after = run_trials(&mut sim, &mut agent, 7);
    for (k, o) in after.iter().enumerate() {
        let e = planned_error(&sim, o);
        assert!(e > 15.0, "trial {k} after the shift: planned {e} px");
    }
}

#[test]
fn same_seed_same_outcomes_and_checkpoints_resume_exactly() {
    let mk = || {
        let sim = SimHumanoid::james(5);
        let agent = Agent::new(AgentConfig::default(), &sim.info(), 5).expect("agent");
        (sim, agent)
    };
    let (mut s1, mut a1) = mk();
    let (mut s2, mut a2) = mk();
    let o1 = run_trials(&mut s1, &mut a1, 12);
    let o2 = run_trials(&mut s2, &mut a2, 12);
    assert_eq!(o1, o2);

    // checkpoint mid-life (postcard, as the experiments' checkpoints do), resume both
    let bytes = postcard::to_allocvec(&a1).expect("serialise agent");
    let mut restored: Agent = postcard::from_bytes(&bytes).expect("deserialise agent");
    let json = serde_json::to_string(&a1).expect("json");
    let mut from_json: Agent = serde_json::from_str(&json).expect("json back");
    let mut s3 = s1.clone();
    let mut s4 = s1.clone();
    let next1 = run_trials(&mut s1, &mut a1, 6);
    let next3 = run_trials(&mut s3, &mut restored, 6);
    let next4 = run_trials(&mut s4, &mut from_json, 6);
    assert_eq!(next1, next3);
    assert_eq!(next1, next4);
}

#[test]
fn bad_config_is_a_typed_error_not_a_panic() {
    let sim = SimHumanoid::james(0);
    let mut c = AgentConfig::default();
    c.closed_loop.success_tol_px = f64::NAN;
    let e = Agent::new(c, &sim.info(), 0).expect_err("NaN tolerance");
    assert_eq!(
        e.to_string(),
        "closed_loop.success_tol_px must be in (0, inf), got NaN"
    );
}

#[test]
fn a_frozen_inverse_map_learns_nothing_while_the_initialization_map_learns() {
    let mut sim = SimHumanoid::james_ideal(3);
    let mut agent = Agent::new(AgentConfig::default(), &sim.info(), 3).expect("agent");
    agent.freeze_inverse_map(true);
    run_trials(&mut sim, &mut agent, 6);
    let s = agent.map_stats();
    assert_eq!(s.inverse.samples, 0, "frozen: {s:?}");
    assert!(s.init.samples > 10 && s.forward.samples > 0, "{s:?}");
    // thawed, the inverse map learns again from the next movements
    agent.freeze_inverse_map(false);
    run_trials(&mut sim, &mut agent, 2);
    assert!(agent.map_stats().inverse.samples > 0);
}

#[test]
fn an_edited_gaze_map_back_off_or_forward_correction_is_refused_by_the_check() {
    let sim = SimHumanoid::james_ideal(2);
    let config =
        AgentConfig::from_toml("[gaze]\nlaw = \"learned\"\n[adapt]\nresidual_forgetting = 0.95\n")
            .expect("config");
    let agent = Agent::new(config, &sim.info(), 2).expect("agent");
    assert_eq!(agent.check(), Ok(()));
    let v = serde_json::to_value(&agent).expect("agent as JSON");
    // the gaze map's input scales cut to one element
    let mut gaze = v.clone();
    *gaze
        .pointer_mut("/gaze/map/rfwr/params/norm_in")
        .expect("the gaze map's input scales") = serde_json::json!([1.0]);
    let edited: Agent = serde_json::from_value(gaze).expect("still decodes");
    let e = edited.check().expect_err("gaze map");
    assert!(e.contains("gaze map"), "{e}");
    // the correction's forgetting out of (0, 1)
    let mut residual = v.clone();
    *residual
        .pointer_mut("/models/residual/lambda")
        .expect("the correction's forgetting") = serde_json::json!(1.5);
    let edited: Agent = serde_json::from_value(residual).expect("still decodes");
    let e = edited.check().expect_err("correction");
    assert!(e.contains("correction"), "{e}");
    // a gaze back-off of joint 7 would index past the head's three joints
    let mut backoff = v;
    *backoff
        .pointer_mut("/gaze/escape")
        .expect("the gaze's back-off") = serde_json::json!([7, 1.4, 0]);
    let edited: Agent = serde_json::from_value(backoff).expect("still decodes");
    let e = edited.check().expect_err("back-off");
    assert!(e.contains("gaze controller"), "{e}");
}

#[test]
fn a_missed_ballistic_motion_gives_a_second_honest_forward_sample() {
    let mut sim = realistic_sim(3);
    let config = AgentConfig::from_toml("[adapt]\nballistic_sample_px = 10.0\n").expect("config");
    let mut agent = Agent::new(config, &sim.info(), 3).expect("agent");
    let targets = table1();
    let mut out = Vec::new();
    let mut samples = 0;
    for k in 0..24 {
        place(&mut sim, &targets[k % targets.len()]);
        let mut before = agent.phase();
        let mut sampled = 0;
        let mut returned = None;
        loop {
            let obs = sim.sense();
            let c = agent.step(&obs);
            sim.act(&c).expect("finite command");
            let now = agent.phase();
            if matches!(before, Phase::FixateBallisticHand { .. })
                && matches!(now, Phase::RefixateTarget { .. })
                && agent.map_stats().forward.samples > samples
            {
                // the posture was sampled with the hand fixated: the 2 px
                // tolerance on 0.5 px of detection noise, at a frame 75 ms
                // old with the arm still (measured at most 1.7 px from the
                // noiseless truth)
                let x = sim.hand_visual_state().expect("hand in view");
                assert!(x.norm() < 3.0, "trial {k}: hand at {x:?} px");
                sampled += 1;
            }
            if matches!(before, Phase::RefixateTarget { .. })
                && matches!(now, Phase::ClosedLoop { .. })
            {
                returned = Some(sim.sense().q_head);
            }
            before = now;
            if let Some(o) = agent.take_outcome() {
                // one sample at the motion's end when it missed by more
                // than 10 px, one when the hand is fixated after the reach
                let missed = o.ballistic_error_px.is_some_and(|e| e > 10.0);
                assert_eq!(sampled, u64::from(missed), "trial {k}: {o:?}");
                // and the closed loop started with the head back where it
                // fixated the target: within the return's 0.05 deg
                // (measured at most 0.013)
                if let (Some(h), Some(q)) = (returned, o.target_q_head) {
                    let off = (h - q).amax().to_degrees();
                    assert!(off < 0.05, "trial {k}: head {off} deg off");
                }
                samples = o.maps.forward.samples;
                out.push(o);
                break;
            }
        }
    }
    // the young maps' reaches miss by more than 10 px (all 24 here): the
    // detour is exercised
    let missed = out
        .iter()
        .filter(|o| o.ballistic_error_px.is_some_and(|e| e > 10.0));
    assert!(missed.count() >= 8, "{out:#?}");
    // and learning to reach is not hurt: the same bar as without the option
    assert_fixates_and_learns(&out, &agent);
}

/// 24 trials over Table 1 (ideal world, seed 3), then the inverse map
/// replaced by one that answers no motion wherever the arm went (and
/// frozen): 8 more trials. `stall_s` as given. Returns the 8 outcomes.
fn reaches_with_a_dead_inverse_map(stall_s: Option<f64>) -> Vec<TrialOutcome> {
    use autoreach_behavior::closed_loop::InverseMap;
    let mut sim = SimHumanoid::james_ideal(3);
    let mut config = AgentConfig::default();
    config.closed_loop.stall_s = stall_s;
    let mut agent = Agent::new(config.clone(), &sim.info(), 3).expect("agent");
    // the postures the reaches visit
    let targets = table1();
    let mut visited = Vec::new();
    for k in 0..24 {
        place(&mut sim, &targets[k % targets.len()]);
        loop {
            let obs = sim.sense();
            let c = agent.step(&obs);
            sim.act(&c).expect("finite command");
            if matches!(agent.phase(), Phase::ClosedLoop { .. }) {
                visited.push((obs.q_arm, obs.q_head));
            }
            if agent.take_outcome().is_some() {
                break;
            }
        }
    }
    let mut dead = InverseMap::new(&config.maps.inverse).expect("map");
    for (i, (q_arm, q_head)) in visited.iter().enumerate().step_by(3) {
        // dx over +-20 px, dq = 0: a map that is sure nothing moves the hand
        let f = |k: usize| ((i * 7 + k * 13) % 41) as f64 - 20.0;
        let dx = Vector3::new(f(0), f(1), f(2) / 4.0);
        dead.train(q_arm, q_head, &dx, &nalgebra::Vector4::zeros())
            .expect("sample");
    }
    *agent.maps_mut().1 = dead;
    agent.freeze_inverse_map(true);
    run_trials(&mut sim, &mut agent, 8)
}

#[test]
fn a_stalled_reach_goes_on_with_the_initialization_map() {
    // the paper's loop follows the dead map's zero answer to the timeout
    // (measured: all 8)
    let off = reaches_with_a_dead_inverse_map(None);
    let reached = |v: &[TrialOutcome]| v.iter().filter(|o| o.success).count();
    assert!(reached(&off) <= 1, "{off:#?}");
    // with the stall rule, 1 s without progress hands the reach to the
    // initialization map, which reaches as it did for the newborn
    // (measured: 7 of 8 within the 8 s timeout)
    let on = reaches_with_a_dead_inverse_map(Some(1.0));
    assert!(reached(&on) >= 6, "{on:#?}");
    for o in on.iter().filter(|o| o.success) {
        assert!(
            o.closed_loop_ticks[0] > 0 && o.closed_loop_ticks[1] > 0,
            "{o:?}"
        );
    }
}
