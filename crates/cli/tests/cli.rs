//! Integration tests of the `autoreach` binary (the crate's single
//! integration-test entry point): they run the built executable.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn autoreach(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_autoreach"))
        .args(args)
        .output()
        .expect("run the autoreach binary")
}

fn stdout_json_lines(out: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON: {l:?}: {e}")))
        .collect()
}

/// A fresh directory under the system temp dir, unique to this process and test.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("autoreach-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

/// Folders `dir/a` (the uninterrupted run) and `dir/b` (the interrupted
/// one), as paths and as arguments.
fn two_outputs(dir: &Path) -> (PathBuf, PathBuf, String, String) {
    let (a, b) = (dir.join("a"), dir.join("b"));
    let (a_s, b_s) = (
        a.to_string_lossy().into_owned(),
        b.to_string_lossy().into_owned(),
    );
    (a, b, a_s, b_s)
}

#[test]
fn bench_learners_cross2d_c_rfwr_json() {
    let out = autoreach(&[
        "bench",
        "learners",
        "--workload",
        "cross2d_c",
        "--learner",
        "rfwr",
        "--seeds",
        "1",
        "--repeat",
        "2",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = stdout_json_lines(&out);
    assert_eq!(lines.len(), 1, "one (workload, learner, seed) line");
    let r = &lines[0];
    assert_eq!(r["workload"], "cross2d_c");
    assert_eq!(r["learner"], "rfwr");
    assert_eq!(r["seed"], 1);
    for key in ["nmse", "update_us", "predict_us"] {
        let v = r[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing: {r}"));
        assert!(v.is_finite() && v >= 0.0, "{key} = {v}");
    }
    assert!(r["n_rfs"].as_u64().is_some_and(|n| n > 0), "{r}");
    assert!(r["bytes_per_rf"].as_u64().is_some_and(|n| n > 0), "{r}");
    // The reference LWPR library reaches nMSE 0.023 on this exact stream
    // (docs/learners.md, section Results); 0.05 leaves room for RFWR's different updates
    // while still failing on a broken learner or scoring (predicting the
    // mean scores 1.0).
    let nmse = r["nmse"].as_f64().unwrap_or(f64::NAN);
    assert!(nmse < 0.05, "nmse {nmse}");
}

#[test]
fn bench_learners_custom_csv() {
    let dir = temp_dir("custom");
    // y1 = x1^2 + x2, y2 = x1 - x2 on a grid; test on the cell midpoints.
    let write = |name: &str, offset: f64, n: usize| {
        let mut text = String::from("x1,x2,y1,y2\n");
        for i in 0..n {
            for j in 0..n {
                let x1 = -1.0 + (i as f64 + offset) * 2.0 / n as f64;
                let x2 = -1.0 + (j as f64 + offset) * 2.0 / n as f64;
                text.push_str(&format!("{x1},{x2},{},{}\n", x1 * x1 + x2, x1 - x2));
            }
        }
        let path = dir.join(name);
        std::fs::write(&path, text).expect("write csv");
        path
    };
    let train = write("train.csv", 0.0, 15);
    let test = write("test.csv", 0.5, 8);
    let params = dir.join("params.toml");
    std::fs::write(&params, "w_gen = 0.2\ninit_d = 10\n").expect("write toml");
    let (train, test, params) = (
        train.to_string_lossy().into_owned(),
        test.to_string_lossy().into_owned(),
        params.to_string_lossy().into_owned(),
    );
    let base = [
        "bench",
        "learners",
        "--learner",
        "rfwr",
        "--json",
        "--train",
        &train,
        "--test",
        &test,
        "--inputs",
        "2",
    ];
    let mut args = base.to_vec();
    args.extend(["--epochs", "10", "--shuffle-seed", "3", "--params", &params]);
    let out = autoreach(&args);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = stdout_json_lines(&out);
    assert_eq!(lines.len(), 1);
    let r = &lines[0];
    assert_eq!(r["workload"], "train.csv");
    assert_eq!(r["seed"], 3);
    assert_eq!(r["n_updates"], 10 * 15 * 15);
    assert_eq!(r["n_predictions"], 8 * 8);
    let nmse = r["nmse"].as_f64().unwrap_or(f64::NAN);
    // Two smooth functions, 2250 updates: well below the mean predictor's 1.
    assert!(nmse < 0.2, "nmse {nmse}");

    // An unknown parameter is an error naming it.
    let bad_params = dir.join("bad.toml");
    std::fs::write(&bad_params, "w_gne = 0.2\n").expect("write toml");
    let bad_params = bad_params.to_string_lossy().into_owned();
    let mut args = base.to_vec();
    args.extend(["--params", &bad_params]);
    let out = autoreach(&args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("w_gne"), "stderr: {stderr}");

    // A non-numeric cell fails with its row and column, without a panic.
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "x1,x2,y\n0.1,0.2,0.3\n0.4,oops,0.6\n").expect("write csv");
    let bad = bad.to_string_lossy().into_owned();
    let out = autoreach(&[
        "bench", "learners", "--train", &bad, "--test", &test, "--inputs", "2",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "malformed CSV must fail");
    assert!(
        stderr.contains("row 2") && stderr.contains("x2") && stderr.contains("oops"),
        "stderr: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "stderr: {stderr}");
    // a user error reads as one line of causes, never as a backtrace, even
    // with backtraces switched on
    let out = Command::new(env!("CARGO_BIN_EXE_autoreach"))
        .args(["experiment", "no-such-experiment"])
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("run");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.starts_with("error: unknown experiment \"no-such-experiment\"")
            && stderr.contains("analytic")
            && !stderr.to_lowercase().contains("backtrace"),
        "stderr: {stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

// ---- resumable runs ----

/// `trials.csv` and `summary.json` of `dir`, the summary without its
/// wall-clock fields (wall_s, tick_us_p50, tick_us_p99, agent_us_p99,
/// body_us_p99).
fn run_outputs(dir: &std::path::Path) -> (Vec<u8>, serde_json::Value) {
    let csv = std::fs::read(dir.join("trials.csv")).expect("trials.csv");
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    let mut summary: serde_json::Value = serde_json::from_str(&text).expect("summary JSON");
    let map = summary.as_object_mut().expect("summary object");
    for k in autoreach_runtime::lifelong::WALL_CLOCK_FIELDS {
        assert!(map.remove(k).is_some(), "summary lacks {k}");
    }
    (csv, summary)
}

/// Starts `autoreach args` as a child, waits until `ckpt` exists with
/// content other than `not`, then SIGKILLs it; returns the checkpoint bytes
/// seen. Panics if the child ended on its own first (then nothing would
/// have been interrupted).
fn kill_after_checkpoint(args: &[&str], ckpt: &std::path::Path, not: &[u8]) -> Vec<u8> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_autoreach"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn autoreach");
    let seen = loop {
        if let Some(status) = child.try_wait().expect("poll child") {
            panic!("child ended ({status}) before it could be killed");
        }
        // the file is replaced by rename, so a read sees a whole checkpoint
        match std::fs::read(ckpt) {
            Ok(b) if b != not => break b,
            _ => std::thread::sleep(std::time::Duration::from_millis(2)),
        }
    };
    child.kill().expect("SIGKILL the child");
    let status = child.wait().expect("reap child");
    assert!(!status.success(), "killed child reported success");
    seen
}

/// Runs `args` (which checkpoint to `ckpt`) and SIGKILLs it after its first
/// checkpoint, resumes with `resume` and kills that after its next one,
/// then resumes to the end. `outputs` must not exist before the end (else a
/// kill came too late and nothing was interrupted).
fn kill_twice_then_resume(args: &[&str], resume: &[&str], ckpt: &Path, outputs: &Path) {
    let first = kill_after_checkpoint(args, ckpt, &[]);
    assert!(!outputs.exists(), "the first kill came too late");
    kill_after_checkpoint(resume, ckpt, &first);
    assert!(!outputs.exists(), "the second kill came too late");
    let out = autoreach(resume);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn run_killed_twice_and_resumed_matches_an_uninterrupted_run() {
    let dir = temp_dir("resume");
    let (a, b, a_s, b_s) = two_outputs(&dir);
    // 400 trials take about 0.7 s in release, the first checkpoint comes
    // after 10: the kills land mid-run (asserted below: no outputs yet).
    let common = ["run", "--trials", "400", "--seed", "3", "--quiet"];
    let mut args = common.to_vec();
    args.extend(["--out", &a_s]);
    let out = autoreach(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let ckpt = b.join("checkpoint.bin");
    let mut args = common.to_vec();
    args.extend(["--out", &b_s, "--checkpoint-every", "10"]);
    let resume = ["run", "--resume", &b_s, "--quiet"];
    // summary.json is written last: until then the run is not complete
    kill_twice_then_resume(&args, &resume, &ckpt, &b.join("summary.json"));
    assert!(!ckpt.exists(), "a finished run leaves no checkpoint behind");

    let (csv_a, sum_a) = run_outputs(&a);
    let (csv_b, sum_b) = run_outputs(&b);
    assert_eq!(csv_a.len(), csv_b.len(), "trials.csv sizes differ");
    assert!(csv_a == csv_b, "trials.csv differs after kill and resume");
    assert_eq!(sum_a, sum_b);
    assert_eq!(sum_b["trials"], 400);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resuming_from_a_damaged_checkpoint_is_an_error_naming_the_file() {
    let dir = temp_dir("damaged");
    let d = dir.join("r");
    let d_s = d.to_string_lossy().into_owned();
    // a finished run removes its checkpoint: take one from a killed run
    let ckpt = d.join("checkpoint.bin");
    let good = kill_after_checkpoint(
        &[
            "run",
            "--trials",
            "400",
            "--quiet",
            "--out",
            &d_s,
            "--checkpoint-every",
            "3",
        ],
        &ckpt,
        &[],
    );
    let resume = ["run", "--resume", &d_s, "--quiet"];
    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x40;
    let mut version = good.clone();
    version[16] = version[16].wrapping_add(1);
    let cases: [(&str, Vec<u8>, &str); 4] = [
        ("a flipped byte", flipped, "corrupt"),
        (
            "a truncated file",
            good[..good.len() - 100].to_vec(),
            "truncated",
        ),
        (
            "a foreign file",
            b"{\"not\": \"a checkpoint\"}".to_vec(),
            "not an autoreach checkpoint",
        ),
        ("another version", version, "format version"),
    ];
    for (what, bytes, expect) in cases {
        std::fs::write(&ckpt, bytes).expect("write damaged checkpoint");
        let out = autoreach(&resume);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{what}: resumed anyway");
        assert!(
            stderr.contains(&*ckpt.to_string_lossy()) && stderr.contains(expect),
            "{what}: stderr {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    }
    // a missing checkpoint is an error too, not a fresh start
    std::fs::remove_file(&ckpt).expect("remove");
    let out = autoreach(&resume);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("no checkpoint"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every data file of a reproduce output folder, and its metrics without
/// the wall time.
fn reproduce_outputs(dir: &std::path::Path) -> (Vec<(String, Vec<u8>)>, serde_json::Value) {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir.join("data"))
        .expect("data folder")
        .map(|e| {
            let p = e.expect("entry").path();
            let name = p.file_name().expect("name").to_string_lossy().into_owned();
            (name, std::fs::read(&p).expect("read data"))
        })
        .collect();
    files.sort();
    let text = std::fs::read_to_string(dir.join("metrics.json")).expect("metrics.json");
    let m: serde_json::Value = serde_json::from_str(&text).expect("metrics JSON");
    assert!(
        m["metrics"].get("wall_s").is_none(),
        "no wall time in metrics.json"
    );
    (files, m)
}

#[test]
fn reproduce_killed_twice_and_resumed_matches_an_uninterrupted_run() {
    let dir = temp_dir("reproduce-resume");
    let (a, b, a_s, b_s) = two_outputs(&dir);
    let out = autoreach(&["reproduce", "--quick", "--quiet", "--out", &a_s]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // --quick takes about 5 s in release; the reachable-space job (400
    // trials) checkpoints every 10 trials, so both kills land mid-run
    // (asserted: no report yet)
    let ckpt = b.join("checkpoints").join("reachable-space-seed1.bin");
    let args = [
        "reproduce",
        "--quick",
        "--quiet",
        "--out",
        &b_s,
        "--checkpoint-every",
        "10",
    ];
    let resume = ["reproduce", "--resume", &b_s, "--quiet"];
    kill_twice_then_resume(&args, &resume, &ckpt, &b.join("report.html"));
    let (files_a, metrics_a) = reproduce_outputs(&a);
    let (files_b, metrics_b) = reproduce_outputs(&b);
    assert!(files_a.len() >= 10, "{} data files", files_a.len());
    assert_eq!(
        files_a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        files_b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((name, x), (_, y)) in files_a.iter().zip(&files_b) {
        assert!(x == y, "{name} differs after kill and resume");
    }
    assert_eq!(metrics_a, metrics_b);
    // the checkpoints are gone once the outputs are written
    assert!(!b.join("checkpoints").exists());
    // a folder without a checkpoint is an error naming the file
    let out = autoreach(&resume);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("no checkpoint") && stderr.contains("options.bin"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_config_schedule_perturbs_run_and_experiment_and_bad_entries_are_named() {
    let dir = temp_dir("schedule");
    let cfg = dir.join("rotate.toml");
    std::fs::write(
        &cfg,
        "[[perturbations]]\ntrial = 20\nkind = \"visual_rotation\"\nangle_deg = 30.0\n",
    )
    .expect("config");
    let cfg_s = cfg.to_str().expect("utf-8 path");
    // the reaching experiment records the user's perturbation, not the paper's
    let out = dir.join("exp");
    let o = autoreach(&[
        "experiment",
        "reaching",
        "--quick",
        "--quiet",
        "--config",
        cfg_s,
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = std::fs::read_to_string(out.join("report.html")).expect("report");
    assert!(
        report.contains("visual rotation") && !report.contains(">marker shift<"),
        "the figures mark the scheduled perturbation, not the paper's"
    );
    // a bad entry is refused before anything runs, naming the entry and field
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[[perturbations]]\ntrial = 20\nkind = \"recalibration\"\nsigma_deg = -1.0\n",
    )
    .expect("config");
    let o = autoreach(&[
        "run",
        "--trials",
        "5",
        "--quiet",
        "--config",
        bad.to_str().expect("utf-8 path"),
        "--out",
        dir.join("run").to_str().expect("utf-8 path"),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(
            "perturbations[0] (trial 20, recalibration): sigma_deg must be in [0, 10] deg, got -1"
        ),
        "{err}"
    );
    // and an experiment without trials refuses a schedule rather than ignoring it
    let o = autoreach(&[
        "experiment",
        "init-map",
        "--quiet",
        "--config",
        cfg_s,
        "--out",
        dir.join("im").to_str().expect("utf-8 path"),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("init-map runs no trials"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn robot_check_passes_james_and_its_left_mirror_and_fails_an_unreachable_task() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../bodies/");
    for body in ["james.toml", "james-left.toml"] {
        let out = autoreach(&[
            "robot",
            "check",
            "--robot",
            &format!("{root}{body}"),
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{body}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        // james 0.998, the derived left-arm box 1.0
        let f = j["reaching_box_reachable_fraction"]
            .as_f64()
            .expect("fraction");
        assert!(f > 0.95, "{body}: {f}");
    }
    // the reaching box moved to the robot's left, away from james's right arm
    let dir = temp_dir("robot-check-unreachable");
    let text = std::fs::read_to_string(format!("{root}james.toml"))
        .expect("james.toml")
        .replacen(
            "reaching_box_min_deg = [-2.0, 20.0, -20.0]\nreaching_box_max_deg = [2.0, 60.0, 20.0]",
            "reaching_box_min_deg = [-2.0, -55.0, -20.0]\nreaching_box_max_deg = [2.0, -35.0, 20.0]",
            1,
        );
    let file = dir.join("left-box.toml");
    std::fs::write(&file, text).expect("write");
    let out = autoreach(&["robot", "check", "--robot", file.to_str().expect("utf-8")]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("of the reaching box is reachable (needs >= 0.5)"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_learners_prequential_on_a_users_csv() {
    let dir = temp_dir("prequential");
    // 1500 samples of y = x1^2 + x2 along a deterministic pseudo-random walk.
    let mut text = String::from("x1,x2,y\n");
    for i in 0..1500 {
        let x1 = (0.37 * i as f64).sin();
        let x2 = (0.23 * i as f64).cos();
        text.push_str(&format!("{x1},{x2},{}\n", x1 * x1 + x2));
    }
    let train = dir.join("stream.csv");
    std::fs::write(&train, text).expect("write csv");
    let train = train.to_string_lossy().into_owned();
    let run = |extra: &[&str]| {
        let mut args = vec![
            "bench",
            "learners",
            "--learner",
            "lwpr",
            "--json",
            "--train",
            &train,
            "--inputs",
            "2",
            "--prequential",
        ];
        args.extend(extra);
        autoreach(&args)
    };
    let out = run(&["--window", "400"]);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = stdout_json_lines(&out);
    assert_eq!(lines.len(), 1);
    let r = &lines[0];
    // One pass; only the last 400 predictions are scored.
    assert_eq!(r["n_updates"], 1500);
    assert_eq!(r["n_predictions"], 400);
    assert_eq!(r["window"], 400);
    assert_eq!(r["prequential"], true);
    let nmse = r["nmse"].as_f64().unwrap_or(f64::NAN);
    // A smooth function after 1100 updates: far below the mean predictor's 1.
    assert!(nmse < 0.2, "nmse {nmse}");
    // The default window is 1000 samples.
    let out = run(&[]);
    assert!(out.status.success());
    assert_eq!(stdout_json_lines(&out)[0]["n_predictions"], 1000);
    // A second pass over the data is not prequential.
    let out = run(&["--epochs", "2"]);
    assert!(!out.status.success());
}

#[test]
fn bench_learners_refuses_a_run_too_long_to_count_without_allocating_it() {
    let dir = temp_dir("epochs");
    let data = dir.join("d.csv");
    std::fs::write(&data, "x,y\n0.1,0.2\n0.3,0.4\n0.5,0.1\n").expect("write csv");
    let data = data.to_string_lossy().into_owned();
    // epochs x rows beyond 2^53 (the first wraps a 64-bit product), and
    // u64::MAX: a clear error, no panic, no allocation.
    for epochs in [
        "61489146912365173",
        "18446744073709551615",
        "3002399751580417",
    ] {
        let out = autoreach(&[
            "bench", "learners", "--train", &data, "--test", &data, "--inputs", "1", "--epochs",
            epochs,
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "--epochs {epochs} must fail");
        assert!(
            stderr.contains("--epochs") && stderr.contains("2^53"),
            "stderr: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "stderr: {stderr}");
    }
    // Neither a test file nor --prequential: an error saying so.
    let out = autoreach(&["bench", "learners", "--train", &data, "--inputs", "1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("--prequential"), "stderr: {stderr}");
}

#[test]
fn ctrl_c_stops_a_run_with_a_checkpoint_and_the_resumed_run_matches() {
    let dir = temp_dir("ctrl-c");
    let (a, b, a_s, b_s) = two_outputs(&dir);
    let common = ["run", "--trials", "300", "--seed", "4", "--quiet"];
    let out = autoreach(&[&common[..], &["--out", &a_s]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let child = Command::new(env!("CARGO_BIN_EXE_autoreach"))
        .args([&common[..], &["--out", &b_s]].concat())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn autoreach");
    // interrupt once some rows are written (300 trials take about 2 s)
    let csv = b.join("trials.csv");
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < 20 {
        assert!(t0.elapsed().as_secs() < 60, "no rows written");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let pid = child.id().to_string();
    let kill = Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .expect("kill -INT");
    assert!(kill.success());
    let out = child.wait_with_output().expect("reap");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "an interrupted run is not a success");
    assert!(
        err.contains("interrupted after") && err.contains("--resume"),
        "{err}"
    );
    assert!(b.join("checkpoint.bin").exists() && !b.join("summary.json").exists());
    let out = autoreach(&["run", "--resume", &b_s, "--quiet"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (csv_a, sum_a) = run_outputs(&a);
    let (csv_b, sum_b) = run_outputs(&b);
    assert!(csv_a == csv_b, "trials.csv differs after Ctrl-C and resume");
    assert_eq!(sum_a, sum_b);
    let _ = std::fs::remove_dir_all(&dir);
}

// ---- inputs refused up front ----

/// stderr of a run that must fail, checked to be a one-line user error.
fn refused(args: &[&str]) -> String {
    let out = autoreach(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    err
}

#[test]
fn resume_refuses_every_flag_it_would_ignore_the_same_way_in_all_three_commands() {
    let dir = temp_dir("resume-flags");
    let d = dir.join("none");
    let d = d.to_str().expect("utf-8 path");
    // (command, flag and value): each would be silently ignored by a
    // resumed run, whose settings come from the checkpoint
    let file = "f.toml";
    let cases: &[(&[&str], &[&str])] = &[
        (&["run"], &["--seed", "3"]),
        (&["run"], &["--trials", "5"]),
        (&["run"], &["--out", "x"]),
        (&["run"], &["--robot", file]),
        (&["run"], &["--config", file]),
        (&["run"], &["--learner", "lwpr"]),
        (&["run"], &["--targets", "reaching"]),
        (&["experiment", "reaching"], &["--seed", "3"]),
        (&["experiment"], &["--seed", "3"]),
        (&["experiment"], &["--quick"]),
        (&["experiment"], &["--out", "x"]),
        (&["experiment"], &["--robot", file]),
        (&["experiment"], &["--config", file]),
        (&["reproduce"], &["--seeds", "3"]),
        (&["reproduce"], &["--quick"]),
        (&["reproduce"], &["--out", "x"]),
        (&["reproduce"], &["--robot", file]),
        (&["reproduce"], &["--config", file]),
    ];
    for (cmd, flag) in cases {
        let args = [*cmd, &["--resume", d, "--quiet"], *flag].concat();
        let err = refused(&args);
        assert!(
            err.contains("cannot be used with") && err.contains(flag[0]),
            "{args:?}: {err}"
        );
    }
    // --checkpoint-every is honoured on resume (tested below), so it is
    // accepted by all three: the error is the missing checkpoint
    for cmd in ["run", "experiment", "reproduce"] {
        let err = refused(&[cmd, "--resume", d, "--checkpoint-every", "5"]);
        assert!(err.contains("no checkpoint"), "{cmd}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_checkpoint_period_given_on_resume_is_honoured_and_kept() {
    use autoreach_runtime::checkpoint::Checkpointer;
    use autoreach_runtime::lifelong::RunCheckpoint;
    let dir = temp_dir("resume-period");
    let (a, b, a_s, b_s) = two_outputs(&dir);
    // 400 trials take about 0.7 s: the kills land mid-run (asserted)
    let common = ["run", "--trials", "400", "--seed", "2", "--quiet"];
    let out = autoreach(&[&common[..], &["--out", &a_s]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ckpt = b.join("checkpoint.bin");
    let first = kill_after_checkpoint(
        &[&common[..], &["--out", &b_s, "--checkpoint-every", "10"]].concat(),
        &ckpt,
        &[],
    );
    let resume = ["run", "--resume", &b_s, "--quiet"];
    kill_after_checkpoint(
        &[&resume[..], &["--checkpoint-every", "7"]].concat(),
        &ckpt,
        &first,
    );
    assert!(
        !b.join("summary.json").exists(),
        "the second kill came too late"
    );
    // the checkpoint after 10 was followed by one at a multiple of 7, which
    // records the new period for later resumes
    let c = RunCheckpoint::load(&Checkpointer::in_dir(&b, 0)).expect("checkpoint");
    let done = c.progress.trials_done();
    assert!(
        done > 10 && done.is_multiple_of(7),
        "checkpoint after {done} trials"
    );
    let meta: serde_json::Value = serde_json::from_str(&c.progress.meta).expect("meta");
    assert_eq!(meta["checkpoint_every"], 7, "{meta}");
    let out = autoreach(&resume);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        run_outputs(&a).0 == run_outputs(&b).0,
        "trials.csv differs from the uninterrupted run's"
    );

    // experiment: the new period is stored with the checkpointed options
    let e = dir.join("e");
    let e_s = e.to_string_lossy().into_owned();
    let job = e.join("checkpoints").join("reaching-seed1.bin");
    let args = [
        "experiment",
        "reaching",
        "--quick",
        "--quiet",
        "--out",
        &e_s,
        "--checkpoint-every",
        "10",
    ];
    let first = kill_after_checkpoint(&args, &job, &[]);
    kill_after_checkpoint(
        &[
            "experiment",
            "--resume",
            &e_s,
            "--quiet",
            "--checkpoint-every",
            "25",
        ],
        &job,
        &first,
    );
    let opts = autoreach_experiments::reproduce::checkpointed_options(&e).expect("options");
    assert_eq!(opts.checkpoint_every, 25);
    let out = autoreach(&["experiment", "--resume", &e_s, "--quiet"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_checkpoint_of_another_job_is_refused_naming_both_jobs() {
    let dir = temp_dir("other-job");
    let start = |name: &str| {
        let out = dir.join(name);
        let out_s = out.to_string_lossy().into_owned();
        let ckpt = out.join("checkpoints").join(format!("{name}-seed1.bin"));
        let args = [
            "experiment",
            name,
            "--quick",
            "--quiet",
            "--out",
            &out_s,
            "--checkpoint-every",
            "10",
        ];
        kill_after_checkpoint(&args, &ckpt, &[]);
        (out_s, ckpt)
    };
    let (_, rfwr) = start("reaching");
    let (lwpr_dir, lwpr) = start("reaching-lwpr");
    // the RFWR reaching state where the LWPR comparison's is expected
    std::fs::copy(&rfwr, &lwpr).expect("copy the checkpoint");
    let err = refused(&["experiment", "--resume", &lwpr_dir, "--quiet"]);
    assert!(
        err.contains("experiment reaching seed 1, quick, learner rfwr")
            && err.contains("experiment reaching-lwpr seed 1, quick, learner lwpr")
            && err.contains(&*lwpr.to_string_lossy()),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn phase_timeouts_at_the_top_of_their_range_run_to_the_end() {
    let dir = temp_dir("timeouts");
    let top = dir.join("top.toml");
    // 600 s, the largest value the config accepts for either timeout
    std::fs::write(
        &top,
        "[gaze]\ntimeout_s = 600.0\n[closed_loop]\ntimeout_s = 600.0\n",
    )
    .expect("config");
    let out = dir.join("run");
    let o = autoreach(&[
        "run",
        "--trials",
        "10",
        "--quiet",
        "--config",
        top.to_str().expect("utf-8 path"),
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut rows = csv::Reader::from_path(out.join("trials.csv")).expect("trials.csv");
    let durations: Vec<f64> = rows
        .deserialize::<std::collections::HashMap<String, String>>()
        .map(|r| r.expect("row")["duration_s"].parse().expect("duration"))
        .collect();
    assert_eq!(durations.len(), 10);
    // (10 trials: the first ones fail, and a run without a success is an
    // error) the early trials time out after their 600 s of closed loop:
    // far beyond the fixed 60 s limit that used to stop such a run
    assert!(durations.iter().any(|&d| d > 600.0), "{durations:?}");
    // one step above the range is refused, naming field, range and value
    let over = dir.join("over.toml");
    std::fs::write(&over, "[closed_loop]\ntimeout_s = 601.0\n").expect("config");
    let err = refused(&["run", "--config", over.to_str().expect("utf-8"), "--quiet"]);
    assert!(
        err.contains("closed_loop.timeout_s must be in (0, 600] s, got 601"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn errors_print_each_cause_once_and_quote_no_binary() {
    let dir = temp_dir("errors");
    let once = |err: &str, cause: &str| {
        assert_eq!(
            err.matches(cause).count(),
            1,
            "{cause:?} not exactly once: {err}"
        );
        // one line: the chain of causes, no excerpt of any file
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    };
    // an --out that cannot be created (under a file: also as root)
    let file = dir.join("a-file");
    std::fs::write(&file, "x").expect("file");
    let under = file.join("out");
    let under = under.to_str().expect("utf-8");
    for cmd in [&["run", "--trials", "2"][..], &["experiment", "init-map"]] {
        let err = refused(&[cmd, &["--quiet", "--out", under]].concat());
        once(&err, "Not a directory (os error 20)");
    }
    // an image that cannot be written (its name taken by a folder)
    let render = dir.join("render");
    std::fs::create_dir_all(render.join("left.png")).expect("folder");
    let err = refused(&["robot", "render", "--out", render.to_str().expect("utf-8")]);
    once(&err, "Is a directory (os error 21)");
    // an unreadable --config (a folder)
    let err = refused(&["run", "--config", dir.to_str().expect("utf-8"), "--quiet"]);
    once(&err, "Is a directory (os error 21)");
    // binary files as --robot and --config: named, never quoted
    let zeros = dir.join("zeros.bin");
    std::fs::write(&zeros, vec![0u8; 5000]).expect("binary");
    let zeros = zeros.to_str().expect("utf-8");
    for flag in ["--robot", "--config"] {
        let err = refused(&["run", flag, zeros, "--quiet"]);
        assert!(
            err.contains("is not a text file") && err.len() < 300,
            "{err}"
        );
        once(&err, zeros);
    }
    let err = refused(&["robot", "check", "--robot", zeros]);
    assert!(
        err.contains("is not a text file") && err.len() < 300,
        "{err}"
    );
    // a text file with a 5000-character line: the parser's position, not the line
    let long = dir.join("long.toml");
    std::fs::write(&long, "x".repeat(5000)).expect("long line");
    let err = refused(&["run", "--config", long.to_str().expect("utf-8"), "--quiet"]);
    assert!(
        err.contains("line 1, column 5001") && err.len() < 300,
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_learners_scales_a_users_10_input_data_by_its_spread() {
    let dir = temp_dir("bench-scale");
    // the robot10x4 stream in a user's units: joints in degrees, the
    // displacement command in pixels (50 px per unit), outputs in degrees
    let wl = autoreach_learn::workloads::robot_stream(1);
    let mut text = String::from("q1,q2,q3,q4,h1,h2,h3,dx1,dx2,dx3,dq1,dq2,dq3,dq4\n");
    for (x, y) in wl.train.iter().take(3000) {
        let cells: Vec<String> = x
            .iter()
            .enumerate()
            .map(|(i, v)| v * if i < 7 { 57.2958 } else { 50.0 })
            .chain(y.iter().map(|v| v * 57.2958))
            .map(|v| format!("{v:.5}"))
            .collect();
        text.push_str(&cells.join(","));
        text.push('\n');
    }
    let data = dir.join("a.csv");
    std::fs::write(&data, text).expect("csv");
    let data = data.to_str().expect("utf-8");
    let base = [
        "bench", "learners", "--train", data, "--test", data, "--inputs", "10", "--json",
    ];
    let out = autoreach(&base);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = stdout_json_lines(&out);
    let rec = |l: &str| {
        lines
            .iter()
            .find(|r| r["learner"] == l)
            .unwrap_or_else(|| panic!("no {l} record"))
            .clone()
    };
    let lwpr = rec("lwpr");
    assert_eq!(lwpr["norm_in_from"], "data", "{lwpr}");
    assert_eq!(lwpr["norm_in"].as_array().map(Vec::len), Some(10));
    let nmse = lwpr["nmse"].as_f64().unwrap_or(f64::NAN);
    // measured 0.024; the mean predictor and all-null predictions score
    // about 1, so 0.1 fails any return of the scale problem with margin
    assert!(nmse.is_finite() && nmse < 0.1, "lwpr nmse {nmse}");
    assert_eq!(lwpr["null_predictions"], 0, "{lwpr}");
    // RFWR's reference prior (init_p 1e10) trusts no field on 10 inputs in
    // 3000 samples: the bench says so and what to set, rather than a bare 1
    let rfwr = rec("rfwr");
    assert_eq!(rfwr["null_predictions"], rfwr["n_predictions"], "{rfwr}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("rfwr") && err.contains("init_p = 1e3"),
        "{err}"
    );
    // with the library's norm_in of ones the same run predicts nothing:
    // the data's scale is what makes the difference
    let ones = dir.join("ones.toml");
    std::fs::write(&ones, "norm_in = 1.0\n").expect("params");
    let mut args = base.to_vec();
    args.extend([
        "--learner",
        "lwpr",
        "--params",
        ones.to_str().expect("utf-8"),
    ]);
    let out = autoreach(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = &stdout_json_lines(&out)[0];
    assert_eq!(r["norm_in_from"], "params");
    assert_eq!(r["null_predictions"], r["n_predictions"], "{r}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_long_runs_summary_line_shows_its_first_and_last_blocks_only() {
    // 700 trials are 14 blocks of 50: the line keeps 4 + 8 of them (a
    // million-trial run would otherwise print 20 000 numbers per list);
    // summary.json keeps all.
    let dir = temp_dir("long-line");
    let ideal = concat!(env!("CARGO_MANIFEST_DIR"), "/../../bodies/james-ideal.toml");
    let out = autoreach(&[
        "run",
        "--robot",
        ideal,
        "--trials",
        "700",
        "--quiet",
        "--out",
        dir.to_str().expect("utf-8"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        line.matches("(2 more in summary.json)").count(),
        2,
        "{line}"
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).expect("summary"))
            .expect("json");
    assert_eq!(
        summary["success_rate_by_block"].as_array().map(Vec::len),
        Some(14)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
