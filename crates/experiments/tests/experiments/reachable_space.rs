//! The reachable-space experiment (paper section 6.3): the map learned
//! during reaching separates reachable from unreachable head
//! configurations on a held-out grid, its scores are computed right, and
//! its outputs are written.

use autoreach_behavior::AgentConfig;
use autoreach_experiments::job;
use autoreach_experiments::reachable_space::{
    self, HoldoutPoint, ReachableSpaceJob, ReachableSpaceRecords, ReachableSpaceSettings,
};
use autoreach_experiments::stats::{calibration, roc_auc};
use autoreach_runtime::checkpoint::Checkpointer;

/// The experiment for `seed`, checkpointing with `ckpt` if given.
fn run(
    settings: &ReachableSpaceSettings,
    seed: u64,
    ckpt: Option<&Checkpointer>,
    progress: &dyn Fn(u64, u64),
) -> ReachableSpaceRecords {
    let job = ReachableSpaceJob::new(settings, seed).expect("job");
    job::drive(job, ckpt, progress)
        .expect("trials")
        .evaluate()
        .expect("evaluation")
}

#[test]
fn roc_auc_and_calibration_on_known_cases() {
    // perfect ranking, inverted ranking, all tied, one class only
    let perfect = [(0.1, false), (0.2, false), (0.8, true), (0.9, true)];
    assert_eq!(roc_auc(&perfect), Some(1.0));
    let inverted: Vec<_> = perfect.iter().map(|&(p, y)| (1.0 - p, y)).collect();
    assert_eq!(roc_auc(&inverted), Some(0.0));
    assert_eq!(roc_auc(&[(0.5, true), (0.5, false)]), Some(0.5));
    assert_eq!(roc_auc(&[(0.3, true), (0.7, true)]), None);
    // 1 of the 3 negatives outranks 1 of the 2 positives: U = 5 of 6
    let mixed = [
        (0.1, false),
        (0.2, false),
        (0.6, false),
        (0.5, true),
        (0.9, true),
    ];
    assert!((roc_auc(&mixed).expect("both classes") - 5.0 / 6.0).abs() < 1e-12);

    let pt = |p: Option<f64>, reachable| HoldoutPoint {
        vergence_deg: 0.0,
        yaw_deg: 0.0,
        pitch_deg: 0.0,
        p,
        reachable,
    };
    let pts = [
        pt(None, false),
        pt(Some(0.05), true),
        pt(Some(1.0), true),
        pt(Some(0.95), false),
    ];
    let c = calibration(&pts.map(|h| h.scored()), 2);
    assert_eq!(c.len(), 2);
    assert_eq!((c[0].count, c[1].count), (2, 2));
    assert_eq!(c[0].observed_reachable, Some(0.5));
    assert!((c[1].mean_predicted.expect("filled") - 0.975).abs() < 1e-12);
}

