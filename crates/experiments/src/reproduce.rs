//! `autoreach reproduce` and `autoreach experiment NAME` (issue 5): the
//! registry of the paper's experiments (section 6), run for one or more
//! seeds in parallel (rayon), written as `DIR/data/*.csv`,
//! `DIR/figures/*.png|svg`, `DIR/metrics.json` and `DIR/report.html`.
//!
//! Each experiment is a function from settings and a seed to a records
//! struct ([`Records`]); figures, metrics and report sections are drawn
//! from the records of all seeds afterwards.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use autoreach_learn::LearnerKind;

use crate::babbling::{babbling, BabblingError, BabblingRecords, BabblingSettings};
use crate::figures::{mean_sd, Figure, FigureError, Panel, Series, Style};
use crate::probes::table1_points;
use crate::probes_init_map::{run_init_map, InitMapRecords, InitMapSettings};
use crate::probes_rotation::{rotation_units, run_rotation, RotationRecords, RotationSettings};
use crate::reachable_space::{
    reachable_space_with, ReachableSpaceError, ReachableSpaceRecords, ReachableSpaceSettings,
};
use crate::reaching::{fresh, run_reaching, ReachingRecords, ReachingSettings};
use crate::report::{self, Comparison, Section};
use crate::run::ProbeMovement;
use crate::run::RunError;

/// Why an experiment or its outputs failed.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The run itself failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// A figure failed.
    #[error(transparent)]
    Figure(#[from] FigureError),
    /// Writing an output failed.
    #[error("writing {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        reason: String,
    },
    /// The reachable-space experiment failed.
    #[error(transparent)]
    ReachableSpace(#[from] ReachableSpaceError),
    /// The babbling comparison failed.
    #[error(transparent)]
    Babbling(#[from] BabblingError),
    /// No experiment of that name.
    #[error("unknown experiment {0:?}; known: {known}", known = ExperimentName::ALL.map(|e| e.name()).join(", "))]
    Unknown(String),
}

/// The experiments of the registry (the analytic-model comparison is not
/// in it yet; the LWPR run compares learners on the reaching metrics). A metric key of issue 5 whose experiment did not run is
/// listed in the report as not yet measured, never given a value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ExperimentName {
    /// E1 with its ballistic (Fig. 5) and closed-loop (Fig. 7) probes.
    Reaching,
    /// The 45 deg visual rotation (Fig. 8).
    Rotation,
    /// The initialization map (Fig. 3).
    InitMap,
    /// The reachable-space map (Figs. 9-10), [`crate::reachable_space`].
    ReachableSpace,
    /// Motor babbling against goal-directed learning, [`crate::babbling`].
    Babbling,
    /// `reaching` with LWPR for every map instead of RFWR (the learner
    /// comparison the paper lacked).
    ReachingLwpr,
}

impl ExperimentName {
    /// Every registered experiment, in report order.
    pub const ALL: [ExperimentName; 6] = [
        ExperimentName::InitMap,
        ExperimentName::Reaching,
        ExperimentName::Rotation,
        ExperimentName::ReachableSpace,
        ExperimentName::Babbling,
        ExperimentName::ReachingLwpr,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            ExperimentName::Reaching => "reaching",
            ExperimentName::Rotation => "rotation",
            ExperimentName::InitMap => "init-map",
            ExperimentName::ReachableSpace => "reachable-space",
            ExperimentName::Babbling => "babbling",
            ExperimentName::ReachingLwpr => "reaching-lwpr",
        }
    }

    /// Parses a command-line name.
    pub fn parse(s: &str) -> Result<Self, ExperimentError> {
        Self::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| ExperimentError::Unknown(s.to_string()))
    }
}

/// The records of one experiment for one seed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Records {
    /// `reaching`.
    Reaching(ReachingRecords),
    /// `rotation`.
    Rotation(RotationRecords),
    /// `init-map`.
    InitMap(InitMapRecords),
    /// `reachable-space`.
    ReachableSpace(Box<ReachableSpaceRecords>),
    /// `babbling`.
    Babbling(Box<BabblingRecords>),
    /// `reaching-lwpr`.
    ReachingLwpr(ReachingRecords),
}

/// A progress report: `done` of `total` units of `experiment` for `seed`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// The experiment.
    pub experiment: ExperimentName,
    /// The seed.
    pub seed: u64,
    /// Units done (trials).
    pub done: u64,
    /// Units in all.
    pub total: u64,
}

/// Options of a reproduce or experiment run.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Output folder.
    pub out: PathBuf,
    /// Experiments to run.
    pub experiments: Vec<ExperimentName>,
    /// Seeds (one run per seed and experiment, in parallel).
    pub seeds: Vec<u64>,
    /// The shrunken protocols (CI).
    pub quick: bool,
}

/// The total work units of `e` (for progress bars).
pub fn total_units(e: ExperimentName, quick: bool) -> u64 {
    match e {
        ExperimentName::Reaching | ExperimentName::ReachingLwpr => reaching_settings(quick).trials,
        ExperimentName::Rotation => rotation_units(&rotation_settings(quick)),
        ExperimentName::InitMap | ExperimentName::Babbling => 1,
        ExperimentName::ReachableSpace => reachable_settings(quick).trials,
    }
}

fn reachable_settings(quick: bool) -> ReachableSpaceSettings {
    if quick {
        ReachableSpaceSettings::quick()
    } else {
        ReachableSpaceSettings::default()
    }
}

fn rotation_settings(quick: bool) -> RotationSettings {
    if quick {
        RotationSettings::quick()
    } else {
        RotationSettings::paper()
    }
}

fn reaching_settings(quick: bool) -> ReachingSettings {
    if quick {
        ReachingSettings::quick()
    } else {
        ReachingSettings::paper()
    }
}

