//! Experiment `rotation-sweep` (past the paper, which rotates by 45 deg
//! only): how large a rotation of the visual space each gaze law survives.
//! For each law (eq. 1's constant diagonal G, and the learned image
//! Jacobian of [`GazeLaw::Learned`]) a newborn agent is trained on ordinary
//! reaching trials; then, for every angle, a copy of the trained body and
//! agent has its visual space rotated by that angle about x0 and makes
//! `trials_per_angle` reaching trials with learning on, the same targets
//! for every angle and law. Recorded per (law, angle): the success rate,
//! the trials that never fixated their target, and the median straightness
//! of the closed-loop test movement (section 6.2) made at the end, learning
//! off.
//!
//! Everything but the gaze law comes from the setup; the setup's
//! perturbation schedule, if any, applies to the training trials.

use autoreach_behavior::config::GazeLaw;
use autoreach_behavior::Agent;
use autoreach_robot::{Body, Perturbation, SimHumanoid};
use serde::{Deserialize, Serialize};

use crate::job::Job;
use crate::probes::test_movement;
use crate::setup::Setup;
use crate::stats::median;
use autoreach_runtime::lifelong::{self as run, RunError, RunProgress, RunSettings, Targets};

/// Settings of the `rotation-sweep` experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RotationSweepSettings {
    /// Reaching trials before any rotation, per law.
    pub train_trials: u64,
    /// Rotation angles (deg, counter-clockwise about x0), each from the
    /// same trained agent.
    pub angles_deg: Vec<f64>,
    /// Reaching trials after each rotation (the success rate's window).
    pub trials_per_angle: u64,
    /// The gaze laws compared.
    pub laws: Vec<GazeLaw>,
    /// Body, agent (its gaze law replaced by each of `laws`) and,
    /// optionally, a schedule for the training trials.
    #[serde(default)]
    pub setup: Setup,
}

impl Default for RotationSweepSettings {
    /// 300 training trials (the maps are past their growth), -90 to 90 deg
    /// in steps of 15, 200 trials each, eq. 1 against the learned law.
    fn default() -> Self {
        Self {
            train_trials: 300,
            angles_deg: (-6..=6).map(|k| 15.0 * k as f64).collect(),
            trials_per_angle: 200,
            laws: vec![GazeLaw::Diagonal, GazeLaw::Learned],
            setup: Setup::default(),
        }
    }
}

impl RotationSweepSettings {
    /// `--quick`: every trial number scaled by 1/4, angles in steps of 45.
    pub fn quick() -> Self {
        Self {
            train_trials: 75,
            angles_deg: vec![-90.0, -45.0, 0.0, 45.0, 90.0],
            trials_per_angle: 50,
            ..Self::default()
        }
    }

    /// Units of progress: one per trial.
    pub fn units(&self) -> u64 {
        self.laws.len() as u64
            * (self.train_trials + self.angles_deg.len() as u64 * self.trials_per_angle)
    }
}

/// One (law, angle) of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// The gaze law.
    pub law: GazeLaw,
    /// The rotation (deg).
    pub angle_deg: f64,
    /// Trials made after the rotation.
    pub trials: u64,
    /// Of which reached their target.
    pub successes: u64,
    /// Of which never fixated their target (`target_not_found`).
    pub not_fixated: u64,
    /// Median straightness of the test movement after the trials (`None`:
    /// the hand was lost).
    pub straightness: Option<f64>,
}

impl SweepPoint {
    /// Successes per trial.
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.trials.max(1) as f64
    }
}

/// The records of one `rotation-sweep` run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RotationSweepRecords {
    /// The seed.
    pub seed: u64,
    /// The settings.
    pub settings: RotationSweepSettings,
    /// The points, law by law, angle by angle.
    pub points: Vec<SweepPoint>,
}

impl RotationSweepRecords {
    /// The points of `law`, angle by angle.
    pub fn of(&self, law: GazeLaw) -> impl Iterator<Item = &SweepPoint> {
        self.points.iter().filter(move |p| p.law == law)
    }

    /// The point of `law` at `angle_deg`, if it was run.
    pub fn at(&self, law: GazeLaw, angle_deg: f64) -> Option<&SweepPoint> {
        self.of(law).find(|p| p.angle_deg == angle_deg)
    }
}

/// Where the job stands.
#[derive(Debug, Clone, Serialize, Deserialize)]
enum Stage {
    /// Training the law's newborn agent.
    Train,
    /// Trials after rotation `angles_deg[i]`, from a copy of `trained`.
    Angle {
        i: usize,
        trained: Box<(SimHumanoid, Agent)>,
        successes: u64,
        not_fixated: u64,
    },
}

/// The `rotation-sweep` experiment as a resumable [`Job`]: one unit per
/// trial.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RotationSweepJob {
    /// The law being run (index into `laws`).
    law: usize,
    stage: Stage,
    sim: SimHumanoid,
    agent: Agent,
    run: RunProgress,
    rec: RotationSweepRecords,
    done: u64,
}

