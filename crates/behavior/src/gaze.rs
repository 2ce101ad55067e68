//! Gaze controller (paper section 5.1): the proportional law of eq. 1 on the
//! stereo visual state x of eq. 2, the fixation test, and the search pattern
//! of neck movements used while the object is not seen.
//!
//! Eq. 1's constant diagonal G assumes that each head joint moves one
//! component of x. That holds with the head facing forward but not at the
//! edge of the neck's range: the neck pitches about the root's lateral axis
//! and yaws inside it, so at yaw 90 deg (encoder; the end of the yaw range)
//! the pitch axis is parallel to the optical axis. There pitch rolls the
//! image about its centre and, through the eyes' offset from the pitch axis,
//! shifts a near object sideways, instead of moving it vertically. With the
//! diagonal law the pitch then chases the vertical error in whichever
//! direction the roll makes it grow, into its range limit, while the yaw
//! sits saturated at its own: half the targets at yaw >= 80 deg were never
//! fixated. [`GazeLaw::Broyden`] (an option; eq. 1 stays the default) keeps eq. 1's gain as the
//! initial estimate of the image Jacobian `J = dx/dq_head`, updates it from
//! the motion the object makes in the image as the head moves (Broyden's
//! rank-one update, the uncalibrated visual servoing of Hosoda & Asada 1994
//! and Jagersand 1997; the scheme the paper's initialization map uses for the
//! arm), and commands `qdot_head = J^+ (-B x)` (damped least squares, B the
//! per-axis bandwidths), leaving out a joint held at its range limit so that
//! the others finish the fixation. With `J = J0` this is eq. 1 exactly.
//!
//! [`GazeLaw::Learned`] gives that estimate a memory, the way the
//! initialization map remembers the arm's Jacobian (section 5.3): every
//! Broyden step also trains a map `J(q_head)` (a learner q_head -> vec(J),
//! `maps.gaze`) at the step's mid-point, and the estimate is no longer
//! reset to `J0` for a new object: each fixation starts from the map's
//! answer at the head's configuration where the map has one, and from the
//! previous fixation's final estimate elsewhere (eq. 1's `J0` for a
//! newborn). Within a fixation the commands follow the running estimate,
//! which a changed camera corrects within a few frames, while the map
//! catches up over a few fixations.

use autoreach_robot::{BodyInfo, StereoPoint};
use nalgebra::{Matrix3, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::{GazeConfig, GazeLaw, MapConfig};
use crate::error::Result;
use crate::map::Map;
use crate::trial::MapStats;

/// A head joint this close to its range limit (rad, 0.5 deg) counts as at it.
const LIMIT_MARGIN: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// What the eyes report about the object being gazed at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Sight {
    /// Both images see it: the visual state x = [uL - uR, (uL + uR)/2,
    /// (vL + vR)/2] (eq. 2, px).
    Stereo(Vector3<f64>),
    /// Only one image sees it, at (u, v) px: enough to turn the neck.
    Mono(Vector2<f64>),
    /// Neither image sees it.
    Lost,
}

impl Sight {
    /// From one frame's detections of the object.
    pub fn of(p: &StereoPoint) -> Self {
        match (p.visual_state(), p.left, p.right) {
            (Some(x), _, _) => Sight::Stereo(x),
            (None, Some(l), None) => Sight::Mono(l),
            (None, None, Some(r)) => Sight::Mono(r),
            _ => Sight::Lost,
        }
    }
}