/// Runs experiment `e` for `seed`.
pub fn run_experiment(
    e: ExperimentName,
    quick: bool,
    seed: u64,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<Records, ExperimentError> {
    match e {
        ExperimentName::Reaching | ExperimentName::ReachingLwpr => {
            let mut s = reaching_settings(quick);
            if e == ExperimentName::ReachingLwpr {
                s.learner = LearnerKind::Lwpr;
            }
            let total = s.trials;
            let r = run_reaching(&s, seed, &|done| {
                progress(Progress {
                    experiment: e,
                    seed,
                    done,
                    total,
                })
            })?;
            Ok(if e == ExperimentName::ReachingLwpr {
                Records::ReachingLwpr(r)
            } else {
                Records::Reaching(r)
            })
        }
        ExperimentName::Rotation => {
            let s = rotation_settings(quick);
            let total = rotation_units(&s);
            let r = run_rotation(&s, seed, &|done| {
                progress(Progress {
                    experiment: e,
                    seed,
                    done,
                    total,
                })
            })?;
            Ok(Records::Rotation(r))
        }
        ExperimentName::InitMap => {
            let r = run_init_map(&InitMapSettings::default(), seed)?;
            progress(Progress {
                experiment: e,
                seed,
                done: 1,
                total: 1,
            });
            Ok(Records::InitMap(r))
        }
        ExperimentName::ReachableSpace => {
            let s = reachable_settings(quick);
            let total = s.trials;
            let r = reachable_space_with(&s, seed, None, false, |row, _| {
                progress(Progress {
                    experiment: e,
                    seed,
                    done: row.index + 1,
                    total,
                })
            })?;
            Ok(Records::ReachableSpace(Box::new(r)))
        }
        ExperimentName::Babbling => {
            let s = if quick {
                BabblingSettings::quick()
            } else {
                BabblingSettings::default()
            };
            let r = babbling(&s, seed)?;
            progress(Progress {
                experiment: e,
                seed,
                done: 1,
                total: 1,
            });
            Ok(Records::Babbling(Box::new(r)))
        }
    }
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// The metrics (the keys of issue 5 that were measured).
    pub metrics: BTreeMap<String, f64>,
    /// Keys of issue 5 not measured by this run.
    pub not_measured: Vec<String>,
    /// Wall time (s).
    pub wall_s: f64,
}

/// Every metric key of issue 5, with the experiment that measures it.
pub const METRIC_KEYS: [(&str, &str); 10] = [
    ("reaching.success_rate_after_25", "reaching"),
    ("ballistic.rmse_px_at_500", "reaching"),
    ("ballistic.rmse_px_after_shift", "reaching"),
    ("ballistic.rmse_px_at_1200", "reaching"),
    ("closed_loop.straightness_at_1200", "reaching"),
    ("rotation.iterations_to_recover", "rotation"),
    ("reachable.accuracy", "reachable-space"),
    ("reachable.auc", "reachable-space"),
    ("babbling.movements_ratio", "babbling"),
    ("wall_s", "all"),
];

fn io(p: &Path, e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Io {
        path: p.display().to_string(),
        reason: e.to_string(),
    }
}

fn write_csv<T: Serialize>(
    path: &Path,
    rows: impl IntoIterator<Item = T>,
) -> Result<(), ExperimentError> {
    let mut w = csv::Writer::from_path(path).map_err(|e| io(path, e))?;
    for r in rows {
        w.serialize(r).map_err(|e| io(path, e))?;
    }
    w.flush().map_err(|e| io(path, e))
}

/// Runs `opts`, writing every output under `opts.out`; `progress` is called
/// from the worker threads.
pub fn reproduce(
    opts: &Options,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<Outcome, ExperimentError> {
    let wall = Instant::now();
    let data = opts.out.join("data");
    let figs = opts.out.join("figures");
    for d in [&opts.out, &data, &figs] {
        std::fs::create_dir_all(d).map_err(|e| io(d, e))?;
    }
    let jobs: Vec<(ExperimentName, u64)> = opts
        .experiments
        .iter()
        .flat_map(|&e| opts.seeds.iter().map(move |&s| (e, s)))
        .collect();
    let results: Vec<Records> = jobs
        .par_iter()
        .map(|&(e, s)| run_experiment(e, opts.quick, s, progress))
        .collect::<Result<_, _>>()?;
    let mut metrics = BTreeMap::new();
    let mut sections = Vec::new();
    let init: Vec<&InitMapRecords> = results
        .iter()
        .filter_map(|r| match r {
            Records::InitMap(r) => Some(r),
            _ => None,
        })
        .collect();
    if !init.is_empty() {
        sections.extend(init_map_outputs(&init, &data, &figs)?);
    }
    let reaching: Vec<&ReachingRecords> = results
        .iter()
        .filter_map(|r| match r {
            Records::Reaching(r) => Some(r),
            _ => None,
        })
        .collect();
    if !reaching.is_empty() {
        sections.extend(reaching_outputs(&reaching, &data, &figs, &mut metrics)?);
    }
    let rotation: Vec<&RotationRecords> = results
        .iter()
        .filter_map(|r| match r {
            Records::Rotation(r) => Some(r),
            _ => None,
        })
        .collect();
    if !rotation.is_empty() {
        sections.extend(rotation_outputs(&rotation, &data, &figs, &mut metrics)?);
    }
    let reach: Vec<&ReachableSpaceRecords> = results
        .iter()
        .filter_map(|r| match r {
            Records::ReachableSpace(r) => Some(r.as_ref()),
            _ => None,
        })
        .collect();
    if !reach.is_empty() {
        sections.extend(reachable_outputs(&reach, &opts.out, &mut metrics)?);
    }
    let babble: Vec<&BabblingRecords> = results
        .iter()
        .filter_map(|r| match r {
            Records::Babbling(r) => Some(r.as_ref()),
            _ => None,
        })
        .collect();
    if !babble.is_empty() {
        sections.extend(babbling_outputs(&babble, &opts.out, &mut metrics)?);
    }
    let lwpr: Vec<&ReachingRecords> = results
        .iter()
        .filter_map(|r| match r {
            Records::ReachingLwpr(r) => Some(r),
            _ => None,
        })
        .collect();
    if !lwpr.is_empty() {
        sections.extend(learner_outputs(
            &reaching,
            &lwpr,
            &data,
            &figs,
            &mut metrics,
        )?);
    }
    let wall_s = wall.elapsed().as_secs_f64();
    metrics.insert("wall_s".to_string(), wall_s);
    let not_measured: Vec<String> = METRIC_KEYS
        .iter()
        .filter(|(k, _)| !metrics.contains_key(*k))
        .map(|(k, e)| format!("{k} (experiment `{e}`)"))
        .collect();
    let outcome = Outcome {
        metrics,
        not_measured,
        wall_s,
    };
    let mpath = opts.out.join("metrics.json");
    let text = serde_json::to_string_pretty(&outcome.metrics).map_err(|e| io(&mpath, e))?;
    std::fs::write(&mpath, text + "\n").map_err(|e| io(&mpath, e))?;
    let html = report::html(&report::Page {
        version: env!("CARGO_PKG_VERSION"),
        seeds: &opts.seeds,
        quick: opts.quick,
        experiments: &opts
            .experiments
            .iter()
            .map(|e| e.name())
            .collect::<Vec<_>>(),
        wall_s,
        sections: &sections,
        metrics: &outcome.metrics,
        not_measured: &outcome.not_measured,
        headline: &METRIC_KEYS.map(|(k, _)| k),
    });
    let rpath = opts.out.join("report.html");
    std::fs::write(&rpath, html).map_err(|e| io(&rpath, e))?;
    Ok(outcome)
}

/// Mean over seeds of the values that exist, inserted as `key` (and
/// `key.sd` with several seeds).
fn put(metrics: &mut BTreeMap<String, f64>, key: &str, v: Vec<Option<f64>>) -> Option<(f64, f64)> {
    let v: Vec<f64> = v.into_iter().flatten().collect();
    let (m, sd) = mean_sd(&v)?;
    metrics.insert(key.to_string(), m);
    if v.len() > 1 {
        metrics.insert(format!("{key}.sd"), sd);
    }
    Some((m, sd))
}

fn fmt_ms(v: Option<(f64, f64)>, unit: &str, seeds: usize) -> String {
    match v {
        Some((m, sd)) if seeds > 1 => format!("{m:.2} {unit} (s.d. {sd:.2} over {seeds} seeds)"),
        Some((m, _)) => format!("{m:.2} {unit}"),
        None => "not measured".into(),
    }
}

#[derive(Serialize)]
struct ProbeCsvRow {
    seed: u64,
    stage: u64,
    after_perturbation: bool,
    config: usize,
    error_px: Option<f64>,
    reachable: bool,
}

#[derive(Serialize)]
struct ClosedLoopCsvRow {
    seed: u64,
    stage: u64,
    inverse_samples: u64,
    movement: usize,
    goal_x1: f64,
    goal_x2: f64,
    straightness: f64,
    reached: bool,
    path: String,
}

#[derive(Serialize)]
struct Table1CsvRow {
    config: usize,
    vergence_deg: f64,
    yaw_deg: f64,
    pitch_deg: f64,
    x_m: Option<f64>,
    y_m: Option<f64>,
    z_m: Option<f64>,
}

/// Writes the `reaching` data, Figs. 4-7 and Table 1; fills its metrics.
fn reaching_outputs(
    recs: &[&ReachingRecords],
    data: &Path,
    figs: &Path,
    metrics: &mut BTreeMap<String, f64>,
) -> Result<Vec<Section>, ExperimentError> {
    let k = recs.len();
    for r in recs {
        let s = r.seed;
        write_csv(
            &data.join(format!("reaching_trials_seed{s}.csv")),
            &r.trials,
        )?;
        write_csv(
            &data.join(format!("ballistic_seed{s}.csv")),
            r.ballistic.iter().flat_map(|p| {
                p.errors_px
                    .iter()
                    .zip(&p.reachable)
                    .enumerate()
                    .map(move |(i, (e, &reachable))| ProbeCsvRow {
                        seed: s,
                        stage: p.stage,
                        after_perturbation: p.after_perturbation,
                        config: i + 1,
                        error_px: *e,
                        reachable,
                    })
            }),
        )?;
        write_csv(
            &data.join(format!("closed_loop_seed{s}.csv")),
            r.closed_loop.iter().flat_map(|c| {
                c.movements
                    .iter()
                    .enumerate()
                    .map(move |(i, m)| ClosedLoopCsvRow {
                        seed: s,
                        stage: c.stage,
                        inverse_samples: c.inverse_samples,
                        movement: i,
                        goal_x1: m.goal[1],
                        goal_x2: m.goal[2],
                        straightness: m.straightness,
                        reached: m.reached,
                        path: m
                            .path
                            .iter()
                            .map(|p| format!("{:.2}:{:.2}", p[0], p[1]))
                            .collect::<Vec<_>>()
                            .join(" "),
                    })
            }),
        )?;
        write_csv(
            &data.join(format!("trajectories_seed{s}.csv")),
            &r.trajectories,
        )?;
    }
    let first = recs[0];
    let set = &first.settings;

    // metrics
    let succ = put(
        metrics,
        "reaching.success_rate_after_25",
        recs.iter().map(|r| r.success_rate_from(25)).collect(),
    );
    let at500 = put(
        metrics,
        "ballistic.rmse_px_at_500",
        recs.iter().map(|r| r.rmse_at_shift()).collect(),
    );
    let after = put(
        metrics,
        "ballistic.rmse_px_after_shift",
        recs.iter().map(|r| r.rmse_after_shift()).collect(),
    );
    let end = put(
        metrics,
        "ballistic.rmse_px_at_1200",
        recs.iter().map(|r| r.rmse_at_end()).collect(),
    );
    let end_r = put(
        metrics,
        "ballistic.rmse_px_at_1200_reachable_only",
        recs.iter()
            .map(|r| r.probe(r.settings.trials, false)?.rmse_reachable())
            .collect(),
    );
    let unreachable_end = put(
        metrics,
        "ballistic.unreachable_configs_at_1200",
        recs.iter()
            .map(|r| {
                r.probe(r.settings.trials, false)
                    .map(|p| p.reachable.iter().filter(|&&x| !x).count() as f64)
            })
            .collect(),
    );
    let recover = put(
        metrics,
        "ballistic.trials_to_1.2x_pre_shift",
        recs.iter()
            .map(|r| r.trials_to_recover_from_shift(1.2).map(|t| t as f64))
            .collect(),
    );
    let straight = put(
        metrics,
        "closed_loop.straightness_at_1200",
        recs.iter().map(|r| r.straightness_at_end()).collect(),
    );
    let early_fail: Vec<Option<f64>> = recs
        .iter()
        .map(|r| Some(r.trials.iter().take(25).filter(|t| !t.success).count() as f64))
        .collect();
    let early = put(metrics, "reaching.failures_in_first_25", early_fail);
    let stage_note = |t: u64| {
        if set.trials == 1200 {
            String::new()
        } else {
            format!(" (quick: stage {t})")
        }
    };

    let mut sections = Vec::new();

    // Fig. 4
    let tr: Vec<u64> = {
        let mut v: Vec<u64> = first.trajectories.iter().map(|p| p.trial).collect();
        v.dedup();
        v
    };
    let half = fresh(first.seed)
        .map(|(_, a)| a.config().closed_loop.central_half_width_px)
        .unwrap_or(60.0);
    let panels = tr
        .iter()
        .map(|&t| {
            let pts = |closed: bool| {
                let mut v = Vec::new();
                let mut last: Option<bool> = None;
                for p in first.trajectories.iter().filter(|p| p.trial == t) {
                    if p.closed_loop == closed {
                        v.push((p.x1, p.x2));
                    } else if last == Some(closed) {
                        v.push((f64::NAN, f64::NAN));
                    }
                    last = Some(p.closed_loop);
                }
                v
            };
            Panel {
                title: format!("trial {}", t + 1),
                x_label: "x1 (px)".into(),
                y_label: "x2 (px)".into(),
                series: vec![
                    Series::line("open loop", 0, pts(false)),
                    Series::line("closed loop", 1, pts(true)),
                ],
                rects: vec![((-half, -half), (half, half))],
                x_range: Some((-160.0, 160.0)),
                y_range: Some((-120.0, 120.0)),
                ..Panel::default()
            }
        })
        .collect();
    let fig4 = Figure {
        name: "fig4_trajectories".into(),
        panels,
        cols: 4,
        panel_size: (330, 270),
    };
    sections.push(Section {
        title: "Fig. 4: visual trajectories of early reaching trials".into(),
        svg: fig4.write(figs)?,
        text: format!(
            "Hand (x1, x2) relative to the fixated target, ground truth, seed {}; the central square (half-width {half} px) where the closed loop starts is shaded.",
            first.seed
        ),
        comparisons: vec![Comparison {
            what: "failed reaches".into(),
            paper: "only among the first 25 trials".into(),
            ours: format!(
                "{} in the first 25; success after trial 25: {}",
                fmt_ms(early, "", k),
                fmt_ms(succ, "", k)
            ),
        }],
    });

    // Fig. 5
    let mut order: Vec<(u64, bool)> = first
        .ballistic
        .iter()
        .map(|p| (p.stage, p.after_perturbation))
        .collect();
    order.sort_unstable();
    let mut rmse_pts = Vec::new();
    let mut band = Vec::new();
    for &(stage, aft) in &order {
        let x = stage as f64 + if aft { 0.5 } else { 0.0 };
        if k == 1 {
            if let Some(p) = first.probe(stage, aft) {
                if let (Some(r), Some((m, sd))) = (p.rmse(), mean_sd(&p.seen())) {
                    rmse_pts.push((x, r));
                    band.push((x, (m - sd).max(0.0), m + sd));
                }
            }
        } else {
            let v: Vec<f64> = recs
                .iter()
                .filter_map(|r| r.probe(stage, aft)?.rmse())
                .collect();
            if let Some((m, sd)) = mean_sd(&v) {
                rmse_pts.push((x, m));
                band.push((x, (m - sd).max(0.0), m + sd));
            }
        }
    }
    let band_name = if k == 1 {
        "RMSE over the 8 (band: mean +- s.d. of the 8)".to_string()
    } else {
        format!("RMSE, mean +- s.d. over {k} seeds")
    };
    let mut markers = vec![(set.shift_at as f64, "marker shift".to_string())];
    markers.extend(
        set.recalibrations
            .iter()
            .map(|&t| (t as f64, "recalibration".to_string())),
    );
    let fig5 = Figure::single(
        "fig5_ballistic_rmse",
        Panel {
            title: "Fig. 5: ballistic reaching error, 8 Table 1 targets".into(),
            x_label: "trials (forward-map samples)".into(),
            y_label: "RMSE (px)".into(),
            series: vec![Series::line(band_name, 0, rmse_pts).with_band(band)],
            markers: markers.clone(),
            ..Panel::default()
        },
    );
    sections.push(Section {
        title: "Fig. 5: ballistic reaching (open loop only, learning frozen)".into(),
        svg: fig5.write(figs)?,
        text: "The head is put at each Table 1 configuration, the eq. 3 posture planned on a clone of the agent, and |x| of the hand measured there (ground truth). At the shift stage the probe runs before and right after the shift.".into(),
        comparisons: vec![
            Comparison {
                what: format!("RMSE after {} trials{}", set.shift_at, stage_note(set.shift_at)),
                paper: "about 10 px (s.d. 5)".into(),
                ours: fmt_ms(at500, "px", k),
            },
            Comparison {
                what: "RMSE right after the 6 cm marker shift".into(),
                paper: "62 px".into(),
                ours: fmt_ms(after, "px", k),
            },
            Comparison {
                what: "trials after the shift to <= 1.2x the pre-shift RMSE".into(),
                paper: "\"decreases again\" (no number)".into(),
                ours: fmt_ms(recover, "trials", k),
            },
            Comparison {
                what: format!("RMSE after {} trials", set.trials),
                paper: "not reported (decreasing)".into(),
                ours: format!(
                    "{} over all 8; {} over the reachable ones ({} of the 8 out of reach of the shifted marker)",
                    fmt_ms(end, "px", k),
                    fmt_ms(end_r, "px", k),
                    fmt_ms(unreachable_end, "", k)
                ),
            },
        ],
    });

    // Table 1
    let (sim, _) = fresh(first.seed)?;
    let t1 = table1_points(&sim);
    write_csv(
        &data.join("table1.csv"),
        t1.iter().map(|(i, q, p)| Table1CsvRow {
            config: *i,
            vergence_deg: q[0],
            yaw_deg: q[1],
            pitch_deg: q[2],
            x_m: p.map(|p| p[0]),
            y_m: p.map(|p| p[1]),
            z_m: p.map(|p| p[2]),
        }),
    )?;
    let err_at = |stage: u64, i: usize| {
        let v: Vec<f64> = recs
            .iter()
            .filter_map(|r| r.probe(stage, false)?.errors_px.get(i).copied().flatten())
            .collect();
        mean_sd(&v).map_or("-".to_string(), |(m, _)| format!("{m:.1}"))
    };
    let mut rows = String::new();
    for (i, q, p) in &t1 {
        let pt = p.map_or("-".to_string(), |p| {
            format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2])
        });
        rows.push_str(&format!(
            "<tr><td>{i}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{pt}</td><td>{}</td><td>{}</td></tr>\n",
            q[0],
            q[1],
            q[2],
            err_at(set.shift_at, i - 1),
            err_at(set.trials, i - 1)
        ));
    }
    sections.push(Section {
        title: "Table 1: the eight probe head configurations".into(),
        svg: format!(
            "<table><tr><th>#</th><th>vergence (deg)</th><th>yaw (deg)</th><th>pitch (deg)</th><th>fixated 3D point (m, body root frame)</th><th>error at {} (px)</th><th>error at {} (px)</th></tr>\n{rows}</table>",
            set.shift_at, set.trials
        ),
        text: "James encoding (DESIGN.md section 3.2); configuration 1's pitch is unreadable in the source: 0 deg.".into(),
        comparisons: vec![],
    });

    // Fig. 6
    let n = set.trials as usize;
    let smooth = |r: &ReachingRecords| -> Vec<Option<f64>> {
        let w = 10usize;
        (0..n)
            .map(|i| {
                let lo = i.saturating_sub(w - 1);
                let v: Vec<f64> = r.trials[lo..=i.min(r.trials.len().saturating_sub(1))]
                    .iter()
                    .filter_map(|t| t.fwd_error_before_update_deg)
                    .collect();
                mean_sd(&v).map(|(m, _)| m)
            })
            .collect()
    };
    let sm: Vec<Vec<Option<f64>>> = recs.iter().map(|r| smooth(r)).collect();
    let mut pts = Vec::new();
    let mut band6 = Vec::new();
    for i in 0..n {
        let v: Vec<f64> = sm
            .iter()
            .filter_map(|s| s.get(i).copied().flatten())
            .collect();
        if let Some((m, sd)) = mean_sd(&v) {
            pts.push(((i + 1) as f64, m));
            band6.push(((i + 1) as f64, (m - sd).max(0.0), m + sd));
        }
    }
    let raw: Vec<(f64, f64)> = first
        .trials
        .iter()
        .filter_map(|t| Some(((t.index + 1) as f64, t.fwd_error_before_update_deg?)))
        .collect();
    let mut series = vec![];
    if k == 1 {
        series.push(Series::line("per trial", 5, raw).styled(Style::Points));
        series.push(Series::line("running mean of 10", 0, pts));
    } else {
        series.push(
            Series::line(
                format!("running mean of 10, mean +- s.d. over {k} seeds"),
                0,
                pts,
            )
            .with_band(band6),
        );
    }
    let fig6 = Figure::single(
        "fig6_forward_error",
        Panel {
            title: "Fig. 6: forward-map error before each update".into(),
            x_label: "trials (forward-map samples)".into(),
            y_label: "error, mean of the 3 outputs (deg)".into(),
            series,
            markers,
            ..Panel::default()
        },
    );
    sections.push(Section {
        title: "Fig. 6: arm-head forward map estimation error".into(),
        svg: fig6.write(figs)?,
        text: format!(
            "Prequential error: each new sample is predicted, then learned. Recalibration: encoder offsets of s.d. {} deg on all 7 joints (the paper gives no value).",
            set.recalibration_sigma_deg
        ),
        comparisons: vec![Comparison {
            what: "shape".into(),
            paper: "decreasing; a sudden rise at the shift (500), small rises at the recalibrations (800, 1000), then decreasing".into(),
            ours: "see the figure".into(),
        }],
    });

    // Fig. 7
    let panels = first
        .closed_loop
        .iter()
        .map(|c| Panel {
            title: format!(
                "{} trials ({} inverse samples): {}",
                c.stage,
                c.inverse_samples,
                c.median_straightness()
                    .map_or("-".into(), |s| format!("{s:.2}"))
            ),
            x_label: "x1 (px)".into(),
            y_label: "x2 (px)".into(),
            series: c
                .movements
                .iter()
                .enumerate()
                .map(|(i, m)| {
                    Series::line("", i / 2, m.path.iter().map(|p| (p[0], p[1])).collect())
                        .styled(Style::Thin)
                })
                .collect(),
            x_range: Some((-80.0, 80.0)),
            y_range: Some((-80.0, 80.0)),
            ..Panel::default()
        })
        .collect();
    let fig7 = Figure {
        name: "fig7_closed_loop".into(),
        panels,
        cols: 4,
        panel_size: (360, 340),
    };
    sections.push(Section {
        title: "Fig. 7: closed-loop test movement at learning stages".into(),
        svg: fig7.write(figs)?,
        text: format!("Gaze still, the hand driven from the fixation point to (x1, x2) in {{-50, 0, 50}}^2 and back, learning frozen (a clone), seed {}. Straightness = path length / straight distance, median of the 16 movements.", first.seed),
        comparisons: vec![Comparison {
            what: format!("straightness after {} trials", set.trials),
            paper: "\"almost straight\" after 1200 trials (about 15,000 samples)".into(),
            ours: fmt_ms(straight, "", k),
        }],
    });
    Ok(sections)
}

