//! Checkpoints: a run resumed from a mid-run checkpoint continues exactly
//! like the uninterrupted run (perturbations before and after the
//! checkpoint included), and damaged files are typed errors naming the
//! file, never panics.

use autoreach_behavior::{Agent, AgentConfig};
use autoreach_robot::{Body, Perturbation, SimHumanoid};
use autoreach_runtime::checkpoint::{self, CheckpointError, Checkpointer, FORMAT_VERSION};
use autoreach_runtime::lifelong::{self as run, RunCheckpoint, RunProgress, RunSettings, Targets};
use autoreach_runtime::ScheduledPerturbation;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

fn fresh(seed: u64) -> (SimHumanoid, Agent) {
    let sim = SimHumanoid::james(seed);
    let agent = Agent::new(AgentConfig::default(), &sim.info(), seed).expect("agent");
    (sim, agent)
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("autoreach-ckpt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn settings() -> RunSettings {
    RunSettings {
        trials: 40,
        seed: run::target_stream(5),
        targets: Targets::Reaching,
        perturbations: vec![
            // one before the checkpoint at 20 (restored with the body) and
            // one after it (applied by the resumed loop)
            ScheduledPerturbation {
                before_trial: 15,
                perturbation: Perturbation::MarkerShift(Vector3::new(0.0, -0.03, 0.0)),
            },
            ScheduledPerturbation {
                before_trial: 27,
                perturbation: Perturbation::Recalibration {
                    seed: 9,
                    sigma: 0.02,
                },
            },
        ],
        ..RunSettings::default()
    }
}

#[test]
fn a_run_resumed_from_a_mid_run_checkpoint_equals_the_uninterrupted_run() {
    let dir = temp_dir("resume");
    let ckpt = Checkpointer::in_dir(&dir, 10);
    let copy = dir.join("at20.bin");
    let (mut sim, mut agent) = fresh(2);
    let mut progress = RunProgress::new(settings(), sim.time());
    // after trial 30 is recorded, the file still holds the state after 20
    let full = run::run_resumable(
        &mut sim,
        &mut agent,
        &mut progress,
        Some(&ckpt),
        |_, rows| {
            if rows.trials() == 30 {
                std::fs::copy(ckpt.path(), &copy).expect("copy checkpoint");
            }
        },
    )
    .expect("run");
    let full_rows = progress.rows.clone();

    // the same run without checkpointing: checkpointing changes nothing
    let (mut sim2, mut agent2) = fresh(2);
    let (plain_rows, _) = run::run(&mut sim2, &mut agent2, &settings(), |_, _| {}).expect("run");
    assert_eq!(plain_rows, full_rows);

    let c = RunCheckpoint::load(&Checkpointer::new(&copy, 0)).expect("load");
    // any simulator will do: the checkpoint restores its whole state
    let mut c_sim = SimHumanoid::james(99);
    let (mut c_agent, mut c_progress) = c.restore(&mut c_sim).expect("restore");
    assert_eq!(c_progress.trials_done(), 20);
    assert_eq!(c_agent.trials_done(), 20);
    assert_eq!(c_progress.rows[..], full_rows[..20]);
    let resumed = run::run_resumable(&mut c_sim, &mut c_agent, &mut c_progress, None, |_, _| {})
        .expect("resume");
    assert_eq!(c_progress.rows, full_rows);
    // everything but the wall-clock fields
    assert_eq!(resumed.control_ticks, full.control_ticks);
    assert_eq!(resumed.body_time_s, full.body_time_s);
    assert_eq!(resumed.success_rate_by_block, full.success_rate_by_block);
    assert_eq!(
        resumed.ballistic_error_px_by_block,
        full.ballistic_error_px_by_block
    );
    assert_eq!(resumed.fwd_error_deg_by_block, full.fwd_error_deg_by_block);
    // the body carried on from the same true state, perturbed twice
    assert_eq!(c_sim.time(), sim.time());
    assert_eq!(c_sim.hand_position(), sim.hand_position());
    assert_eq!(c_sim.description(), sim.description());
    assert_ne!(c_sim.description(), c_sim.nominal());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A real checkpoint of a run after 3 trials.
fn small_checkpoint(path: &Path) -> Vec<u8> {
    let (mut sim, mut agent) = fresh(1);
    let mut progress = RunProgress::new(
        RunSettings {
            trials: 3,
            ..RunSettings::default()
        },
        sim.time(),
    );
    run::run_resumable(&mut sim, &mut agent, &mut progress, None, |_, _| {}).expect("run");
    run::save_checkpoint(&Checkpointer::new(path, 1), &sim, &agent, &progress).expect("save");
    std::fs::read(path).expect("read back")
}

#[test]
fn damaged_checkpoints_are_typed_errors_naming_the_file() {
    let dir = temp_dir("damaged");
    let path = dir.join("checkpoint.bin");
    let good = small_checkpoint(&path);
    let named = |e: &CheckpointError| e.to_string().contains(&*path.to_string_lossy());
    let decode = |b: &[u8]| checkpoint::decode::<RunCheckpoint>(&path, RunCheckpoint::KIND, b);
    assert!(decode(&good).is_ok());
    // no temporary file is left behind by the atomic write
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .expect("list")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name() != "checkpoint.bin")
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // every truncation (a crash mid-write without the rename) is an error
    for n in 0..good.len() {
        match decode(&good[..n]) {
            Err(e @ (CheckpointError::Truncated { .. } | CheckpointError::Foreign { .. })) => {
                assert!(named(&e), "{e}")
            }
            other => panic!("prefix of {n} bytes: {other:?}"),
        }
    }
    // any single flipped byte of the checksum or the payload is caught,
    // spread over the file (the header's kind and job tags are checked by
    // name where a reader expects them)
    let u16_at = |i: usize| usize::from(u16::from_le_bytes([good[i], good[i + 1]]));
    let kind_end = 22 + u16_at(20);
    let checksum_end = kind_end + 2 + u16_at(kind_end) + 16;
    for i in (checksum_end - 1..good.len()).step_by(97) {
        let mut b = good.clone();
        b[i] ^= 0x01;
        match decode(&b) {
            Err(e @ CheckpointError::Corrupt { .. }) => assert!(named(&e)),
            other => panic!("flip at {i}: {other:?}"),
        }
    }
    let mut b = good.clone();
    b.extend_from_slice(b"junk");
    assert!(matches!(decode(&b), Err(CheckpointError::Corrupt { .. })));
    let mut b = good.clone();
    b[16..20].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    match decode(&b) {
        Err(e @ CheckpointError::Version { found, .. }) => {
            assert_eq!(found, FORMAT_VERSION + 1);
            assert!(named(&e));
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        decode(b"PK\x03\x04 a zip file, not ours"),
        Err(CheckpointError::Foreign { .. })
    ));
    // the right file read as another kind of state
    match checkpoint::decode::<RunCheckpoint>(&path, "reaching", &good) {
        Err(e @ CheckpointError::Kind { .. }) => {
            assert!(e.to_string().contains("`run`") && named(&e), "{e}")
        }
        other => panic!("{other:?}"),
    }
    let missing = dir.join("nothing.bin");
    match checkpoint::load::<RunCheckpoint>(&missing, RunCheckpoint::KIND) {
        Err(e @ CheckpointError::Missing { .. }) => {
            assert!(e.to_string().contains("nothing.bin"))
        }
        other => panic!("{other:?}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Drives `fresh` to the end checkpointing every `every` units, copies the
/// latest checkpoint when unit `at` is done (progress is reported before
/// that unit's own checkpoint, so the copy is of an earlier one), resumes
/// from the copy, and returns (uninterrupted, resumed, copy path).
fn resumed_job<J: autoreach_experiments::job::Job + Clone>(
    name: &str,
    fresh: J,
    every: u64,
    at: u64,
) -> (J, J, PathBuf)
where
    J::Error: std::fmt::Debug,
{
    use autoreach_experiments::job;
    let dir = temp_dir(name);
    let ckpt = Checkpointer::new(dir.join("job.bin"), every);
    let copy = dir.join("copy.bin");
    let full = job::drive(fresh, Some(&ckpt), &|done, _| {
        if done == at {
            std::fs::copy(ckpt.path(), &copy).expect("copy the checkpoint");
        }
    })
    .expect("uninterrupted");
    let loaded: J = job::load(&Checkpointer::new(&copy, 0)).expect("load the copy");
    let resumed = job::drive(loaded, None, &|_, _| {}).expect("resumed");
    (full, resumed, copy)
}

#[test]
fn experiment_jobs_resumed_mid_way_equal_the_uninterrupted_ones() {
    use autoreach_experiments::job;
    use autoreach_experiments::probes_rotation::{RotationJob, RotationSettings};
    use autoreach_experiments::reaching::{ReachingJob, ReachingSettings};
    // reaching (quick: 300 trials, shift at 125, recalibrations at 200 and
    // 250): the copy at 140 is past the shift and before both
    // recalibrations, with probes on either side (the copy is of trial 140)
    let s = ReachingSettings::quick();
    let (full, resumed, copy) =
        resumed_job("reaching", ReachingJob::new(&s, 2).expect("job"), 20, 141);
    assert_eq!(resumed.records(), full.records());
    // a reaching checkpoint is not a rotation job: a typed error
    match job::load::<RotationJob>(&Checkpointer::new(&copy, 0)) {
        Err(CheckpointError::Kind {
            found, expected, ..
        }) => {
            assert_eq!(
                (found.as_str(), expected.as_str()),
                ("reaching", "rotation")
            );
        }
        Err(other) => panic!("expected a kind error, got {other}"),
        Ok(_) => panic!("a reaching checkpoint loaded as a rotation job"),
    }
    // rotation: resumed inside the training run (copy of unit 20) and,
    // separately, after the first rotated test iteration (unit 41)
    let r = RotationSettings {
        train_trials: 40,
        iterations: 3,
        ..RotationSettings::quick()
    };
    for (every, at) in [(20, 21), (1, 42)] {
        let job = RotationJob::new(&r, 3).expect("job");
        let (full, resumed, _) = resumed_job("rotation", job, every, at);
        assert_eq!(resumed.records(), full.records(), "resumed at unit {at}");
    }
}
