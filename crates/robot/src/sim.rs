//! `SimHumanoid`: the simulated James-like humanoid, one implementation of
//! [`Body`]. It owns the true state, the world (one target ball), the clock
//! and a seeded RNG (DESIGN.md section 3).

use crate::body::{Body, BodyError, BodyInfo, Command, Observation, StereoPoint, VisionFrame};
use crate::body_file::{BodyDescription, VisionMode};
use crate::head::{HeadAngles, HeadFrames};
use crate::perturb::{Link, Perturbation, PerturbationError};
use crate::range::Range;
use crate::vision::{perceive, rotate_visual, Ball, RgbImage, StereoRenderer};
use nalgebra::{Vector2, Vector3, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The simulated humanoid. Same seed and same commands give identical
/// observations. Serde-serialisable whole (checkpoints); the renderer is a
/// buffer cache, rebuilt on demand after deserialisation.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SimHumanoid {
    nominal: BodyDescription,
    body: BodyDescription,
    nominal_pp: [Vector2<f64>; 2],
    arm_ranges: [Range; 4],
    head_ranges: [Range; 3],
    arm: Vector4<f64>,
    head: HeadAngles,
    visual_rotation: f64,
    target: Option<Vector3<f64>>,
    tick: u64,
    frame_period: f64,
    next_frame: f64,
    seq: u64,
    latest: Option<VisionFrame>,
    rng: ChaCha8Rng,
    #[serde(skip)]
    renderer: Option<StereoRenderer>,
}

/// Arm rest posture (encoder frame, deg): forearm forward, in front of the body.
const REST_ARM_DEG: [f64; 4] = [-30.0, 30.0, 0.0, 50.0];

impl SimHumanoid {
    /// A simulator of `body` seeded with `seed`; arm at rest, head at encoder
    /// zero (both clamped into range), no target, first frame at time 0.
    pub fn new(body: BodyDescription, seed: u64) -> Self {
        let arm_ranges = body.arm_physical_ranges();
        let head_ranges = body.head_physical_ranges();
        let rest = Vector4::from_fn(|i, _| REST_ARM_DEG[i].to_radians());
        let arm =
            Vector4::from_fn(|i, _| arm_ranges[i].clamp(body.arm_encoders[i].decode(rest[i])));
        let h0 = body.decode_head(&Vector3::zeros());
        let head = HeadAngles {
            vergence: head_ranges[0].clamp(h0.vergence),
            yaw: head_ranges[1].clamp(h0.yaw),
            pitch: head_ranges[2].clamp(h0.pitch),
        };
        let nominal_pp = [
            Vector2::new(body.cameras[0].cx, body.cameras[0].cy),
            Vector2::new(body.cameras[1].cx, body.cameras[1].cy),
        ];
        let renderer =
            (body.vision_mode == VisionMode::Render).then(|| StereoRenderer::new(&body.cameras));
        let frame_period = 1.0 / (body.vision_rate_hz * body.control_dt);
        let mut sim = Self {
            nominal: body.clone(),
            body,
            nominal_pp,
            arm_ranges,
            head_ranges,
            arm,
            head,
            visual_rotation: 0.0,
            target: None,
            tick: 0,
            frame_period,
            next_frame: 0.0,
            seq: 0,
            latest: None,
            rng: ChaCha8Rng::seed_from_u64(seed),
            renderer,
        };
        sim.capture();
        sim
    }

    /// The default body `james`.
    pub fn james(seed: u64) -> Self {
        Self::new(BodyDescription::james(), seed)
    }

    /// The true current body (with perturbations and recalibrated encoders).
    pub fn description(&self) -> &BodyDescription {
        &self.body
    }

    /// The body as loaded, before any perturbation.
    pub fn nominal(&self) -> &BodyDescription {
        &self.nominal
    }

    /// Switch between oracle and render vision.
    pub fn set_vision_mode(&mut self, mode: VisionMode) {
        self.body.vision_mode = mode;
        if mode == VisionMode::Render && self.renderer.is_none() {
            self.renderer = Some(StereoRenderer::new(&self.body.cameras));
        }
    }

    /// Place the target ball at a root-frame point (m), or remove it.
    /// Non-finite points remove it.
    pub fn set_target(&mut self, target: Option<Vector3<f64>>) {
        self.target = target.filter(|p| p.iter().all(|x| x.is_finite()));
    }

    /// The target ball centre, if any.
    pub fn target(&self) -> Option<Vector3<f64>> {
        self.target
    }

    /// Teleport the arm to encoder angles (clamped into range; NaN -> mid).
    /// Simulator only: for probes and tests, a real robot has to move there.
    pub fn set_arm(&mut self, q_arm: &Vector4<f64>) {
        let m = self.body.decode_arm(q_arm);
        self.arm = Vector4::from_fn(|i, _| self.arm_ranges[i].clamp(m[i]));
    }

    /// Teleport the head to encoder angles (clamped into range). Simulator only.
    pub fn set_head(&mut self, q_head: &Vector3<f64>) {
        let h = self.body.decode_head(q_head);
        self.head = HeadAngles {
            vergence: self.head_ranges[0].clamp(h.vergence),
            yaw: self.head_ranges[1].clamp(h.yaw),
            pitch: self.head_ranges[2].clamp(h.pitch),
        };
    }

