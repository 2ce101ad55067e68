//! The `babbling` comparison the paper lacked: goal-directed learning (the
//! paper's exploration, section 5.4) against motor babbling (random arm
//! postures, the hand fixated, the forward map trained on each), by the
//! ballistic RMSE of the Table 1 probe (Fig. 5) against the number of arm
//! movements spent.
//!
//! - **goal-directed**: a newborn agent reaches `budget` targets in the
//!   reaching box (one ballistic movement each), probed at stages;
//! - **babbling**: a newborn agent makes up to `babble_factor * budget`
//!   random movements (arm postures uniform in the joint box); after each
//!   the hand is fixated by ground truth (exact head angles: babbling gets a
//!   perfect gaze, which only favours it) and the forward map learns
//!   `<q_arm, q_head>`; movements whose hand the head cannot fixate are
//!   spent but teach nothing;
//! - **babble then reach**: `budget / 2` babbling movements, then
//!   `budget / 2` reaching trials: the same movement budget as the
//!   goal-directed run, split.
//!
//! [`BabblingMetrics::movements_ratio`] = movements babbling needs to reach
//! the goal-directed RMSE at `budget` (interpolated in log N between its
//! stages) / `budget`; a lower bound `babble_factor` when babbling never
//! gets there.

use autoreach_behavior::{Agent, BehaviorError};

use crate::setup::Setup;
use crate::stats;
use autoreach_robot::{Body, SimHumanoid};
use nalgebra::Vector4;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use crate::probes::ballistic_probe;
use autoreach_runtime::lifelong::{self as run, RunError, RunProgress, RunSettings, Targets};

/// Settings of the comparison.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BabblingSettings {
    /// Movements of the goal-directed run (and of babble-then-reach).
    pub budget: u64,
    /// Babbling runs up to this many times the budget.
    pub babble_factor: u64,
    /// Body and agent (a schedule is refused: babbling has no trial
    /// sequence to apply it to).
    #[serde(default)]
    pub setup: Setup,
}

impl Default for BabblingSettings {
    /// 500 movements (the paper's first phase, before the marker shift),
    /// babbling up to 8x that.
    fn default() -> Self {
        Self {
            budget: 500,
            babble_factor: 8,
            setup: Setup::default(),
        }
    }
}

impl BabblingSettings {
    /// `--quick`: 100 movements, babbling up to 4x.
    pub fn quick() -> Self {
        Self {
            budget: 100,
            babble_factor: 4,
            ..Self::default()
        }
    }
}

/// Why the comparison failed.
#[derive(Debug, thiserror::Error)]
pub enum BabblingError {
    /// A reaching run failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The agent could not be built.
    #[error("building the agent")]
    Agent(#[source] BehaviorError),
    /// Writing an output failed.
    #[error("writing {}: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        reason: String,
    },
}

/// One point of a learning curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// `goal_directed`, `babbling` or `babble_then_reach`.
    pub method: String,
    /// Arm movements spent.
    pub movements: u64,
    /// Forward-map samples learned.
    pub fwd_samples: u64,
    /// Ballistic RMSE over the Table 1 configurations (px), None if the
    /// hand ended out of sight in all of them.
    pub rmse_px: Option<f64>,
}

/// Metrics (`babbling.*` in `metrics.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BabblingMetrics {
    /// Goal-directed RMSE at the budget (px).
    pub goal_directed_rmse_px: Option<f64>,
    /// Babbling RMSE after the budget (px).
    pub babbling_rmse_px_at_budget: Option<f64>,
    /// Babble-then-reach RMSE at the budget (px).
    pub babble_then_reach_rmse_px: Option<f64>,
    /// Babbling movements needed for the goal-directed RMSE / budget.
    pub movements_ratio: f64,
    /// Whether babbling reached the goal-directed RMSE at all (else the
    /// ratio is a lower bound).
    pub babbling_reached: bool,
    /// Fraction of babbling movements whose hand could be fixated.
    pub babbling_fixated_fraction: f64,
}

impl BabblingMetrics {
    /// Flat `(key, value)` pairs for `metrics.json`.
    pub fn entries(&self) -> Vec<(String, f64)> {
        let mut v = vec![
            ("babbling.movements_ratio".to_string(), self.movements_ratio),
            (
                "babbling.reached".to_string(),
                f64::from(u8::from(self.babbling_reached)),
            ),
            (
                "babbling.fixated_fraction".to_string(),
                self.babbling_fixated_fraction,
            ),
        ];
        for (k, x) in [
            ("babbling.goal_directed_rmse_px", self.goal_directed_rmse_px),
            (
                "babbling.babbling_rmse_px_at_budget",
                self.babbling_rmse_px_at_budget,
            ),
            (
                "babbling.babble_then_reach_rmse_px",
                self.babble_then_reach_rmse_px,
            ),
        ] {
            if let Some(x) = x {
                v.push((k.to_string(), x));
            }
        }
        v
    }
}