#[derive(Serialize)]
struct MovementCsvRow<'a> {
    seed: u64,
    phase: &'a str,
    iteration: usize,
    movement: usize,
    goal_x1: f64,
    goal_x2: f64,
    straightness: f64,
    reached: bool,
    path: String,
}

fn path_text(m: &ProbeMovement) -> String {
    m.path
        .iter()
        .map(|p| format!("{:.2}:{:.2}", p[0], p[1]))
        .collect::<Vec<_>>()
        .join(" ")
}

fn movement_panel(title: String, ms: &[ProbeMovement], lim: f64) -> Panel {
    Panel {
        title,
        x_label: "x1 (px)".into(),
        y_label: "x2 (px)".into(),
        series: ms
            .iter()
            .enumerate()
            .map(|(i, m)| {
                Series::line("", i / 2, m.path.iter().map(|p| (p[0], p[1])).collect())
                    .styled(Style::Thin)
            })
            .collect(),
        x_range: Some((-lim, lim)),
        y_range: Some((-lim, lim)),
        ..Panel::default()
    }
}

/// Writes the `rotation` data and Fig. 8; fills its metrics.
fn rotation_outputs(
    recs: &[&RotationRecords],
    data: &Path,
    figs: &Path,
    metrics: &mut BTreeMap<String, f64>,
) -> Result<Vec<Section>, ExperimentError> {
    let k = recs.len();
    for r in recs {
        let s = r.seed;
        write_csv(
            &data.join(format!("rotation_seed{s}.csv")),
            r.iterations.iter().flat_map(|it| {
                it.movements
                    .iter()
                    .enumerate()
                    .map(move |(i, m)| MovementCsvRow {
                        seed: s,
                        phase: &it.phase,
                        iteration: it.iteration,
                        movement: i,
                        goal_x1: m.goal[1],
                        goal_x2: m.goal[2],
                        straightness: m.straightness,
                        reached: m.reached,
                        path: path_text(m),
                    })
            }),
        )?;
    }
    let first = recs[0];
    let n = first.settings.iterations;
    let rec = put(
        metrics,
        "rotation.iterations_to_recover",
        recs.iter()
            .map(|r| r.iterations_to_recover("rotated").map(|i| i as f64))
            .collect(),
    );
    let rec_removed = put(
        metrics,
        "rotation.iterations_to_recover_removed",
        recs.iter()
            .map(|r| r.iterations_to_recover("removed").map(|i| i as f64))
            .collect(),
    );
    let base = put(
        metrics,
        "rotation.straightness_before",
        recs.iter().map(|r| r.baseline()).collect(),
    );
    let peak = put(
        metrics,
        "rotation.straightness_peak",
        recs.iter().map(|r| r.peak("rotated")).collect(),
    );
    let not_rec = recs
        .iter()
        .filter(|r| r.iterations_to_recover("rotated").is_none())
        .count();
    // straightness per iteration: rotated 1..n at x = 1..n, removed at n+1..2n
    let mut series = Vec::new();
    for (ci, phase) in ["rotated", "removed"].into_iter().enumerate() {
        let mut pts = Vec::new();
        let mut band = Vec::new();
        for it in 1..=n {
            let v: Vec<f64> = recs
                .iter()
                .filter_map(|r| {
                    r.iterations
                        .iter()
                        .find(|i| i.phase == phase && i.iteration == it)?
                        .straightness
                })
                .collect();
            if let Some((m, sd)) = mean_sd(&v) {
                let x = (it + ci * n) as f64;
                pts.push((x, m));
                band.push((x, (m - sd).max(0.0), m + sd));
            }
        }
        let name = if k > 1 {
            format!("{phase} (mean +- s.d. over {k} seeds)")
        } else {
            phase.to_string()
        };
        series.push(Series::line(name, ci, pts).with_band(if k > 1 { band } else { vec![] }));
    }
    if let Some((b, _)) = base {
        series.push(
            Series::line(
                format!("before the rotation x {}", first.settings.recover_factor),
                6,
                vec![
                    (1.0, b * first.settings.recover_factor),
                    ((2 * n) as f64, b * first.settings.recover_factor),
                ],
            )
            .styled(Style::Thin),
        );
    }
    let mut panels = vec![Panel {
        title: "median straightness per iteration".into(),
        x_label: format!("iteration (1-{n}: rotated; {}-{}: removed)", n + 1, 2 * n),
        y_label: "path length / straight distance".into(),
        series,
        markers: vec![((n as f64) + 0.5, "rotation removed".into())],
        ..Panel::default()
    }];
    let pick = |phase: &str, it: usize| {
        first
            .iterations
            .iter()
            .find(|i| i.phase == phase && i.iteration == it)
    };
    let mut shown = vec![("before", 0)];
    for it in [1, 2, 4, n] {
        if !shown.contains(&("rotated", it)) {
            shown.push(("rotated", it));
        }
    }
    for (phase, it) in shown {
        if let Some(i) = pick(phase, it) {
            let st = i.straightness.map_or("-".into(), |s| format!("{s:.2}"));
            let title = if phase == "before" {
                format!("before the rotation: {st}")
            } else {
                format!("rotated, iteration {it}: {st}")
            };
            panels.push(movement_panel(title, &i.movements, 80.0));
        }
    }
    let fig8 = Figure {
        name: "fig8_rotation".into(),
        panels,
        cols: 3,
        panel_size: (380, 340),
    };
    Ok(vec![Section {
        title: format!(
            "Fig. 8: closed loop after a {} deg CCW rotation of the visual space",
            first.settings.angle_deg
        ),
        svg: fig8.write(figs)?,
        text: format!(
            "After {} training trials, the test movement is repeated with learning on, one reaching trial before each iteration; seed {} in the panels. Recovered: median straightness at most {} x the one before the rotation.",
            first.settings.train_trials, first.seed, first.settings.recover_factor
        ),
        comparisons: vec![
            Comparison {
                what: "iterations to recover".into(),
                paper: "about 8 (improving from the second)".into(),
                ours: format!(
                    "{}{}",
                    fmt_ms(rec, "", k),
                    if not_rec > 0 {
                        format!(" ({not_rec} of {k} seeds not within {n} iterations)")
                    } else {
                        String::new()
                    }
                ),
            },
            Comparison {
                what: "straightness before, and worst of iterations 1-2".into(),
                paper: "straight, then \"curved and ungracious\"".into(),
                ours: format!("{} -> {}", fmt_ms(base, "", k), fmt_ms(peak, "", k)),
            },
            Comparison {
                what: "iterations to recover once the rotation is removed".into(),
                paper: "\"a similar effect\" (not shown)".into(),
                ours: fmt_ms(rec_removed, "", k),
            },
        ],
    }])
}

