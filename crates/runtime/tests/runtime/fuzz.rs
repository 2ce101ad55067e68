//! Fuzzing of run configuration files (the agent's tables and the
//! `[[perturbations]]` schedule, through `RunConfig::from_toml`) and of run
//! checkpoints (`checkpoint::decode` of a `RunCheckpoint`), as `autoreach
//! run --config` and `autoreach run --resume` read them. Seeds come from
//! the real code: the default configuration, a schedule of every kind, and
//! a checkpoint written by a real two-trial run of the simulated humanoid.
//! An accepted configuration builds an agent and applies its schedule to a
//! simulator; an accepted checkpoint is restored into a simulator. No input may panic, take longer than
//! the harness's time bound or hold more than its heap bound
//! (autoreach_fuzzing::MAX_LIVE_BYTES, MAX_INPUT_TIME). The long mode:
//! `AUTOREACH_FUZZ_SECS=600 cargo test --release -p autoreach-runtime --test runtime fuzz_configs -- --nocapture`
//! (and `fuzz_checkpoints`).

use std::path::Path;
use std::sync::OnceLock;

use autoreach_behavior::{Agent, AgentConfig};
use autoreach_fuzzing as fuzz;
use autoreach_robot::{Body, BodyDescription, BodyInfo, SimHumanoid};
use autoreach_runtime::checkpoint::{self, Checkpointer};
use autoreach_runtime::lifelong::{self as run, RunProgress, RunSettings};
use autoreach_runtime::{RunCheckpoint, RunConfig};
use rand::Rng;

fn corpus_dir(target: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz-corpus")
        .join(target)
}

/// The simulated humanoid `james`, built once (cloned per input).
fn james() -> &'static (SimHumanoid, BodyInfo) {
    static SIM: OnceLock<(SimHumanoid, BodyInfo)> = OnceLock::new();
    SIM.get_or_init(|| {
        let sim = SimHumanoid::new(BodyDescription::james(), 1);
        let info = sim.info();
        (sim, info)
    })
}

/// Every perturbation kind once (the schedule format's own example).
const SCHEDULE: &str = r#"
[[perturbations]]
trial = 500
kind = "marker_shift"
offset_m = [0.0, 0.0, 0.06]

[[perturbations]]
trial = 800
kind = "recalibration"
sigma_deg = 1.0

[[perturbations]]
trial = 801
kind = "recalibration"
sigma_deg = 2.0
seed = 7

[[perturbations]]
trial = 300
kind = "visual_rotation"
angle_deg = 45.0

[[perturbations]]
trial = 900
kind = "link_length"
link = "forearm"
length_m = 0.16

[[perturbations]]
trial = 950
kind = "camera_offset"
left_px = [3.0, 0.0]
right_px = [0.0, -2.0]
"#;

fn config_seeds() -> Vec<Vec<u8>> {
    let default = AgentConfig::default().to_toml().expect("default config");
    let mut lwpr = AgentConfig::default().with_learner(autoreach_learn::LearnerKind::Lwpr);
    lwpr.gaze.sign = Some([1.0, -1.0, -1.0]);
    lwpr.gaze.search_points_deg = Some(vec![[-40.0, 0.0], [10.0, -5.0]]);
    let lwpr = lwpr.to_toml().expect("config");
    let generated = vec![
        format!("{default}\n{SCHEDULE}").into_bytes(),
        lwpr.into_bytes(),
        SCHEDULE.as_bytes().to_vec(),
        b"[closed_loop]\ngain = 4.0\n".to_vec(),
    ];
    fuzz::corpus(generated, &corpus_dir("config"))
}

/// Reads a configuration; an accepted one builds the agent for `james` and
/// applies its schedule to a simulator, as a run does.
fn config_exec(bytes: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return false;
    };
    let Ok(c) = RunConfig::from_toml(text) else {
        return false;
    };
    let (sim, info) = james();
    let schedule = c.schedule(3);
    let _ = Agent::new(c.agent, info, 3);
    let mut sim = sim.clone();
    let trials = schedule.last().map_or(0, |p| p.before_trial);
    for trial in schedule
        .iter()
        .map(|p| p.before_trial)
        .filter(|&t| t <= trials)
    {
        let _ = run::apply_scheduled(&mut sim, &schedule, trial);
    }
    let _ = sim.sense();
    true
}

fn mutate_config(rng: &mut fuzz::FuzzRng, seed: &[u8]) -> Vec<u8> {
    if rng.random_bool(0.6) {
        fuzz::mutate_toml(rng, seed)
    } else {
        fuzz::mutate_text(rng, seed)
    }
}

#[test]
fn fuzz_configs() {
    let settings = fuzz::Settings::from_env(1500);
    let report = fuzz::run(
        "config",
        settings,
        &config_seeds(),
        mutate_config,
        config_exec,
    );
    assert!(report.accepted >= 4, "{report:?}");
    fuzz::assert_clean(&report);
}

