//! The `reachable-space` experiment (paper section 6.3, Figs. 9-10): a
//! newborn agent makes `trials` reaches (1400 in the paper) toward targets
//! uniform in the reachable-space box, reachable or not, learning its
//! reachable-space map along the way (section 5.5); then the map is read out
//!
//! - on the paper's slices: pitch/vergence at yaw 90 deg (Fig. 9, right) and
//!   vergence/yaw at pitch -30, -15, 0, 15, 30 deg (Fig. 10), with the ground
//!   truth alongside;
//! - on a held-out grid of cell centres over the whole box, against ground
//!   truth (the paper had none): accuracy at `threshold`, ROC AUC, Brier
//!   score and a calibration table (predicted probability bins vs observed
//!   reachable fraction).
//!
//! Ground truth is [`Reacher::reach_head`] with the run's 3 mm tolerance
//! ([`REACH_TOLERANCE_M`]). Where the map is null (no receptive field
//! active) its answer counts as probability 0 ("no evidence of
//! reachability"); the null fraction is reported.
//!
//! Known weakness, measured rather than tuned away: near neck yaw 90 deg the
//! paper's diagonal gaze law (eq. 1) fails to fixate about half the
//! targets; such trials end `target_not_found` and teach the map nothing.
//! There the pitch axis is nearly parallel to the line of sight, so pitch
//! rotates the image instead of tilting it, and eq. 1 drives pitch into its
//! limit while yaw sits at its own. The opt-in `gaze.law = "broyden"`
//! fixates most of them (in-band failures 0.51 -> 0.18 on seed 1), but the
//! newly fixated targets mostly become failed reaches, so the map's scores
//! do not improve. [`ReachableMetrics`] splits the failure rate, the null
//! fraction, accuracy and AUC at `fixation_band_yaw_deg`.

use std::path::{Path, PathBuf};

use autoreach_behavior::reachable::ReachableMap;
use autoreach_behavior::{Agent, BehaviorError};
use autoreach_robot::ground_truth::{ReachOptions, Reacher};
use autoreach_robot::{Body, SimHumanoid};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::job::Job;
use crate::stats;
pub use crate::stats::CalibrationBin;
use autoreach_robot::ground_truth::REACH_TOLERANCE_M;

use crate::setup::Setup;
use autoreach_runtime::checkpoint::CheckpointError;
use autoreach_runtime::lifelong::{
    self as run, RunError, RunProgress, RunSettings, Targets, TrialRow,
};

/// Settings of the experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReachableSpaceSettings {
    /// Reaching trials of the learning phase (paper: 1400).
    pub trials: u64,
    /// Cells per axis of each slice.
    pub slice_cells: usize,
    /// Held-out grid: cells per axis [vergence, yaw, pitch] (cell centres).
    pub holdout: [usize; 3],
    /// Bins of predicted probability in the calibration table.
    pub calibration_bins: usize,
    /// Decision threshold on P(reachable) for the accuracy.
    pub threshold: f64,
    /// Yaw of the pitch/vergence slice (encoder deg; paper: 90).
    pub yaw_slice_deg: f64,
    /// Pitches of the vergence/yaw slices (encoder deg).
    pub pitch_slices_deg: Vec<f64>,
    /// Metrics are also split at this yaw (deg): at and above it the gaze
    /// is known to fail to fixate some targets.
    pub fixation_band_yaw_deg: f64,
    /// Edges (encoder deg) of the head regions the fixation rate is
    /// reported for: yaw, then pitch, each ascending. Default yaw 10, 30,
    /// 50, 70, 90 and pitch -30, -10, 10, 30: twelve 20 x 20 deg regions
    /// over the box.
    pub fixation_regions_deg: [Vec<f64>; 2],
    /// Body, agent and, optionally, a schedule for the learning trials.
    #[serde(default)]
    pub setup: Setup,
}