/// The proportional gaze law `qdot_head = -G x` (eq. 1) with diagonal G,
/// `G_ii = -sign_i * bandwidth_i / focal_px` (the signs that reduce x for the
/// body's encoders), and the search pattern.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GazeController {
    /// `-diag(G)`: rad/s of [vergence, yaw, pitch] per px of [x0, x1, x2].
    gain: Vector3<f64>,
    tol: f64,
    frames: u32,
    search: Vec<Vector2<f64>>,
    search_speed: f64,
    search_vergence: f64,
    /// Index of the next search way-point.
    next_point: usize,
    /// Consecutive frames under the tolerance.
    under_tol: u32,
    /// The law.
    law: GazeLaw,
    /// `J0 = dx/dq_head` implied by eq. 1's gain (px/rad, diagonal).
    j0: Matrix3<f64>,
    /// The current estimate of `dx/dq_head` (Broyden law), reset to `J0`
    /// for every new object.
    jacobian: Matrix3<f64>,
    /// Head motion (rad) a Broyden step needs (well above the pixel noise).
    min_dq: f64,
    /// Damping of the pseudo-inverse (px).
    damping_px: f64,
    /// Head joint ranges [vergence, yaw, pitch] (encoder rad, lo, hi).
    ranges: [(f64, f64); 3],
    /// The frame the next Broyden step starts from: head encoders and x.
    anchor: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Learned law: `J(q_head)`, row-major, px/rad.
    map: Option<Map<3, 9>>,
    /// Learned law: the next stereo frame starts a new object's fixation
    /// (the estimate is taken from the map there).
    fresh: bool,
    /// Progress of the current fixation (Broyden and learned laws): the
    /// smallest |x| so far (px) and the frames seen since it last fell by
    /// a tenth.
    #[serde(default)]
    progress: Option<(f64, u32)>,
    /// A neck joint backing off its range limit after a stall, the encoder
    /// angle (rad) at which it stops and the frames it has taken so far
    /// ([`Self::observe`]).
    #[serde(default)]
    escape: Option<(usize, f64, u32)>,
}

/// Frames without progress, with a neck joint at a range limit, before
/// that joint backs off (about 0.5 s at 15 fps).
const STALL_FRAMES: u32 = 8;

/// How far a stalled neck joint backs off its limit (rad). Near neck yaw
/// 90 deg the pitch barely moves the line of sight (the axes line up):
/// the law centres the target horizontally with the yaw pressed against
/// its limit and is left with a few pixels of vertical error that the
/// pitch cannot remove. Backing off lets the law approach the fixation
/// again from inside the range, and the motion gives the estimate the yaw
/// column it cannot learn while the joint is held. Measured on
/// `reachable-space` with the learned law (seeds 1-10, fixation rate over
/// the box): 2 deg 0.977, 4 deg 0.983, 8 deg 0.990, 10 deg 0.993, 12 deg
/// 0.992, 16 deg 0.991; none 0.974.
const BACKOFF: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// Frames a back-off may take before the law takes the joint back (a head
/// that does not follow its commands); 10 deg at [`BACKOFF_SPEED`] takes
/// 0.33 s, about 5 frames.
const BACKOFF_FRAMES: u32 = 15;

/// Speed of the back-off (rad/s).
const BACKOFF_SPEED: f64 = 30.0 * std::f64::consts::PI / 180.0;

impl GazeController {
    /// From the configuration (degrees converted to radians) for `body`:
    /// its head ranges, and its gaze signs and search pattern where the
    /// configuration leaves them out.
    pub fn for_body(c: &GazeConfig, body: &BodyInfo) -> Self {
        Self::with_ranges(
            c,
            body,
            std::array::from_fn(|i| (body.head_ranges[i].min(), body.head_ranges[i].max())),
        )
    }

    /// As [`Self::for_body`], for a head with unbounded joints.
    pub fn new(c: &GazeConfig, body: &BodyInfo) -> Self {
        Self::with_ranges(c, body, [(f64::NEG_INFINITY, f64::INFINITY); 3])
    }

    /// As [`Self::for_body`], for a head with joint `ranges` [vergence, yaw,
    /// pitch] (encoder rad, (min, max)).
    pub fn with_ranges(c: &GazeConfig, body: &BodyInfo, ranges: [(f64, f64); 3]) -> Self {
        let sign = c.sign.map(Vector3::from).unwrap_or(body.gaze_sign);
        let search = match &c.search_points_deg {
            Some(v) => v
                .iter()
                .map(|p| Vector2::new(p[0].to_radians(), p[1].to_radians()))
                .collect(),
            None => body.search_points.clone(),
        };
        let j0 = Matrix3::from_diagonal(&Vector3::from_fn(|i, _| -sign[i] * c.focal_px));
        Self {
            law: c.law,
            j0,
            jacobian: j0,
            min_dq: c.broyden_min_dq_deg.to_radians(),
            damping_px: c.broyden_damping_px,
            ranges,
            anchor: None,
            map: None,
            fresh: true,
            progress: None,
            escape: None,
            gain: Vector3::from_fn(|i, _| sign[i] * c.bandwidth[i] / c.focal_px),
            tol: c.fixation_tol_px,
            frames: c.fixation_frames,
            search,
            search_speed: c.search_speed_deg_s.to_radians(),
            search_vergence: c.search_vergence_deg.to_radians(),
            next_point: 0,
            under_tol: 0,
        }
    }