/// Writes the `init-map` data and Fig. 3.
fn init_map_outputs(
    recs: &[&InitMapRecords],
    data: &Path,
    figs: &Path,
) -> Result<Vec<Section>, ExperimentError> {
    for r in recs {
        let s = r.seed;
        write_csv(
            &data.join(format!("init_map_seed{s}.csv")),
            [("fixed", &r.fixed), ("online", &r.online)]
                .into_iter()
                .filter_map(|(phase, m)| Some((phase, m.as_ref()?)))
                .map(|(phase, m)| MovementCsvRow {
                    seed: s,
                    phase,
                    iteration: 0,
                    movement: 0,
                    goal_x1: m.goal[1],
                    goal_x2: m.goal[2],
                    straightness: m.straightness,
                    reached: m.reached,
                    path: path_text(m),
                }),
        )?;
    }
    let first = recs[0];
    let panel = |title: &str, m: &Option<ProbeMovement>| {
        let mut series = Vec::new();
        if let Some(m) = m {
            series.push(Series::line(
                "hand",
                0,
                m.path.iter().map(|p| (p[0], p[1])).collect(),
            ));
            series.push(
                Series::line("start", 4, vec![(m.start[1], m.start[2])]).styled(Style::Points),
            );
            series.push(Series::line("goal", 6, vec![(0.0, 0.0)]).styled(Style::Points));
        }
        let status = match m {
            Some(m) if m.reached => format!("reached, straightness {:.2}", m.straightness),
            Some(_) => "not reached".to_string(),
            None => "hand not in view".to_string(),
        };
        Panel {
            title: format!("{title}: {status}"),
            x_label: "x1 (px)".into(),
            y_label: "x2 (px)".into(),
            series,
            x_range: Some((-160.0, 160.0)),
            y_range: Some((-120.0, 120.0)),
            ..Panel::default()
        }
    };
    let fig3 = Figure {
        name: "fig3_init_map".into(),
        panels: vec![
            panel("all-ones matrix, no update", &first.fixed),
            panel("initialization map updated online", &first.online),
        ],
        cols: 2,
        panel_size: (480, 380),
    };
    let status = |m: &Option<ProbeMovement>| match m {
        Some(m) if m.reached => format!("reached (straightness {:.2})", m.straightness),
        Some(m) => format!(
            "not reached ({} frames, {:.0} px from the goal at the end)",
            m.path.len(),
            m.path.last().map_or(f64::NAN, |p| p[0].hypot(p[1]))
        ),
        None => "hand not in view at the start".into(),
    };
    Ok(vec![Section {
        title: "Fig. 3: the initialization map".into(),
        svg: fig3.write(figs)?,
        text: format!(
            "A fresh agent (no maps) drives the hand to the fixation point by the closed loop: the all-ones fallback matrix without any update, and with the initialization map learning online; head at Table 1 configuration 3, seed {}.",
            first.seed
        ),
        comparisons: vec![
            Comparison {
                what: "all-ones matrix, no update".into(),
                paper: "the hand moves away from the target and out of view".into(),
                ours: status(&first.fixed),
            },
            Comparison {
                what: "online update".into(),
                paper: "reaches the fixation point, straight".into(),
                ours: format!(
                    "{}; {} initialization-map samples during the movement{}",
                    status(&first.online),
                    first.online_init_samples,
                    if first.fixed == first.online {
                        " (the same path as without update: with all ones every joint gets the same speed, K (x0 + x1 + x2), which vanishes once the hand is on the plane x0 + x1 + x2 = 0; the arm stalls there after too few 2.5 deg training pairs for the initialization map to answer)"
                    } else {
                        ""
                    }
                ),
            },
        ],
    }])
}

