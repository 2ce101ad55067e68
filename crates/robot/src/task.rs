//! The task geometry of a body: where in head space its targets are drawn
//! (the paper's reaching and reachable-space boxes, section 6), the
//! ballistic probe configurations (the paper's Table 1), the a-priori motor
//! synergies (section 5.2) and the gaze search pattern (section 5.1).
//!
//! A body file may give any of these in an optional `[task]` table (degrees,
//! head/arm *encoder* frame); what it leaves out is derived from the body
//! ([`TaskGeometry::derive`]):
//!
//! - **boxes**: centred on the arm's workspace centre as the head sees it
//!   ([`workspace_centre`]: the mean head configuration fixating the hand
//!   over a grid of arm postures), with james's half-widths
//!   ([`REACHING_HALF_WIDTH_DEG`], [`REACHABLE_SPACE_HALF_WIDTH_DEG`]),
//!   shifted inside the head ranges. For james this gives a reaching box
//!   centred at [-2.6, 47.5, -9.8] deg (the paper's: [0, 40, 0]), 1.0
//!   reachable, and a reachable-space box 0.81 reachable (the paper's
//!   0.85). The mean of the hand positions instead, fixated, put the box
//!   lower (pitch -14.9 deg) and at the arm's edge: 0.96 reachable, and one
//!   300-trial run of 9 fell to 0.90 success;
//! - **ballistic probes**: the first eight ground-truth-reachable points of
//!   a fixed pattern in box-normalised coordinates ([`PROBE_PATTERN`]);
//! - **synergies**: the ground-truth IK postures for the centres of the four
//!   (yaw, pitch) quadrants of the reaching box, rounded to whole degrees
//!   (how james's were chosen, `crates/behavior/examples/choose_synergies.rs`);
//! - **search pattern**: a centre-first snake over a 3 x 3 grid of the
//!   reachable-space box (yaw fractions 0.15 / 0.5 / 0.85, pitch 1/6 / 1/2 /
//!   5/6).

use crate::body_file::{BodyDescription, BodyFileError};
use crate::ground_truth::{ReachOptions, Reacher, REACH_TOLERANCE_M};
use nalgebra::{Vector2, Vector3, Vector4};
use serde::{Deserialize, Serialize};

/// One motor synergy: an a-priori arm posture and the head configuration
/// it serves (paper section 5.2), encoder frame, radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Synergy {
    /// Head configuration `q_head` the nearest-neighbour look-up keys on.
    pub q_head: Vector3<f64>,
    /// Arm posture `q_arm^S`.
    pub q_arm: Vector4<f64>,
}

/// An axis-aligned box in head-encoder space (rad), `min <= max`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeadBox {
    /// Lower corner [vergence, yaw, pitch].
    pub min: Vector3<f64>,
    /// Upper corner.
    pub max: Vector3<f64>,
}

impl HeadBox {
    /// Centre of the box.
    pub fn centre(&self) -> Vector3<f64> {
        (self.min + self.max) / 2.0
    }

    /// The point at box-normalised coordinates `u` (0 = min, 1 = max).
    pub fn at(&self, u: &Vector3<f64>) -> Vector3<f64> {
        self.min + (self.max - self.min).component_mul(u)
    }
}

/// The validated task geometry (encoder frame, radians).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskGeometry {
    /// Where reaching targets are drawn (the paper's reaching box).
    pub reaching_box: HeadBox,
    /// Where reachable-space targets are drawn (reachable or not).
    pub reachable_space_box: HeadBox,
    /// Head configurations of the ballistic probe (the paper's Table 1).
    pub ballistic_probes: Vec<Vector3<f64>>,
    /// The a-priori motor synergies.
    pub synergies: Vec<Synergy>,
    /// Gaze search way-points (neck [yaw, pitch]) visited in turn while the
    /// object is not seen.
    pub search_points: Vec<Vector2<f64>>,
}

/// Arm postures per joint of the workspace sample (13^4 = 28561 postures, a
/// few ms; from 13 to 17 per joint james's centre moves by 0.4 deg, a
/// hundredth of the box).
pub const WORKSPACE_GRID: usize = 13;

/// Half-widths of james's reaching box ([vergence, yaw, pitch], deg).
pub const REACHING_HALF_WIDTH_DEG: [f64; 3] = [2.0, 20.0, 20.0];

