//! The runtime on a body that is not the simulated humanoid, perturbation
//! schedules read from TOML, and run configuration files.

#[path = "runtime/fuzz.rs"]
mod fuzz;
#[path = "runtime/toy.rs"]
mod toy;

use autoreach_behavior::{Agent, AgentConfig};
use autoreach_robot::{Body, Perturbation};
use autoreach_runtime::lifelong::{self as run, RunSettings};
use autoreach_runtime::schedule;
use autoreach_runtime::{RunConfig, ScheduledPerturbation};
use toy::ToyBody;

/// The agent for the toy: the paper's defaults; the toy's own synergies,
/// gaze signs and search pattern come through its `BodyInfo`.
fn toy_agent(body: &ToyBody, seed: u64) -> Agent {
    let mut c = AgentConfig::default();
    c.gaze.search_vergence_deg = 14.0;
    Agent::new(c, &body.info(), seed).expect("agent for the toy body")
}

fn success_rate(rows: &[run::TrialRow]) -> f64 {
    rows.iter().filter(|r| r.success).count() as f64 / rows.len() as f64
}

#[test]
fn the_runtime_learns_to_reach_on_a_body_that_is_not_the_simulator() {
    let mut body = ToyBody::new(3, true);
    let mut agent = toy_agent(&body, 3);
    let settings = RunSettings {
        trials: 200,
        seed: 17,
        ..RunSettings::default()
    };
    let (rows, summary) = run::run(&mut body, &mut agent, &settings, |_, _| {}).expect("run");
    assert_eq!(rows.len(), 200);
    // Learning, not luck: the ballistic error with the learned forward map
    // (last block, alpha ~ 0) must be well under that of the synergies
    // (first block, alpha ~ 1): at least halved, as on the humanoid.
    let b = &summary.ballistic_error_px_by_block;
    let (first, last) = (
        b[0].expect("first block"),
        b[b.len() - 1].expect("last block"),
    );
    assert!(
        last < 0.5 * first,
        "ballistic px: first block {first:.1}, last {last:.1}"
    );
    // And the reaches succeed once the maps are learned: the humanoid's bar
    // (>= 0.95 from trial 100 on) holds for any body the agent fits.
    let late = success_rate(&rows[100..]);
    assert!(late >= 0.95, "success on trials 100-200: {late:.3}");
    // the ground truth came from the toy's own World
    assert!(rows.iter().all(|r| r.target_reachable == Some(true)));
}

#[test]
fn without_a_world_the_runtime_records_no_ground_truth_and_still_runs() {
    let mut body = ToyBody::new(4, false);
    let mut agent = toy_agent(&body, 4);
    let settings = RunSettings {
        trials: 30,
        ..RunSettings::default()
    };
    let (rows, _) = run::run(&mut body, &mut agent, &settings, |_, _| {}).expect("run");
    assert_eq!(rows.len(), 30);
    assert!(rows
        .iter()
        .all(|r| r.target_reachable.is_none() && r.ballistic_error_px.is_none()));
    // the targets it records are the ones it fixated (the experimenter's)
    assert!(rows.iter().any(|r| r.target_yaw_deg.is_some()));
    assert!(rows.iter().any(|r| r.success), "no trial succeeded");
    // and a schedule cannot be applied to a body that has no world
    let mut settings = settings;
    settings.trials = 32;
    settings.perturbations = vec![ScheduledPerturbation {
        before_trial: 31,
        perturbation: Perturbation::VisualRotation(0.5),
    }];
    let mut progress = run::RunProgress::new(settings, body.time());
    let err = run::run_resumable(&mut body, &mut agent, &mut progress, None, |_, _| {})
        .expect_err("perturbation without a world");
    assert!(err.to_string().contains("before trial 31"), "{err}");
}

/// A driver that loses its robot after `after` ticks.
struct Failing {
    inner: ToyBody,
    ticks: u64,
    after: u64,
}

