//! Outputs of `reaching`: its CSVs, Figs. 4-7, Table 1 and metrics.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::probes_out::{half_width, path_text};
use super::{fmt_ms, put, write_csv, ExperimentError};
use crate::figures::{render, Figure, Legend, Panel, Series, Style};
use crate::probes::table1_points;
use crate::reaching::ReachingRecords;
use crate::report::{Comparison, Section};
use crate::stats::mean_sd;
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
pub(super) fn reaching_outputs(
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
                        path: path_text(m),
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
        &set.rmse_at_shift_key(),
        recs.iter().map(|r| r.rmse_at_shift()).collect(),
    );
    let after = put(
        metrics,
        "ballistic.rmse_px_after_shift",
        recs.iter().map(|r| r.rmse_after_shift()).collect(),
    );
    let end = put(
        metrics,
        &set.rmse_at_end_key(),
        recs.iter().map(|r| r.rmse_at_end()).collect(),
    );
    let end_r = put(
        metrics,
        &format!("{}_reachable_only", set.rmse_at_end_key()),
        recs.iter()
            .map(|r| r.probe(r.settings.trials, false)?.rmse_reachable())
            .collect(),
    );
    let unreachable_end = put(
        metrics,
        &format!("ballistic.unreachable_configs_at_{}", set.trials),
        recs.iter()
            .map(|r| {
                r.probe(r.settings.trials, false)
                    .map(|p| p.reachable.iter().filter(|&&x| !x).count() as f64)
            })
            .collect(),
    );
    // each seed's trials to recover, once: the metric, the count and the
    // window below read it
    let recovery: Vec<Option<u64>> = recs
        .iter()
        .map(|r| r.trials_to_recover_from_shift(1.2))
        .collect();
    let recover = put(
        metrics,
        "ballistic.trials_to_1.2x_pre_shift",
        recovery.iter().map(|t| t.map(|t| t as f64)).collect(),
    );
    let recovered = recovery.iter().flatten().count();
    // change-aware forgetting, when on (the keys are absent when off)
    let adapt_on = recs
        .iter()
        .all(|r| r.alarms_before(r.settings.trials).is_some());
    let mut adapt_line = None;
    if adapt_on {
        let alarms =
            |r: &ReachingRecords, t: u64, k: usize| r.alarms_before(t).map(|a| a[k] as f64);
        let mut pre = [None, None];
        let mut all = [None, None];
        for (k, name) in ["forward", "inverse"].into_iter().enumerate() {
            pre[k] = put(
                metrics,
                &format!("adapt.{name}_alarms_before_shift"),
                recs.iter()
                    .map(|r| alarms(r, r.settings.shift_at, k))
                    .collect(),
            );
            all[k] = put(
                metrics,
                &format!("adapt.{name}_alarms"),
                recs.iter()
                    .map(|r| alarms(r, r.settings.trials, k))
                    .collect(),
            );
        }
        // a run that never recovers counts as not within the window
        let window = (150.0 * set.trials as f64 / 1200.0).round() as u64;
        let within = put(
            metrics,
            &format!("adapt.seeds_recovered_within_{window}"),
            vec![Some(
                recovery.iter().flatten().filter(|&&t| t <= window).count() as f64,
            )],
        );
        let recal = put(
            metrics,
            "adapt.trials_to_1.2x_pre_recalibration",
            recs.iter()
                .flat_map(|r| {
                    r.settings
                        .recalibrations
                        .iter()
                        .map(|&t| r.trials_to_recover_from(t, 1.2).map(|n| n as f64))
                })
                .collect(),
        );
        adapt_line = Some(Comparison {
            what: "change-aware forgetting (option): detector alarms; recovery".into(),
            paper: "no such mechanism (forgetting on RFWR's schedule only)".into(),
            ours: format!(
                "alarms before the shift: forward {}, inverse {}; in all: forward {}, inverse {}; back to <= 1.2x the pre-shift RMSE within {window} trials on {} of {k} seeds; trials to <= 1.2x the pre-recalibration RMSE (mean over the recalibrations recovered from): {}",
                fmt_ms(pre[0], "", k),
                fmt_ms(pre[1], "", k),
                fmt_ms(all[0], "", k),
                fmt_ms(all[1], "", k),
                within.map_or(0.0, |w| w.0),
                fmt_ms(recal, "trials", k)
            ),
        });
    }
    let straight = put(
        metrics,
        &set.straightness_at_end_key(),
        recs.iter().map(|r| r.straightness_at_end()).collect(),
    );
    // the RFWR twin of the comparisons' `lwpr.` / `analytic.` key
    put(
        metrics,
        "forward.error_deg_last_100",
        recs.iter().map(|r| r.forward_error_last(100)).collect(),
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
    let half = first
        .settings
        .setup
        .fresh(None, false, first.seed)
        .map(|(_, a)| a.config().closed_loop.central_half_width_px)
        .unwrap_or(60.0);
    // shared axes holding every plotted point, at least the image's
    // central 320 x 240 px (a path that leaves them was clipped before)
    let tp = &first.trajectories;
    let x_lim = half_width(tp.iter().map(|p| p.x1)).max(160.0);
    let y_lim = half_width(tp.iter().map(|p| p.x2)).max(120.0);
    let panels = tr
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let start = |t: u64| {
                first
                    .trajectories
                    .iter()
                    .find(|p| p.trial == t)
                    .map(|p| vec![(p.x1, p.x2)])
                    .unwrap_or_default()
            };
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
                    Series::line("start", 4, start(t)).styled(Style::Points),
                    // the fixated target
                    Series::line("goal", 6, vec![(0.0, 0.0)]).styled(Style::Points),
                ],
                rects: vec![((-half, -half), (half, half))],
                x_range: Some((-x_lim, x_lim)),
                y_range: Some((-y_lim, y_lim)),
                // one legend, in the grid's free slot, clear of the paths
                legend: Legend::FreeSlot,
                no_legend: k > 0,
                ..Panel::default()
            }
        })
        .collect();
    // four to a row, or three when that leaves the legend's slot free
    let cols = if tr.len().is_multiple_of(4) { 3 } else { 4 };
    let fig4 = Figure {
        name: "fig4_trajectories".into(),
        panels,
        cols,
        panel_size: if cols == 3 { (380, 300) } else { (300, 270) },
    };
    sections.push(Section {
        columns: None,
        title: "Fig. 4: visual trajectories of early reaching trials".into(),
        svg: render(&fig4, figs)?,
        text: format!(
            "Hand (x1, x2) relative to the fixated target, ground truth, seed {}; the central square (half-width {half} px) where the closed loop starts is shaded.",
            first.seed
        ),
        comparisons: vec![Comparison {
            what: "failed reaches".into(),
            paper: "only among the first 25 trials".into(),
            ours: format!(
                "{} in the first 25; success after trial 25: {}",
                // one seed: a count, printed as one
                match early {
                    Some((n, _)) if k == 1 => super::fmt_value(n),
                    _ => fmt_ms(early, "", k),
                },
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
        "RMSE (band: mean +- s.d. of the 8)".to_string()
    } else {
        format!("RMSE, mean +- s.d. over {k} seeds")
    };
    // the perturbations as applied (the paper's, or a schedule of the user's)
    let markers: Vec<(f64, String)> = first
        .events
        .iter()
        .map(|e| (e.trial as f64, e.kind.replace('_', " ")))
        .collect();
    let fig5 = Figure::single(
        "fig5_ballistic_rmse",
        Panel {
            title: "Fig. 5: ballistic reaching error, 8 Table 1 targets".into(),
            x_label: "trials (forward-map samples)".into(),
            y_label: "RMSE (px)".into(),
            series: vec![Series::line(band_name, 0, rmse_pts).with_band(band)],
            markers: markers.clone(),
            legend: Legend::MiddleRight,
            ..Panel::default()
        },
    );
    sections.push(Section {
        columns: None,
        title: "Fig. 5: ballistic reaching (open loop only, learning frozen)".into(),
        svg: render(&fig5, figs)?,
        text: "The head is put at each Table 1 configuration, the eq. 3 posture planned on a clone of the agent, and |x| of the hand measured there (ground truth). At the shift stage the probe runs before and right after the shift.".into(),
        comparisons: [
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
                ours: recovery_text(recover, recovered, k, set.trials),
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
        ]
        .into_iter()
        .chain(adapt_line)
        .collect(),
    });

    // Table 1
    let (sim, _) = first.settings.setup.fresh(None, false, first.seed)?;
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
        columns: None,
        title: "Table 1: the eight probe head configurations".into(),
        svg: format!(
            "<table><tr><th>#</th><th>vergence (deg)</th><th>yaw (deg)</th><th>pitch (deg)</th><th>fixated 3D point (m, body root frame)</th><th>error at {} (px)</th><th>error at {} (px)</th></tr>\n{rows}</table>",
            set.shift_at, set.trials
        ),
        text: "James encoding (docs/design.md, section Encodings); configuration 1's pitch is unreadable in the source: 0 deg.".into(),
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
            legend: Legend::Clearest,
            x_range: Some((0.0, set.trials as f64)),
            ..Panel::default()
        },
    );
    sections.push(Section {
        columns: None,
        title: "Fig. 6: arm-head forward map estimation error".into(),
        svg: render(&fig6, figs)?,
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
    let lim = super::probes_out::movement_lim(first.closed_loop.iter().flat_map(|c| &c.movements));
    let panels = first
        .closed_loop
        .iter()
        .map(|c| {
            super::probes_out::movement_panel(
                format!(
                    "{} trials ({} inverse samples): straightness {}",
                    c.stage,
                    c.inverse_samples,
                    c.median_straightness()
                        .map_or("-".into(), |s| format!("{s:.2}"))
                ),
                &c.movements,
                lim,
            )
        })
        .collect();
    let fig7 = Figure {
        name: "fig7_closed_loop".into(),
        panels,
        // two to a row: the long titles fit and the paths stay legible
        cols: 2,
        panel_size: (520, 420),
    };
    sections.push(Section {
        columns: None,
        title: "Fig. 7: closed-loop test movement at learning stages".into(),
        svg: render(&fig7, figs)?,
        text: format!("Gaze still, the hand driven from the fixation point to (x1, x2) in {{-50, 0, 50}}^2 and back, learning frozen (a clone), seed {}. Straightness = path length / straight distance, median of the 16 movements.", first.seed),
        comparisons: vec![Comparison {
            what: format!("straightness after {} trials", set.trials),
            paper: "\"almost straight\" after 1200 trials (about 15,000 samples)".into(),
            ours: fmt_ms(straight, "", k),
        }],
    });
    Ok(sections)
}

/// The recovery row: the mean over the seeds that got back, saying how
/// many did; "not measured" would hide that none did.
fn recovery_text(mean: Option<(f64, f64)>, recovered: usize, k: usize, trials: u64) -> String {
    match mean {
        None => format!("not back within the run (no probe up to trial {trials} within 1.2x)"),
        Some(_) if recovered < k => format!(
            "{} on the {recovered} of {k} seeds that got back",
            fmt_ms(mean, "trials", recovered)
        ),
        Some(_) => fmt_ms(mean, "trials", k),
    }
}