    /// Apply a perturbation (DESIGN.md 3.6).
    pub fn apply(&mut self, p: Perturbation) -> Result<(), PerturbationError> {
        p.validate()?;
        match p {
            Perturbation::MarkerShift(v) => {
                self.body.marker_offset = self.nominal.marker_offset + v
            }
            Perturbation::VisualRotation(a) => self.visual_rotation = a,
            Perturbation::Recalibration { seed, sigma } => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let mut draw = || sigma * rng.sample::<f64, _>(StandardNormal);
                // Shift the encoder-frame limits with the offsets: the
                // mechanical limits stay where they are.
                for (e, l) in self
                    .body
                    .arm_encoders
                    .iter_mut()
                    .zip(self.body.arm_limits.iter_mut())
                {
                    let d = draw();
                    e.offset += d;
                    l.range = l.range.affine(1.0, d);
                }
                for (e, l) in self
                    .body
                    .head_encoders
                    .iter_mut()
                    .zip(self.body.head_limits.iter_mut())
                {
                    let d = draw();
                    e.offset += d;
                    l.range = l.range.affine(1.0, d);
                }
            }
            Perturbation::LinkLength { link, length } => {
                let d = match link {
                    Link::UpperArm => &mut self.body.arm.links[2].d,
                    Link::Forearm => &mut self.body.arm.wrist.d,
                };
                *d = if *d < 0.0 { -length } else { length };
            }
            Perturbation::CameraOffset { left, right } => {
                for (i, s) in [left, right].iter().enumerate() {
                    self.body.cameras[i].cx = self.nominal.cameras[i].cx + s.x;
                    self.body.cameras[i].cy = self.nominal.cameras[i].cy + s.y;
                }
            }
        }
        Ok(())
    }

    /// Current visual-rotation angle (rad).
    pub fn visual_rotation(&self) -> f64 {
        self.visual_rotation
    }

    /// Ground truth: physical arm motor angles (rad).
    pub fn arm_motor_angles(&self) -> Vector4<f64> {
        self.arm
    }

    /// Ground truth: physical head angles.
    pub fn head_angles(&self) -> HeadAngles {
        self.head
    }

    /// Ground truth: the hand marker centre (root frame, m).
    pub fn hand_position(&self) -> Vector3<f64> {
        self.body.marker_position(&self.arm)
    }

    /// Ground truth: head frames and the fixation point of the current head.
    pub fn head_frames(&self) -> Option<HeadFrames> {
        self.body.head.frames(&self.head).ok()
    }

    /// Ground truth: the point the eyes fixate.
    pub fn fixation_point(&self) -> Option<Vector3<f64>> {
        self.head_frames().map(|f| f.fixation)
    }

    /// Ground truth for metrics: the hand's noiseless visual state `x` (px)
    /// as the robot's perception would report it (with camera offset and
    /// visual rotation), also when the hand is outside the images; None only
    /// if it is behind a camera. |x| is the visual error w.r.t. fixation.
    pub fn hand_visual_state(&self) -> Option<Vector3<f64>> {
        let frames = self.head_frames()?;
        let s = perceive(
            &self.body.cameras,
            &frames,
            &self.nominal_pp,
            &self.hand_position(),
            false,
        );
        rotate_visual(&s, self.visual_rotation).visual_state()
    }

    /// Render the current scene into both frame buffers (any vision mode) and
    /// return the images, e.g. to write them as PNG.
    pub fn render_images(&mut self) -> Option<&[RgbImage; 2]> {
        let frames = self.head_frames()?;
        let hand = Ball {
            centre: self.hand_position(),
            radius: self.body.marker_radius,
        };
        let target = self.target.map(|c| Ball {
            centre: c,
            radius: self.body.target_radius,
        });
        let r = self
            .renderer
            .get_or_insert_with(|| StereoRenderer::new(&self.body.cameras));
        r.render(&self.body.cameras, &frames, &hand, target.as_ref());
        Some(r.frames())
    }

    /// Detections of the current scene without noise (in the current vision mode).
    fn detect(&mut self) -> (StereoPoint, StereoPoint) {
        let Some(frames) = self.head_frames() else {
            return (StereoPoint::default(), StereoPoint::default());
        };
        let hand = self.hand_position();
        match self.body.vision_mode {
            VisionMode::Oracle => {
                let see = |p: &Vector3<f64>| {
                    perceive(&self.body.cameras, &frames, &self.nominal_pp, p, true)
                };
                (see(&hand), self.target.map(|t| see(&t)).unwrap_or_default())
            }
            VisionMode::Render => {
                self.push_target_on_contact(&hand);
                let hb = Ball {
                    centre: hand,
                    radius: self.body.marker_radius,
                };
                let tb = self.target.map(|c| Ball {
                    centre: c,
                    radius: self.body.target_radius,
                });
                let r = self
                    .renderer
                    .get_or_insert_with(|| StereoRenderer::new(&self.body.cameras));
                r.render(&self.body.cameras, &frames, &hb, tb.as_ref());
                r.segment(&self.nominal_pp)
            }
        }
    }

    /// Render mode: the target is a free solid ball that the hand marker
    /// pushes on contact (quasi-statically, no friction or rolling): its
    /// centre moves along the line of centres until the balls touch, so they
    /// never interpenetrate, as on a real robot touching a ball. Resolved at
    /// frame times, the only times anything looks at the target; exact while
    /// the hand moves less than the sum of the radii between frames (about
    /// 2 cm per frame at full arm speed and 15 Hz, against 4 cm). Oracle
    /// balls are points: nothing to push, the oracle's numbers stay as they
    /// are.
    fn push_target_on_contact(&mut self, hand: &Vector3<f64>) {
        let Some(t) = self.target else { return };
        let contact = self.body.marker_radius + self.body.target_radius;
        let d = t - hand;
        let dist = d.norm();
        if dist >= contact {
            return;
        }
        // coincident centres: push straight ahead (root x points backwards)
        let dir = if dist > 1e-9 { d / dist } else { -Vector3::x() };
        self.target = Some(hand + dir * contact);
    }

    fn capture(&mut self) {
        let (hand, target) = self.detect();
        let sigma = self.body.pixel_noise;
        let mut noisy = |s: StereoPoint| {
            let mut n = |p: Option<Vector2<f64>>| {
                p.map(|p| {
                    if sigma > 0.0 {
                        let dx: f64 = self.rng.sample(StandardNormal);
                        let dy: f64 = self.rng.sample(StandardNormal);
                        p + sigma * Vector2::new(dx, dy)
                    } else {
                        p
                    }
                })
            };
            let left = n(s.left);
            let right = n(s.right);
            rotate_visual(&StereoPoint { left, right }, self.visual_rotation)
        };
        let hand = noisy(hand);
        let target = noisy(target);
        self.latest = Some(VisionFrame {
            time: self.time(),
            seq: self.seq,
            hand,
            target,
        });
        self.seq += 1;
        self.next_frame += self.frame_period;
    }
}

