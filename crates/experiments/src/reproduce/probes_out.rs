//! Outputs of the closed-loop experiments: `rotation` (Fig. 8) and
//! `init-map` (Fig. 3).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::{fmt_ms, put, write_csv, ExperimentError};
use crate::figures::{render, Figure, Legend, Panel, Series, Style};
use crate::probes::ProbeMovement;
use crate::probes_init_map::InitMapRecords;
use crate::probes_rotation::RotationRecords;
use crate::report::{Comparison, Section};
use crate::rotation_sweep::{RotationSweepRecords, SweepPoint};
use crate::stats::mean_sd;
use autoreach_behavior::config::GazeLaw;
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

impl<'a> MovementCsvRow<'a> {
    fn of(seed: u64, phase: &'a str, iteration: usize, movement: usize, m: &ProbeMovement) -> Self {
        Self {
            seed,
            phase,
            iteration,
            movement,
            goal_x1: m.goal[1],
            goal_x2: m.goal[2],
            straightness: m.straightness,
            reached: m.reached,
            path: path_text(m),
        }
    }
}

/// A movement's path as `x1:x2` pairs (px, 2 decimals), space-separated.
pub(super) fn path_text(m: &ProbeMovement) -> String {
    m.path
        .iter()
        .map(|p| format!("{:.2}:{:.2}", p[0], p[1]))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Half-width (px) of axes that hold every path and goal of `ms`, with a
/// margin, in steps of 10 px (Figs. 7-8 share it across panels).
pub(super) fn movement_lim<'a>(ms: impl IntoIterator<Item = &'a ProbeMovement>) -> f64 {
    half_width(ms.into_iter().flat_map(|m| {
        m.path
            .iter()
            .flat_map(|p| [p[0], p[1]])
            .chain([m.goal[1], m.goal[2]])
    }))
}

/// Half-width (px) of axes centred on 0 that hold every finite value, with
/// an 8% margin, in steps of 10 px (at least 10).
pub(super) fn half_width(values: impl IntoIterator<Item = f64>) -> f64 {
    let top = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |a, v| a.max(v.abs()));
    (1.08 * top / 10.0).ceil().max(1.0) * 10.0
}

/// One panel of closed-loop test movements (Figs. 7-8): each path thin,
/// coloured by goal, and the goals (the fixation point among them) as dots.
pub(super) fn movement_panel(title: String, ms: &[ProbeMovement], lim: f64) -> Panel {
    let mut goals: Vec<(f64, f64)> = Vec::new();
    for m in ms {
        let g = (m.goal[1], m.goal[2]);
        if !goals.contains(&g) {
            goals.push(g);
        }
    }
    let mut series: Vec<Series> = ms
        .iter()
        .enumerate()
        .map(|(i, m)| {
            Series::line("", i / 2, m.path.iter().map(|p| (p[0], p[1])).collect())
                .styled(Style::Thin)
        })
        .collect();
    series.push(Series::line("", 6, goals).styled(Style::Points));
    Panel {
        title,
        x_label: "x1 (px)".into(),
        y_label: "x2 (px)".into(),
        series,
        x_range: Some((-lim, lim)),
        y_range: Some((-lim, lim)),
        ..Panel::default()
    }
}