impl Default for ReachableSpaceSettings {
    /// The paper's protocol: 1400 trials; slices of 41 x 41 cells; a
    /// held-out grid of 11 x 17 x 13 cells (2431 points).
    fn default() -> Self {
        Self {
            trials: 1400,
            slice_cells: 41,
            holdout: [11, 17, 13],
            calibration_bins: 10,
            threshold: 0.5,
            yaw_slice_deg: 90.0,
            pitch_slices_deg: vec![-30.0, -15.0, 0.0, 15.0, 30.0],
            fixation_band_yaw_deg: 80.0,
            fixation_regions_deg: [
                vec![10.0, 30.0, 50.0, 70.0, 90.0],
                vec![-30.0, -10.0, 10.0, 30.0],
            ],
            setup: Setup::default(),
        }
    }
}

impl ReachableSpaceSettings {
    /// `--quick`: the same code on 400 trials and coarser grids.
    pub fn quick() -> Self {
        Self {
            trials: 400,
            slice_cells: 15,
            holdout: [5, 9, 7],
            calibration_bins: 5,
            ..Self::default()
        }
    }
}

/// Why the experiment failed.
#[derive(Debug, thiserror::Error)]
pub enum ReachableSpaceError {
    /// The learning run failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The agent could not be built.
    #[error("building the agent")]
    Agent(#[source] BehaviorError),
    /// Writing or reading the checkpoint failed.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Invalid settings.
    #[error("reachable-space setting {field}: {reason}")]
    Settings {
        /// The field.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// Writing an output failed.
    #[error("writing {}: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        reason: String,
    },
}

/// One map slice: the map and the ground truth on a grid of two head joints
/// with the third fixed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Slice {
    /// Short name (`yaw90`, `pitch-30`, ...).
    pub name: String,
    /// Joint on the horizontal axis (0 vergence, 1 yaw, 2 pitch).
    pub x_joint: usize,
    /// Joint on the vertical axis.
    pub y_joint: usize,
    /// The fixed joint and its value (deg).
    pub fixed: (usize, f64),
    /// Horizontal grid (deg).
    pub xs_deg: Vec<f64>,
    /// Vertical grid (deg).
    pub ys_deg: Vec<f64>,
    /// Map output, `p[iy][ix]`, None where null.
    pub p: Vec<Vec<Option<f64>>>,
    /// Ground truth, `truth[iy][ix]`.
    pub truth: Vec<Vec<bool>>,
}

/// One held-out grid point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HoldoutPoint {
    /// Vergence (encoder deg).
    pub vergence_deg: f64,
    /// Yaw (encoder deg).
    pub yaw_deg: f64,
    /// Pitch (encoder deg).
    pub pitch_deg: f64,
    /// Map output (None: null).
    pub p: Option<f64>,
    /// Ground truth.
    pub reachable: bool,
}

impl HoldoutPoint {
    /// (probability, ground truth) with a null map answer as probability 0.
    pub fn scored(&self) -> (f64, bool) {
        (self.p.unwrap_or(0.0), self.reachable)
    }
}

/// Scores of the map on a set of held-out points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// Points scored.
    pub n: usize,
    /// Fraction classified right at the threshold (null = 0).
    pub accuracy: f64,
    /// ROC AUC (None if one class is absent).
    pub auc: Option<f64>,
    /// Mean squared error of the probability.
    pub brier: f64,
    /// Fraction of points where the map is null.
    pub null_fraction: f64,
    /// Fraction truly reachable.
    pub reachable_fraction: f64,
}

