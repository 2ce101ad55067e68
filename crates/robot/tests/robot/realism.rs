//! The imperfect world of the default `bodies/james.toml`: actuator dynamics
//! (first-order velocity response, velocity noise), sensing latency
//! (delivered detections, exposure-time jitter, late encoders), each
//! optional, deterministic per seed and carried through a checkpoint.

use super::common::{fixate_hand, scene};
use autoreach_robot::{Body, BodyDescription, Command, Observation, SimHumanoid, VisionMode};
use nalgebra::{Vector3, Vector4};

fn realistic() -> BodyDescription {
    BodyDescription::james()
}

#[test]
fn james_is_the_realistic_world_and_james_ideal_the_ideal_one() {
    let r = realistic();
    let s = r.sensing.expect("[sensing]");
    let a = r.actuators.expect("[actuators]");
    // about one 15 fps frame period plus a few ms of processing
    assert!(s.vision_delay > 1.0 / 15.0 && s.vision_delay < 0.1);
    assert!((1..=2).contains(&s.encoder_delay_ticks));
    // shoulder slower than elbow, neck faster than the arm
    let (arm, head) = (a.arm_time_constant, a.head_time_constant);
    assert!(arm[0] > arm[3] && arm[1] > arm[3]);
    assert!(head
        .iter()
        .all(|&h| h < arm.iter().cloned().fold(f64::MAX, f64::min)));
    // image-based attention is the default vision
    assert_eq!(r.vision_mode, VisionMode::Render);
    // apart from the two sections, the vision mode and the name it is the
    // ideal james, which has neither section
    let mut same = r.clone();
    same.sensing = None;
    same.actuators = None;
    same.vision_mode = VisionMode::Oracle;
    same.name = "james-ideal".into();
    assert_eq!(same, BodyDescription::james_ideal());
    let j = BodyDescription::james_ideal();
    assert!(j.sensing.is_none() && j.actuators.is_none());
}

#[test]
fn bad_sensing_and_actuator_values_name_the_field() {
    // the ideal james has neither section, so each can be added once
    let base = autoreach_robot::JAMES_IDEAL_TOML;
    let with = |extra: &str| BodyDescription::from_toml(&format!("{base}\n{extra}"));
    let e = with("[actuators]\narm_time_constant_ms = [60.0, 55.0, -1.0, 35.0]\nhead_time_constant_ms = [15.0, 25.0, 25.0]\nvelocity_noise = 0.03\nvelocity_noise_correlation_ms = 150.0\n")
        .expect_err("negative time constant");
    assert_eq!(
        e.to_string(),
        "actuators.arm_time_constant_ms[2] must be in [0, 2000] ms, got -1"
    );
    let e = with(
        "[sensing]\nvision_delay_ms = 75.0\nvision_jitter_ms = 20.0\nencoder_delay_ticks = 1\n",
    )
    .expect_err("jitter above a tenth of the frame period");
    assert!(
        e.to_string()
            .starts_with("sensing.vision_jitter_ms must be in [0, 6.6"),
        "{e}"
    );
    let e = with("[sensing]\nvision_delay_ms = 75.0\nvision_jitter_ms = 2.0\n")
        .expect_err("missing field");
    assert!(e.to_string().contains("encoder_delay_ticks"), "{e}");
}

/// Shoulder pitch motor angle (rad) after each of `n` ticks of `cmd`.
fn trace(body: BodyDescription, cmd: &Command, n: usize) -> Vec<f64> {
    let mut sim = SimHumanoid::new(body, 7);
    (0..n)
        .map(|_| {
            sim.act(cmd).expect("finite");
            sim.arm_motor_angles()[0]
        })
        .collect()
}