    /// Under [`GazeLaw::Learned`], the map of the image Jacobian that `c`
    /// describes (3 -> 9); under the other laws `self` unchanged. Without
    /// it the learned law is the Broyden law with its estimate carried
    /// from one fixation to the next.
    pub fn with_learned_map(mut self, c: &MapConfig) -> Result<Self> {
        if self.law == GazeLaw::Learned {
            self.map = Some(Map::new(c, "gaze")?);
        }
        Ok(self)
    }

    /// The learned Jacobian map, `None` without one.
    pub fn learned_map(&self) -> Option<&Map<3, 9>> {
        self.map.as_ref()
    }

    /// Samples and receptive fields of the learned Jacobian map, `None`
    /// without one.
    pub fn map_stats(&self) -> Option<MapStats> {
        self.map.as_ref().map(Map::stats)
    }

    /// The learned map's Jacobian at `q_head` (px/rad), `None` without a
    /// map or where it is null.
    pub fn learned_jacobian(&self, q_head: &Vector3<f64>) -> Option<Matrix3<f64>> {
        self.map
            .as_ref()?
            .predict(q_head)
            .filter(|y| y.iter().all(|v| v.is_finite()))
            .map(|y| Matrix3::from_row_slice(y.as_slice()))
    }

    /// Eq. 1: head velocity that reduces the visual state x (px -> rad/s).
    pub fn velocity(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.gain.component_mul(x)
    }

    /// Head velocity for a sight: eq. 1 in stereo; with one image, the
    /// neck turns towards the point and vergence holds; `None` when lost.
    pub fn velocity_for(&self, sight: &Sight) -> Option<Vector3<f64>> {
        match sight {
            Sight::Stereo(x) => Some(self.velocity(x)),
            Sight::Mono(uv) => Some(self.velocity(&Vector3::new(0.0, uv.x, uv.y))),
            Sight::Lost => None,
        }
    }

    /// The current estimate of the image Jacobian `dx/dq_head` (px/rad).
    pub fn jacobian(&self) -> &Matrix3<f64> {
        &self.jacobian
    }

    /// Feeds the Broyden estimate one new frame of the (still) object seen
    /// with the head at `q_head` (as it was when the frame was exposed):
    /// `J <- J + (dx - J dq) dq^T / |dq|^2` over the head motion since the
    /// anchor frame, once it exceeds `broyden_min_dq_deg`. The learned law
    /// starts a new object from the map's estimate at `q_head` and trains
    /// the map with each step's J at the step's mid-point. No-op under the
    /// diagonal law.
    pub fn observe(&mut self, sight: &Sight, q_head: &Vector3<f64>) {
        if self.law == GazeLaw::Diagonal {
            return;
        }
        let Sight::Stereo(x) = sight else {
            self.anchor = None;
            return;
        };
        self.watch_progress(x.norm(), q_head);
        let Some((qa, xa)) = self.anchor else {
            if self.fresh {
                if let Some(j) = self.learned_jacobian(q_head) {
                    self.jacobian = j;
                }
                self.fresh = false;
            }
            self.anchor = Some((*q_head, *x));
            return;
        };
        let dq = q_head - qa;
        let n2 = dq.norm_squared();
        if n2.sqrt() < self.min_dq {
            return;
        }
        let dx = x - xa;
        let step = (dx - self.jacobian * dq) * dq.transpose() / n2;
        if step.iter().all(|v| v.is_finite()) {
            self.jacobian += step;
            if let Some(map) = &mut self.map {
                let y = SVector::<f64, 9>::from_fn(|i, _| self.jacobian[(i / 3, i % 3)]);
                // a learner error (it refuses nothing finite) skips the sample
                let _ = map.update(&((qa + q_head) * 0.5), &y);
            }
        }
        self.anchor = Some((*q_head, *x));
    }

