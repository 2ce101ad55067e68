//! `SimHumanoid`: the simulated James-like humanoid, one implementation of
//! [`Body`]. It owns the true state, the world (one target ball), the clock
//! and a seeded RNG (docs/design.md, section The simulated robot).
//!
//! With the body's optional `[actuators]` section each joint's velocity
//! follows its command through a first-order lag with a slowly varying
//! gain error; with `[sensing]` each frame is exposed at its (jittered)
//! slot, its detections reach [`Body::sense`] `vision_delay` later, and the
//! encoders read a few ticks old. Without them the world is ideal.

use crate::body::{Body, BodyError, BodyInfo, Command, Observation, StereoPoint, VisionFrame};
use crate::body_file::{BodyDescription, Sensing, VisionMode};
use crate::ground_truth;
use crate::head::{HeadAngles, HeadFrames};
use crate::perturb::{Link, Perturbation, PerturbationError};
use crate::range::Range;
use crate::vision::{perceive, rotate_visual, Ball, RgbImage, StereoRenderer};
use crate::world::{TargetRegion, World};
use nalgebra::{Vector2, Vector3, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::collections::VecDeque;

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
    /// Actual joint velocities (encoder frame, rad/s), the state of the
    /// first-order actuator lags; zeros without `[actuators]`.
    arm_vel: Vector4<f64>,
    head_vel: Vector3<f64>,
    /// Unit-variance gain-error processes of the 7 joints.
    gain_noise: [f64; 7],
    /// Actuator noise draws (own stream: the pixel noise stays the same).
    actuator_rng: ChaCha8Rng,
    /// Exposure-time jitter draws (own stream).
    sensing_rng: ChaCha8Rng,
    /// Next exposure time (s) under `[sensing]`.
    next_exposure: f64,
    /// Frames exposed but not yet delivered: (delivery time s, frame).
    pending: VecDeque<(f64, VisionFrame)>,
    /// Past physical states (arm motors, head), newest last, for the
    /// delayed encoder readings: at most `encoder_delay_ticks + 1`.
    past: VecDeque<(Vector4<f64>, HeadAngles)>,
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
        let stream = |k: u64| {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            r.set_stream(k);
            r
        };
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
            arm_vel: Vector4::zeros(),
            head_vel: Vector3::zeros(),
            gain_noise: [0.0; 7],
            actuator_rng: stream(1),
            sensing_rng: stream(2),
            next_exposure: 0.0,
            pending: VecDeque::new(),
            past: VecDeque::new(),
            renderer,
        };
        // the gain errors start from their stationary distribution
        if sim.body.actuators.is_some() {
            for n in sim.gain_noise.iter_mut() {
                *n = sim.actuator_rng.sample(StandardNormal);
            }
        }
        match sim.body.sensing {
            None => sim.capture(),
            Some(s) => sim.expose(&s, 0.0, None),
        }
        sim
    }

    /// The default body `james` (the realistic world).
    pub fn james(seed: u64) -> Self {
        Self::new(BodyDescription::james(), seed)
    }

    /// `james` in the ideal world (oracle vision, no latency, instant joints).
    pub fn james_ideal(seed: u64) -> Self {
        Self::new(BodyDescription::james_ideal(), seed)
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
        // a teleport is not a motion: at rest there, as if always there
        self.arm_vel = Vector4::zeros();
        self.past.clear();
    }

    /// Teleport the head to encoder angles (clamped into range). Simulator only.
    pub fn set_head(&mut self, q_head: &Vector3<f64>) {
        let h = self.body.decode_head(q_head);
        self.head = HeadAngles {
            vergence: self.head_ranges[0].clamp(h.vergence),
            yaw: self.head_ranges[1].clamp(h.yaw),
            pitch: self.head_ranges[2].clamp(h.pitch),
        };
        self.head_vel = Vector3::zeros();
        self.past.clear();
    }

    /// Apply a perturbation (docs/design.md, section Perturbations).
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
                r.render_and_segment(
                    &self.body.cameras,
                    &frames,
                    &hb,
                    tb.as_ref(),
                    &self.nominal_pp,
                )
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

    /// The ideal pipeline: a frame of the current tick, delivered at once.
    fn capture(&mut self) {
        let frame = self.make_frame(self.time());
        self.latest = Some(frame);
        self.next_frame += self.frame_period;
    }

    /// Exposes a frame at time `t` (s) in the last tick, which started in
    /// state `prev` (None: `t` is now): the scene is the state interpolated
    /// between the tick's ends (exact: velocities are constant within a
    /// tick), queued for delivery `vision_delay` later; draws the next
    /// exposure time.
    fn expose(&mut self, s: &Sensing, t: f64, prev: Option<(Vector4<f64>, HeadAngles)>) {
        let (arm, head) = (self.arm, self.head);
        if let Some((pa, ph)) = prev {
            let dt = self.body.control_dt;
            let w = ((t - (self.time() - dt)) / dt).clamp(0.0, 1.0);
            let lerp = |a: f64, b: f64| a + (b - a) * w;
            self.arm = Vector4::from_fn(|i, _| lerp(pa[i], arm[i]));
            self.head = HeadAngles {
                vergence: lerp(ph.vergence, head.vergence),
                yaw: lerp(ph.yaw, head.yaw),
                pitch: lerp(ph.pitch, head.pitch),
            };
        }
        let frame = self.make_frame(t);
        self.arm = arm;
        self.head = head;
        self.pending.push_back((t + s.vision_delay, frame));
        let period = 1.0 / self.body.vision_rate_hz;
        let j: f64 = self.sensing_rng.sample(StandardNormal);
        self.next_exposure = self.seq as f64 * period + s.vision_jitter * j.clamp(-3.0, 3.0);
    }

    /// Detections with noise and visual rotation, stamped with exposure
    /// time `time` and the next sequence number.
    fn make_frame(&mut self, time: f64) -> VisionFrame {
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
        let frame = VisionFrame {
            time,
            seq: self.seq,
            hand,
            target,
        };
        self.seq += 1;
        frame
    }

    /// One tick of joint motion: velocity commands (already finite) clamped
    /// to the limits, through the actuator dynamics if any, integrated and
    /// clamped to the ranges.
    fn integrate(&mut self, command: &Command) {
        let dt = self.body.control_dt;
        let Some(act) = self.body.actuators else {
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
                *angle =
                    self.head_ranges[i].clamp(*angle + self.body.head_encoders[i].sign * v * dt);
            }
            return;
        };
        // Ornstein-Uhlenbeck gain errors, exact discretisation
        let a = if act.velocity_noise_correlation > 0.0 {
            (-dt / act.velocity_noise_correlation).exp()
        } else {
            0.0
        };
        let b = (1.0 - a * a).sqrt();
        for n in self.gain_noise.iter_mut() {
            let z: f64 = self.actuator_rng.sample(StandardNormal);
            *n = a * *n + b * z;
        }
        // First-order lag, exact for a command held over the tick; the
        // velocity of the tick is its value at the tick's end.
        let lag = |tau: f64| {
            if tau > 0.0 {
                1.0 - (-dt / tau).exp()
            } else {
                1.0
            }
        };
        let step = |v_state: &mut f64, cmd: f64, vmax: f64, tau: f64, noise: f64| {
            let u = cmd.clamp(-vmax, vmax);
            *v_state += lag(tau) * (u - *v_state);
            (*v_state * (1.0 + act.velocity_noise * noise)).clamp(-vmax, vmax)
        };
        for i in 0..4 {
            let l = &self.body.arm_limits[i];
            let v = step(
                &mut self.arm_vel[i],
                command.qdot_arm[i],
                l.max_velocity,
                act.arm_time_constant[i],
                self.gain_noise[i],
            );
            let m = self.arm[i] + self.body.arm_encoders[i].sign * v * dt;
            let c = self.arm_ranges[i].clamp(m);
            // a joint driven into its mechanical stop stops there
            self.arm_vel[i] = if c == m { self.arm_vel[i] } else { 0.0 };
            self.arm[i] = c;
        }
        let h = [
            &mut self.head.vergence,
            &mut self.head.yaw,
            &mut self.head.pitch,
        ];
        for (i, angle) in h.into_iter().enumerate() {
            let l = &self.body.head_limits[i];
            let v = step(
                &mut self.head_vel[i],
                command.qdot_head[i],
                l.max_velocity,
                act.head_time_constant[i],
                self.gain_noise[4 + i],
            );
            let m = *angle + self.body.head_encoders[i].sign * v * dt;
            let c = self.head_ranges[i].clamp(m);
            self.head_vel[i] = if c == m { self.head_vel[i] } else { 0.0 };
            *angle = c;
        }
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
            gaze_sign: b.gaze_sign(),
            synergies: b.task.synergies.clone(),
            search_points: b.task.search_points.clone(),
        }
    }

    fn sense(&self) -> Observation {
        // Delayed encoders: the state `encoder_delay_ticks` back (fewer
        // right after the start or a teleport).
        let (arm, head, lag) = match self.past.front() {
            Some(&(a, h)) => (a, h, self.past.len() as f64),
            None => (self.arm, self.head, 0.0),
        };
        // Clamp to the reported ranges: the decode/encode round trip of a
        // state at a bound can differ from the bound by one ulp.
        let (a, h) = (self.body.encode_arm(&arm), self.body.encode_head(&head));
        let time = self.time();
        Observation {
            time,
            encoder_time: time - lag * self.body.control_dt,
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
        let before = (self.arm, self.head);
        let result = match bad {
            Some((joint, value)) => {
                // refused: the joints stop where they are this tick
                self.arm_vel = Vector4::zeros();
                self.head_vel = Vector3::zeros();
                Err(BodyError::NonFiniteCommand {
                    joint: joint.to_string(),
                    value,
                })
            }
            None => {
                self.integrate(command);
                Ok(())
            }
        };
        self.tick += 1;
        match self.body.sensing {
            None => {
                // 1e-9 ticks absorbs the rounding of the accumulated frame period
                if self.tick as f64 >= self.next_frame - 1e-9 {
                    self.capture();
                }
            }
            Some(s) => {
                let now = self.time();
                if s.encoder_delay_ticks > 0 {
                    self.past.push_back(before);
                    while self.past.len() > s.encoder_delay_ticks as usize {
                        self.past.pop_front();
                    }
                }
                // 1e-9 s: the rounding of tick * dt
                while self.next_exposure <= now + 1e-9 {
                    let t = self.next_exposure.min(now);
                    self.expose(&s, t, Some(before));
                }
                while self.pending.front().is_some_and(|(d, _)| *d <= now + 1e-9) {
                    self.latest = self.pending.pop_front().map(|(_, f)| f);
                }
            }
        }
        result
    }

    fn time(&self) -> f64 {
        self.tick as f64 * self.body.control_dt
    }

    fn world(&self) -> Option<&dyn World> {
        Some(self)
    }

    fn world_mut(&mut self) -> Option<&mut dyn World> {
        Some(self)
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        postcard::to_allocvec(self).ok()
    }

    fn load_state(&mut self, state: &[u8]) -> Result<(), BodyError> {
        *self = Self::from_state(state)?;
        Ok(())
    }
}