/// Writes the `rotation` data and Fig. 8; fills its metrics.
pub(super) fn rotation_outputs(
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
                    .map(move |(i, m)| MovementCsvRow::of(s, &it.phase, it.iteration, i, m))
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
        // straightness is at least 1: the lower half is empty
        legend: Legend::LowerLeft,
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
    let shown: Vec<_> = shown
        .into_iter()
        .filter_map(|(phase, it)| Some((phase, it, pick(phase, it)?)))
        .collect();
    let lim = movement_lim(shown.iter().flat_map(|(_, _, i)| &i.movements));
    for (phase, it, i) in shown {
        let st = i.straightness.map_or("-".into(), |s| format!("{s:.2}"));
        let title = if phase == "before" {
            format!("before the rotation: straightness {st}")
        } else {
            format!("rotated, iteration {it}: straightness {st}")
        };
        panels.push(movement_panel(title, &i.movements, lim));
    }
    let fig8 = Figure {
        name: "fig8_rotation".into(),
        panels,
        cols: 3,
        panel_size: (390, 370),
    };
    Ok(vec![Section {
        columns: None,
        title: format!(
            "Fig. 8: closed loop after a {} deg CCW rotation of the visual space",
            first.settings.angle_deg
        ),
        svg: render(&fig8, figs)?,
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
                    // the mean is over the seeds that recovered
                    fmt_ms(rec, "", k - not_rec),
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
pub(super) fn init_map_outputs(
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
                .map(|(phase, m)| MovementCsvRow::of(s, phase, 0, 0, m)),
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
        columns: None,
        title: "Fig. 3: the initialization map".into(),
        svg: render(&fig3, figs)?,
        text: format!(
            "A fresh agent (no maps) drives the hand to the fixation point by the closed loop: the all-ones fallback matrix without any update, and with the initialization map learning online (the visuo-arm inverse map held empty, so the initialization map drives alone); head at Table 1 configuration 3, seed {}.",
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

/// One row of `rotation_sweep_seed{s}.csv`.
#[derive(Serialize)]
struct SweepCsvRow {
    seed: u64,
    law: &'static str,
    angle_deg: f64,
    trials: u64,
    successes: u64,
    not_fixated: u64,
    success_rate: f64,
    straightness: Option<f64>,
}

/// Writes the `rotation-sweep` data and figure, and its metrics per law:
/// `rotation_sweep.LAW.success_min` (the worst angle's success rate),
/// `.success_at_90`, `.success_at_minus_90` and `.straightness_max` (the
/// worst angle's median straightness), each a mean over the seeds.
pub(super) fn rotation_sweep_outputs(
    recs: &[&RotationSweepRecords],
    data: &Path,
    figs: &Path,
    metrics: &mut BTreeMap<String, f64>,
) -> Result<Vec<Section>, ExperimentError> {
    let k = recs.len();
    for r in recs {
        write_csv(
            &data.join(format!("rotation_sweep_seed{}.csv", r.seed)),
            r.points.iter().map(|p| SweepCsvRow {
                seed: r.seed,
                law: p.law.name(),
                angle_deg: p.angle_deg,
                trials: p.trials,
                successes: p.successes,
                not_fixated: p.not_fixated,
                success_rate: p.success_rate(),
                straightness: p.straightness,
            }),
        )?;
    }
    let first = recs[0];
    let s = &first.settings;
    let mut success_series = Vec::new();
    let mut straight_series = Vec::new();
    let mut comparisons = Vec::new();
    for (ci, &law) in s.laws.iter().enumerate() {
        let name = law.name();
        let label = match law {
            GazeLaw::Diagonal => "eq. 1 (constant diagonal G)".to_string(),
            GazeLaw::Learned => "learned image Jacobian".to_string(),
            GazeLaw::Broyden => "Broyden, reset per object".to_string(),
        };
        let label = if k > 1 {
            format!("{label} (mean +- s.d. over {k} seeds)")
        } else {
            label
        };
        let (mut sp, mut sb, mut tp, mut tb) = (vec![], vec![], vec![], vec![]);
        for &a in &s.angles_deg {
            let pts: Vec<&SweepPoint> = recs.iter().filter_map(|r| r.at(law, a)).collect();
            let rate: Vec<f64> = pts.iter().map(|p| p.success_rate()).collect();
            if let Some((m, sd)) = mean_sd(&rate) {
                sp.push((a, m));
                sb.push((a, (m - sd).max(0.0), (m + sd).min(1.0)));
            }
            let st: Vec<f64> = pts.iter().filter_map(|p| p.straightness).collect();
            if let Some((m, sd)) = mean_sd(&st) {
                tp.push((a, m));
                tb.push((a, (m - sd).max(1.0), m + sd));
            }
        }
        let band = |b: Vec<(f64, f64, f64)>| if k > 1 { b } else { vec![] };
        success_series.push(Series::line(label.clone(), ci, sp).with_band(band(sb)));
        straight_series.push(Series::line(label, ci, tp).with_band(band(tb)));
        let per_seed = |f: &dyn Fn(&RotationSweepRecords) -> Option<f64>| -> Vec<Option<f64>> {
            recs.iter().map(|r| f(r)).collect()
        };
        let key = |what: &str| format!("rotation_sweep.{name}.{what}");
        let min = put(
            metrics,
            &key("success_min"),
            per_seed(&|r| r.of(law).map(SweepPoint::success_rate).reduce(f64::min)),
        );
        let plus = put(
            metrics,
            &key("success_at_90"),
            per_seed(&|r| r.at(law, 90.0).map(SweepPoint::success_rate)),
        );
        let minus = put(
            metrics,
            &key("success_at_minus_90"),
            per_seed(&|r| r.at(law, -90.0).map(SweepPoint::success_rate)),
        );
        let worst = put(
            metrics,
            &key("straightness_max"),
            per_seed(&|r| r.of(law).filter_map(|p| p.straightness).reduce(f64::max)),
        );
        comparisons.push(Comparison {
            what: format!("{name}: success at the worst angle / at 90 / at -90 deg"),
            paper: "45 deg only".into(),
            ours: format!(
                "{} / {} / {}",
                fmt_ms(min, "", k),
                fmt_ms(plus, "", k),
                fmt_ms(minus, "", k)
            ),
        });
        comparisons.push(Comparison {
            what: format!("{name}: straightness at the worst angle"),
            paper: "\"almost straight\" once adapted".into(),
            ours: fmt_ms(worst, "", k),
        });
    }
    let x_range = s
        .angles_deg
        .iter()
        .fold(None, |r: Option<(f64, f64)>, &a| {
            Some(r.map_or((a, a), |(lo, hi)| (lo.min(a), hi.max(a))))
        })
        .map(|(lo, hi)| (lo - 5.0, hi + 5.0));
    let fig = Figure {
        name: "rotation_sweep".into(),
        panels: vec![
            Panel {
                title: format!(
                    "success over the {} trials after the rotation",
                    s.trials_per_angle
                ),
                x_label: "rotation of the visual space (deg, counter-clockwise)".into(),
                y_label: "success rate".into(),
                series: success_series,
                markers: vec![(45.0, "the paper's 45 deg".into())],
                x_range,
                y_range: Some((0.0, 1.05)),
                legend: Legend::Clearest,
                ..Panel::default()
            },
            Panel {
                title: "median straightness of the test movement after them".into(),
                x_label: "rotation of the visual space (deg, counter-clockwise)".into(),
                y_label: "path length / straight distance".into(),
                series: straight_series,
                markers: vec![(45.0, "the paper's 45 deg".into())],
                x_range,
                // a movement of a lost hand wanders (straightness 5-50):
                // cut off, so that the adapted ones can be compared
                y_range: Some((1.0, 2.0)),
                no_legend: true,
                ..Panel::default()
            },
        ],
        cols: 2,
        panel_size: (520, 380),
    };
    Ok(vec![Section {
        columns: None,
        title: "Visual rotations from -90 to 90 deg: eq. 1 against the learned gaze law".into(),
        svg: render(&fig, figs)?,
        text: format!(
            "Per gaze law, a newborn agent makes {} reaching trials; then, from a copy of it for each angle, the visual space is rotated and {} more trials follow with learning on (the same targets for every angle and law), and the closed-loop test movement is made, learning off. Eq. 1's diagonal gain turns with the image: beyond about 60 deg its loop loses the target. The learned law corrects its image Jacobian within the first fixations and keeps it.",
            s.train_trials, s.trials_per_angle
        ),
        comparisons,
    }])
}