/// The experiment's metrics (`reachable.*` in `metrics.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReachableMetrics {
    /// Accuracy on the held-out grid (`reachable.accuracy`).
    pub accuracy: f64,
    /// ROC AUC on the held-out grid (`reachable.auc`).
    pub auc: Option<f64>,
    /// All scores on the held-out grid.
    pub holdout: Scores,
    /// Scores at yaw below the fixation band.
    pub below_band: Scores,
    /// Scores at yaw in the band (>= `fixation_band_yaw_deg`).
    pub in_band: Scores,
    /// Expected calibration error: count-weighted |mean predicted -
    /// observed| over the bins.
    pub calibration_error: f64,
    /// Fraction of learning trials whose target was never fixated.
    pub target_not_found_rate: f64,
    /// The same, among targets drawn at yaw below the band.
    pub target_not_found_rate_below_band: f64,
    /// The same, among targets drawn in the band.
    pub target_not_found_rate_in_band: f64,
    /// Fraction of learning trials whose target was fixated
    /// (`reachable.fixation_rate`).
    pub fixation_rate: f64,
    /// The fixation rate per head region of `fixation_regions_deg`.
    pub fixation_by_region: Vec<FixationRegion>,
    /// The lowest of them among regions with trials
    /// (`reachable.fixation_rate_worst_region`).
    pub fixation_rate_worst_region: Option<f64>,
    /// Fraction of learning trials that reached their target.
    pub success_rate: f64,
    /// Success rate among ground-truth reachable targets.
    pub success_rate_reachable: f64,
    /// Label noise: fraction of the map's S = 0 samples (failed reaches,
    /// target fixated, labelled by the agent's `reachable.zero_labels`
    /// rule) whose target was reachable (ground truth). The S = 1 samples
    /// are hand fixations, reachable by construction.
    pub false_unreachable_label_rate: f64,
    /// Diagnostic: the same learner trained on the same fixated targets in
    /// the same order but with ground-truth labels (one sample per target),
    /// scored on the held-out grid: what the map could reach without the
    /// label noise of failed reaches to reachable targets.
    pub clean_labels: Scores,
    /// Samples the reachable map learned.
    pub map_samples: u64,
    /// Its receptive fields.
    pub map_receptive_fields: usize,
}

impl ReachableMetrics {
    /// Flat `(key, value)` pairs for `metrics.json` (`reachable.accuracy`,
    /// `reachable.auc`, ...); absent values are left out.
    pub fn entries(&self) -> Vec<(String, f64)> {
        let mut v = vec![
            ("reachable.accuracy", Some(self.accuracy)),
            ("reachable.auc", self.auc),
            ("reachable.brier", Some(self.holdout.brier)),
            ("reachable.calibration_error", Some(self.calibration_error)),
            ("reachable.null_fraction", Some(self.holdout.null_fraction)),
            (
                "reachable.accuracy_below_band",
                Some(self.below_band.accuracy),
            ),
            ("reachable.accuracy_in_band", Some(self.in_band.accuracy)),
            ("reachable.auc_below_band", self.below_band.auc),
            ("reachable.auc_in_band", self.in_band.auc),
            (
                "reachable.null_fraction_in_band",
                Some(self.in_band.null_fraction),
            ),
            (
                "reachable.target_not_found_rate",
                Some(self.target_not_found_rate),
            ),
            (
                "reachable.target_not_found_rate_in_band",
                Some(self.target_not_found_rate_in_band),
            ),
            ("reachable.fixation_rate", Some(self.fixation_rate)),
            (
                "reachable.fixation_rate_worst_region",
                self.fixation_rate_worst_region,
            ),
            ("reachable.success_rate", Some(self.success_rate)),
            (
                "reachable.clean_label_accuracy",
                Some(self.clean_labels.accuracy),
            ),
            ("reachable.clean_label_auc", self.clean_labels.auc),
            (
                "reachable.false_unreachable_label_rate",
                Some(self.false_unreachable_label_rate),
            ),
        ];
        v.retain(|(_, x)| x.is_some());
        v.into_iter()
            .filter_map(|(k, x)| x.map(|x| (k.to_string(), x)))
            .collect()
    }
}