fn perturb_error(e: impl std::fmt::Display) -> RunError {
    RunError::Io {
        path: "perturbation".into(),
        reason: e.to_string(),
    }
}

impl RotationSweepJob {
    /// A fresh job for `seed`: the first law's newborn agent.
    pub fn new(settings: &RotationSweepSettings, seed: u64) -> Result<Self, RunError> {
        if settings.laws.is_empty() || settings.angles_deg.is_empty() {
            return Err(RunError::Schedule(
                "rotation-sweep needs at least one gaze law and one angle".into(),
            ));
        }
        let rec = RotationSweepRecords {
            seed,
            settings: settings.clone(),
            points: Vec::new(),
        };
        let (sim, agent, run) = Self::newborn(settings, 0, seed)?;
        Ok(Self {
            law: 0,
            stage: Stage::Train,
            sim,
            agent,
            run,
            rec,
            done: 0,
        })
    }

    /// Law `law`'s newborn body and agent and its training run.
    fn newborn(
        s: &RotationSweepSettings,
        law: usize,
        seed: u64,
    ) -> Result<(SimHumanoid, Agent, RunProgress), RunError> {
        let mut setup = s.setup.clone();
        setup.agent.gaze.law = s.laws[law];
        let (sim, agent) = setup.fresh(None, false, seed)?;
        let run = RunProgress::new(
            RunSettings {
                trials: s.train_trials,
                seed,
                targets: Targets::Reaching,
                perturbations: s.setup.schedule(seed)?.unwrap_or_default(),
                ..RunSettings::default()
            },
            sim.time(),
        );
        Ok((sim, agent, run))
    }

    /// Starts angle `i` from a copy of `trained`.
    fn start_angle(
        &mut self,
        i: usize,
        trained: Box<(SimHumanoid, Agent)>,
    ) -> Result<(), RunError> {
        let s = &self.rec.settings;
        let (mut sim, agent) = (trained.0.clone(), trained.1.clone());
        sim.apply(Perturbation::VisualRotation(s.angles_deg[i].to_radians()))
            .map_err(perturb_error)?;
        // the same targets at every angle (and for every law)
        self.run = RunProgress::new(
            RunSettings {
                trials: s.trials_per_angle,
                seed: self.rec.seed.wrapping_add(1),
                targets: Targets::Reaching,
                ..RunSettings::default()
            },
            sim.time(),
        );
        self.sim = sim;
        self.agent = agent;
        self.stage = Stage::Angle {
            i,
            trained,
            successes: 0,
            not_fixated: 0,
        };
        Ok(())
    }

    /// The records so far (all of them once the job is done).
    pub fn records(self) -> RotationSweepRecords {
        self.rec
    }
}

impl Job for RotationSweepJob {
    type Error = RunError;
    const KIND: &'static str = "rotation-sweep";

    fn done(&self) -> u64 {
        self.done
    }

    fn total(&self) -> u64 {
        self.rec.settings.units()
    }

    fn check(&self) -> Result<(), String> {
        self.agent.check().map_err(|e| format!("its agent: {e}"))?;
        if let Stage::Angle { trained, .. } = &self.stage {
            trained
                .1
                .check()
                .map_err(|e| format!("its trained agent: {e}"))?;
        }
        Ok(())
    }

    fn step(&mut self) -> Result<(), RunError> {
        let row = run::next_trial(
            &mut self.sim,
            &mut self.agent,
            &mut self.run,
            &mut Default::default(),
        )?;
        self.done += 1;
        if let Stage::Angle {
            successes,
            not_fixated,
            ..
        } = &mut self.stage
        {
            *successes += u64::from(row.success);
            *not_fixated += u64::from(row.outcome == "target_not_found");
        }
        if !self.run.finished() {
            return Ok(());
        }
        match std::mem::replace(&mut self.stage, Stage::Train) {
            Stage::Train => {
                let trained = Box::new((self.sim.clone(), self.agent.clone()));
                self.start_angle(0, trained)
            }
            Stage::Angle {
                i,
                trained,
                successes,
                not_fixated,
            } => {
                let movements = test_movement(&mut self.sim, &mut self.agent, false);
                let s = &self.rec.settings;
                self.rec.points.push(SweepPoint {
                    law: s.laws[self.law],
                    angle_deg: s.angles_deg[i],
                    trials: s.trials_per_angle,
                    successes,
                    not_fixated,
                    straightness: median(movements.iter().map(|m| m.straightness).collect()),
                });
                if i + 1 < s.angles_deg.len() {
                    return self.start_angle(i + 1, trained);
                }
                if self.law + 1 < s.laws.len() {
                    self.law += 1;
                    let (sim, agent, run) = Self::newborn(s, self.law, self.rec.seed)?;
                    (self.sim, self.agent, self.run) = (sim, agent, run);
                }
                Ok(())
            }
        }
    }
}