/// Mean over seeds of each `(key, value)` entry.
fn put_entries(metrics: &mut BTreeMap<String, f64>, per_seed: &[Vec<(String, f64)>]) {
    let mut keys: Vec<&String> = per_seed.iter().flatten().map(|(k, _)| k).collect();
    keys.sort();
    keys.dedup();
    for k in keys {
        let v = per_seed
            .iter()
            .map(|e| e.iter().find(|(kk, _)| kk == k).map(|(_, x)| *x))
            .collect();
        put(metrics, k, v);
    }
}

/// The `reachable-space` outputs (the experiment's own files for the first
/// seed, its figures inlined) and metrics averaged over seeds.
fn reachable_outputs(
    recs: &[&ReachableSpaceRecords],
    out: &Path,
    metrics: &mut BTreeMap<String, f64>,
) -> Result<Vec<Section>, ExperimentError> {
    let k = recs.len();
    let first = recs[0];
    crate::reachable_space::write_outputs(out, first)?;
    let entries: Vec<Vec<(String, f64)>> = recs.iter().map(|r| r.metrics.entries()).collect();
    put_entries(metrics, &entries);
    let get = |key: &str| {
        let v: Vec<f64> = entries
            .iter()
            .filter_map(|e| e.iter().find(|(kk, _)| kk == key).map(|(_, x)| *x))
            .collect();
        mean_sd(&v)
    };
    let mut sections = Vec::new();
    for (name, title) in [
        (
            "reachable_fig9",
            "Fig. 9: reachable-space map, pitch/vergence at yaw 90 deg",
        ),
        (
            "reachable_fig10",
            "Fig. 10: reachable-space map, vergence/yaw at five pitches",
        ),
    ] {
        let path = out.join("figures").join(format!("{name}.svg"));
        let svg = std::fs::read_to_string(&path).map_err(|e| io(&path, e))?;
        let comparisons = if name == "reachable_fig9" {
            vec![
                Comparison {
                    what: "accuracy on a held-out grid (threshold 0.5)".into(),
                    paper: "not measured (maps shown only)".into(),
                    ours: fmt_ms(get("reachable.accuracy"), "", k),
                },
                Comparison {
                    what: "ROC AUC".into(),
                    paper: "not measured".into(),
                    ours: fmt_ms(get("reachable.auc"), "", k),
                },
            ]
        } else {
            vec![]
        };
        sections.push(Section {
            title: title.into(),
            svg,
            text: format!(
                "A fresh agent, {} trials into the reachable-space box, reachable targets and not; the map's estimate of P(reachable) against ground truth (seed {}). Module `reachable_space`.",
                first.settings.trials, first.seed
            ),
            comparisons,
        });
    }
    Ok(sections)
}

