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

use autoreach_robot::World;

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

/// sqrt(mean x^2); `None` if empty.
fn rms(e: &[f64]) -> Option<f64> {
    (!e.is_empty()).then(|| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt())
}

/// The Fig. 5 probe at `stage` on clones of `body` and `agent`.
pub fn ballistic_probe(
    body: &SimHumanoid,
    agent: &Agent,
    stage: u64,
    after_perturbation: bool,
) -> BallisticProbe {
    let mut agent = agent.clone();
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
    let errors_px = body
        .description()
        .task
        .ballistic_probes
        .iter()
        .map(|q_head| {
            let (q, _, _) = agent.open_loop_posture(q_head, &q_c);
            body.visual_error_at(q_head, &q)
        })
        .collect();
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

/// Median of `v`; `None` if empty.
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(0.5 * (v[(v.len() - 1) / 2] + v[v.len() / 2]))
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

/// One closed-loop probe movement (paper section 6.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeMovement {
    /// Visual goal (px).
    pub goal: Vector3<f64>,
    /// Hand's visual state at the start (px).
    pub start: Vector3<f64>,
    /// The (x1, x2) path, one point per frame (px).
    pub path: Vec<[f64; 2]>,
    /// [`straightness`] of the path: 1 is straight.
    pub straightness: f64,
    /// |x - goal| fell below the tolerance.
    pub reached: bool,
}

/// Straightness index of an (x1, x2) path: its length over the straight
/// distance between its first and last points, so at least 1 (the
/// movement stops within the tolerance of the goal, so measuring to the
/// goal itself would let a straight path score below 1). 1 for a path that
/// did not move.
pub fn straightness(path: &[[f64; 2]]) -> f64 {
    let d = |a: &[f64; 2], b: &[f64; 2]| ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let len: f64 = path.windows(2).map(|w| d(&w[0], &w[1])).sum();
    match (path.first(), path.last()) {
        (Some(a), Some(b)) if d(a, b) > 0.0 => len / d(a, b),
        _ => 1.0,
    }
}

/// The paper's closed-loop probe goals: (x1, x2) in {-50, 0, 50}^2 without
/// the origin, x0 = 0 (Fig. 7).
pub fn probe_goals() -> Vec<Vector3<f64>> {
    let mut g = Vec::new();
    for a in [-50.0, 0.0, 50.0] {
        for b in [-50.0, 0.0, 50.0] {
            if a != 0.0 || b != 0.0 {
                g.push(Vector3::new(0.0, a, b));
            }
        }
    }
    g
}

/// Drives the hand to `goal` with the agent's closed loop (gaze still)
/// until |x - goal| < `tol` px on a frame or `max_s` seconds pass.
pub fn servo_to<B: Body + ?Sized>(
    body: &mut B,
    agent: &mut Agent,
    goal: &Vector3<f64>,
    tol: f64,
    max_s: f64,
    learn: bool,
) -> Option<ProbeMovement> {
    let t0 = body.time();
    let mut path: Vec<[f64; 2]> = Vec::new();
    let mut start = None;
    let mut last_seq = None;
    let mut reached = false;
    while body.time() - t0 < max_s {
        let obs = body.sense();
        let (cmd, x) = agent.servo_step(&obs, goal, learn);
        let seq = obs.vision.map(|f| f.seq);
        // a frame exposed before the movement began says nothing about it:
        // with sensing latency the first frames of a movement are older
        let fresh = obs.vision.is_some_and(|f| f.time >= t0);
        if seq != last_seq && fresh {
            last_seq = seq;
            // hand lost: the movement ends there (unreached)
            let Some(x) = x else { break };
            start.get_or_insert(x);
            path.push([x[1], x[2]]);
            if (x - goal).norm() < tol {
                reached = true;
                break;
            }
        }
        let _ = body.act(&cmd);
    }
    let start = start?;
    Some(ProbeMovement {
        goal: *goal,
        start,
        straightness: straightness(&path),
        path,
        reached,
    })
}

/// One iteration of the closed-loop test movement: to each probe goal and
/// back to the fixation point (16 movements; one that starts with the hand
/// out of sight is left out). `None` if the hand was lost for good.
pub fn closed_loop_probe<B: Body + ?Sized>(
    body: &mut B,
    agent: &mut Agent,
    learn: bool,
) -> Option<Vec<ProbeMovement>> {
    let mut out = Vec::new();
    for g in probe_goals() {
        out.extend(servo_to(body, agent, &g, 3.0, 4.0, learn));
        out.extend(servo_to(body, agent, &Vector3::zeros(), 3.0, 4.0, learn));
    }
    (!out.is_empty()).then_some(out)
}