/// The bytes of a real run checkpoint: `james` and the default agent,
/// checkpointed after each of two trials.
fn real_checkpoint() -> Vec<u8> {
    let dir = std::env::temp_dir().join(format!("autoreach-fuzz-ckpt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut sim = james().0.clone();
    let mut agent = Agent::new(AgentConfig::default(), &james().1, 5).expect("agent");
    let settings = RunSettings {
        trials: 2,
        seed: 5,
        ..RunSettings::default()
    };
    let mut progress = RunProgress::new(settings, sim.time());
    let ckpt = Checkpointer::in_dir(&dir, 1);
    run::run_resumable(&mut sim, &mut agent, &mut progress, Some(&ckpt), |_, _| {})
        .expect("two trials");
    let bytes = std::fs::read(ckpt.path()).expect("checkpoint written");
    let _ = std::fs::remove_dir_all(&dir);
    bytes
}

/// Offset of the payload in a checkpoint of kind `run` (see the layout in
/// `checkpoint`): magic 16, version 4, kind length 2 + 3, length 8, sum 8.
const PAYLOAD_AT: usize = 16 + 4 + 2 + 3 + 16;

/// Rewrites the length and checksum of a checkpoint to match its payload,
/// so that mutants reach the payload decoder instead of stopping at the
/// checksum.
fn reseal(b: &mut [u8]) {
    if b.len() < PAYLOAD_AT {
        return;
    }
    let len = (b.len() - PAYLOAD_AT) as u64;
    let sum = fuzz::fnv1a64(&b[PAYLOAD_AT..]);
    b[PAYLOAD_AT - 16..PAYLOAD_AT - 8].copy_from_slice(&len.to_le_bytes());
    b[PAYLOAD_AT - 8..PAYLOAD_AT].copy_from_slice(&sum.to_le_bytes());
}

fn mutate_checkpoint(rng: &mut fuzz::FuzzRng, seed: &[u8]) -> Vec<u8> {
    let mut b = fuzz::mutate_bytes(rng, seed);
    // mostly a consistent header over a mutated payload; sometimes raw
    if rng.random_bool(0.85) && seed.len() >= PAYLOAD_AT {
        let mut head = seed[..PAYLOAD_AT].to_vec();
        let payload = fuzz::mutate_bytes(rng, &seed[PAYLOAD_AT..]);
        head.extend_from_slice(&payload);
        b = head;
        reseal(&mut b);
    }
    b
}

/// Decodes a run checkpoint; an accepted one has its body state restored
/// into a simulator (`SimHumanoid::from_state`), as a resumed run does.
/// Not stepped: a payload re-sealed with a valid checksum is tampering,
/// which the checksum does not claim to detect, and the simulator and the
/// agent do not re-validate a decoded state (see docs/design.md, section
/// Fuzzing).
fn checkpoint_exec(bytes: &[u8]) -> bool {
    let Ok(c) =
        checkpoint::decode::<RunCheckpoint>(Path::new("fuzz.bin"), RunCheckpoint::KIND, bytes)
    else {
        return false;
    };
    let mut sim = james().0.clone();
    if let Ok((mut agent, progress)) = c.restore(&mut sim) {
        let _ = (progress.trials_done(), agent.map_stats(), sim.time());
        // a restored state must also run (restore re-validates the agent
        // and the body): a few hundred control ticks, a few ms
        for _ in 0..300 {
            let obs = sim.sense();
            let cmd = agent.step(&obs);
            let _ = sim.act(&cmd);
            if agent.take_outcome().is_some() {
                break;
            }
        }
    }
    true
}

#[test]
fn fuzz_checkpoints() {
    let settings = fuzz::Settings::from_env(3000);
    let seeds = fuzz::corpus(vec![real_checkpoint()], &corpus_dir("checkpoint"));
    let report = fuzz::run(
        "checkpoint",
        settings,
        &seeds,
        mutate_checkpoint,
        checkpoint_exec,
    );
    assert!(report.accepted >= 1, "{report:?}");
    fuzz::assert_clean(&report);
}

/// Found by fuzzing (corpus file config/huge-init-d-of-1e308.toml): the
/// configuration was written back as TOML text and parsed again for the
/// agent, and each 1e308 became 300-odd digits: 53 MiB of heap for a 118
/// KB file. Read straight from the parsed tables it is refused, naming the
/// field, within 100 bytes of heap per byte of the file (the parse tree
/// itself takes about 45).
#[test]
fn a_huge_array_of_huge_numbers_is_refused_without_a_heap_blowup() {
    let default = AgentConfig::default().to_toml().expect("default config");
    let at = default.find("[maps.forward]").expect("forward map table");
    let line = at + default[at..].find("\ninit_d = ").expect("init_d") + 1;
    let end = line + default[line..].find('\n').expect("line end");
    let big = vec!["1e308"; 20_000].join(",");
    let text = format!("{}init_d = [{big}]{}", &default[..line], &default[end..]);
    refused_within_heap(&text, "maps.forward.init_d");
}

/// `text` is refused with an error naming `names`, its parse peaking below
/// 100 bytes of heap per input byte (the parse tree's own ~45 bytes per
/// byte, and room to spare).
fn refused_within_heap(text: &str, names: &str) {
    let mut result = None;
    let info = fuzz::allocation_counter::measure(|| result = Some(RunConfig::from_toml(text)));
    let e = result
        .expect("ran")
        .expect_err("an array of the wrong length");
    assert!(e.to_string().contains(names), "{e}");
    let per_byte = info.bytes_max as f64 / text.len() as f64;
    assert!(
        per_byte < 100.0,
        "{} bytes of heap for {} bytes",
        info.bytes_max,
        text.len()
    );
}

/// Found by fuzzing (seed 2026, input 1257587 of `fuzz_configs`): the same
/// blow-up in the schedule, written back as text before it was checked: an
/// `offset_m` of 21 000 copies of 5e-324 (130 KB) took 52 MiB. It is now
/// refused, naming the entry, before any text is written.
#[test]
fn a_huge_schedule_array_is_refused_without_a_heap_blowup() {
    let tiny = vec!["5e-324"; 20_000].join(",");
    let text =
        format!("[[perturbations]]\ntrial = 1\nkind = \"marker_shift\"\noffset_m = [{tiny}]\n");
    refused_within_heap(&text, "perturbation schedule");
}