/// The targets drawn in one head region and how many were fixated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FixationRegion {
    /// Yaw range [lo, hi) (encoder deg; the last region includes hi).
    pub yaw_deg: [f64; 2],
    /// Pitch range [lo, hi) (encoder deg; likewise).
    pub pitch_deg: [f64; 2],
    /// Learning trials whose target was drawn there.
    pub trials: u64,
    /// Of which the gaze fixated the target.
    pub fixated: u64,
}

impl FixationRegion {
    /// Fixated per trial, `None` without trials.
    pub fn rate(&self) -> Option<f64> {
        (self.trials > 0).then(|| self.fixated as f64 / self.trials as f64)
    }
}

/// The fixation rate of `trials` per region of the edges `[yaw, pitch]`
/// (deg); targets outside every region are left out.
pub fn fixation_by_region(trials: &[TrialRow], edges: &[Vec<f64>; 2]) -> Vec<FixationRegion> {
    let bin = |e: &[f64], v: f64| {
        let n = e.len().checked_sub(1)?;
        (0..n).find(|&i| v >= e[i] && (v < e[i + 1] || (i + 1 == n && v <= e[i + 1])))
    };
    let [yaw, pitch] = edges;
    let mut out: Vec<FixationRegion> = (0..yaw.len().saturating_sub(1))
        .flat_map(|i| {
            (0..pitch.len().saturating_sub(1)).map(move |j| FixationRegion {
                yaw_deg: [yaw[i], yaw[i + 1]],
                pitch_deg: [pitch[j], pitch[j + 1]],
                trials: 0,
                fixated: 0,
            })
        })
        .collect();
    let per_yaw = pitch.len().saturating_sub(1);
    for r in trials {
        let (Some(y), Some(p)) = (r.target_yaw_deg, r.target_pitch_deg) else {
            continue;
        };
        if let (Some(i), Some(j)) = (bin(yaw, y), bin(pitch, p)) {
            let region = &mut out[i * per_yaw + j];
            region.trials += 1;
            region.fixated += u64::from(r.outcome != "target_not_found");
        }
    }
    out
}

/// Everything the experiment produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReachableSpaceRecords {
    /// The settings.
    pub settings: ReachableSpaceSettings,
    /// The seed (body, agent; targets from a derived stream).
    pub seed: u64,
    /// The learning trials.
    pub trials: Vec<TrialRow>,
    /// Fig. 9 (first) and Fig. 10 slices.
    pub slices: Vec<Slice>,
    /// The held-out grid.
    pub holdout: Vec<HoldoutPoint>,
    /// Calibration table on the held-out grid.
    pub calibration: Vec<CalibrationBin>,
    /// Metrics.
    pub metrics: ReachableMetrics,
}

/// The learning run of the experiment as a resumable [`Job`], one unit per
/// trial; [`ReachableSpaceJob::evaluate`] reads the map out at the end.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReachableSpaceJob {
    settings: ReachableSpaceSettings,
    seed: u64,
    sim: SimHumanoid,
    agent: Agent,
    progress: RunProgress,
}

impl ReachableSpaceJob {
    /// A newborn agent on a fresh body for `seed`.
    pub fn new(settings: &ReachableSpaceSettings, seed: u64) -> Result<Self, ReachableSpaceError> {
        validate(settings)?;
        let sim = SimHumanoid::new(settings.setup.body.clone(), seed);
        let agent = Agent::new(settings.setup.agent.clone(), &sim.info(), seed)
            .map_err(ReachableSpaceError::Agent)?;
        let rs = RunSettings {
            trials: settings.trials,
            seed,
            targets: Targets::ReachableSpace,
            perturbations: settings.setup.schedule(seed)?.unwrap_or_default(),
            ..RunSettings::default()
        };
        Ok(Self {
            progress: RunProgress::new(rs, sim.time()),
            settings: settings.clone(),
            seed,
            sim,
            agent,
        })
    }