impl Body for Failing {
    fn info(&self) -> autoreach_robot::BodyInfo {
        self.inner.info()
    }
    fn sense(&self) -> autoreach_robot::Observation {
        self.inner.sense()
    }
    fn act(&mut self, c: &autoreach_robot::Command) -> Result<(), autoreach_robot::BodyError> {
        self.ticks += 1;
        self.inner.act(c)
    }
    fn time(&self) -> f64 {
        self.inner.time()
    }
    fn world(&self) -> Option<&dyn autoreach_robot::World> {
        self.inner.world()
    }
    fn world_mut(&mut self) -> Option<&mut dyn autoreach_robot::World> {
        self.inner.world_mut()
    }
    fn fault(&self) -> Option<String> {
        (self.ticks >= self.after).then(|| "connection lost".to_string())
    }
}

#[test]
fn a_body_that_fails_ends_the_run_at_once_with_its_reason() {
    let inner = ToyBody::new(5, true);
    let mut agent = toy_agent(&inner, 5);
    let mut body = Failing {
        inner,
        ticks: 0,
        after: 3000,
    };
    let settings = RunSettings {
        trials: 1000,
        ..RunSettings::default()
    };
    let err = run::run(&mut body, &mut agent, &settings, |_, _| {}).expect_err("fault");
    assert!(
        matches!(err, run::RunError::Body { .. }) && err.to_string().contains("connection lost"),
        "{err}"
    );
    // stopped on the failing tick itself, not at the end of its trial
    assert_eq!(body.ticks, 3000);
}