/// Half-widths of james's reachable-space box ([vergence, yaw, pitch], deg).
pub const REACHABLE_SPACE_HALF_WIDTH_DEG: [f64; 3] = [5.0, 40.0, 30.0];

/// Candidate ballistic probes in box-normalised coordinates: the corners of
/// the inner half-box first (spread over the box like Table 1), then its
/// centre and face centres, then the corners of the inner quarter-box.
pub const PROBE_PATTERN: [[f64; 3]; 21] = [
    [0.25, 0.25, 0.25],
    [0.75, 0.25, 0.25],
    [0.25, 0.75, 0.25],
    [0.75, 0.75, 0.25],
    [0.25, 0.25, 0.75],
    [0.75, 0.25, 0.75],
    [0.25, 0.75, 0.75],
    [0.75, 0.75, 0.75],
    [0.5, 0.5, 0.5],
    [0.5, 0.25, 0.5],
    [0.5, 0.75, 0.5],
    [0.5, 0.5, 0.25],
    [0.5, 0.5, 0.75],
    [0.375, 0.375, 0.375],
    [0.625, 0.375, 0.375],
    [0.375, 0.625, 0.375],
    [0.625, 0.625, 0.375],
    [0.375, 0.375, 0.625],
    [0.625, 0.375, 0.625],
    [0.375, 0.625, 0.625],
    [0.625, 0.625, 0.625],
];

/// Number of derived ballistic probes (as many as Table 1 has).
pub const PROBE_COUNT: usize = 8;

/// A probe point is reachable when the marker gets this close (m): the
/// experiments' target tolerance.
const PROBE_TOLERANCE_M: f64 = REACH_TOLERANCE_M;

// ---- raw `[task]` table (degrees) ----

/// The `[task]` table of a body file; every field optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTask {
    reaching_box_min_deg: Option<[f64; 3]>,
    reaching_box_max_deg: Option<[f64; 3]>,
    reachable_space_box_min_deg: Option<[f64; 3]>,
    reachable_space_box_max_deg: Option<[f64; 3]>,
    ballistic_probes_deg: Option<Vec<[f64; 3]>>,
    synergies: Option<Vec<RawSynergy>>,
    search_points_deg: Option<Vec<[f64; 2]>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSynergy {
    head_deg: [f64; 3],
    arm_deg: [f64; 4],
}

fn invalid(field: String, requirement: String, value: String) -> BodyFileError {
    BodyFileError::Invalid {
        field,
        requirement,
        value,
    }
}

/// Degrees -> radians, checking each value is finite and inside the
/// encoder range of its joint.
fn in_ranges<const N: usize>(
    field: &str,
    v: &[f64; N],
    ranges: &[crate::range::Range; N],
    names: &[&str; N],
) -> Result<[f64; N], BodyFileError> {
    let mut out = [0.0; N];
    for i in 0..N {
        let r = ranges[i];
        let (lo, hi) = (r.min().to_degrees(), r.max().to_degrees());
        // 1e-9 deg: the degree -> radian -> degree round trip of a bound
        if !(v[i].is_finite() && v[i] >= lo - 1e-9 && v[i] <= hi + 1e-9) {
            return Err(invalid(
                format!("{field}[{i}]"),
                format!("inside the {} encoder range [{lo}, {hi}] deg", names[i]),
                format!("{} deg", v[i]),
            ));
        }
        out[i] = v[i].to_radians();
    }
    Ok(out)
}

const HEAD_NAMES: [&str; 3] = ["head vergence", "head yaw", "head pitch"];

fn head_box(
    body: &BodyDescription,
    field: &str,
    min: &[f64; 3],
    max: &[f64; 3],
) -> Result<HeadBox, BodyFileError> {
    let ranges = body.head_limits.clone().map(|l| l.range);
    let lo = in_ranges(&format!("task.{field}_min_deg"), min, &ranges, &HEAD_NAMES)?;
    let hi = in_ranges(&format!("task.{field}_max_deg"), max, &ranges, &HEAD_NAMES)?;
    for i in 0..3 {
        if lo[i] >= hi[i] {
            return Err(invalid(
                format!("task.{field}_min_deg[{i}]"),
                format!("< task.{field}_max_deg[{i}]"),
                format!("min {} >= max {}", min[i], max[i]),
            ));
        }
    }
    Ok(HeadBox {
        min: Vector3::from(lo),
        max: Vector3::from(hi),
    })
}