impl SimHumanoid {
    /// A simulator restored from [`Body::save_state`] bytes, checked: its
    /// body description workable ([`crate::body_file::workable`]) and its
    /// joint, velocity and clock state finite (bytes that decode can still
    /// have been edited; this refuses them rather than panicking later).
    pub fn from_state(state: &[u8]) -> Result<Self, BodyError> {
        let s: Self = postcard::from_bytes(state)
            .map_err(|e| BodyError::State(format!("not a simulated humanoid's state: {e}")))?;
        crate::body_file::workable(&s.nominal)
            .map_err(|e| BodyError::State(format!("its body description: {e}")))?;
        let h = |a: &HeadAngles| [a.vergence, a.yaw, a.pitch];
        let finite = s
            .arm
            .iter()
            .chain(&h(&s.head))
            .chain(s.arm_vel.iter())
            .chain(s.head_vel.iter())
            .chain(&s.gain_noise)
            .chain(&[
                s.visual_rotation,
                s.frame_period,
                s.next_frame,
                s.next_exposure,
            ])
            .all(|v| v.is_finite());
        if !finite || s.frame_period <= 0.0 {
            return Err(BodyError::State(
                "its joint, velocity or clock state is not finite".into(),
            ));
        }
        Ok(s)
    }
}

impl World for SimHumanoid {
    fn target_region(&self, region: TargetRegion) -> (Vector3<f64>, Vector3<f64>) {
        let t = &self.body.task;
        let b = match region {
            TargetRegion::Reaching => &t.reaching_box,
            TargetRegion::ReachableSpace => &t.reachable_space_box,
        };
        (b.min, b.max)
    }