    /// Whether the fixation state is unusable (decoded from an edited
    /// file): a back-off of a joint that is not a neck joint, or a
    /// non-finite angle or error.
    pub fn is_malformed(&self) -> bool {
        let escape_bad = self
            .escape
            .is_some_and(|(k, goal, _)| !(1..3).contains(&k) || !goal.is_finite());
        let progress_bad = self.progress.is_some_and(|(best, _)| best.is_nan());
        escape_bad || progress_bad
    }

    /// Tracks the fixation's progress at a new frame (|x| = `err`, head at
    /// `q_head`): ends a back-off that has reached its angle, and starts
    /// one when the error has not fallen by a tenth for [`STALL_FRAMES`]
    /// frames with a neck joint at a range limit.
    fn watch_progress(&mut self, err: f64, q_head: &Vector3<f64>) {
        if let Some((k, goal, frames)) = self.escape {
            let (lo, hi) = self.ranges[k];
            let there = match q_head[k] > 0.5 * (lo + hi) {
                true => q_head[k] <= goal,
                false => q_head[k] >= goal,
            };
            if !there && frames < BACKOFF_FRAMES {
                self.escape = Some((k, goal, frames + 1));
                return;
            }
            self.escape = None;
            self.progress = None;
        }
        let (best, stale) = match self.progress {
            Some((best, n)) if err >= 0.9 * best => (best, n + 1),
            _ => (err, 0),
        };
        self.progress = Some((best, stale));
        if stale < STALL_FRAMES || err < self.tol {
            return;
        }
        let at_limit = (1..3).find_map(|k| {
            let (lo, hi) = self.ranges[k];
            match self.limit_side(k, q_head) {
                1 => Some((k, hi - BACKOFF, 0)),
                -1 => Some((k, lo + BACKOFF, 0)),
                _ => None,
            }
        });
        if at_limit.is_some() {
            self.escape = at_limit;
            self.progress = None;
        }
    }

    /// Which range limit joint `k` is held at, within [`LIMIT_MARGIN`]: 1
    /// the upper, -1 the lower, 0 none.
    fn limit_side(&self, k: usize, q_head: &Vector3<f64>) -> i8 {
        let (lo, hi) = self.ranges[k];
        if q_head[k] >= hi - LIMIT_MARGIN {
            1
        } else if q_head[k] <= lo + LIMIT_MARGIN {
            -1
        } else {
            0
        }
    }

    /// Head velocity for a sight at head encoders `q_head` under the
    /// configured law; `None` when lost. Diagonal: [`Self::velocity_for`].
    /// Broyden: `J^+ (-B x)` by damped least squares over the joints not
    /// held at a range limit (with one image: yaw and pitch on (u, v)).
    pub fn command(&self, sight: &Sight, q_head: &Vector3<f64>) -> Option<Vector3<f64>> {
        if self.law == GazeLaw::Diagonal {
            return self.velocity_for(sight);
        }
        let (x, rows, mut free) = match sight {
            Sight::Stereo(x) => (*x, [true; 3], [true; 3]),
            Sight::Mono(uv) => (
                Vector3::new(0.0, uv.x, uv.y),
                [false, true, true],
                [false, true, true],
            ),
            Sight::Lost => return None,
        };
        // desired image velocity: eq. 1's per-axis bandwidth, -B x
        let b = Vector3::from_fn(|i, _| (self.gain[i] * self.j0[(i, i)]).abs());
        let xdot = -b.component_mul(&x);
        // a stalled joint backing off its limit leaves the image to the
        // others
        let backoff = self.escape.filter(|_| matches!(sight, Sight::Stereo(_)));
        if let Some((k, _, _)) = backoff {
            free[k] = false;
        }
        let mut v = Vector3::zeros();
        for _ in 0..3 {
            v = self.dls(&xdot, rows, free);
            // each joint's test reads only its own flag: freeze in place,
            // no allocation on the per-tick path
            let mut blocked = false;
            for k in 0..3 {
                if free[k] && f64::from(self.limit_side(k, q_head)) * v[k] > 0.0 {
                    free[k] = false;
                    blocked = true;
                }
            }
            if !blocked {
                break;
            }
        }
        if let Some((k, goal, _)) = backoff {
            v[k] = (goal - q_head[k]).signum() * BACKOFF_SPEED;
        }
        Some(v)
    }

