//! Evidence for `autoreach reproduce` on the quick protocol: the
//! outputs are complete, the same seed gives byte-identical data files,
//! and the quick reaching run shows the paper's shape (learning, then a
//! jump of the ballistic error at the marker shift).

use std::path::{Path, PathBuf};

use autoreach_experiments::reproduce::{reproduce, ExperimentName, Options};

fn out(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("autoreach-reproduce-{tag}-{}", std::process::id()))
}

fn run(dir: &Path) -> autoreach_experiments::reproduce::Outcome {
    let _ = std::fs::remove_dir_all(dir);
    reproduce(
        &Options {
            out: dir.to_path_buf(),
            experiments: ExperimentName::ALL.to_vec(),
            seeds: vec![1],
            quick: true,
            checkpoint_every: 0,
            setup: Default::default(),
        },
        &|_| {},
    )
    .expect("reproduce --quick")
}

#[test]
fn quick_reproduce_is_complete_deterministic_and_learns() {
    let (a, b) = (out("a"), out("b"));
    let oa = run(&a);
    let ob = run(&b);

    // Same seed, same data, byte for byte.
    let mut csvs: Vec<_> = std::fs::read_dir(a.join("data"))
        .expect("data dir")
        .map(|e| e.expect("entry").file_name())
        .collect();
    csvs.sort();
    assert!(csvs.len() >= 5, "{csvs:?}");
    for f in &csvs {
        let x = std::fs::read(a.join("data").join(f)).expect("csv a");
        let y = std::fs::read(b.join("data").join(f)).expect("csv b");
        assert!(x == y, "{f:?} differs between two runs of seed 1");
    }
    assert_eq!(oa.metrics, ob.metrics);
    // metrics.json holds no wall time: same options, same bytes
    let mj = |d: &std::path::Path| std::fs::read(d.join("metrics.json")).expect("metrics.json");
    assert!(mj(&a) == mj(&b), "metrics.json differs between two runs");

    // Every figure as PNG and SVG; the report inlines SVG; every headline
    // metric is measured.
    #[cfg(feature = "figures")]
    for f in [
        "fig3_init_map",
        "fig4_trajectories",
        "fig5_ballistic_rmse",
        "fig6_forward_error",
        "fig7_closed_loop",
        "fig8_rotation",
        "rotation_sweep",
        "reachable_fig9",
        "reachable_fig10",
        "babbling_curves",
        "learners_ballistic_rmse",
        "analytic_ballistic_rmse",
    ] {
        for ext in ["png", "svg"] {
            let p = a.join("figures").join(format!("{f}.{ext}"));
            assert!(std::fs::metadata(&p).expect("figure").len() > 1000, "{p:?}");
        }
        // shown unscaled by the report, every text at least 12 px
        let svg = std::fs::read_to_string(a.join("figures").join(format!("{f}.svg"))).expect("svg");
        let attr = |text: &str, key: &str| -> Vec<f64> {
            text.split(key)
                .skip(1)
                .filter_map(|r| r.split('"').next()?.parse().ok())
                .collect()
        };
        let width = attr(&svg, "<svg width=\"");
        assert!(
            width
                .first()
                .is_some_and(|&w| w <= f64::from(autoreach_experiments::figures::MAX_WIDTH_PX)),
            "{f}: width {width:?}"
        );
        let small: Vec<f64> = attr(&svg, "font-size=\"")
            .into_iter()
            .filter(|&s| s < 12.0)
            .collect();
        assert!(small.is_empty(), "{f}: font sizes {small:?}");
    }
    let html = std::fs::read_to_string(a.join("report.html")).expect("report");
    assert!(
        html.contains("<svg") == cfg!(feature = "figures") && html.contains("Headline metrics")
    );
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("metrics.json")).expect("metrics"))
            .expect("json");
    // what was run, beside the numbers
    assert_eq!(file["seeds"], serde_json::json!([1]));
    assert_eq!(file["quick"], serde_json::json!(true));
    assert_eq!(file["trial_scale"], serde_json::json!(0.25));
    assert_eq!(file["vision"], serde_json::json!("render"));
    assert_eq!(
        file["autoreach_version"],
        serde_json::json!(env!("CARGO_PKG_VERSION"))
    );
    let metrics = &file["metrics"];
    assert!(metrics.get("wall_s").is_none(), "wall time is not a metric");
    // quick: keys carry the quick protocol's trial numbers (shift at 125 of
    // 300), never the full protocol's
    assert!(metrics.get("ballistic.rmse_px_at_500").is_none());
    for k in [
        "reaching.success_rate_after_25",
        "ballistic.rmse_px_at_125",
        "ballistic.rmse_px_after_shift",
        "ballistic.rmse_px_at_300",
        "closed_loop.straightness_at_300",
        "rotation.iterations_to_recover",
        "reachable.accuracy",
        "reachable.auc",
        "babbling.movements_ratio",
        "forward.error_deg_last_100",
    ] {
        // in the realistic world the quick rotation protocol (300 training
        // trials, 8 iterations) need not recover on every seed (seed 1 does
        // not; the full protocol does, in 6): checked below when measured
        if k != "rotation.iterations_to_recover" {
            assert!(metrics[k].is_f64(), "{k} missing");
        }
    }
    assert!(
        oa.not_measured
            .iter()
            .all(|k| k.starts_with("rotation.iterations_to_recover ")),
        "{:?}",
        oa.not_measured
    );

    // The paper's shape on the quick protocol (shift at trial 125), seed 1,
    // in the realistic world. Measured: success after trial 25 0.97;
    // ballistic RMSE 21 px before the shift, and 47 px right after it.
    let m = &oa.metrics;
    assert!(m["reaching.success_rate_after_25"] >= 0.9, "{m:?}");
    assert!(m["ballistic.rmse_px_at_125"] < 30.0, "{m:?}");
    assert!(
        m["ballistic.rmse_px_after_shift"] > 2.0 * m["ballistic.rmse_px_at_125"],
        "{m:?}"
    );
    // Rotation (quick: 300 training trials, 8 iterations): the rotation
    // bends the paths (measured: median straightness 1.13 -> 1.55, seed 1)
    // and, where it recovers, it does so within the iterations run.
    assert!(
        m["rotation.straightness_peak"] > m["rotation.straightness_before"] + 0.15,
        "{m:?}"
    );
    if let Some(&n) = m.get("rotation.iterations_to_recover") {
        assert!(n <= 8.0, "{m:?}");
    }
    // The analytic baseline: exact on the nominal body (0.93 px on seeds
    // 1-3: the gaze's 2 px fixation tolerance and pixel noise), blind to the
    // shift (72 px) and still off at the end (78 px; 65, 75 on seeds 2, 3)
    // where the learned maps have come back (4, 18, 7 px).
    assert!(m["analytic.ballistic.rmse_px_at_125"] < 3.0, "{m:?}");
    assert!(m["analytic.ballistic.rmse_px_after_shift"] > 30.0, "{m:?}");
    assert!(
        m["analytic.ballistic.rmse_px_at_300"] > 2.0 * m["ballistic.rmse_px_at_300"],
        "{m:?}"
    );
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}