    /// The map against ground truth, from the trials done so far.
    pub fn evaluate(self) -> Result<ReachableSpaceRecords, ReachableSpaceError> {
        validate(&self.settings)?;
        Ok(evaluate(
            &self.settings,
            self.seed,
            &self.sim,
            &self.agent,
            self.progress.rows,
        ))
    }
}

impl Job for ReachableSpaceJob {
    type Error = ReachableSpaceError;
    const KIND: &'static str = "reachable-space";

    fn done(&self) -> u64 {
        self.progress.trials_done()
    }

    fn total(&self) -> u64 {
        self.progress.settings.trials
    }

    fn check(&self) -> Result<(), String> {
        self.agent.check().map_err(|e| format!("its agent: {e}"))
    }

    fn step(&mut self) -> Result<(), ReachableSpaceError> {
        run::next_trial(
            &mut self.sim,
            &mut self.agent,
            &mut self.progress,
            &mut Default::default(),
        )?;
        Ok(())
    }
}

fn validate(s: &ReachableSpaceSettings) -> Result<(), ReachableSpaceError> {
    let bad = |field, reason: &str| {
        Err(ReachableSpaceError::Settings {
            field,
            reason: reason.to_string(),
        })
    };
    if s.slice_cells < 2 {
        return bad("slice_cells", "must be >= 2");
    }
    if s.holdout.contains(&0) {
        return bad("holdout", "every axis needs >= 1 cell");
    }
    if s.calibration_bins == 0 {
        return bad("calibration_bins", "must be >= 1");
    }
    if !(s.threshold > 0.0 && s.threshold < 1.0) {
        return bad("threshold", "must be in (0, 1)");
    }
    for e in &s.fixation_regions_deg {
        if e.len() < 2 || e.iter().any(|v| !v.is_finite()) || e.windows(2).any(|w| w[0] >= w[1]) {
            return bad(
                "fixation_regions_deg",
                "each axis needs >= 2 ascending finite edges",
            );
        }
    }
    Ok(())
}