    fn reachable(&self, q_head: &Vector3<f64>) -> bool {
        ground_truth::Reacher::new(&self.body, ground_truth::ReachOptions::task())
            .reach_head(q_head)
            .reachable
    }

    fn place_target(&mut self, q_head: &Vector3<f64>) -> bool {
        let p = self
            .body
            .head
            .fixation_point(&self.body.decode_head(q_head))
            .ok();
        self.set_target(p);
        self.target.is_some()
    }

    /// Render mode only (oracle balls are points and never hide each
    /// other): the balls do not touch, and from each eye of the fixating
    /// head the hand marker's disc is clear of the target's.
    fn in_clear_view(&self, q_head: &Vector3<f64>) -> bool {
        if self.body.vision_mode == VisionMode::Oracle {
            return true;
        }
        let h = self.body.decode_head(q_head);
        let Ok(frames) = self.body.head.frames(&h) else {
            return true;
        };
        let hand = self.hand_position();
        let (rh, rt) = (self.body.marker_radius, self.body.target_radius);
        if (hand - frames.fixation).norm() < rh + rt {
            return false;
        }
        frames.eyes.iter().all(|eye| {
            let at = |p: &Vector3<f64>| p - eye.translation.vector;
            let (a, b) = (at(&hand), at(&frames.fixation));
            // angular radii and separation of the two balls seen from the eye
            let half = |r: f64, d: &Vector3<f64>| (r / d.norm()).clamp(-1.0, 1.0).asin();
            a.angle(&b) > half(rh, &a) + half(rt, &b)
        })
    }

    fn visual_error_at(&self, q_head: &Vector3<f64>, q_arm: &Vector4<f64>) -> Option<f64> {
        let mut b = self.clone();
        b.set_head(q_head);
        b.set_arm(q_arm);
        b.hand_visual_state().map(|x| x.norm())
    }

    fn perturb(&mut self, p: &Perturbation) -> Result<(), PerturbationError> {
        self.apply(*p)
    }
}