fn non_empty<T>(field: &str, v: &[T]) -> Result<(), BodyFileError> {
    if v.is_empty() {
        Err(invalid(
            format!("task.{field}"),
            "at least one entry".into(),
            "an empty list".into(),
        ))
    } else {
        Ok(())
    }
}

impl TaskGeometry {
    /// An empty placeholder (zero boxes, no lists) while a body is built.
    pub(crate) fn placeholder() -> Self {
        let z = HeadBox {
            min: Vector3::zeros(),
            max: Vector3::zeros(),
        };
        Self {
            reaching_box: z,
            reachable_space_box: z,
            ballistic_probes: Vec::new(),
            synergies: Vec::new(),
            search_points: Vec::new(),
        }
    }

    /// Validate the `[task]` table of `body`'s file and derive what it
    /// leaves out (see the module documentation).
    pub(crate) fn resolve(
        raw: Option<RawTask>,
        body: &BodyDescription,
    ) -> Result<Self, BodyFileError> {
        let raw = raw.unwrap_or_default();
        let pair = |name: &str, a: Option<[f64; 3]>, b: Option<[f64; 3]>| match (a, b) {
            (Some(a), Some(b)) => Ok(Some((a, b))),
            (None, None) => Ok(None),
            _ => Err(invalid(
                format!("task.{name}_min_deg/max_deg"),
                "both given or both left out".into(),
                "only one of them".into(),
            )),
        };
        let reaching_box = match pair(
            "reaching_box",
            raw.reaching_box_min_deg,
            raw.reaching_box_max_deg,
        )? {
            Some((a, b)) => head_box(body, "reaching_box", &a, &b)?,
            None => centred_box(body, &REACHING_HALF_WIDTH_DEG),
        };
        let reachable_space_box = match pair(
            "reachable_space_box",
            raw.reachable_space_box_min_deg,
            raw.reachable_space_box_max_deg,
        )? {
            Some((a, b)) => head_box(body, "reachable_space_box", &a, &b)?,
            None => centred_box(body, &REACHABLE_SPACE_HALF_WIDTH_DEG),
        };
        let head_ranges = body.head_limits.clone().map(|l| l.range);
        let ballistic_probes = match raw.ballistic_probes_deg {
            Some(v) => {
                non_empty("ballistic_probes_deg", &v)?;
                v.iter()
                    .enumerate()
                    .map(|(i, p)| {
                        in_ranges(
                            &format!("task.ballistic_probes_deg[{i}]"),
                            p,
                            &head_ranges,
                            &HEAD_NAMES,
                        )
                        .map(Vector3::from)
                    })
                    .collect::<Result<_, _>>()?
            }
            None => derive_probes(body, &reaching_box),
        };
        let synergies = match raw.synergies {
            Some(v) => {
                non_empty("synergies", &v)?;
                let arm_ranges = body.arm_limits.clone().map(|l| l.range);
                let arm_names = body.arm_limits.each_ref().map(|l| l.name.as_str());
                v.iter()
                    .enumerate()
                    .map(|(i, s)| {
                        Ok(Synergy {
                            q_head: Vector3::from(in_ranges(
                                &format!("task.synergies[{i}].head_deg"),
                                &s.head_deg,
                                &head_ranges,
                                &HEAD_NAMES,
                            )?),
                            q_arm: Vector4::from(in_ranges(
                                &format!("task.synergies[{i}].arm_deg"),
                                &s.arm_deg,
                                &arm_ranges,
                                &arm_names,
                            )?),
                        })
                    })
                    .collect::<Result<_, BodyFileError>>()?
            }
            None => derive_synergies(body, &reaching_box),
        };
        let search_points = match raw.search_points_deg {
            Some(v) => {
                non_empty("search_points_deg", &v)?;
                let neck = [head_ranges[1], head_ranges[2]];
                v.iter()
                    .enumerate()
                    .map(|(i, p)| {
                        in_ranges(
                            &format!("task.search_points_deg[{i}]"),
                            p,
                            &neck,
                            &["head yaw", "head pitch"],
                        )
                        .map(Vector2::from)
                    })
                    .collect::<Result<_, _>>()?
            }
            None => derive_search(&reachable_space_box),
        };
        Ok(Self {
            reaching_box,
            reachable_space_box,
            ballistic_probes,
            synergies,
            search_points,
        })
    }