/// Everything the comparison produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BabblingRecords {
    /// The settings.
    pub settings: BabblingSettings,
    /// The seed.
    pub seed: u64,
    /// All curve points, by method then movements.
    pub curve: Vec<CurvePoint>,
    /// Metrics.
    pub metrics: BabblingMetrics,
}

/// Probe stages up to `max`: 0, 25, 50, 100, 200, ... doubling, and `max`.
pub fn stages(max: u64) -> Vec<u64> {
    let mut s = vec![0];
    let mut k = 25;
    while k < max {
        s.push(k);
        k *= 2;
    }
    s.push(max);
    s
}

fn fresh(settings: &BabblingSettings, seed: u64) -> Result<(SimHumanoid, Agent), BabblingError> {
    if settings.setup.schedule(seed)?.is_some() {
        return Err(RunError::Schedule(
            "babbling compares learning curves on an unperturbed body; a perturbation schedule does not apply".into(),
        )
        .into());
    }
    let sim = SimHumanoid::new(settings.setup.body.clone(), seed);
    let agent = Agent::new(settings.setup.agent.clone(), &sim.info(), seed)
        .map_err(BabblingError::Agent)?;
    Ok((sim, agent))
}

fn point(method: &str, movements: u64, sim: &SimHumanoid, agent: &Agent) -> CurvePoint {
    CurvePoint {
        method: method.to_string(),
        movements,
        fwd_samples: agent.map_stats().forward.samples,
        rmse_px: ballistic_probe(sim, agent, movements, false).rmse(),
    }
}

/// Reaching trials on `(sim, agent)` up to `upto` in total, continuing
/// `progress`.
fn reach_to(
    sim: &mut SimHumanoid,
    agent: &mut Agent,
    progress: &mut RunProgress,
    upto: u64,
) -> Result<(), BabblingError> {
    progress.settings.trials = upto;
    run::run_resumable(sim, agent, progress, None, |_, _| {})?;
    Ok(())
}

/// One babbling movement: a random arm posture, the hand fixated (ground
/// truth), the forward map trained. Returns whether the hand was fixated.
fn babble(sim: &mut SimHumanoid, agent: &mut Agent, rng: &mut ChaCha8Rng) -> bool {
    let info = sim.info();
    let q = Vector4::from_fn(|i, _| {
        let r = info.arm_ranges[i];
        r.min() + (r.max() - r.min()) * rng.random::<f64>()
    });
    sim.set_arm(&q);
    let q_arm = sim.sense().q_arm;
    let desc = sim.description();
    let Ok(h) = desc.head.fixate(&sim.hand_position()) else {
        return false;
    };
    let ranges = desc.head_physical_ranges();
    if !(ranges[0].contains(h.vergence) && ranges[1].contains(h.yaw) && ranges[2].contains(h.pitch))
    {
        return false;
    }
    let q_head = desc.encode_head(&h);
    let (fwd, _, _, reach) = agent.maps_mut();
    let _ = fwd.update(&q_arm, &q_head);
    let _ = reach.train(&q_head, true);
    true
}

/// Runs the comparison.
pub fn babbling(settings: &BabblingSettings, seed: u64) -> Result<BabblingRecords, BabblingError> {
    let m = settings.budget.max(1);
    let run_settings = |sim: &SimHumanoid| {
        RunProgress::new(
            RunSettings {
                trials: 0,
                seed,
                targets: Targets::Reaching,
                ..RunSettings::default()
            },
            sim.time(),
        )
    };
    let mut curve = Vec::new();

    // goal-directed
    let (mut sim, mut agent) = fresh(settings, seed)?;
    let mut progress = run_settings(&sim);
    for s in stages(m) {
        reach_to(&mut sim, &mut agent, &mut progress, s)?;
        curve.push(point("goal_directed", s, &sim, &agent));
    }

    // babbling
    let (mut sim, mut agent) = fresh(settings, seed)?;
    let mut rng = ChaCha8Rng::seed_from_u64(stats::stream_seed(seed, b"babble"));
    let max_b = m * settings.babble_factor.max(1);
    let (mut done, mut fixated) = (0u64, 0u64);
    let mut babble_stages = stages(max_b);
    if !babble_stages.contains(&m) {
        babble_stages.push(m);
        babble_stages.sort_unstable();
    }
    for s in babble_stages {
        while done < s {
            fixated += u64::from(babble(&mut sim, &mut agent, &mut rng));
            done += 1;
        }
        curve.push(point("babbling", s, &sim, &agent));
    }

    // babble then reach, same budget
    let (mut sim, mut agent) = fresh(settings, seed)?;
    let mut rng = ChaCha8Rng::seed_from_u64(stats::stream_seed(seed, b"babble"));
    for _ in 0..m / 2 {
        babble(&mut sim, &mut agent, &mut rng);
    }
    curve.push(point("babble_then_reach", m / 2, &sim, &agent));
    let mut progress = run_settings(&sim);
    reach_to(&mut sim, &mut agent, &mut progress, m - m / 2)?;
    curve.push(point("babble_then_reach", m, &sim, &agent));

    let at = |method: &str, n: u64| {
        curve
            .iter()
            .find(|p| p.method == method && p.movements == n)
            .and_then(|p| p.rmse_px)
    };
    let target = at("goal_directed", m);
    let babbling: Vec<(u64, f64)> = curve
        .iter()
        .filter(|p| p.method == "babbling")
        .filter_map(|p| p.rmse_px.map(|r| (p.movements, r)))
        .collect();
    let needed = target.and_then(|t| movements_to_reach(&babbling, t));
    let metrics = BabblingMetrics {
        goal_directed_rmse_px: target,
        babbling_rmse_px_at_budget: at("babbling", m),
        babble_then_reach_rmse_px: at("babble_then_reach", m),
        movements_ratio: needed.unwrap_or(max_b as f64) / m as f64,
        babbling_reached: needed.is_some(),
        babbling_fixated_fraction: fixated as f64 / done.max(1) as f64,
    };
    Ok(BabblingRecords {
        settings: settings.clone(),
        seed,
        curve,
        metrics,
    })
}