    /// `J^T (J J^T + lambda^2 I)^-1 xdot` on the selected rows (image
    /// components) and free columns (joints); zero for the others.
    fn dls(&self, xdot: &Vector3<f64>, rows: [bool; 3], free: [bool; 3]) -> Vector3<f64> {
        let j = Matrix3::from_fn(|r, c| {
            if rows[r] && free[c] {
                self.jacobian[(r, c)]
            } else {
                0.0
            }
        });
        let e = Vector3::from_fn(|r, _| if rows[r] { xdot[r] } else { 0.0 });
        let a = j * j.transpose() + Matrix3::identity() * self.damping_px.powi(2);
        match a.try_inverse() {
            Some(inv) => j.transpose() * (inv * e),
            None => Vector3::zeros(),
        }
    }

    /// Feeds the fixation test one new frame; true once |x| has been under
    /// the tolerance on the configured number of consecutive frames.
    pub fn fixated(&mut self, sight: &Sight) -> bool {
        match sight {
            Sight::Stereo(x) if x.norm() < self.tol => self.under_tol += 1,
            _ => self.under_tol = 0,
        }
        self.under_tol >= self.frames
    }

    /// Forgets the fixation count and restarts the search pattern where it
    /// left off (a new object to look for). The Broyden law's estimate goes
    /// back to `J0`; the learned law's is kept, to be replaced by the map's
    /// where it has one.
    pub fn reset(&mut self) {
        self.under_tol = 0;
        if self.law != GazeLaw::Learned {
            self.jacobian = self.j0;
        }
        self.fresh = true;
        self.anchor = None;
        self.progress = None;
        self.escape = None;
    }