/// Reads the map of `agent` out against ground truth on the body of `sim`.
pub fn evaluate(
    settings: &ReachableSpaceSettings,
    seed: u64,
    sim: &SimHumanoid,
    agent: &Agent,
    trials: Vec<TrialRow>,
) -> ReachableSpaceRecords {
    let reacher = Reacher::new(
        sim.description(),
        ReachOptions {
            tolerance: REACH_TOLERANCE_M,
            ..ReachOptions::default()
        },
    );
    let map = agent.reachable_map();
    let probe = |q_deg: [f64; 3]| {
        let q = Vector3::from_fn(|i, _| q_deg[i].to_radians());
        (map.probability(&q), reacher.reach_head(&q).reachable)
    };
    let (lo, hi) = (
        sim.description().task.reachable_space_box.min,
        sim.description().task.reachable_space_box.max,
    );
    let (lo, hi) = (lo.map(f64::to_degrees), hi.map(f64::to_degrees));
    let lin = |j: usize, n: usize| -> Vec<f64> {
        (0..n)
            .map(|i| lo[j] + (hi[j] - lo[j]) * i as f64 / (n - 1) as f64)
            .collect()
    };
    let n = settings.slice_cells;
    let slice = |name: String, x_joint: usize, y_joint: usize, fixed: (usize, f64)| {
        let (xs, ys) = (lin(x_joint, n), lin(y_joint, n));
        let mut p = Vec::with_capacity(n);
        let mut truth = Vec::with_capacity(n);
        for &y in &ys {
            let (mut pr, mut tr) = (Vec::with_capacity(n), Vec::with_capacity(n));
            for &x in &xs {
                let mut q = [0.0; 3];
                q[x_joint] = x;
                q[y_joint] = y;
                q[fixed.0] = fixed.1;
                let (pp, t) = probe(q);
                pr.push(pp);
                tr.push(t);
            }
            p.push(pr);
            truth.push(tr);
        }
        Slice {
            name,
            x_joint,
            y_joint,
            fixed,
            xs_deg: xs,
            ys_deg: ys,
            p,
            truth,
        }
    };
    let mut slices = vec![slice(
        format!("yaw{}", settings.yaw_slice_deg),
        0,
        2,
        (1, settings.yaw_slice_deg),
    )];
    for &pitch in &settings.pitch_slices_deg {
        slices.push(slice(format!("pitch{pitch}"), 1, 0, (2, pitch)));
    }

    let centre =
        |j: usize, i: usize, k: usize| lo[j] + (hi[j] - lo[j]) * (i as f64 + 0.5) / k as f64;
    let [nv, ny, np] = settings.holdout;
    let mut holdout = Vec::with_capacity(nv * ny * np);
    for iv in 0..nv {
        for iy in 0..ny {
            for ip in 0..np {
                let q = [centre(0, iv, nv), centre(1, iy, ny), centre(2, ip, np)];
                let (p, reachable) = probe(q);
                holdout.push(HoldoutPoint {
                    vergence_deg: q[0],
                    yaw_deg: q[1],
                    pitch_deg: q[2],
                    p,
                    reachable,
                });
            }
        }
    }
    let scored: Vec<(f64, bool)> = holdout.iter().map(HoldoutPoint::scored).collect();
    let calibration = stats::calibration(&scored, settings.calibration_bins);
    let band = settings.fixation_band_yaw_deg;
    let t = settings.threshold;
    let all: Vec<&HoldoutPoint> = holdout.iter().collect();
    let below: Vec<&HoldoutPoint> = holdout.iter().filter(|h| h.yaw_deg < band).collect();
    let inside: Vec<&HoldoutPoint> = holdout.iter().filter(|h| h.yaw_deg >= band).collect();
    let scores_all = scores(&all, t);
    let rate = |rows: &[&TrialRow], f: &dyn Fn(&TrialRow) -> bool| {
        stats::fraction(rows, |r| f(r)).unwrap_or(0.0)
    };
    let nf = |r: &TrialRow| r.outcome == "target_not_found";
    let rows: Vec<&TrialRow> = trials.iter().collect();
    let rows_below: Vec<&TrialRow> = trials
        .iter()
        .filter(|r| r.target_yaw_deg.is_some_and(|y| y < band))
        .collect();
    let rows_in: Vec<&TrialRow> = trials
        .iter()
        .filter(|r| r.target_yaw_deg.is_some_and(|y| y >= band))
        .collect();
    let reachable_rows: Vec<&TrialRow> = trials
        .iter()
        .filter(|r| r.target_reachable == Some(true))
        .collect();
    let zero_labels: Vec<&TrialRow> = zero_labelled(&trials);
    let stats = agent.map_stats().reachable;
    let clean_labels = clean_label_scores(settings, &trials, &holdout);
    let calibration_error = stats::calibration_error(&calibration);
    let fixation = fixation_by_region(&trials, &settings.fixation_regions_deg);
    let metrics = ReachableMetrics {
        accuracy: scores_all.accuracy,
        auc: scores_all.auc,
        holdout: scores_all,
        below_band: scores(&below, t),
        in_band: scores(&inside, t),
        calibration_error,
        target_not_found_rate: rate(&rows, &nf),
        target_not_found_rate_below_band: rate(&rows_below, &nf),
        target_not_found_rate_in_band: rate(&rows_in, &nf),
        fixation_rate: 1.0 - rate(&rows, &nf),
        fixation_rate_worst_region: fixation
            .iter()
            .filter_map(FixationRegion::rate)
            .reduce(f64::min),
        fixation_by_region: fixation,
        success_rate: rate(&rows, &|r| r.success),
        success_rate_reachable: rate(&reachable_rows, &|r| r.success),
        false_unreachable_label_rate: rate(&zero_labels, &|r| r.target_reachable == Some(true)),
        clean_labels,
        map_samples: stats.samples,
        map_receptive_fields: stats.receptive_fields,
    };
    ReachableSpaceRecords {
        settings: settings.clone(),
        seed,
        trials,
        slices,
        holdout,
        calibration,
        metrics,
    }
}