/// First movement count at which a curve `(movements, rmse)` falls to
/// `target`, interpolated linearly in log(movements) between the stage
/// before and the first stage at or under it; None if it never does.
pub fn movements_to_reach(curve: &[(u64, f64)], target: f64) -> Option<f64> {
    let i = curve.iter().position(|&(_, r)| r <= target)?;
    if i == 0 {
        return Some(curve[0].0 as f64);
    }
    let ((n0, r0), (n1, r1)) = (curve[i - 1], curve[i]);
    if n0 == 0 || r0 == r1 {
        return Some(n1 as f64);
    }
    let f = (r0 - target) / (r0 - r1);
    let (l0, l1) = ((n0 as f64).ln(), (n1 as f64).ln());
    Some((l0 + f * (l1 - l0)).exp())
}

/// Writes `DIR/data/babbling_curve.csv` and `DIR/data/babbling_metrics.json`.
pub fn write_outputs(dir: &Path, rec: &BabblingRecords) -> Result<Vec<PathBuf>, BabblingError> {
    let io = |p: &Path, e: &dyn std::fmt::Display| BabblingError::Io {
        path: p.to_path_buf(),
        reason: e.to_string(),
    };
    let data = dir.join("data");
    std::fs::create_dir_all(&data).map_err(|e| io(&data, &e))?;
    let csv_path = data.join("babbling_curve.csv");
    let mut w = csv::Writer::from_path(&csv_path).map_err(|e| io(&csv_path, &e))?;
    for p in &rec.curve {
        w.serialize(p).map_err(|e| io(&csv_path, &e))?;
    }
    w.flush().map_err(|e| io(&csv_path, &e))?;
    let json_path = data.join("babbling_metrics.json");
    let text = serde_json::to_string_pretty(&rec.metrics).map_err(|e| io(&json_path, &e))?;
    std::fs::write(&json_path, text + "\n").map_err(|e| io(&json_path, &e))?;
    Ok(vec![csv_path, json_path])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_in_log_movements() {
        let c = [(0, 80.0), (25, 40.0), (100, 10.0), (400, 5.0)];
        assert_eq!(movements_to_reach(&c, 90.0), Some(0.0));
        assert_eq!(movements_to_reach(&c, 1.0), None);
        // halfway from 40 to 10 px is halfway from log 25 to log 100: 50
        let n = movements_to_reach(&c, 25.0).expect("reached");
        assert!((n - 50.0).abs() < 1e-9, "{n}");
        assert_eq!(movements_to_reach(&c, 40.0), Some(25.0));
        assert_eq!(stages(100), vec![0, 25, 50, 100]);
    }

    #[test]
    fn quick_comparison_produces_both_curves() {
        let rec = babbling(&BabblingSettings::quick(), 1).expect("comparison");
        let m = &rec.metrics;
        eprintln!("{m:#?}");
        let n = |method: &str| rec.curve.iter().filter(|p| p.method == method).count();
        assert_eq!(n("goal_directed"), stages(100).len());
        assert_eq!(n("babbling"), stages(400).len());
        assert_eq!(n("babble_then_reach"), 2);
        // with learning, both methods beat the synergies alone (stage 0)
        let first = |method: &str| {
            rec.curve
                .iter()
                .find(|p| p.method == method)
                .and_then(|p| p.rmse_px)
        };
        let g0 = first("goal_directed").expect("stage 0 seen");
        let g = m.goal_directed_rmse_px.expect("seen");
        assert!(g < g0, "goal-directed {g} vs synergies {g0}");
        assert!(m.movements_ratio > 0.0 && m.movements_ratio.is_finite());
        assert!((0.0..=1.0).contains(&m.babbling_fixated_fraction));
    }
}