/// The `babbling` outputs and a figure of its learning curves.
fn babbling_outputs(
    recs: &[&BabblingRecords],
    out: &Path,
    metrics: &mut BTreeMap<String, f64>,
) -> Result<Vec<Section>, ExperimentError> {
    let k = recs.len();
    let first = recs[0];
    crate::babbling::write_outputs(out, first)?;
    let entries: Vec<Vec<(String, f64)>> = recs.iter().map(|r| r.metrics.entries()).collect();
    put_entries(metrics, &entries);
    let ratio = mean_sd(
        &recs
            .iter()
            .map(|r| r.metrics.movements_ratio)
            .collect::<Vec<_>>(),
    );
    let methods = ["goal_directed", "babbling", "babble_then_reach"];
    let series = methods
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let mut movements: Vec<u64> = first
                .curve
                .iter()
                .filter(|p| p.method == *m)
                .map(|p| p.movements)
                .collect();
            movements.sort_unstable();
            movements.dedup();
            let mut pts = Vec::new();
            let mut band = Vec::new();
            for mv in movements {
                let v: Vec<f64> = recs
                    .iter()
                    .filter_map(|r| {
                        r.curve
                            .iter()
                            .find(|p| p.method == *m && p.movements == mv)?
                            .rmse_px
                    })
                    .collect();
                if let Some((mean, sd)) = mean_sd(&v) {
                    pts.push((mv as f64, mean));
                    band.push((mv as f64, (mean - sd).max(0.0), mean + sd));
                }
            }
            Series::line(m.replace('_', " "), i, pts).with_band(if k > 1 { band } else { vec![] })
        })
        .collect();
    let fig = Figure::single(
        "babbling_curves",
        Panel {
            title: "ballistic RMSE vs arm movements: goal-directed vs motor babbling".into(),
            x_label: "arm movements".into(),
            y_label: "RMSE over the 8 Table 1 targets (px)".into(),
            series,
            ..Panel::default()
        },
    );
    let figs = out.join("figures");
    Ok(vec![Section {
        title: "Comparison the paper lacked: motor babbling".into(),
        svg: fig.write(&figs)?,
        text: format!(
            "Goal-directed learning ({} movements) against babbling (up to {}x as many) and babble-then-reach on the same budget; seed {}. Module `babbling`.",
            first.settings.budget, first.settings.babble_factor, first.seed
        ),
        comparisons: vec![Comparison {
            what: "babbling movements needed for the goal-directed RMSE, / budget".into(),
            paper: "not measured (the paper argues goal-directed exploration is cheaper)".into(),
            ours: format!(
                "{}{}",
                fmt_ms(ratio, "x", k),
                if recs.iter().any(|r| !r.metrics.babbling_reached) {
                    " (a lower bound: babbling did not reach it within its movements)"
                } else {
                    ""
                }
            ),
        }],
    }])
}

