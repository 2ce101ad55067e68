//! `ToyBody`: a robot that is not the simulated humanoid, with kinematics
//! of its own (a telescopic 4-joint arm, a spherical head, two pinhole
//! eyes), to show that the runtime and the agent need nothing but `Body`.
//!
//! Frame: x forward, y left, z up (m). Head encoders [vergence, yaw,
//! pitch] (rad): yaw positive to the right, pitch positive up, vergence the
//! full angle between the optical axes. Arm [azimuth, elevation, wrist
//! roll, extension]: the hand sits at `S + L(q3) dir(q0, q1)` plus a 3 cm
//! wrist offset turned by q2 (the redundant joint).

use autoreach_robot::{
    Body, BodyError, BodyInfo, Command, Observation, Perturbation, PerturbationError, Range,
    StereoPoint, Synergy, TargetRegion, VisionFrame, World,
};
use nalgebra::{Vector2, Vector3, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const DT: f64 = 0.005;
const FRAME_TICKS: u64 = 13; // about 15 Hz
const BASELINE: f64 = 0.07;
const FOCAL: f64 = 250.0;
const HALF_W: f64 = 160.0;
const HALF_H: f64 = 120.0;
const SHOULDER: [f64; 3] = [0.0, -0.15, -0.2];
const WRIST: f64 = 0.03;

fn r(lo_deg: f64, hi_deg: f64) -> Range {
    Range::try_new(lo_deg.to_radians(), hi_deg.to_radians()).expect("range")
}

/// Unit direction of azimuth `az` (positive right) and elevation `el`.
fn dir(az: f64, el: f64) -> Vector3<f64> {
    Vector3::new(el.cos() * az.cos(), -el.cos() * az.sin(), el.sin())
}

/// The toy robot.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ToyBody {
    arm: Vector4<f64>,
    head: Vector3<f64>,
    target: Option<Vector3<f64>>,
    marker_shift: f64,
    tick: u64,
    latest: Option<VisionFrame>,
    rng: ChaCha8Rng,
    /// Whether it offers its `World` (placing targets, ground truth).
    pub with_world: bool,
    /// Without a world: the "experimenter" shows a new object this often (s).
    pub show_every_s: f64,
}

impl ToyBody {
    pub fn new(seed: u64, with_world: bool) -> Self {
        let mut b = Self {
            arm: Vector4::new(-0.2, 0.3, 0.0, 0.5),
            head: Vector3::new(14f64.to_radians(), 0.0, 0.0),
            target: None,
            marker_shift: 0.0,
            tick: 0,
            latest: None,
            rng: ChaCha8Rng::seed_from_u64(seed),
            with_world,
            show_every_s: 6.0,
        };
        b.capture();
        b
    }

    pub fn arm_ranges() -> [Range; 4] {
        [r(-60.0, 40.0), r(-20.0, 60.0), r(-90.0, 90.0), r(0.0, 70.0)]
    }

    pub fn head_ranges() -> [Range; 3] {
        [r(6.0, 30.0), r(-40.0, 60.0), r(-50.0, 30.0)]
    }

    /// The reaching box (encoder rad).
    pub fn reaching_box() -> (Vector3<f64>, Vector3<f64>) {
        let d = |v: [f64; 3]| Vector3::from_fn(|i, _| v[i].to_radians());
        (d([12.0, 10.0, -30.0]), d([16.0, 30.0, -10.0]))
    }

    /// The hand (marker) position at arm encoders `q`.
    pub fn hand_at(&self, q: &Vector4<f64>) -> Vector3<f64> {
        let d = dir(q[0], q[1]);
        let e1 = dir(q[0] + std::f64::consts::FRAC_PI_2, 0.0);
        let e2 = d.cross(&e1);
        let len = 0.18 + 0.25 * q[3];
        Vector3::from(SHOULDER)
            + len * d
            + (WRIST + self.marker_shift) * (q[2].cos() * e1 + q[2].sin() * e2)
    }

    /// The point fixated by head encoders `h`.
    pub fn fixation(h: &Vector3<f64>) -> Vector3<f64> {
        let dist = (BASELINE / 2.0) / (h[0] / 2.0).tan();
        dist * dir(h[1], h[2])
    }

