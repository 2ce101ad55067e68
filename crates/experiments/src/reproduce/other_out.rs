//! Outputs of `reachable-space`, `babbling` and the comparisons the paper
//! lacked (learners, analytic model).

use std::collections::BTreeMap;
use std::path::Path;

use super::{fmt_ms, io, put, write_csv, ExperimentError};
use crate::babbling::BabblingRecords;
use crate::figures::{render, Figure, Legend, Panel, Series};
use crate::reachable_space::ReachableSpaceRecords;
use crate::reaching::ReachingRecords;
use crate::report::{Comparison, Section};
use crate::stats::mean_sd;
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
pub(super) fn reachable_outputs(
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
        let svg = if cfg!(feature = "figures") {
            std::fs::read_to_string(&path).map_err(|e| io(&path, e))?
        } else {
            String::new()
        };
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
                Comparison {
                    what: "targets fixated: whole box / worst 20 x 20 deg head region".into(),
                    paper: "not measured".into(),
                    ours: format!(
                        "{} / {}",
                        fmt_ms(get("reachable.fixation_rate"), "", k),
                        fmt_ms(get("reachable.fixation_rate_worst_region"), "", k)
                    ),
                },
            ]
        } else {
            vec![]
        };
        sections.push(Section {
            columns: None,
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
pub(super) fn babbling_outputs(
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
        .collect::<Vec<Series>>();
    // the comparison on the goal-directed budget, then babbling's whole run
    let budget = first.settings.budget as f64;
    // one legend, in the first panel's lower left, below every curve
    let panel = |title: &str, x_range, no_legend| Panel {
        title: title.into(),
        x_label: "arm movements".into(),
        y_label: "RMSE over the 8 Table 1 targets (px)".into(),
        series: series.clone(),
        x_range,
        legend: Legend::LowerLeft,
        no_legend,
        ..Panel::default()
    };
    let fig = Figure {
        name: "babbling_curves".into(),
        panels: vec![
            panel(
                "on the goal-directed budget",
                Some((0.0, 1.1 * budget)),
                false,
            ),
            panel("babbling's whole run", None, true),
        ],
        cols: 2,
        panel_size: (540, 400),
    };
    let figs = out.join("figures");
    Ok(vec![Section {
        columns: None,
        title: "Comparison the paper lacked: motor babbling".into(),
        svg: render(&fig, &figs)?,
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

/// One comparison of the reaching protocol against a variant of it.
pub(super) struct ComparisonSpec {
    /// Metric prefix and CSV name stem of the variant (`lwpr`, `analytic`).
    pub key: &'static str,
    /// The baseline's name in the legend.
    pub baseline: &'static str,
    /// The variant's name in the legend.
    pub variant: &'static str,
    /// Section title.
    pub title: &'static str,
    /// Section text.
    pub text: &'static str,
    /// Figure file stem.
    pub figure: &'static str,
}

/// RFWR (the paper's learner) against LWPR for every map.
pub(super) const LEARNER_COMPARISON: ComparisonSpec = ComparisonSpec {
    key: "lwpr",
    baseline: "RFWR",
    variant: "LWPR",
    title: "Comparison the paper lacked: RFWR vs LWPR",
    text: "The reaching experiment (same protocol, seeds and perturbations) with LWPR for all four maps.",
    figure: "learners_ballistic_rmse",
};

/// RFWR against ISSGPR, the third learner.
pub(super) const ISSGPR_COMPARISON: ComparisonSpec = ComparisonSpec {
    key: "issgpr",
    baseline: "RFWR",
    variant: "ISSGPR",
    title: "Comparison the paper lacked: RFWR vs ISSGPR",
    text: "The reaching experiment (same protocol, seeds and perturbations) with ISSGPR (a sparse spectrum Gaussian process, 200 random frequencies) for all four maps.",
    figure: "issgpr_ballistic_rmse",
};

/// Learned maps against the nominal kinematic model.
pub(super) const ANALYTIC_COMPARISON: ComparisonSpec = ComparisonSpec {
    key: "analytic",
    baseline: "learned (RFWR)",
    variant: "nominal model",
    title: "Comparison the paper lacked: learned maps vs the analytic model",
    text: "The reaching experiment (same protocol, seeds and perturbations) driven by the body file's nominal kinematic and camera model instead of learned maps, learning nothing: it is exact until the marker shift and the recalibrations, and blind to them.",
    figure: "analytic_ballistic_rmse",
};

/// The largest finite y of `series`.
fn series_top(series: &[Series]) -> f64 {
    series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .filter(|y| y.is_finite())
        .fold(0.0, f64::max)
}

/// The reaching protocol's metrics for a variant (`spec`) beside the
/// baseline (when run): `spec.key.*` metrics, its trial CSVs, a figure of
/// both ballistic RMSE curves.
pub(super) fn comparison_outputs(
    baseline: &[&ReachingRecords],
    variant: &[&ReachingRecords],
    spec: &ComparisonSpec,
    data: &Path,
    figs: &Path,
    metrics: &mut BTreeMap<String, f64>,
) -> Result<Vec<Section>, ExperimentError> {
    let k = variant.len();
    for r in variant {
        write_csv(
            &data.join(format!("reaching_{}_trials_seed{}.csv", spec.key, r.seed)),
            &r.trials,
        )?;
    }
    // keys named by the protocol's own trial numbers (quick: 125, 300)
    let Some(first) = variant.first() else {
        return Ok(Vec::new());
    };
    let set = &first.settings;
    let rows: [(String, &str, ReachingMetric); 6] = [
        ("reaching.success_rate_after_25".into(), "", |r| {
            r.success_rate_from(25)
        }),
        (set.rmse_at_shift_key(), "px", |r| r.rmse_at_shift()),
        ("ballistic.rmse_px_after_shift".into(), "px", |r| {
            r.rmse_after_shift()
        }),
        (set.rmse_at_end_key(), "px", |r| r.rmse_at_end()),
        (set.straightness_at_end_key(), "", |r| {
            r.straightness_at_end()
        }),
        ("forward.error_deg_last_100".into(), "deg", |r| {
            r.forward_error_last(100)
        }),
    ];
    let mut comparisons = Vec::new();
    for (key, unit, f) in rows {
        let l = put(
            metrics,
            &format!("{}.{key}", spec.key),
            variant.iter().map(|r| f(r)).collect(),
        );
        let v: Vec<f64> = baseline.iter().filter_map(|r| f(r)).collect();
        comparisons.push(Comparison {
            what: key,
            paper: fmt_ms(mean_sd(&v), unit, baseline.len()),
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
    let mut series = vec![Series::line(spec.variant, 1, curve(variant))];
    if !baseline.is_empty() {
        series.insert(0, Series::line(spec.baseline, 0, curve(baseline)));
    }
    let top = series_top(&series);
    let fig = Figure::single(
        spec.figure,
        Panel {
            title: format!("ballistic RMSE: {} vs {}", spec.baseline, spec.variant),
            x_label: "trials".into(),
            y_label: "RMSE over the 8 Table 1 targets (px)".into(),
            series,
            // the perturbations, as in Fig. 5
            markers: variant[0]
                .events
                .iter()
                .map(|e| (e.trial as f64, e.kind.replace('_', " ")))
                .collect(),
            // before the first event every curve is below half the top
            legend: Legend::UpperLeft,
            x_range: Some((0.0, variant[0].settings.trials as f64)),
            // room above the highest curve for the event labels
            y_range: Some((0.0, 1.15 * top.max(1.0))),
            ..Panel::default()
        },
    );
    Ok(vec![Section {
        columns: Some([spec.baseline.into(), spec.variant.into()]),
        title: spec.title.into(),
        svg: render(&fig, figs)?,
        text: spec.text.into(),
        comparisons,
    }])
}