/// The trials that taught the map `(target, S = 0)`.
fn zero_labelled(trials: &[TrialRow]) -> Vec<&TrialRow> {
    trials.iter().filter(|r| r.zero_label).collect()
}

/// The clean-label diagnostic of [`ReachableMetrics::clean_labels`].
fn clean_label_scores(
    settings: &ReachableSpaceSettings,
    trials: &[TrialRow],
    holdout: &[HoldoutPoint],
) -> Scores {
    let Ok(mut map) = ReachableMap::new(&settings.setup.agent.maps.reachable) else {
        return scores(&[], settings.threshold);
    };
    let deg = |a: f64, b: f64, c: f64| Vector3::new(a.to_radians(), b.to_radians(), c.to_radians());
    for r in trials
        .iter()
        .filter(|r| r.outcome != "target_not_found" && r.outcome != "skipped")
    {
        // rows of this simulator experiment always carry the drawn target
        let (Some(v), Some(y), Some(p), Some(ok)) = (
            r.target_vergence_deg,
            r.target_yaw_deg,
            r.target_pitch_deg,
            r.target_reachable,
        ) else {
            continue;
        };
        let q = deg(v, y, p);
        let _ = map.train(&q, ok);
    }
    let points: Vec<HoldoutPoint> = holdout
        .iter()
        .map(|h| HoldoutPoint {
            p: map.probability(&deg(h.vergence_deg, h.yaw_deg, h.pitch_deg)),
            ..*h
        })
        .collect();
    let refs: Vec<&HoldoutPoint> = points.iter().collect();
    scores(&refs, settings.threshold)
}

/// Scores of points at threshold `t` (null = probability 0).
pub fn scores(points: &[&HoldoutPoint], t: f64) -> Scores {
    let pairs: Vec<(f64, bool)> = points.iter().map(|h| h.scored()).collect();
    let squared: Vec<f64> = pairs
        .iter()
        .map(|&(p, y)| (p - if y { 1.0 } else { 0.0 }).powi(2))
        .collect();
    // an empty set scores 0 everywhere and has no AUC
    Scores {
        n: points.len(),
        accuracy: stats::fraction(&pairs, |&(p, y)| (p >= t) == y).unwrap_or(0.0),
        auc: stats::roc_auc(&pairs),
        brier: stats::mean(&squared).unwrap_or(0.0),
        null_fraction: stats::fraction(points, |h| h.p.is_none()).unwrap_or(0.0),
        reachable_fraction: stats::fraction(&pairs, |&(_, y)| y).unwrap_or(0.0),
    }
}