    /// Derive the whole task from the body alone (what a body file without
    /// `[task]` gets).
    pub fn derive(body: &BodyDescription) -> Self {
        let reaching_box = centred_box(body, &REACHING_HALF_WIDTH_DEG);
        let reachable_space_box = centred_box(body, &REACHABLE_SPACE_HALF_WIDTH_DEG);
        Self {
            ballistic_probes: derive_probes(body, &reaching_box),
            synergies: derive_synergies(body, &reaching_box),
            search_points: derive_search(&reachable_space_box),
            reaching_box,
            reachable_space_box,
        }
    }
}

/// The arm's workspace centre as the head sees it: the mean head
/// configuration (encoder frame) that fixates the hand, over a grid of arm
/// postures ([`WORKSPACE_GRID`] per joint over the mechanical ranges),
/// counting the postures whose hand the head can fixate inside its ranges;
/// None if no posture qualifies.
pub fn workspace_centre(body: &BodyDescription) -> Option<Vector3<f64>> {
    let arm = body.arm_physical_ranges();
    let head = body.head_limits.clone().map(|l| l.range);
    let n = WORKSPACE_GRID;
    let at = |k: usize, i: usize| arm[k].min() + arm[k].span() * i as f64 / (n - 1) as f64;
    let (mut sum, mut count) = (Vector3::zeros(), 0usize);
    for i in 0..n.pow(4) {
        let q = Vector4::new(
            at(0, i / (n * n * n)),
            at(1, (i / (n * n)) % n),
            at(2, (i / n) % n),
            at(3, i % n),
        );
        let p = body.marker_position(&q);
        let Ok(h) = body.head.fixate(&p) else {
            continue;
        };
        let e = body.encode_head(&h);
        if (0..3).all(|k| head[k].contains(e[k])) {
            sum += e;
            count += 1;
        }
    }
    if count == 0 {
        return None;
    }
    Some(sum / count as f64)
}

/// The box of half-widths `half_deg` centred on [`workspace_centre`] (the
/// head ranges' centre if there is none), shifted inside the head ranges;
/// on an axis where the range is narrower than the box, the box is the range.
fn centred_box(body: &BodyDescription, half_deg: &[f64; 3]) -> HeadBox {
    let head = body.head_limits.clone().map(|l| l.range);
    let c = workspace_centre(body).unwrap_or_else(|| Vector3::from_fn(|k, _| head[k].mid()));
    let half: Vector3<f64> =
        Vector3::from_fn(|k, _| half_deg[k].to_radians().min(head[k].span() / 2.0));
    // min + span/2 can exceed max - span/2 by an ulp: then the box is the range
    let centre = Vector3::from_fn(|k, _| {
        let (lo, hi) = (head[k].min() + half[k], head[k].max() - half[k]);
        if lo < hi {
            c[k].clamp(lo, hi)
        } else {
            head[k].mid()
        }
    });
    HeadBox {
        min: centre - half,
        max: centre + half,
    }
}

/// The first [`PROBE_COUNT`] points of [`PROBE_PATTERN`] the arm can reach
/// (ground truth); the box centre if none is.
fn derive_probes(body: &BodyDescription, b: &HeadBox) -> Vec<Vector3<f64>> {
    let reacher = Reacher::new(
        body,
        ReachOptions {
            tolerance: PROBE_TOLERANCE_M,
            ..ReachOptions::default()
        },
    );
    let probes: Vec<_> = PROBE_PATTERN
        .iter()
        .map(|u| b.at(&Vector3::from(*u)))
        .filter(|q| reacher.reach_head(q).reachable)
        .take(PROBE_COUNT)
        .collect();
    if probes.is_empty() {
        vec![b.centre()]
    } else {
        probes
    }
}