    fn project(&self, p: &Vector3<f64>) -> StereoPoint {
        let f = Self::fixation(&self.head);
        let right = Vector3::new(-self.head[1].sin(), -self.head[1].cos(), 0.0);
        let eye = |s: f64| {
            let e = s * BASELINE / 2.0 * right;
            let z = (f - e).normalize();
            let x = (right - right.dot(&z) * z).normalize();
            let y = z.cross(&x);
            let v = p - e;
            let (cx, cy, cz) = (x.dot(&v), y.dot(&v), z.dot(&v));
            let uv = Vector2::new(FOCAL * cx / cz, FOCAL * cy / cz);
            (cz > 0.0 && uv.x.abs() < HALF_W && uv.y.abs() < HALF_H).then_some(uv)
        };
        StereoPoint {
            left: eye(-1.0),
            right: eye(1.0),
        }
    }

    fn noisy(&mut self, s: StereoPoint) -> StereoPoint {
        let mut n = |p: Option<Vector2<f64>>| {
            p.map(|p| {
                let a: f64 = self.rng.sample(StandardNormal);
                let b: f64 = self.rng.sample(StandardNormal);
                p + 0.5 * Vector2::new(a, b)
            })
        };
        StereoPoint {
            left: n(s.left),
            right: n(s.right),
        }
    }

    fn capture(&mut self) {
        let hand = self.project(&self.hand_at(&self.arm));
        let target = self.target.map(|t| self.project(&t)).unwrap_or_default();
        let (hand, target) = (self.noisy(hand), self.noisy(target));
        let seq = self.latest.map_or(0, |f| f.seq + 1);
        self.latest = Some(VisionFrame {
            time: self.time(),
            seq,
            hand,
            target,
        });
    }

    /// The a-priori knowledge the toy's makers give it: ground-truth
    /// postures for the quadrant centres of its reaching box, rounded to
    /// degrees (as a lab would measure four postures on its robot).
    pub fn synergies(&self) -> Vec<Synergy> {
        let (lo, hi) = Self::reaching_box();
        let mid = (lo + hi) / 2.0;
        [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)]
            .iter()
            .map(|&(a, b)| {
                let h = Vector3::new(
                    mid[0],
                    lo[1] + a * (hi[1] - lo[1]),
                    lo[2] + b * (hi[2] - lo[2]),
                );
                let (q, _) = self.solve(&Self::fixation(&h));
                Synergy {
                    q_head: h,
                    q_arm: q.map(|x| x.to_degrees().round().to_radians()),
                }
            })
            .collect()
    }

    /// Ground-truth inverse kinematics by damped least squares from a few
    /// starts; the posture and its residual (m).
    pub fn solve(&self, p: &Vector3<f64>) -> (Vector4<f64>, f64) {
        let ranges = Self::arm_ranges();
        let mut best = (Vector4::zeros(), f64::INFINITY);
        for start in [
            [-0.2, 0.3, 0.0, 0.5],
            [0.3, 0.6, 1.0, 0.8],
            [-0.6, 0.0, -1.0, 0.3],
        ] {
            let mut q = Vector4::from(start);
            for _ in 0..200 {
                let e = p - self.hand_at(&q);
                let mut j = nalgebra::Matrix3x4::zeros();
                for k in 0..4 {
                    let mut dq = q;
                    dq[k] += 1e-6;
                    j.set_column(k, &((self.hand_at(&dq) - self.hand_at(&q)) / 1e-6));
                }
                let jjt = j * j.transpose() + nalgebra::Matrix3::identity() * 1e-4;
                let step = j.transpose() * jjt.try_inverse().unwrap_or_default() * e;
                q += step;
                for k in 0..4 {
                    q[k] = ranges[k].clamp(q[k]);
                }
            }
            let err = (p - self.hand_at(&q)).norm();
            if err < best.1 {
                best = (q, err);
            }
        }
        best
    }
}