#[test]
fn a_velocity_step_reaches_63_percent_after_one_time_constant() {
    let mut body = realistic();
    let mut a = body.actuators.expect("[actuators]");
    a.velocity_noise = 0.0;
    body.actuators = Some(a);
    let dt = body.control_dt;
    let u = -0.2; // rad/s, well inside the 60 deg/s limit
    let mut sim = SimHumanoid::new(body.clone(), 7);
    let cmd = Command {
        qdot_arm: Vector4::repeat(u),
        qdot_head: Vector3::repeat(0.2),
    };
    let mut prev = (sim.arm_motor_angles(), sim.head_angles());
    let taus: Vec<f64> = a
        .arm_time_constant
        .iter()
        .chain(&a.head_time_constant)
        .copied()
        .collect();
    let mut ratio = vec![Vec::new(); 7];
    for _ in 0..200 {
        sim.act(&cmd).expect("finite");
        let (arm, head) = (sim.arm_motor_angles(), sim.head_angles());
        let hv = [
            head.vergence - prev.1.vergence,
            -(head.yaw - prev.1.yaw), // yaw encoder sign -1
            head.pitch - prev.1.pitch,
        ];
        for i in 0..4 {
            ratio[i].push((arm[i] - prev.0[i]) / (u * dt));
        }
        for i in 0..3 {
            ratio[4 + i].push(hv[i] / (0.2 * dt));
        }
        prev = (arm, head);
    }
    for (i, tau) in taus.iter().enumerate() {
        let r = &ratio[i];
        // not at once: the first tick moves at most dt / tau of the step
        assert!(
            r[0] < 1.05 * dt / tau && r[0] > 0.0,
            "joint {i}: first tick {}",
            r[0]
        );
        // after one time constant 1 - 1/e = 63.2%; +-2 points covers a
        // time constant that is not a whole number of 5 ms ticks
        let k = (tau / dt).round() as usize - 1;
        assert!(
            (r[k] - 0.632).abs() < 0.02,
            "joint {i}: {} after {tau} s",
            r[k]
        );
        // and it settles on the command
        assert!((r[199] - 1.0).abs() < 1e-6, "joint {i}: {}", r[199]);
    }
    // without [actuators] the command is the velocity in the same tick
    let mut ideal = body;
    ideal.actuators = None;
    let q0 = SimHumanoid::new(ideal.clone(), 7).arm_motor_angles()[0];
    let t = trace(ideal, &cmd, 1);
    assert!(((t[0] - q0) / (u * dt) - 1.0).abs() < 1e-9);
}

#[test]
fn velocity_noise_is_a_few_percent_and_seeded() {
    let body = realistic();
    let a = body.actuators.expect("[actuators]");
    let dt = body.control_dt;
    let u = -0.05;
    let cmd = Command {
        qdot_arm: Vector4::new(u, 0.0, 0.0, 0.0),
        qdot_head: Vector3::zeros(),
    };
    // 10 s (0.5 rad of shoulder pitch, inside its range from rest)
    let q = trace(body.clone(), &cmd, 2000);
    let r: Vec<f64> = q
        .windows(2)
        .skip(200)
        .map(|w| (w[1] - w[0]) / (u * dt))
        .collect();
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    let sd = (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / r.len() as f64).sqrt();
    // ~60 correlation times of 150 ms: the s.d. estimate is within about
    // +-25% (3 sigma) of the configured 3%, the mean within 1.5% of 1
    assert!(
        (sd - a.velocity_noise).abs() < 0.25 * a.velocity_noise,
        "s.d. {sd}"
    );
    assert!((mean - 1.0).abs() < 0.015, "mean {mean}");
    assert_eq!(q, trace(body.clone(), &cmd, 2000), "same seed, same motion");
    let mut other = SimHumanoid::new(body, 8);
    let q8: Vec<f64> = (0..2000)
        .map(|_| {
            other.act(&cmd).expect("finite");
            other.arm_motor_angles()[0]
        })
        .collect();
    assert_ne!(q, q8, "the noise depends on the seed");
}

#[test]
fn a_moved_target_shows_up_only_after_the_vision_delay() {
    let mut body = realistic();
    body.pixel_noise = 0.0;
    let s = body.sensing.expect("[sensing]");
    let dt = body.control_dt;
    let mut sim = scene(body, 2, Vector3::zeros(), 4);
    fixate_hand(&mut sim);
    let still = Command::default();
    for _ in 0..100 {
        sim.act(&still).expect("finite");
    }
    let before = sim.sense().vision.expect("frames by now").target;
    let t_move = sim.time();
    let p = sim.target().expect("target");
    sim.set_target(Some(p + Vector3::new(0.0, 0.02, 0.0)));
    let mut seen = None;
    let mut seq = sim.sense().vision.map(|f| f.seq);
    for _ in 0..100 {
        sim.act(&still).expect("finite");
        let o = sim.sense();
        let f = o.vision.expect("frame");
        if Some(f.seq) == seq {
            continue;
        }
        seq = Some(f.seq);
        // a frame is delivered vision_delay after its exposure (to a tick)
        assert!(
            (o.time - f.time - s.vision_delay).abs() <= dt + 1e-9,
            "{} {}",
            o.time,
            f.time
        );
        if f.target != before {
            seen = Some((o.time, f.time));
            break;
        }
    }
    let (t_seen, exposed) = seen.expect("the move shows up");
    assert!(
        exposed >= t_move,
        "exposed {exposed} before the move at {t_move}"
    );
    assert!(
        t_seen >= t_move + s.vision_delay,
        "seen {t_seen}, moved {t_move}"
    );
    // the first frame exposed after the move: within a frame period (+
    // 3 s.d. of jitter and a tick) of the delay
    let late = s.vision_delay + 1.0 / 15.0 + 3.0 * s.vision_jitter + dt;
    assert!(
        t_seen <= t_move + late + 1e-9,
        "seen {t_seen}, moved {t_move}"
    );
}

