//! Integration tests of the `autoreach` binary (the crate's single
//! integration-test entry point): they run the built executable.

use std::path::PathBuf;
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
    // (DESIGN.md section 7); 0.05 leaves room for RFWR's different updates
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
    let _ = std::fs::remove_dir_all(&dir);
}