#[allow(clippy::needless_range_loop)] // k indexes joints, ranges and commands alike
impl Body for ToyBody {
    fn info(&self) -> BodyInfo {
        BodyInfo {
            name: "toy".into(),
            control_dt: DT,
            arm_names: [
                "azimuth".into(),
                "elevation".into(),
                "roll".into(),
                "extension".into(),
            ],
            arm_ranges: Self::arm_ranges(),
            arm_max_velocity: Vector4::repeat(1.0),
            head_ranges: Self::head_ranges(),
            head_max_velocity: Vector3::repeat(1.7),
            image_size: (320, 240),
            // yaw right and pitch up are positive, as the gaze law's
            // diagonal expects for x1 (right) and x2 (down)
            gaze_sign: Vector3::new(1.0, 1.0, -1.0),
            synergies: self.synergies(),
            search_points: vec![
                Vector2::new(20f64.to_radians(), -20f64.to_radians()),
                Vector2::new(10f64.to_radians(), -30f64.to_radians()),
                Vector2::new(30f64.to_radians(), -10f64.to_radians()),
            ],
        }
    }

    fn sense(&self) -> Observation {
        Observation {
            time: self.time(),
            encoder_time: self.time(),
            q_arm: self.arm,
            q_head: self.head,
            vision: self.latest,
        }
    }

    fn act(&mut self, c: &Command) -> Result<(), BodyError> {
        if let Some(v) = c
            .qdot_arm
            .iter()
            .chain(c.qdot_head.iter())
            .find(|v| !v.is_finite())
        {
            return Err(BodyError::NonFiniteCommand {
                joint: "any".into(),
                value: *v,
            });
        }
        let (ar, hr) = (Self::arm_ranges(), Self::head_ranges());
        for k in 0..4 {
            self.arm[k] = ar[k].clamp(self.arm[k] + c.qdot_arm[k].clamp(-1.0, 1.0) * DT);
        }
        for k in 0..3 {
            self.head[k] = hr[k].clamp(self.head[k] + c.qdot_head[k].clamp(-1.7, 1.7) * DT);
        }
        self.tick += 1;
        if !self.with_world {
            let every = (self.show_every_s / DT) as u64;
            if self.tick % every == 1 {
                let (lo, hi) = Self::reaching_box();
                let q = Vector3::from_fn(|i, _| lo[i] + (hi[i] - lo[i]) * self.rng.random::<f64>());
                self.target = Some(Self::fixation(&q));
            }
        }
        if self.tick.is_multiple_of(FRAME_TICKS) {
            self.capture();
        }
        Ok(())
    }

    fn time(&self) -> f64 {
        self.tick as f64 * DT
    }

    fn world(&self) -> Option<&dyn World> {
        self.with_world.then_some(self as &dyn World)
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        postcard::to_allocvec(self).ok()
    }

    fn load_state(&mut self, state: &[u8]) -> Result<(), BodyError> {
        *self = postcard::from_bytes(state).map_err(|e| BodyError::State(e.to_string()))?;
        Ok(())
    }

    fn world_mut(&mut self) -> Option<&mut dyn World> {
        if self.with_world {
            Some(self)
        } else {
            None
        }
    }
}

impl World for ToyBody {
    fn target_region(&self, _: TargetRegion) -> (Vector3<f64>, Vector3<f64>) {
        Self::reaching_box()
    }

    fn reachable(&self, q_head: &Vector3<f64>) -> bool {
        self.solve(&Self::fixation(q_head)).1 < 0.003
    }

    fn place_target(&mut self, q_head: &Vector3<f64>) -> bool {
        self.target = Some(Self::fixation(q_head));
        true
    }

    fn visual_error_at(&self, q_head: &Vector3<f64>, q_arm: &Vector4<f64>) -> Option<f64> {
        let mut b = self.clone();
        b.head = *q_head;
        let s = b.project(&b.hand_at(q_arm));
        s.visual_state().map(|x| x.norm())
    }

    fn perturb(&mut self, p: &Perturbation) -> Result<(), PerturbationError> {
        match p {
            Perturbation::MarkerShift(v) => {
                self.marker_shift = v.norm();
                Ok(())
            }
            _ => Err(PerturbationError {
                field: "kind",
                requirement: "a marker shift (the toy has no other)",
                value: format!("{p:?}"),
            }),
        }
    }
}