/// A reaching metric of one seed's records.
type ReachingMetric = fn(&ReachingRecords) -> Option<f64>;

/// The learner comparison: `reaching` with LWPR beside RFWR (when run).
fn learner_outputs(
    rfwr: &[&ReachingRecords],
    lwpr: &[&ReachingRecords],
    data: &Path,
    figs: &Path,
    metrics: &mut BTreeMap<String, f64>,
) -> Result<Vec<Section>, ExperimentError> {
    let k = lwpr.len();
    for r in lwpr {
        write_csv(
            &data.join(format!("reaching_lwpr_trials_seed{}.csv", r.seed)),
            &r.trials,
        )?;
    }
    let rows: [(&str, &str, ReachingMetric); 5] = [
        ("reaching.success_rate_after_25", "", |r| {
            r.success_rate_from(25)
        }),
        ("ballistic.rmse_px_at_500", "px", |r| r.rmse_at_shift()),
        ("ballistic.rmse_px_after_shift", "px", |r| {
            r.rmse_after_shift()
        }),
        ("ballistic.rmse_px_at_1200", "px", |r| r.rmse_at_end()),
        ("closed_loop.straightness_at_1200", "", |r| {
            r.straightness_at_end()
        }),
    ];
    let mut comparisons = Vec::new();
    for (key, unit, f) in rows {
        let l = put(
            metrics,
            &format!("lwpr.{key}"),
            lwpr.iter().map(|r| f(r)).collect(),
        );
        let v: Vec<f64> = rfwr.iter().filter_map(|r| f(r)).collect();
        comparisons.push(Comparison {
            what: format!("{key}: RFWR (the paper's) vs LWPR"),
            paper: fmt_ms(mean_sd(&v), unit, rfwr.len()),
            ours: fmt_ms(l, unit, k),
        });
    }
    let curve = |recs: &[&ReachingRecords]| -> Vec<(f64, f64)> {
        let mut order: Vec<(u64, bool)> = recs[0]
            .ballistic
            .iter()
            .map(|p| (p.stage, p.after_perturbation))
            .collect();
        order.sort_unstable();
        order
            .into_iter()
            .filter_map(|(st, aft)| {
                let v: Vec<f64> = recs
                    .iter()
                    .filter_map(|r| r.probe(st, aft)?.rmse())
                    .collect();
                mean_sd(&v).map(|(m, _)| (st as f64 + if aft { 0.5 } else { 0.0 }, m))
            })
            .collect()
    };
    let mut series = vec![Series::line("LWPR", 1, curve(lwpr))];
    if !rfwr.is_empty() {
        series.insert(0, Series::line("RFWR", 0, curve(rfwr)));
    }
    let fig = Figure::single(
        "learners_ballistic_rmse",
        Panel {
            title: "ballistic RMSE: RFWR vs LWPR for every map".into(),
            x_label: "trials (forward-map samples)".into(),
            y_label: "RMSE over the 8 Table 1 targets (px)".into(),
            series,
            ..Panel::default()
        },
    );
    Ok(vec![Section {
        title: "Comparison the paper lacked: RFWR vs LWPR".into(),
        svg: fig.write(figs)?,
        text: "The reaching experiment (same protocol, seeds and perturbations) with LWPR for all four maps. In the table the \"paper\" column holds RFWR, the paper's learner, run here.".into(),
        comparisons,
    }])
}