#[test]
fn quick_reachable_space_map_matches_ground_truth_and_writes_outputs() {
    let settings = ReachableSpaceSettings::quick();
    let rec = run(&settings, 1, None, &|_, _| {});
    let m = &rec.metrics;
    eprintln!("quick metrics: {m:#?}");
    assert_eq!(rec.trials.len() as u64, settings.trials);
    let [a, b, c] = settings.holdout;
    assert_eq!(rec.holdout.len(), a * b * c);
    assert_eq!(
        rec.calibration.iter().map(|b| b.count).sum::<usize>(),
        rec.holdout.len()
    );
    assert_eq!(rec.slices.len(), 1 + settings.pitch_slices_deg.len());
    // The held-out grid is mixed (about 85% of the box is reachable,
    // docs/design.md, section Encodings), so always answering "reachable" scores about 0.85
    // and a constant map has AUC 0.5. After 400 trials the map must beat
    // the base rate and rank clearly better than chance (seed 1 measured
    // accuracy 0.90, AUC 0.98 on this coarse grid). The full protocol's
    // scores are read with `full_protocol_metrics` (seed 1: 0.91, 0.97).
    let frac = m.holdout.reachable_fraction;
    assert!((0.6..0.95).contains(&frac), "reachable fraction {frac}");
    assert!(
        m.accuracy > frac.max(1.0 - frac),
        "accuracy {} vs base rate {frac}",
        m.accuracy
    );
    let auc = m.auc.expect("both classes on the grid");
    assert!(auc > 0.85, "auc {auc}");

    let dir = std::env::temp_dir().join(format!("autoreach-reach-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let written = reachable_space::write_outputs(&dir, &rec).expect("write");
    let figures: &[&str] = if cfg!(feature = "figures") {
        &["figures/reachable_fig9.png", "figures/reachable_fig10.svg"]
    } else {
        &[]
    };
    for name in [
        "data/reachable_trials.csv",
        "data/reachable_slices.csv",
        "data/reachable_holdout.csv",
        "data/reachable_calibration.csv",
        "data/reachable_metrics.json",
    ]
    .iter()
    .chain(figures)
    {
        let p = dir.join(name);
        assert!(written.contains(&p), "{name} not reported");
        let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        assert!(len > 100, "{name}: {len} bytes");
    }
    if cfg!(feature = "figures") {
        let svg = std::fs::read_to_string(dir.join("figures/reachable_fig10.svg")).expect("svg");
        // the slices, their axes and the key of the colours and the hatching
        assert!(svg.contains("vergence (deg)") && svg.contains("pitch = 30 deg"));
        assert!(svg.contains("P(reachable)") && svg.contains("truly unreachable"));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn honest_labels_put_fewer_zeros_on_reachable_targets_and_label_each_trial_once() {
    let paper = ReachableSpaceSettings::quick();
    let mut honest = paper.clone();
    honest.setup.agent =
        AgentConfig::from_toml(include_str!("../../../../configs/reachable-evidence.toml"))
            .expect("configs/reachable-evidence.toml");
    let runs = [&paper, &honest].map(|s| run(s, 1, None, &|_, _| {}));
    for (rec, once) in runs.iter().zip([false, true]) {
        let mut prev = (0, 0);
        for r in &rec.trials {
            let d_reach = r.reach_samples - prev.0;
            let d_fwd = r.fwd_samples - prev.1;
            prev = (r.reach_samples, r.fwd_samples);
            // a 0-label only for a failed reach of a fixated target
            if r.zero_label {
                assert!(!r.success && r.outcome != "target_not_found", "{r:?}");
            }
            // the hand's fixation (a forward-map sample) labels 1 in every
            // trial under the paper's rule, only in reached ones otherwise
            let hand = if once {
                d_fwd * u64::from(r.success)
            } else {
                d_fwd
            };
            assert_eq!(d_reach, hand + u64::from(r.zero_label), "{r:?}");
        }
    }
    let [p, h] = [0, 1].map(|i| runs[i].metrics.false_unreachable_label_rate);
    // seed 1 measured 0.28 under the paper's rule and 0.064 with the
    // evidence rule (seeds 1-4: 0.28-0.35 against 0.06-0.13): at least
    // halved, and it must not get there by giving no 0-label at all
    assert!(h < 0.5 * p, "false 0-label rate {h} against {p}");
    let zeros = runs[1].trials.iter().filter(|r| r.zero_label).count();
    assert!(zeros >= 30, "{zeros} 0-labels");

    // metrics.json and the report name what the config changed, leaf by
    // leaf; nothing for the default agent
    assert!(paper.setup.agent_changes().is_empty());
    let changes = honest.setup.agent_changes();
    let keys: Vec<&str> = changes.keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "maps.reachable.init_d",
            "maps.reachable.max_rfs",
            "maps.reachable.norm_in",
            "maps.reachable.w_gen",
            "reachable.label_hand_after_failure",
            "reachable.zero_labels",
        ]
    );
    assert_eq!(changes["reachable.zero_labels"], "evidence");
    assert_eq!(changes["maps.reachable.w_gen"], 0.2);
}

#[test]
fn a_resumed_reachable_space_run_gives_the_same_records() {
    let settings = ReachableSpaceSettings {
        trials: 120,
        slice_cells: 5,
        holdout: [3, 4, 3],
        ..ReachableSpaceSettings::quick()
    };
    let dir = std::env::temp_dir().join(format!("autoreach-reach-ckpt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let ckpt = Checkpointer::in_dir(&dir, 50);
    let copy = dir.join("at50.bin");
    let full = run(&settings, 4, Some(&ckpt), &|done, _| {
        if done == 60 {
            std::fs::copy(ckpt.path(), &copy).expect("copy checkpoint");
        }
    });
    let at50 = Checkpointer::new(&copy, 50);
    let loaded: ReachableSpaceJob = job::load(&at50).expect("checkpoint");
    let resumed = job::drive(loaded, Some(&at50), &|_, _| {})
        .expect("resumed trials")
        .evaluate()
        .expect("evaluation");
    assert_eq!(resumed, full);
    // and the same as without checkpoints at all
    assert_eq!(run(&settings, 4, None, &|_, _| {}), full);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_fixation_rate_is_counted_per_head_region() {
    use autoreach_runtime::lifelong::TrialRow;
    let row = |yaw: f64, pitch: f64, outcome: &str| TrialRow {
        target_yaw_deg: Some(yaw),
        target_pitch_deg: Some(pitch),
        outcome: outcome.into(),
        ..TrialRow::default()
    };
    let rows = [
        row(15.0, 0.0, "reached"),
        row(29.9, -5.0, "target_not_found"),
        // an upper edge inside belongs to the next region, the last
        // region's upper edge to the last region
        row(30.0, 0.0, "timeout"),
        row(50.0, 10.0, "skipped"),
        row(50.0, 10.0, "target_not_found"),
        // outside every region: left out
        row(5.0, 0.0, "reached"),
        row(20.0, 11.0, "reached"),
        TrialRow::default(),
    ];
    let regions =
        reachable_space::fixation_by_region(&rows, &[vec![10.0, 30.0, 50.0], vec![-10.0, 10.0]]);
    let got: Vec<_> = regions
        .iter()
        .map(|r| (r.yaw_deg, r.pitch_deg, r.trials, r.fixated, r.rate()))
        .collect();
    assert_eq!(
        got,
        vec![
            ([10.0, 30.0], [-10.0, 10.0], 2, 1, Some(0.5)),
            ([30.0, 50.0], [-10.0, 10.0], 3, 2, Some(2.0 / 3.0)),
        ]
    );
    // a region without trials has no rate
    let empty =
        reachable_space::fixation_by_region(&rows[..1], &[vec![40.0, 60.0], vec![0.0, 5.0]]);
    assert_eq!(empty[0].rate(), None);
}

#[test]
fn region_edges_that_do_not_ascend_are_refused() {
    let s = ReachableSpaceSettings {
        fixation_regions_deg: [vec![10.0, 30.0, 30.0], vec![-30.0, 30.0]],
        ..ReachableSpaceSettings::quick()
    };
    let e = ReachableSpaceJob::new(&s, 1).expect_err("refused");
    assert!(e.to_string().contains("fixation_regions_deg"), "{e}");
}