    /// Search pattern (section 5.1): head velocity that moves the neck
    /// towards the current way-point at the search speed, vergence back to
    /// its default; the way-point advances when reached.
    pub fn search_velocity(&mut self, q_head: &Vector3<f64>) -> Vector3<f64> {
        let target = self.search[self.next_point % self.search.len()];
        let d = Vector3::new(
            self.search_vergence - q_head[0],
            target.x - q_head[1],
            target.y - q_head[2],
        );
        let neck = Vector2::new(d.y, d.z);
        if neck.norm() < 0.02 {
            self.next_point = (self.next_point + 1) % self.search.len();
        }
        // proportional with a speed cap: smooth arrival at each way-point
        let v = d * 4.0;
        let n = v.norm();
        if n > self.search_speed {
            v * (self.search_speed / n)
        } else {
            v
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use autoreach_robot::{Body, Command, SimHumanoid};
    use nalgebra::{Matrix3, Vector4};

    fn james() -> BodyInfo {
        SimHumanoid::james(0).info()
    }

    #[test]
    fn gain_signs_follow_the_james_encoding() {
        let g = GazeController::new(&GazeConfig::default(), &james());
        // nearer target: positive disparity -> vergence up
        assert!(g.velocity(&Vector3::new(10.0, 0.0, 0.0))[0] > 0.0);
        // target right of centre -> encoder yaw up
        assert!(g.velocity(&Vector3::new(0.0, 10.0, 0.0))[1] > 0.0);
        // target below (v > 0) -> pitch down
        assert!(g.velocity(&Vector3::new(0.0, 0.0, 10.0))[2] < 0.0);
    }

    #[test]
    fn signs_are_the_body_s_unless_the_config_gives_them() {
        let x = Vector3::new(10.0, 10.0, 10.0);
        // a body whose yaw encoder runs the other way
        let mut flipped = james();
        flipped.gaze_sign[1] = -1.0;
        let v = GazeController::new(&GazeConfig::default(), &flipped).velocity(&x);
        assert!(v[0] > 0.0 && v[1] < 0.0 && v[2] < 0.0, "{v}");
        // an explicit sign wins over the body's
        let c = GazeConfig {
            sign: Some([-1.0, 1.0, 1.0]),
            ..GazeConfig::default()
        };
        let v = GazeController::new(&c, &flipped).velocity(&x);
        assert!(v[0] < 0.0 && v[1] > 0.0 && v[2] > 0.0, "{v}");
    }

    fn broyden() -> GazeController {
        let c = GazeConfig {
            law: GazeLaw::Broyden,
            ..GazeConfig::default()
        };
        let r = 90f64.to_radians();
        GazeController::with_ranges(&c, &james(), [(-r, r), (-r, r), (-r, r)])
    }

    #[test]
    fn broyden_law_is_eq1_until_it_sees_otherwise() {
        let g = broyden();
        let x = Vector3::new(6.0, -20.0, 12.0);
        let d = GazeController::new(&GazeConfig::default(), &james()).velocity(&x);
        let b = g
            .command(&Sight::Stereo(x), &Vector3::zeros())
            .expect("seen");
        // with J = J0 only the damping separates the two laws (<1%)
        assert!((b - d).norm() < 0.01 * d.norm(), "{b} vs {d}");
    }

    #[test]
    fn broyden_law_learns_a_rolled_pitch_and_drives_it_the_right_way() {
        // Near yaw 90 deg the pitch rolls the image: it moves an object
        // sideways (x1) more than vertically (x2), and vertically the wrong
        // way for eq. 1 when the roll dominates. The true Jacobian:
        let f = 257.34;
        let truth = Matrix3::new(f, 0.0, 0.0, 0.0, -f, -0.9 * f, 0.0, 0.0, -0.1 * f);
        let mut g = broyden();
        let q_star = Vector3::new(0.0, 0.3, 0.2);
        let mut q = Vector3::zeros();
        let x_of = |q: &Vector3<f64>| truth * (q - q_star);
        let diagonal = GazeController::new(&GazeConfig::default(), &james());
        // eq. 1's diagonal law drives the pitch away from the target here
        let mut qd = q;
        for _ in 0..150 {
            qd += diagonal.velocity(&x_of(&qd)) / 15.0;
        }
        assert!((qd - q_star).norm() > 1.0, "diagonal: q = {qd}");
        // the Broyden law, fed frames at 15 Hz, fixates
        for _ in 0..150 {
            let s = Sight::Stereo(x_of(&q));
            g.observe(&s, &q);
            q += g.command(&s, &q).expect("seen") / 15.0;
        }
        assert!(x_of(&q).norm() < 1.0, "x = {}", x_of(&q));
        assert!((q - q_star).norm() < 0.01, "q = {q}");
        // a new object: back to eq. 1's estimate
        g.reset();
        assert_eq!(*g.jacobian(), g.j0);
    }

    /// Fixates q* from q under the linear image model `x = truth (q -
    /// q*)`, frames at 15 Hz: the frames it took (`None`: not within 300)
    /// and the angle (deg) between the image motion of the first command
    /// and the direction to the image centre.
    fn fixate(
        g: &mut GazeController,
        truth: &Matrix3<f64>,
        q: &mut Vector3<f64>,
        q_star: &Vector3<f64>,
    ) -> (Option<usize>, f64) {
        g.reset();
        let mut first = None;
        for k in 0..300 {
            let x = truth * (*q - q_star);
            if x.norm() < 1.0 {
                return (Some(k), first.unwrap_or(0.0));
            }
            let s = Sight::Stereo(x);
            g.observe(&s, q);
            let v = g.command(&s, q).expect("seen");
            first.get_or_insert_with(|| (truth * v).angle(&-x).to_degrees());
            *q += v / 15.0;
        }
        (None, first.unwrap_or(0.0))
    }

    #[test]
    fn the_learned_law_remembers_a_rotated_camera_from_one_object_to_the_next() {
        // The camera rolled by 90 deg: eq. 1's G is orthogonal to the truth
        // in the image plane, so its commands move the target sideways. The
        // Broyden law relearns that in every fixation; the learned law once.
        let f = 257.34;
        let j0 = Matrix3::from_diagonal(&Vector3::new(f, -f, f));
        let roll = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0);
        let truth = roll * j0;
        let targets = [
            Vector3::new(0.05, 0.6, 0.1),
            Vector3::new(0.0, 0.9, -0.2),
            Vector3::new(0.08, 0.7, 0.25),
            Vector3::new(0.02, 1.0, 0.0),
        ];
        let c = |law| GazeConfig {
            law,
            ..GazeConfig::default()
        };
        let r = 90f64.to_radians();
        let ranges = [(-r, r), (-r, r), (-r, r)];
        let mut learned = GazeController::with_ranges(&c(GazeLaw::Learned), &james(), ranges)
            .with_learned_map(&crate::config::MapsConfig::default().gaze)
            .expect("valid map");
        let mut broyden = GazeController::with_ranges(&c(GazeLaw::Broyden), &james(), ranges);
        let (mut ql, mut qb) = (Vector3::new(0.0, 0.8, 0.0), Vector3::new(0.0, 0.8, 0.0));
        // two rounds over the targets: the second also starts from the map
        for (i, t) in targets.iter().chain(&targets).enumerate() {
            let (nl, al) = fixate(&mut learned, &truth, &mut ql, t);
            let (nb, ab) = fixate(&mut broyden, &truth, &mut qb, t);
            // both fixate (Broyden's rank-one steps learn within one)
            assert!(nl.is_some() && nb.is_some(), "object {i}: {nl:?} {nb:?}");
            // the Broyden law starts every object from eq. 1: its first
            // command moves the image at right angles to the centre
            assert!(ab > 60.0, "object {i}: broyden starts {ab} deg off");
            // from the second object on the learned law starts from the
            // map's rotated estimate: within 30 deg, and within 15 deg from
            // the second round on (the map, forgetting at 0.98, moves
            // towards each fixation's estimates over a few fixations;
            // measured: 23, 14, 13 deg, then 10, 5, 5, 4)
            if i > 0 {
                let bound = if i < targets.len() { 30.0 } else { 15.0 };
                assert!(al < bound, "object {i}: learned starts {al} deg off");
            }
        }
        // every Broyden step trained the map
        assert!(learned.map_stats().expect("a map").samples > 20);
    }

    #[test]
    fn a_joint_at_its_limit_leaves_the_fixation_to_the_others() {
        // yaw at its upper limit and x1 asking for more yaw: the yaw stays,
        // the pitch (which the estimate says also moves x1) takes over
        let mut g = broyden();
        let f = 257.34;
        g.jacobian = Matrix3::new(f, 0.0, 0.0, 0.0, -f, -0.5 * f, 0.0, 0.0, 0.1 * f);
        let at_limit = Vector3::new(0.0, 90f64.to_radians(), 0.0);
        let x = Vector3::new(0.0, 30.0, 0.0);
        let free = g
            .command(&Sight::Stereo(x), &Vector3::zeros())
            .expect("seen");
        assert!(free[1] > 0.0);
        let v = g.command(&Sight::Stereo(x), &at_limit).expect("seen");
        assert_eq!(v[1], 0.0);
        // pitch up reduces x1 (J[1][2] < 0)
        assert!(v[2] > 0.0 && (g.jacobian * v)[1] < 0.0, "{v}");
    }

    #[test]
    fn a_fixation_stalled_at_a_limit_backs_the_joint_off_and_then_resumes() {
        // the estimate says more yaw would centre the target, the yaw is at
        // its limit and the pitch cannot help: no progress, frame after frame
        let c = GazeConfig {
            law: GazeLaw::Broyden,
            ..GazeConfig::default()
        };
        let r = 90f64.to_radians();
        let mut g = GazeController::with_ranges(&c, &james(), [(-r, r), (-r, r), (-r, r)]);
        let f = 257.34;
        g.jacobian = Matrix3::new(f, 0.0, 0.0, 0.0, -f, 0.0, 0.0, 0.0, 0.0);
        let x = Sight::Stereo(Vector3::new(0.0, 3.0, 0.0));
        let at_limit = Vector3::new(0.0, r, 0.0);
        let inside = Vector3::new(0.0, r - 0.3, 0.0);
        // away from a limit a stall is left to the law
        let mut free = g.clone();
        for _ in 0..3 * STALL_FRAMES {
            free.observe(&x, &inside);
        }
        assert!(free.command(&x, &inside).expect("seen")[1] > 0.0);
        for _ in 0..STALL_FRAMES {
            g.observe(&x, &at_limit);
            assert_eq!(g.command(&x, &at_limit).expect("seen")[1], 0.0);
        }
        g.observe(&x, &at_limit);
        let v = g.command(&x, &at_limit).expect("seen");
        assert_eq!(v[1], -BACKOFF_SPEED, "{v}");
        // still backing off short of the angle, the law again beyond it
        let short = Vector3::new(0.0, r - 0.5 * BACKOFF, 0.0);
        g.observe(&x, &short);
        assert_eq!(g.command(&x, &short).expect("seen")[1], -BACKOFF_SPEED);
        let past = Vector3::new(0.0, r - 1.1 * BACKOFF, 0.0);
        g.observe(&x, &past);
        assert!(g.escape.is_none());
        assert_ne!(g.command(&x, &past).expect("seen")[1], -BACKOFF_SPEED);
        // a new object starts without a back-off
        g.escape = Some((1, r - BACKOFF, 0));
        g.reset();
        assert_eq!(g.command(&x, &at_limit).expect("seen")[1], 0.0);
    }

    #[test]
    fn the_learning_laws_fixate_next_to_neck_yaw_90() {
        // james's head (ideal world: no latency) starts where eq. 1's
        // estimate stalls for a target at neck yaw 84.8 deg: the yaw at its
        // 90 deg limit, the target centred horizontally, a few pixels off
        // vertically that the pitch cannot remove there
        let target = Vector3::new(0.6f64, 84.8, 16.7).map(f64::to_radians);
        let start = Vector3::new(0.8f64, 90.0, 6.0).map(f64::to_radians);
        let fixate = |law: GazeLaw| {
            let mut sim = SimHumanoid::james_ideal(0);
            assert!(sim.world_mut().expect("a world").place_target(&target));
            sim.set_head(&start);
            let c = GazeConfig {
                law,
                ..GazeConfig::default()
            };
            let info = sim.info();
            let mut g = GazeController::for_body(&c, &info)
                .with_learned_map(&crate::config::MapsConfig::default().gaze)
                .expect("valid map");
            let (mut last, mut sight) = (None, Sight::Lost);
            // the agent's gaze timeout, 8 s
            for _ in 0..(8.0 / info.control_dt) as usize {
                let obs = sim.sense();
                if let Some(frame) = obs.vision.filter(|f| Some(f.seq) != last) {
                    last = Some(frame.seq);
                    sight = Sight::of(&frame.target);
                    if g.fixated(&sight) {
                        return true;
                    }
                    g.observe(&sight, &obs.q_head);
                }
                let v = g.command(&sight, &obs.q_head).unwrap_or_default();
                sim.act(&Command {
                    qdot_arm: Vector4::zeros(),
                    qdot_head: v,
                })
                .expect("finite command");
            }
            false
        };
        // (without the back-off neither fixates within the timeout)
        assert!(fixate(GazeLaw::Broyden));
        assert!(fixate(GazeLaw::Learned));
    }

    #[test]
    fn fixation_needs_consecutive_frames() {
        let mut g = GazeController::new(&GazeConfig::default(), &james());
        let near = Sight::Stereo(Vector3::new(0.5, 0.5, 0.5));
        let far = Sight::Stereo(Vector3::new(5.0, 0.0, 0.0));
        assert!(!g.fixated(&near));
        assert!(!g.fixated(&far));
        assert!(!g.fixated(&near));
        assert!(g.fixated(&near));
    }

    #[test]
    fn a_sight_serialises_as_the_mirror_checkpoints_were_written_with() {
        // the agent's checkpoints stored sights through this enum
        #[derive(Serialize)]
        enum S {
            Stereo(Vector3<f64>),
            Mono(Vector2<f64>),
            Lost,
        }
        let cases = [
            (
                Sight::Stereo(Vector3::new(1.5, -2.0, 0.25)),
                S::Stereo(Vector3::new(1.5, -2.0, 0.25)),
            ),
            (
                Sight::Mono(Vector2::new(-3.0, 4.5)),
                S::Mono(Vector2::new(-3.0, 4.5)),
            ),
            (Sight::Lost, S::Lost),
        ];
        for (sight, mirror) in cases {
            let bytes = postcard::to_allocvec(&sight).expect("postcard");
            assert_eq!(bytes, postcard::to_allocvec(&mirror).expect("postcard"));
            let json = serde_json::to_string(&sight).expect("json");
            assert_eq!(json, serde_json::to_string(&mirror).expect("json"));
            assert_eq!(
                postcard::from_bytes::<Sight>(&bytes).expect("decodes"),
                sight
            );
        }
    }
}