/// Writes `DIR/data/reachable_{trials,slices,holdout,calibration}.csv`,
/// `DIR/data/reachable_metrics.json` and the figures
/// `DIR/figures/reachable_fig9.{png,svg}` and `reachable_fig10.{png,svg}`
/// (with the `figures` feature); returns the paths written.
pub fn write_outputs(
    dir: &Path,
    rec: &ReachableSpaceRecords,
) -> Result<Vec<PathBuf>, ReachableSpaceError> {
    let io = |p: &Path, e: &dyn std::fmt::Display| ReachableSpaceError::Io {
        path: p.to_path_buf(),
        reason: e.to_string(),
    };
    let data = dir.join("data");
    let figs = dir.join("figures");
    for d in [&data, &figs] {
        std::fs::create_dir_all(d).map_err(|e| io(d, &e))?;
    }
    let mut written = Vec::new();
    let mut csv_out = |name: &str,
                       fill: &mut dyn FnMut(&mut csv::Writer<std::fs::File>) -> csv::Result<()>|
     -> Result<(), ReachableSpaceError> {
        let path = data.join(name);
        let mut w = csv::Writer::from_path(&path).map_err(|e| io(&path, &e))?;
        fill(&mut w).map_err(|e| io(&path, &e))?;
        w.flush().map_err(|e| io(&path, &e))?;
        written.push(path);
        Ok(())
    };
    csv_out("reachable_trials.csv", &mut |w| {
        rec.trials.iter().try_for_each(|r| w.serialize(r))
    })?;
    csv_out("reachable_holdout.csv", &mut |w| {
        rec.holdout.iter().try_for_each(|r| w.serialize(r))
    })?;
    csv_out("reachable_calibration.csv", &mut |w| {
        rec.calibration.iter().try_for_each(|r| w.serialize(r))
    })?;
    csv_out("reachable_fixation.csv", &mut |w| {
        w.write_record([
            "yaw_lo_deg",
            "yaw_hi_deg",
            "pitch_lo_deg",
            "pitch_hi_deg",
            "trials",
            "fixated",
            "rate",
        ])?;
        rec.metrics.fixation_by_region.iter().try_for_each(|r| {
            let rate = r.rate().map_or(String::new(), |v| v.to_string());
            w.write_record([
                r.yaw_deg[0].to_string(),
                r.yaw_deg[1].to_string(),
                r.pitch_deg[0].to_string(),
                r.pitch_deg[1].to_string(),
                r.trials.to_string(),
                r.fixated.to_string(),
                rate,
            ])
        })
    })?;
    csv_out("reachable_slices.csv", &mut |w| {
        w.write_record([
            "slice",
            "vergence_deg",
            "yaw_deg",
            "pitch_deg",
            "p",
            "reachable",
        ])?;
        for s in &rec.slices {
            for (iy, y) in s.ys_deg.iter().enumerate() {
                for (ix, x) in s.xs_deg.iter().enumerate() {
                    let mut q = [0.0; 3];
                    q[s.x_joint] = *x;
                    q[s.y_joint] = *y;
                    q[s.fixed.0] = s.fixed.1;
                    let p = s.p[iy][ix].map(|p| p.to_string()).unwrap_or_default();
                    w.write_record([
                        s.name.clone(),
                        q[0].to_string(),
                        q[1].to_string(),
                        q[2].to_string(),
                        p,
                        s.truth[iy][ix].to_string(),
                    ])?;
                }
            }
        }
        Ok(())
    })?;
    let mpath = data.join("reachable_metrics.json");
    let text = serde_json::to_string_pretty(&rec.metrics).map_err(|e| io(&mpath, &e))?;
    std::fs::write(&mpath, text + "\n").map_err(|e| io(&mpath, &e))?;
    written.push(mpath);

    #[cfg(feature = "figures")]
    {
        let fig9: Vec<&Slice> = rec.slices.iter().take(1).collect();
        let fig10: Vec<&Slice> = rec.slices.iter().skip(1).collect();
        // Fig. 10's five slices three to a row, the key in the sixth slot
        for (name, title, panels, cols, panel) in [
            (
                "reachable_fig9",
                "Fig. 9: pitch/vergence at yaw 90 deg",
                fig9,
                1,
                (560, 460),
            ),
            (
                "reachable_fig10",
                "Fig. 10: vergence/yaw at five pitches",
                fig10,
                3,
                (390, 370),
            ),
        ] {
            if panels.is_empty() {
                continue;
            }
            let t = format!("{title} ({} trials)", rec.trials.len());
            crate::figures::heat_maps(&figs, name, &t, &panels, cols, panel).map_err(|e| {
                ReachableSpaceError::Io {
                    path: figs.join(name),
                    reason: e.to_string(),
                }
            })?;
            written.push(figs.join(format!("{name}.png")));
            written.push(figs.join(format!("{name}.svg")));
        }
    }
    Ok(written)
}