/// Ground-truth postures for the four (yaw, pitch) quadrant centres of the
/// reaching box at its centre vergence, rounded to whole encoder degrees;
/// order (low yaw, low pitch), (high, low), (low, high), (high, high).
pub fn derive_synergies(body: &BodyDescription, b: &HeadBox) -> Vec<Synergy> {
    let reacher = Reacher::new(body, ReachOptions::default());
    let arm = body.arm_limits.clone().map(|l| l.range);
    [[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]]
        .iter()
        .map(|&[uy, up]| {
            let q_head = b.at(&Vector3::new(0.5, uy, up));
            let r = reacher.reach_head(&q_head);
            let q_arm =
                Vector4::from_fn(|i, _| arm[i].clamp(r.q_arm[i].to_degrees().round().to_radians()));
            Synergy { q_head, q_arm }
        })
        .collect()
}

/// A centre-first snake over a 3 x 3 (yaw, pitch) grid of the box.
fn derive_search(b: &HeadBox) -> Vec<Vector2<f64>> {
    let (y, p) = ([0.15, 0.5, 0.85], [1.0 / 6.0, 0.5, 5.0 / 6.0]);
    [
        (1, 1),
        (0, 0),
        (1, 0),
        (2, 0),
        (2, 1),
        (2, 2),
        (1, 2),
        (0, 2),
        (0, 1),
    ]
    .iter()
    .map(|&(i, j)| {
        let q = b.at(&Vector3::new(0.5, y[i], p[j]));
        Vector2::new(q[1], q[2])
    })
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Body, SimHumanoid, JAMES_TOML};

    const LEFT_TOML: &str = include_str!("../../../bodies/james-left.toml");

    fn without_task(text: &str) -> BodyDescription {
        let cut = text.find("\n[task]").unwrap_or(text.len());
        let text: String = text[..cut]
            .lines()
            .filter(|l| !l.starts_with("[[task."))
            .collect::<Vec<_>>()
            .join("\n");
        BodyDescription::from_toml(&text).expect("valid without [task]")
    }

    /// Yaw negated: the mirror image of a head configuration for a body
    /// whose encoder yaw is -psi.
    fn mirror(q: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(q[0], -q[1], q[2])
    }

    #[test]
    fn derived_synergies_for_the_paper_box_are_james_s() {
        // how james's four were chosen: this derivation reproduces them
        let james = BodyDescription::james();
        let derived = derive_synergies(&james, &james.task.reaching_box);
        assert_eq!(derived.len(), james.task.synergies.len());
        for (d, j) in derived.iter().zip(&james.task.synergies) {
            assert_eq!(d.q_arm, j.q_arm);
            // the box corners' degrees -> radians differ from the file's
            // keys by an ulp
            assert!((d.q_head - j.q_head).norm() < 1e-12);
        }
    }

    #[test]
    fn derived_task_of_james_is_mostly_reachable_and_near_the_paper_s() {
        let body = without_task(JAMES_TOML);
        let t = &body.task;
        let reacher = Reacher::new(&body, ReachOptions::default());
        let b = t.reaching_box;
        // the paper's box is 0.998 reachable; the derived one must serve
        // for reaching (measured 1.0)
        let f = reacher.box_fraction(&b.min, &b.max, [9, 21, 21]);
        assert!(f > 0.9, "derived reaching box {f}");
        // the workspace centre is near where the paper put its box (measured
        // [-2.6, 47.5, -9.8] deg against [0, 40, 0])
        let c = b.centre().map(f64::to_degrees);
        assert!(
            (c - Vector3::new(0.0, 40.0, 0.0)).abs() < Vector3::new(3.0, 10.0, 12.0),
            "{c}"
        );
        assert_eq!(t.ballistic_probes.len(), PROBE_COUNT);
        assert_eq!(t.synergies.len(), 4);
        let probe = Reacher::new(
            &body,
            ReachOptions {
                tolerance: PROBE_TOLERANCE_M,
                ..ReachOptions::default()
            },
        );
        assert!(t
            .ballistic_probes
            .iter()
            .all(|q| probe.reach_head(q).reachable));
    }

    #[test]
    fn the_left_arm_body_is_james_mirrored() {
        let left = BodyDescription::from_toml(LEFT_TOML).expect("james-left is valid");
        let james = BodyDescription::james();
        // hand positions mirror exactly (y -> -y) at equal encoders
        for q in james.task.synergies.iter().map(|s| s.q_arm) {
            let (r, l) = (
                james.marker_position(&james.decode_arm(&q)),
                left.marker_position(&left.decode_arm(&q)),
            );
            assert!(
                (r - Vector3::new(l.x, -l.y, l.z)).norm() < 1e-5,
                "{r} vs {l}"
            );
        }
        // james's task mirrored is as reachable for the left arm as for
        // james (IK seeds are not mirrored: a few grid points may differ)
        let (rj, rl) = (
            Reacher::new(&james, ReachOptions::default()),
            Reacher::new(&left, ReachOptions::default()),
        );
        let b = james.task.reaching_box;
        let (lo, hi) = (mirror(&b.max), mirror(&b.min));
        let (lo, hi) = (lo.inf(&hi), lo.sup(&hi));
        let fj = rj.box_fraction(&b.min, &b.max, [9, 21, 21]);
        let fl = rl.box_fraction(&lo, &hi, [9, 21, 21]);
        assert!((fj - fl).abs() < 0.01, "james {fj}, left {fl}");
        for q in &james.task.ballistic_probes {
            assert!(rl.reach_head(&mirror(q)).reachable, "{q}");
        }
        // and its derived task is the mirror of james's derived task
        let dj = without_task(JAMES_TOML).task;
        let dl = &left.task;
        let near = |a: &Vector3<f64>, b: &Vector3<f64>| (a - b).norm() < 1e-9;
        assert!(near(
            &dl.reaching_box.min,
            &mirror(&dj.reaching_box.max).inf(&mirror(&dj.reaching_box.min))
        ));
        assert!(near(
            &dl.reaching_box.max,
            &mirror(&dj.reaching_box.min).sup(&mirror(&dj.reaching_box.max))
        ));
        for s in &dj.synergies {
            assert!(
                dl.synergies
                    .iter()
                    .any(|l| near(&l.q_head, &mirror(&s.q_head)) && l.q_arm == s.q_arm),
                "synergy {s:?} has no mirror"
            );
        }
    }

    /// The gaze signs oppose the image motion a head displacement causes
    /// where eq. 1's diagonal holds, the head facing forward (psi = theta =
    /// 0, at the reaching box's vergence): with a point fixated, moving head
    /// joint i by +1 deg (encoder) shifts x_i so that eq. 1's command
    /// `sign_i k x_i` turns joint i back.
    fn gaze_signs_oppose_the_image_motion(body: BodyDescription) {
        let sign = body.gaze_sign();
        let pp = body.cameras.map(|c| Vector2::new(c.cx, c.cy));
        let v = body.decode_head(&body.task.reaching_box.centre()).vergence;
        let h = crate::HeadAngles {
            vergence: v,
            yaw: 0.0,
            pitch: 0.0,
        };
        let q = body.encode_head(&h);
        let p = body.head.fixation_point(&h).expect("fixates");
        for i in 0..3 {
            let mut dq = Vector3::zeros();
            dq[i] = 1f64.to_radians();
            let frames = body
                .head
                .frames(&body.decode_head(&(q + dq)))
                .expect("fixates");
            let x = crate::vision::perceive(&body.cameras, &frames, &pp, &p, false)
                .visual_state()
                .expect("in front of the cameras");
            assert!(
                sign[i] * x[i] < 0.0,
                "{}: joint {i}, x {x}, sign {sign}",
                body.name
            );
        }
        assert_eq!(sign, SimHumanoid::new(body, 0).info().gaze_sign);
    }

    #[test]
    fn gaze_signs_follow_the_head_encoder_signs() {
        gaze_signs_oppose_the_image_motion(BodyDescription::james());
        let flipped = JAMES_TOML
            .replacen("head_sign = [1, -1, 1]", "head_sign = [1, 1, 1]", 1)
            .replacen(
                "min_deg = -55.0\nmax_deg = 90.0",
                "min_deg = -90.0\nmax_deg = 55.0",
                1,
            );
        let flipped = without_task(&flipped);
        assert_eq!(flipped.gaze_sign(), Vector3::new(1.0, -1.0, -1.0));
        gaze_signs_oppose_the_image_motion(flipped);
        gaze_signs_oppose_the_image_motion(BodyDescription::from_toml(LEFT_TOML).expect("valid"));
    }
}
