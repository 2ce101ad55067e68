//! Experiment `init-map` (paper section 5.3, Fig. 3): a fresh agent (no
//! inverse map, no initialization map) drives the hand to the fixation
//! point by the closed loop, which then falls back to the all-ones matrix;
//! once without any update (the matrix stays all ones) and once with the
//! initialization map learning online (the Broyden-style update). The
//! visuo-arm inverse map stays empty in both, so the closed loop runs on
//! the initialization map alone.
//!
//! Setup (the paper's is not given): the head at Table 1 configuration 3,
//! the arm at the ground-truth posture that reaches its fixation point,
//! then displaced so that the hand starts about 30-60 px away in view.

use autoreach_robot::ground_truth::{ReachOptions, Reacher};
use autoreach_robot::{Body, Command};
use nalgebra::{Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::probes::{servo_to, ProbeMovement};
use crate::setup::Setup;
use autoreach_runtime::RunError;

/// Settings of `init-map`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitMapSettings {
    /// Arm displacement from the reaching posture (deg, encoders).
    pub displacement_deg: [f64; 4],
    /// Time limit of each movement (body s).
    pub max_s: f64,
    /// Body and agent (a schedule is refused: there are no trials).
    #[serde(default)]
    pub setup: Setup,
}

impl Default for InitMapSettings {
    fn default() -> Self {
        Self {
            displacement_deg: [0.0, -10.0, 0.0, 0.0],
            max_s: 12.0,
            setup: Setup::default(),
        }
    }
}

/// The records of `init-map`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitMapRecords {
    /// The seed.
    pub seed: u64,
    /// The settings.
    pub settings: InitMapSettings,
    /// All-ones matrix, no update (`None`: the hand never came into view).
    pub fixed: Option<ProbeMovement>,
    /// Initialization map updated online.
    pub online: Option<ProbeMovement>,
    /// Initialization-map samples after the online movement.
    pub online_init_samples: u64,
}

/// Runs `init-map` for `seed`.
pub fn run_init_map(settings: &InitMapSettings, seed: u64) -> Result<InitMapRecords, RunError> {
    if settings.setup.schedule(seed)?.is_some() {
        return Err(RunError::Schedule(
            "init-map runs no trials, so a perturbation schedule has nothing to apply to".into(),
        ));
    }
    let (mut sim, agent) = settings.setup.fresh(None, false, seed)?;
    let probes = &sim.description().task.ballistic_probes;
    let q_head = probes[2.min(probes.len() - 1)];
    let reach = {
        let r = Reacher::new(
            sim.description(),
            ReachOptions {
                tolerance: autoreach_robot::ground_truth::REACH_TOLERANCE_M,
                ..ReachOptions::default()
            },
        );
        r.reach_head(&q_head).q_arm
    };
    sim.set_head(&q_head);
    // shrink the displacement until the hand is in view of both cameras
    let d = Vector4::from_fn(|i, _| settings.displacement_deg[i].to_radians());
    for k in 0..6 {
        sim.set_arm(&(reach + d * 0.7f64.powi(k)));
        if sim.hand_visual_state().is_some() {
            break;
        }
    }
    // hold still until a camera frame taken at the new posture arrives
    for _ in 0..400 {
        let o = sim.sense();
        let _ = sim.act(&Command::default());
        if o.vision.is_some_and(|f| f.seq > 0) {
            break;
        }
    }
    let goal = Vector3::zeros();
    let movement = |learn: bool| {
        let (mut b, mut a) = (sim.clone(), agent.clone());
        // the figure shows the initialization map alone: an inverse map
        // learning in the same movement takes over with fields trained on
        // a few pairs of one direction
        a.freeze_inverse_map(true);
        let m = servo_to(&mut b, &mut a, &goal, 3.0, settings.max_s, learn);
        (m, a.map_stats().init.samples)
    };
    let (fixed, _) = movement(false);
    let (online, online_init_samples) = movement(true);
    Ok(InitMapRecords {
        seed,
        settings: settings.clone(),
        fixed,
        online,
        online_init_samples,
    })
}
