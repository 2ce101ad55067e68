//! Probes of the learned behaviour on any [`Body`] (paper sections 6.1 and
//! 6.2), for every body that the runtime drives, simulated or real:
//!
//! - [`ballistic_errors`] (Fig. 5, Table 1): on a clone of the agent, the
//!   open-loop posture of eq. 3 for each probe head configuration, and its
//!   ground-truth visual error from the body's [`World`] (no motion, no
//!   learning).
//! - [`servo_to`] and [`closed_loop_probe`] (Fig. 7): the closed-loop test
//!   movement, gaze still, to the 8 goals at +-50 px and back, on the body
//!   itself; [`straightness`] scores each path.
//!
//! The experiments build their figures on these; the Python runtime uses
//! them on bodies written in Python.

use autoreach_behavior::Agent;
use autoreach_robot::{Body, World};
use nalgebra::{Vector3, Vector4};
use serde::{Deserialize, Serialize};

/// The ground-truth error (px) of the open-loop reach to each of `probes`
/// (head configurations, encoder frame), planned by a clone of `agent` from
/// arm posture `q_c`: the ballistic probe of Fig. 5. `None` where the hand
/// would be out of sight. The agent itself is untouched (its clone draws
/// the synergy noise).
pub fn ballistic_errors<W: World + ?Sized>(
    world: &W,
    agent: &Agent,
    probes: &[Vector3<f64>],
    q_c: &Vector4<f64>,
) -> Vec<Option<f64>> {
    let mut agent = agent.clone();
    probes
        .iter()
        .map(|q_head| {
            let (q, _, _) = agent.open_loop_posture(q_head, q_c);
            world.visual_error_at(q_head, &q)
        })
        .collect()
}

/// sqrt(mean x^2) of `e`, the probes' RMSE; `None` if empty.
pub fn rms(e: &[f64]) -> Option<f64> {
    (!e.is_empty()).then(|| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt())
}

/// Median of `v`; `None` if empty.
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(0.5 * (v[(v.len() - 1) / 2] + v[v.len() / 2]))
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