#[test]
fn frames_keep_their_jittered_exposure_times_at_the_vision_rate() {
    let body = realistic();
    let s = body.sensing.expect("[sensing]");
    let mut sim = scene(body, 2, Vector3::zeros(), 5);
    let mut times = Vec::new();
    for _ in 0..(200 * 20) {
        sim.act(&Command::default()).expect("finite");
        if let Some(f) = sim.sense().vision {
            if times.last().is_none_or(|&(q, _)| q != f.seq) {
                times.push((f.seq, f.time));
            }
        }
    }
    // consecutive, 15 per second
    assert!(times.windows(2).all(|w| w[1].0 == w[0].0 + 1));
    assert!((299..=301).contains(&times.len()), "{}", times.len());
    // exposure off its slot by the jitter: s.d. within 25% of 2 ms
    let dev: Vec<f64> = times
        .iter()
        .skip(1)
        .map(|&(k, t)| t - k as f64 / 15.0)
        .collect();
    let sd = (dev.iter().map(|d| d * d).sum::<f64>() / dev.len() as f64).sqrt();
    assert!(
        (sd - s.vision_jitter).abs() < 0.25 * s.vision_jitter,
        "{sd}"
    );
    assert!(dev.iter().all(|d| d.abs() <= 3.0 * s.vision_jitter + 1e-12));
}

#[test]
fn encoders_read_the_configured_number_of_ticks_late() {
    let body = realistic();
    let d = body.sensing.expect("[sensing]").encoder_delay_ticks as usize;
    let dt = body.control_dt;
    let mut sim = SimHumanoid::new(body.clone(), 3);
    let cmd = Command {
        qdot_arm: Vector4::repeat(0.3),
        qdot_head: Vector3::repeat(0.3),
    };
    let mut truth = vec![body.encode_arm(&sim.arm_motor_angles())];
    for k in 1..50 {
        sim.act(&cmd).expect("finite");
        truth.push(body.encode_arm(&sim.arm_motor_angles()));
        let o = sim.sense();
        let lag = d.min(k);
        assert!((o.q_arm - truth[k - lag]).amax() < 1e-12, "tick {k}");
        assert!((o.time - o.encoder_time - lag as f64 * dt).abs() < 1e-12);
        if k > d {
            assert!((o.q_arm - truth[k]).amax() > 1e-4, "moving: late differs");
        }
    }
}

fn realistic_run(
    seed: u64,
    sim: Option<SimHumanoid>,
    ticks: u32,
) -> (SimHumanoid, Vec<Observation>) {
    let mut sim = sim.unwrap_or_else(|| {
        let mut body = realistic();
        body.vision_mode = VisionMode::Oracle;
        scene(body, 3, Vector3::new(0.0, 0.03, -0.02), seed)
    });
    let obs = (0..ticks)
        .map(|k| {
            let s = (f64::from(k) * 0.05).sin();
            let cmd = Command {
                qdot_arm: Vector4::new(0.3 * s, -0.2 * s, 0.1, 0.2 * s),
                qdot_head: Vector3::new(0.01, 0.05 * s, 0.0),
            };
            sim.act(&cmd).expect("finite");
            sim.sense()
        })
        .collect();
    (sim, obs)
}

#[test]
fn the_realistic_world_is_deterministic_per_seed() {
    let (_, a) = realistic_run(11, None, 400);
    assert_eq!(a, realistic_run(11, None, 400).1);
    assert_ne!(
        a,
        realistic_run(12, None, 400).1,
        "noise must depend on the seed"
    );
}

#[test]
fn a_checkpointed_realistic_simulator_resumes_identically() {
    // 313 ticks: mid-frame, with a frame exposed and not yet delivered,
    // actuators moving, encoder history full
    let (sim, _) = realistic_run(21, None, 313);
    let bytes = postcard::to_allocvec(&sim).expect("serialises");
    let back: SimHumanoid = postcard::from_bytes(&bytes).expect("deserialises");
    let (_, straight) = realistic_run(21, Some(sim), 500);
    let (_, resumed) = realistic_run(21, Some(back), 500);
    assert_eq!(straight, resumed);
}
