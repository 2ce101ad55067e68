//! Probes of the learned behaviour at learning stages (paper sections 6.1
//! and 6.2), each on a *clone* of the agent and the body: the lifelong
//! state is never touched, so nothing has to be restored.
//!
//! - [`ballistic_probe`] (Fig. 5, Table 1): the head put at each of the 8
//!   Table 1 configurations (the paper's "simulated attention system"), the
//!   open-loop posture of eq. 3 planned from the current arm posture, no
//!   closed loop, no learning; the error is the ground-truth |x| of the hand
//!   at that posture (the minimum-jerk motion ends there on the simulated
//!   body), in pixels.
//! - [`closed_loop_stage`] (Fig. 7): the closed-loop test movement (gaze
//!   still, to the 8 goals at +-50 px and back) with learning frozen;
//!   [`servo_to`] and [`closed_loop_probe`] drive it on any [`Body`].

use autoreach_behavior::Agent;
use autoreach_robot::ground_truth::{ReachOptions, Reacher};
use autoreach_robot::{Body, SimHumanoid};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub use autoreach_runtime::probes::{
    ballistic_errors, closed_loop_probe, probe_goals, servo_to, straightness, ProbeMovement,
};

use crate::stats::{median, rms};

/// The closed-loop test movement on the simulated body as it stands
/// (learning on if `learn`), with its target ball taken away for the
/// movement and put back afterwards (section 6.2: no object at the
/// fixation point); no movements if the hand was lost.
pub fn test_movement(sim: &mut SimHumanoid, agent: &mut Agent, learn: bool) -> Vec<ProbeMovement> {
    let target = sim.target();
    sim.set_target(None);
    let movements = closed_loop_probe(sim, agent, learn).unwrap_or_default();
    sim.set_target(target);
    movements
}

/// One ballistic probe: the 8 Table 1 reaches at one learning stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BallisticProbe {
    /// Reaching trials done (= forward-map samples, the paper's x axis).
    pub stage: u64,
    /// Taken right after the perturbations scheduled at this trial.
    pub after_perturbation: bool,
    /// Error of each configuration (px); `None` when the hand ended out of
    /// sight of a camera.
    pub errors_px: Vec<Option<f64>>,
    /// Whether each configuration's fixation point is reachable by the
    /// current body (ground truth; a marker shift can move a Table 1 point
    /// out of reach, and then the reach ends at the closest posture).
    pub reachable: Vec<bool>,
}

impl BallisticProbe {
    /// Errors of the reaches that ended with the hand in sight.
    pub fn seen(&self) -> Vec<f64> {
        self.errors_px.iter().flatten().copied().collect()
    }

    /// RMSE over the 8 configurations (px): sqrt(mean e^2) of the visible
    /// ones; `None` if none was visible.
    pub fn rmse(&self) -> Option<f64> {
        let e = self.seen();
        rms(&e)
    }

    /// RMSE over the configurations reachable by the current body.
    pub fn rmse_reachable(&self) -> Option<f64> {
        let e: Vec<f64> = self
            .errors_px
            .iter()
            .zip(&self.reachable)
            .filter_map(|(e, &r)| if r { *e } else { None })
            .collect();
        rms(&e)
    }
}

/// The Fig. 5 probe at `stage` on clones of `body` and `agent`.
pub fn ballistic_probe(
    body: &SimHumanoid,
    agent: &Agent,
    stage: u64,
    after_perturbation: bool,
) -> BallisticProbe {
    let q_c = body.clone().sense().q_arm;
    let reacher = Reacher::new(
        body.description(),
        ReachOptions {
            tolerance: autoreach_robot::ground_truth::REACH_TOLERANCE_M,
            ..ReachOptions::default()
        },
    );
    let reachable = body
        .description()
        .task
        .ballistic_probes
        .iter()
        .map(|q| reacher.reach_head(q).reachable)
        .collect();
    let errors_px = ballistic_errors(body, agent, &body.description().task.ballistic_probes, &q_c);
    BallisticProbe {
        stage,
        after_perturbation,
        errors_px,
        reachable,
    }
}

/// Table 1 with each configuration's fixation point on `body` (m, in the
/// body's root frame): rows (index from 1, q_head in encoder deg, point).
pub fn table1_points(body: &SimHumanoid) -> Vec<(usize, [f64; 3], Option<[f64; 3]>)> {
    let desc = body.description();
    desc.task
        .ballistic_probes
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let p = desc
                .head
                .fixation_point(&desc.decode_head(q))
                .ok()
                .map(|p: Vector3<f64>| [p[0], p[1], p[2]]);
            (
                i + 1,
                [q[0].to_degrees(), q[1].to_degrees(), q[2].to_degrees()],
                p,
            )
        })
        .collect()
}

/// The closed-loop test movement at one learning stage (Fig. 7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopStage {
    /// Reaching trials done.
    pub stage: u64,
    /// Inverse-map samples at that stage.
    pub inverse_samples: u64,
    /// The movements (to each goal and back); empty if the hand was lost.
    pub movements: Vec<ProbeMovement>,
}

impl ClosedLoopStage {
    /// Median straightness (path length / straight distance) of the
    /// movements: robust to a movement that starts next to its goal.
    pub fn median_straightness(&self) -> Option<f64> {
        median(self.movements.iter().map(|m| m.straightness).collect())
    }
}

/// The Fig. 7 probe at `stage` on clones, learning frozen. Every stage
/// starts from the same place, so that stages differ only by what was
/// learned: the head fixates the centre of the reaching box and the arm is
/// put (ground-truth IK, simulator only) where the hand is at that fixation
/// point. (Starting wherever the last trial left the arm made a stage's
/// straightness depend on that trial's posture: near a joint limit no
/// goal was reachable at all.)
pub fn closed_loop_stage(body: &SimHumanoid, agent: &Agent, stage: u64) -> ClosedLoopStage {
    let (mut b, mut a) = (body.clone(), agent.clone());
    let q_head = b.description().task.reaching_box.centre();
    let ik = Reacher::new(b.description(), ReachOptions::default()).reach_head(&q_head);
    b.set_head(&q_head);
    if ik.reachable {
        b.set_arm(&ik.q_arm);
    }
    // the test movement has no object at the fixation point (section 6.2);
    // a target ball there would hide the hand or be pushed by it
    b.set_target(None);
    let inverse_samples = a.map_stats().inverse.samples;
    ClosedLoopStage {
        stage,
        inverse_samples,
        movements: closed_loop_probe(&mut b, &mut a, false).unwrap_or_default(),
    }
}