#[test]
fn an_edited_checkpoint_that_passes_its_checksum_is_refused_not_a_panic() {
    use autoreach_runtime::checkpoint::Checkpointer;
    let body = ToyBody::new(6, true);
    let agent = toy_agent(&body, 6);
    // the forward map's input scales cut to one element: every prediction
    // would index past it
    let mut v = serde_json::to_value(&agent).expect("agent as JSON");
    let norm_in = v
        .pointer_mut("/models/forward/rfwr/params/norm_in")
        .expect("the forward map's input scales");
    *norm_in = serde_json::json!([1.0]);
    let edited: Agent = serde_json::from_value(v).expect("still decodes");
    let dir = std::env::temp_dir().join(format!("autoreach-edited-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let ckpt = Checkpointer::in_dir(&dir, 1);
    let state = run::RunCheckpoint {
        agent: edited,
        body_state: None,
        progress: run::RunProgress::streaming(settings_for_edit(), body.time()),
    };
    // saved through the checkpointer: a valid checksum over the edit
    ckpt.save(run::RunCheckpoint::KIND, &state).expect("save");
    let err = run::RunCheckpoint::load(&ckpt).expect_err("edited agent");
    assert!(
        err.to_string().contains("forward map") && err.to_string().contains("norm_in"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn settings_for_edit() -> RunSettings {
    RunSettings {
        trials: 3,
        ..RunSettings::default()
    }
}

#[test]
fn a_scheduled_perturbation_applies_exactly_before_its_trial() {
    let text =
        "[[perturbations]]\ntrial = 7\nkind = \"marker_shift\"\noffset_m = [0.0, 0.0, 0.05]\n";
    let mut body = ToyBody::new(5, true);
    let mut agent = toy_agent(&body, 5);
    let settings = RunSettings {
        trials: 10,
        perturbations: schedule::from_toml(text, 1).expect("schedule"),
        ..RunSettings::default()
    };
    let mut progress = run::RunProgress::new(settings, body.time());
    let mut seen = Vec::new();
    let mut ticks = run::TickHistogram::default();
    while !progress.finished() {
        run::next_trial(&mut body, &mut agent, &mut progress, &mut ticks).expect("trial");
        seen.push(body.clone());
    }
    // the toy's marker offset is visible in its hand position at a fixed posture
    let q = body.sense().q_arm;
    let offsets: Vec<f64> = seen
        .iter()
        .map(|b| (b.hand_at(&q) - ToyBody::new(0, true).hand_at(&q)).norm())
        .collect();
    for (i, d) in offsets.iter().enumerate() {
        // trials 0-6 ran on the unshifted body, 7 onwards on the shifted one
        assert_eq!(*d > 1e-9, i >= 7, "after trial {i}: marker moved {d} m");
    }
}

#[test]
fn schedule_errors_name_the_entry_the_field_the_range_and_the_value() {
    let case = |body: &str| {
        schedule::from_toml(body, 1)
            .expect_err("must be refused")
            .to_string()
    };
    let e = case("[[perturbations]]\ntrial = 3\nkind = \"wobble\"\n");
    assert!(
        e.contains("perturbations[0] (trial 3, wobble)") && e.contains("kind must be one of"),
        "{e}"
    );
    let e = case("[[perturbations]]\ntrial = 800\nkind = \"recalibration\"\nsigma_deg = 50.0\n");
    assert!(
        e.contains("sigma_deg must be in [0, 10] deg, got 50"),
        "{e}"
    );
    let e = case("[[perturbations]]\ntrial = 1\nkind = \"visual_rotation\"\n");
    assert!(e.contains("angle_deg must be given"), "{e}");
    let e = case("[[perturbations]]\ntrial = 1\nkind = \"visual_rotation\"\nangle_deg = 10.0\noffset_m = [0.0, 0.0, 0.0]\n");
    assert!(
        e.contains("offset_m must be absent for visual_rotation"),
        "{e}"
    );
    let e = case(
        "[[perturbations]]\ntrial = 1\nkind = \"link_length\"\nlink = \"tail\"\nlength_m = 0.2\n",
    );
    assert!(
        e.contains("link must be \"forearm\" or \"upper_arm\", got \"tail\""),
        "{e}"
    );
    let e =
        case("[[perturbations]]\ntrial = 1\nkind = \"marker_shift\"\noffset_m = [0.0, 0.0, 2.0]\n");
    assert!(
        e.contains("offset_m must be finite with |value| <= 1 m, got 2"),
        "{e}"
    );
    // an unknown key is a parse error that names it
    let e =
        case("[[perturbations]]\ntrial = 1\nkind = \"marker_shift\"\noffset = [0.0, 0.0, 0.0]\n");
    assert!(e.contains("unknown field `offset`"), "{e}");
}

#[test]
fn schedules_sort_by_trial_and_derive_recalibration_seeds_from_the_run() {
    let text = "[[perturbations]]\ntrial = 9\nkind = \"recalibration\"\nsigma_deg = 1.0\n\n[[perturbations]]\ntrial = 2\nkind = \"visual_rotation\"\nangle_deg = 45.0\n";
    let a = schedule::from_toml(text, 1).expect("schedule");
    let b = schedule::from_toml(text, 2).expect("schedule");
    assert_eq!(a.iter().map(|p| p.before_trial).collect::<Vec<_>>(), [2, 9]);
    assert_eq!(
        a[0].perturbation,
        Perturbation::VisualRotation(45f64.to_radians())
    );
    // another run seed draws other offsets (as each seed of a study should)
    assert_ne!(a[1], b[1]);
    assert_eq!(
        a,
        schedule::from_toml(text, 1).expect("schedule"),
        "deterministic"
    );
}

#[test]
fn a_config_file_carries_the_agent_and_the_schedule() {
    let text = "[closed_loop]\ngain = 4.0\n\n[[perturbations]]\ntrial = 5\nkind = \"visual_rotation\"\nangle_deg = 30.0\n";
    let c = RunConfig::from_toml(text).expect("config");
    assert_eq!(c.agent.closed_loop.gain, 4.0);
    assert_eq!(c.schedule(1).len(), 1);
    // the agent's own validation still applies, naming the field
    let e = RunConfig::from_toml("[closed_loop]\ngain = -1.0\n")
        .expect_err("bad gain")
        .to_string();
    assert!(e.contains("closed_loop.gain"), "{e}");
    let e = RunConfig::from_toml("[perturbations]\ntrial = 1\n")
        .expect_err("not an array")
        .to_string();
    assert!(e.contains("perturbation schedule"), "{e}");
}

mod session_files {
    use super::*;
    use autoreach_runtime::session::{self, Ending};
    use std::path::PathBuf;
    use std::sync::atomic::AtomicBool;

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("autoreach-rt-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn settings(trials: u64) -> RunSettings {
        RunSettings {
            trials,
            seed: 8,
            ..RunSettings::default()
        }
    }

    /// A fresh toy run of `trials` into `dir`, stopped after `stop_after`.
    fn run_to(dir: &std::path::Path, trials: u64, stop_after: Option<u64>) -> Ending {
        let mut body = ToyBody::new(8, true);
        let mut agent = toy_agent(&body, 8);
        let mut p = run::RunProgress::streaming(settings(trials), body.time());
        let stop = AtomicBool::new(false);
        session::run_in_dir(
            &mut body,
            &mut agent,
            &mut p,
            dir,
            false,
            0,
            Some(&stop),
            |_, t, _, _| {
                if Some(t.trials()) == stop_after {
                    stop.store(true, std::sync::atomic::Ordering::Relaxed);
                }
            },
        )
        .expect("run")
    }

    #[test]
    fn a_stopped_run_killed_mid_row_resumes_to_the_same_files() {
        let (a, b) = (temp("whole"), temp("stopped"));
        assert!(matches!(run_to(&a, 40, None), Ending::Finished(_)));
        assert_eq!(run_to(&b, 40, Some(15)), Ending::Stopped { trials: 15 });
        assert!(
            !b.join("summary.json").exists(),
            "no summary before the end"
        );
        // a kill while writing leaves a cut row after what the checkpoint covers
        let csv = b.join("trials.csv");
        let mut bytes = std::fs::read(&csv).expect("csv");
        bytes.extend_from_slice(b"15,1.2,20.5,-3");
        std::fs::write(&csv, bytes).expect("cut row");
        let mut body = ToyBody::new(0, true);
        let (mut agent, mut p) = session::load_checkpoint(&b, &mut body).expect("checkpoint");
        // the checkpoint holds no rows, however long the run
        assert!(p.rows.is_empty());
        let end = session::run_in_dir(
            &mut body,
            &mut agent,
            &mut p,
            &b,
            true,
            0,
            None,
            |_, _, _, _| {},
        )
        .expect("resume");
        assert!(matches!(end, Ending::Finished(_)));
        let whole = std::fs::read_to_string(a.join("trials.csv")).expect("csv");
        let resumed = std::fs::read_to_string(&csv).expect("csv");
        let first_diff = whole.lines().zip(resumed.lines()).position(|(x, y)| x != y);
        assert!(
            whole == resumed,
            "trials.csv differs after stop, cut row and resume: {} vs {} lines, first differing line {first_diff:?}",
            whole.lines().count(),
            resumed.lines().count()
        );
        let strip = |d: &std::path::Path| {
            let v: serde_json::Value =
                serde_json::from_slice(&std::fs::read(d.join("summary.json")).expect("summary"))
                    .expect("json");
            let mut v = v;
            for k in autoreach_runtime::lifelong::WALL_CLOCK_FIELDS {
                v[k] = serde_json::Value::Null;
            }
            v
        };
        assert_eq!(strip(&a), strip(&b));
        assert!(
            !b.join("checkpoint.bin").exists(),
            "a finished run removes its checkpoint"
        );
        let _ = std::fs::remove_dir_all(&a);
        let _ = std::fs::remove_dir_all(&b);
    }

    #[test]
    fn a_new_run_removes_a_stale_summary_and_an_unwritable_folder_fails_before_any_trial() {
        let d = temp("stale");
        std::fs::create_dir_all(&d).expect("dir");
        std::fs::write(d.join("summary.json"), "{}").expect("stale summary");
        assert_eq!(run_to(&d, 5, Some(2)), Ending::Stopped { trials: 2 });
        assert!(
            !d.join("summary.json").exists(),
            "the stale summary must go first"
        );
        // a folder that cannot be created (its parent is a file)
        let file = d.join("not-a-dir");
        std::fs::write(&file, "x").expect("file");
        let mut body = ToyBody::new(1, true);
        let mut agent = toy_agent(&body, 1);
        let mut p = run::RunProgress::streaming(settings(1000), body.time());
        let mut trials = 0;
        let err = session::run_in_dir(
            &mut body,
            &mut agent,
            &mut p,
            &file.join("out"),
            false,
            0,
            None,
            |_, _, _, _| trials += 1,
        )
        .expect_err("unwritable");
        assert_eq!(trials, 0, "failed only after {trials} trials");
        assert!(err.to_string().contains("not-a-dir"), "{err}");
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn a_checkpoint_of_another_job_or_format_version_is_refused_naming_both() {
    use autoreach_runtime::checkpoint::{self, CheckpointError, Checkpointer, FORMAT_VERSION};
    let dir = std::env::temp_dir().join(format!("autoreach-rt-job-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let ckpt =
        Checkpointer::new(dir.join("c.bin"), 1).for_job("experiment reaching seed 1, learner rfwr");
    ckpt.save("state", &[1u32, 2, 3][..]).expect("save");
    // the same file where another job's state is expected
    let other =
        Checkpointer::new(ckpt.path(), 1).for_job("experiment reaching-lwpr seed 1, learner lwpr");
    match other.load::<Vec<u32>>("state") {
        Err(e @ CheckpointError::Job { .. }) => {
            let m = e.to_string();
            assert!(
                m.contains("`experiment reaching seed 1, learner rfwr`")
                    && m.contains("`experiment reaching-lwpr seed 1, learner lwpr`"),
                "{m}"
            );
        }
        other => panic!("{other:?}"),
    }
    // its own job, or a reader that asks for none, gets the state back
    assert_eq!(
        ckpt.load::<Vec<u32>>("state").expect("own job"),
        vec![1, 2, 3]
    );
    assert!(checkpoint::load::<Vec<u32>>(ckpt.path(), "state").is_ok());
    // a file of the previous format version (no job label) names both versions
    let mut old = std::fs::read(ckpt.path()).expect("read");
    old[16..20].copy_from_slice(&(FORMAT_VERSION - 1).to_le_bytes());
    let e = checkpoint::decode::<Vec<u32>>(ckpt.path(), "state", &old).expect_err("old");
    assert!(
        e.to_string().contains(&format!(
            "written by format version {}; this build reads format version {FORMAT_VERSION}",
            FORMAT_VERSION - 1
        )),
        "{e}"
    );
    // a damaged kind tag of 64 KiB of binary is quoted as a short escaped excerpt
    let mut junk = old[..16].to_vec();
    junk.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    junk.extend_from_slice(&u16::MAX.to_le_bytes());
    junk.extend((0..u16::MAX as usize + 20).map(|i| (i % 251) as u8));
    let e = checkpoint::decode::<Vec<u32>>(ckpt.path(), "state", &junk).expect_err("junk");
    assert!(matches!(e, CheckpointError::Kind { .. }), "{e}");
    // the path, the excerpt (60 characters, each at most a 10-byte escape)
    // and the words: well under 1000 bytes
    assert!(e.to_string().len() < 1000, "{} bytes", e.to_string().len());
    assert!(!e.to_string().contains('\0'));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A committed run checkpoint (james in the realistic world, 2 trials):
/// decoding it and saving the restored state again must give its bytes
/// back, so a change to any checkpointed type without a `FORMAT_VERSION`
/// bump fails here. After a bump, rewrite it:
/// `AUTOREACH_WRITE_FIXTURES=1 cargo test --release -p autoreach-runtime committed`.
#[test]
fn the_committed_run_checkpoint_decodes_and_saves_back_to_its_bytes() {
    use autoreach_robot::SimHumanoid;
    use autoreach_runtime::checkpoint::{Checkpointer, FORMAT_VERSION};
    use autoreach_runtime::session;
    let fixture = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/runtime/fixtures/run-checkpoint.bin");
    let tmp = std::env::temp_dir().join(format!("autoreach-rt-fixture-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    if std::env::var_os("AUTOREACH_WRITE_FIXTURES").is_some() {
        let mut body = SimHumanoid::james(1);
        let mut agent = Agent::new(AgentConfig::default(), &body.info(), 1).expect("agent");
        let settings = RunSettings {
            trials: 10,
            seed: 1,
            ..RunSettings::default()
        };
        let mut p = run::RunProgress::streaming(settings, body.time());
        let stop = std::sync::atomic::AtomicBool::new(false);
        session::run_in_dir(
            &mut body,
            &mut agent,
            &mut p,
            &tmp,
            false,
            1,
            Some(&stop),
            |_, t, _, _| {
                if t.trials() == 2 {
                    stop.store(true, std::sync::atomic::Ordering::Relaxed);
                }
            },
        )
        .expect("run");
        std::fs::copy(tmp.join("checkpoint.bin"), &fixture).expect("write the fixture");
    }
    let bytes = std::fs::read(&fixture).expect("the committed fixture");
    let version = u32::from_le_bytes(bytes[16..20].try_into().expect("header"));
    assert_eq!(
        version, FORMAT_VERSION,
        "the fixture is of format version {version}, this build writes {FORMAT_VERSION}: rewrite it (see this test's doc)"
    );
    let state = run::RunCheckpoint::load(&Checkpointer::new(fixture.clone(), 0)).expect("decodes");
    let mut body = SimHumanoid::james(1);
    let (agent, progress) = state.restore(&mut body).expect("restores");
    assert_eq!(progress.trials_done(), 2);
    let again = Checkpointer::new(tmp.join("again.bin"), 1);
    std::fs::create_dir_all(&tmp).expect("temp dir");
    run::save_checkpoint(&again, &body, &agent, &progress).expect("save");
    let back = std::fs::read(again.path()).expect("read back");
    assert!(
        back == bytes,
        "a checkpointed type changed shape without a FORMAT_VERSION bump ({} bytes saved, {} committed)",
        back.len(),
        bytes.len()
    );
    let _ = std::fs::remove_dir_all(&tmp);
}

/// Checkpoints are written on a thread of their own: a write that fails
/// there must still end the run with an error naming the file (at the
/// next due checkpoint, at the latest when the run ends), never be lost;
/// and a stopped run's checkpoint is waited for, so its failure is
/// reported by the stop itself.
#[test]
fn a_checkpoint_that_cannot_be_written_ends_the_run_with_an_error_naming_it() {
    use autoreach_runtime::session;
    use std::sync::atomic::{AtomicBool, Ordering};
    let dir = std::env::temp_dir().join(format!("autoreach-rt-unwritable-{}", std::process::id()));
    for (every, stop_after) in [(1, None), (0, Some(3))] {
        let _ = std::fs::remove_dir_all(&dir);
        // a non-empty folder where the checkpoint file should go: the
        // rename onto it fails
        let blocker = dir.join("checkpoint.bin");
        std::fs::create_dir_all(&blocker).expect("folder");
        std::fs::write(blocker.join("keep"), b"x").expect("file");
        let mut body = ToyBody::new(3, true);
        let mut agent = toy_agent(&body, 3);
        let settings = RunSettings {
            trials: 50,
            seed: 17,
            ..RunSettings::default()
        };
        let mut p = run::RunProgress::streaming(settings, body.time());
        let stop = AtomicBool::new(false);
        let e = session::run_in_dir(
            &mut body,
            &mut agent,
            &mut p,
            &dir,
            false,
            every,
            Some(&stop),
            |_, t, _, _| {
                if stop_after == Some(t.trials()) {
                    stop.store(true, Ordering::Relaxed);
                }
            },
        )
        .expect_err("the checkpoint cannot be written");
        assert!(e.to_string().contains("checkpoint.bin"), "{e}");
        assert!(
            !dir.join("summary.json").exists(),
            "a failed run is not complete"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
