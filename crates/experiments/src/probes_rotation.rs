//! Experiment `rotation` (paper section 6.2, Fig. 8): after a lifelong
//! training run, the visual space is rotated 45 deg counter-clockwise about
//! x0 and the closed-loop test movement (gaze still, to the 8 goals at
//! +-50 px and back) is repeated with learning on; the straightness of each
//! iteration shows the visuo-arm inverse map re-adapting. Then the rotation
//! is removed and the same is done again (the paper: "a similar effect").
//!
//! Each iteration starts with one ordinary reaching trial to the training
//! run's last target, put back where it stood: it brings the hand back to
//! the fixation point if the previous iteration lost it, and learns as
//! usual.

use autoreach_behavior::Agent;
use autoreach_robot::{Body, Perturbation, SimHumanoid};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::job::Job;
use crate::probes::{test_movement, ProbeMovement};
use crate::setup::Setup;
use crate::stats::median;
use autoreach_runtime::lifelong::{self as run, RunError, RunProgress, RunSettings, Targets};

/// Settings of the `rotation` experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RotationSettings {
    /// Reaching trials before the rotation (no other perturbation).
    pub train_trials: u64,
    /// Rotation angle (deg, counter-clockwise; paper: 45).
    pub angle_deg: f64,
    /// Test-movement iterations with the rotation on, and again after it is
    /// removed.
    pub iterations: usize,
    /// Recovered: median straightness at most this factor times the one
    /// before the rotation.
    pub recover_factor: f64,
    /// Body, agent and, optionally, a schedule for the training trials.
    #[serde(default)]
    pub setup: Setup,
}

impl RotationSettings {
    /// The paper's protocol: after 1200 trials, 45 deg, 12 iterations each
    /// way (the paper saw recovery after about 8).
    pub fn paper() -> Self {
        Self {
            train_trials: 1200,
            angle_deg: 45.0,
            iterations: 12,
            recover_factor: 1.1,
            setup: Setup::default(),
        }
    }

    /// `--quick`: 300 training trials, 8 iterations.
    pub fn quick() -> Self {
        Self {
            train_trials: 300,
            iterations: 8,
            ..Self::paper()
        }
    }
}

/// One iteration of the test movement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RotationIteration {
    /// `before`, `rotated` or `removed`.
    pub phase: String,
    /// Iteration within the phase, from 1 (0 for `before`).
    pub iteration: usize,
    /// Median straightness of its movements (`None`: the hand was lost).
    pub straightness: Option<f64>,
    /// The movements.
    pub movements: Vec<ProbeMovement>,
}

/// The records of one `rotation` run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RotationRecords {
    /// The seed.
    pub seed: u64,
    /// The settings.
    pub settings: RotationSettings,
    /// The iterations, in order: before, rotated 1..n, removed 1..n.
    pub iterations: Vec<RotationIteration>,
}

impl RotationRecords {
    /// Straightness before the rotation.
    pub fn baseline(&self) -> Option<f64> {
        self.iterations
            .iter()
            .find(|i| i.phase == "before")?
            .straightness
    }

    /// First iteration of `phase` whose median straightness is at most
    /// `recover_factor` times the baseline (`rotation.iterations_to_recover`
    /// for `rotated`); `None`: not within the iterations run.
    pub fn iterations_to_recover(&self, phase: &str) -> Option<usize> {
        let limit = self.settings.recover_factor * self.baseline()?;
        self.iterations
            .iter()
            .filter(|i| i.phase == phase)
            .find(|i| i.straightness.is_some_and(|s| s <= limit))
            .map(|i| i.iteration)
    }

    /// The worst straightness of the first two iterations of `phase`.
    pub fn peak(&self, phase: &str) -> Option<f64> {
        self.iterations
            .iter()
            .filter(|i| i.phase == phase)
            .take(2)
            .filter_map(|i| i.straightness)
            .reduce(f64::max)
    }
}

/// The `rotation` experiment as a resumable [`Job`]: one unit per training
/// trial, then one per test-movement iteration.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RotationJob {
    sim: SimHumanoid,
    agent: Agent,
    train: RunProgress,
    rec: RotationRecords,
    done: u64,
    /// Where the target stood at the end of training: put back before each
    /// iteration's reach, since a reach can push it off (the hand touches
    /// it) and a pushed target may leave the gaze nothing to find.
    home: Option<Vector3<f64>>,
}

impl RotationJob {
    /// A fresh body and agent for `seed`.
    pub fn new(settings: &RotationSettings, seed: u64) -> Result<Self, RunError> {
        let (sim, agent) = settings.setup.fresh(None, false, seed)?;
        let train = RunSettings {
            trials: settings.train_trials,
            seed,
            targets: Targets::Reaching,
            perturbations: settings.setup.schedule(seed)?.unwrap_or_default(),
            ..RunSettings::default()
        };
        Ok(Self {
            train: RunProgress::new(train, sim.time()),
            sim,
            agent,
            rec: RotationRecords {
                seed,
                settings: settings.clone(),
                iterations: Vec::new(),
            },
            done: 0,
            home: None,
        })
    }

    /// The records so far (all of them once the job is done).
    pub fn records(self) -> RotationRecords {
        self.rec
    }

    /// One iteration of the test movement, learning on.
    fn probe(&mut self, phase: &str, iteration: usize) {
        // the target the re-reach uses is put back afterwards
        let movements = test_movement(&mut self.sim, &mut self.agent, true);
        self.rec.iterations.push(RotationIteration {
            phase: phase.to_string(),
            iteration,
            straightness: median(movements.iter().map(|m| m.straightness).collect()),
            movements,
        });
    }
}

impl Job for RotationJob {
    type Error = RunError;
    const KIND: &'static str = "rotation";

    fn done(&self) -> u64 {
        self.done
    }

    fn total(&self) -> u64 {
        rotation_units(&self.rec.settings)
    }

    fn check(&self) -> Result<(), String> {
        self.agent.check().map_err(|e| format!("its agent: {e}"))
    }

    fn step(&mut self) -> Result<(), RunError> {
        if !self.train.finished() {
            run::next_trial(
                &mut self.sim,
                &mut self.agent,
                &mut self.train,
                &mut Default::default(),
            )?;
            self.done += 1;
            return Ok(());
        }
        if self.rec.iterations.is_empty() {
            self.home = self.sim.target();
            self.probe("before", 0);
        }
        let s = &self.rec.settings;
        let k = (self.done - s.train_trials) as usize;
        let (phase, angle) = if k < s.iterations {
            ("rotated", s.angle_deg)
        } else {
            ("removed", 0.0)
        };
        let iteration = k % s.iterations + 1;
        if iteration == 1 {
            self.sim
                .apply(Perturbation::VisualRotation(angle.to_radians()))
                .map_err(|e| RunError::Io {
                    path: "perturbation".into(),
                    reason: e.to_string(),
                })?;
        }
        self.sim.set_target(self.home);
        let max_s = run::trial_limit_s(&self.sim, &self.agent);
        run::run_trial(
            &mut self.sim,
            &mut self.agent,
            max_s,
            &mut Default::default(),
        )?;
        self.probe(phase, iteration);
        self.done += 1;
        Ok(())
    }
}

/// Units of progress of `settings` (training trials + iterations).
pub fn rotation_units(settings: &RotationSettings) -> u64 {
    settings.train_trials + 2 * settings.iterations as u64
}