impl Body for SimHumanoid {
    fn info(&self) -> BodyInfo {
        let b = &self.body;
        BodyInfo {
            name: b.name.clone(),
            control_dt: b.control_dt,
            arm_names: std::array::from_fn(|i| b.arm_limits[i].name.clone()),
            arm_ranges: std::array::from_fn(|i| b.arm_limits[i].range),
            arm_max_velocity: Vector4::from_fn(|i, _| b.arm_limits[i].max_velocity),
            head_ranges: std::array::from_fn(|i| b.head_limits[i].range),
            head_max_velocity: Vector3::from_fn(|i, _| b.head_limits[i].max_velocity),
            image_size: (b.cameras[0].width, b.cameras[0].height),
        }
    }

    fn sense(&self) -> Observation {
        // Clamp to the reported ranges: the decode/encode round trip of a
        // state at a bound can differ from the bound by one ulp.
        let (a, h) = (
            self.body.encode_arm(&self.arm),
            self.body.encode_head(&self.head),
        );
        Observation {
            time: self.time(),
            q_arm: Vector4::from_fn(|i, _| self.body.arm_limits[i].range.clamp(a[i])),
            q_head: Vector3::from_fn(|i, _| self.body.head_limits[i].range.clamp(h[i])),
            vision: self.latest,
        }
    }

    fn act(&mut self, command: &Command) -> Result<(), BodyError> {
        let bad = command
            .qdot_arm
            .iter()
            .enumerate()
            .map(|(i, &v)| (self.body.arm_limits[i].name.as_str(), v))
            .chain(
                command
                    .qdot_head
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| (self.body.head_limits[i].name.as_str(), v)),
            )
            .find(|(_, v)| !v.is_finite());
        let result = match bad {
            Some((joint, value)) => Err(BodyError::NonFiniteCommand {
                joint: joint.to_string(),
                value,
            }),
            None => {
                let dt = self.body.control_dt;
                for i in 0..4 {
                    let l = &self.body.arm_limits[i];
                    let v = command.qdot_arm[i].clamp(-l.max_velocity, l.max_velocity);
                    let m = self.arm[i] + self.body.arm_encoders[i].sign * v * dt;
                    self.arm[i] = self.arm_ranges[i].clamp(m);
                }
                let h = [
                    &mut self.head.vergence,
                    &mut self.head.yaw,
                    &mut self.head.pitch,
                ];
                for (i, angle) in h.into_iter().enumerate() {
                    let l = &self.body.head_limits[i];
                    let v = command.qdot_head[i].clamp(-l.max_velocity, l.max_velocity);
                    *angle = self.head_ranges[i]
                        .clamp(*angle + self.body.head_encoders[i].sign * v * dt);
                }
                Ok(())
            }
        };
        self.tick += 1;
        // 1e-9 ticks absorbs the rounding of the accumulated frame period
        if self.tick as f64 >= self.next_frame - 1e-9 {
            self.capture();
        }
        result
    }

    fn time(&self) -> f64 {
        self.tick as f64 * self.body.control_dt
    }
}
