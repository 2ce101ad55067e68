"""The official iCub model in the PyBullet physics engine, as an autoreach body.

`ICubPyBullet` implements the Body protocol of docs/python.md, with the
simulator-only world methods. The engine's state is the body: the arm and
neck encoders are PyBullet's joint positions. What the paper's robot James
has and the URDF has not (the eyes, the hand marker, the target) is added
here; docs/icub-pybullet.md describes every choice and its measurement.

Encoder frame: the URDF joint angles (rad), unchanged, and the virtual
vergence v (rad, v > 0 converges). `q_arm` = [r_shoulder_pitch,
r_shoulder_roll, r_shoulder_yaw, r_elbow], `q_head` = [vergence, neck_yaw,
neck_pitch]. World frame: the model's `root_link` (x backwards, y to the
robot's right, z up), fixed in space.

Needs the optional extra `pybullet` (pybullet 3.2.7, icub-models 3.2.0).
The model is read from the installed `icub-models` package, never copied.
"""

from __future__ import annotations

import contextlib
import math
import os
import pickle
import tempfile
import xml.etree.ElementTree as ET
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

try:  # optional extra: the module imports without it, the body needs it
    import pybullet as _p
except ImportError:  # pragma: no cover - exercised only without the extra
    _p = None

DEG = math.pi / 180.0

#: The four arm joints the paper actuates (shoulder pitch, roll, yaw, elbow).
ARM_JOINTS = ("r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow")
#: The neck joints standing for the paper's head yaw and pitch.
NECK_YAW, NECK_PITCH, NECK_ROLL = "neck_yaw", "neck_pitch", "neck_roll"

#: Velocity limits (rad/s). The URDF's `velocity` (50000) is a placeholder,
#: so the limits are James's (docs/design.md, section The simulated robot):
#: arm 60 deg/s, vergence 60 deg/s, neck 100 deg/s.
ARM_MAX_VELOCITY = (60 * DEG,) * 4
HEAD_MAX_VELOCITY = (60 * DEG, 100 * DEG, 100 * DEG)
#: Motor torque limits (N m). The URDF's `effort` (50000) is a placeholder;
#: these are about ten times the largest gravity load measured on each
#: joint (shoulder pitch 3.0, roll 0.6, yaw 0.3, elbow 0.5, neck 0.06 N m;
#: docs/icub-pybullet.md).
ARM_MAX_FORCE = (30.0, 10.0, 5.0, 5.0)
NECK_MAX_FORCE = 1.0
#: Torque of the position motors that hold every other joint (N m).
HOLD_FORCE = 200.0
#: Vergence range (rad): iCub's eyes (0 to 50 deg). The URDF has no eyes.
VERGENCE_RANGE = (0.0, 50 * DEG)

#: iCub 2.x eye geometry (iKin iCubEye v2 chain, from the neck onwards):
#: the cyclopean point lies on the neck yaw axis `H_C` above the neck pitch
#: axis and `E_C` in front of the yaw axis; the eyes are `BASELINE` apart.
H_C = 0.0095 + 0.08205
E_C = 0.0509
BASELINE = 0.068
#: Pinhole intrinsics of the iCub simulator's cameras (docs/design.md,
#: section Cameras and vision): 320 x 240 px, 50 deg vertical field of view.
WIDTH, HEIGHT = 320, 240
FX = FY = 257.34
CX, CY = 160.0, 120.0
#: The paper's balls: 2 cm radius.
BALL_RADIUS = 0.02
#: The marker centre's distance from the wrist centre (m).
MARKER_DISTANCE = 0.045

#: Frame timing (s): 15 Hz frames; a frame reaches `sense()` one frame
#: period plus 8 ms (segmentation, network) after its exposure, as James's
#: `[sensing]` (docs/design.md, section Sensing latency).
FRAME_RATE_HZ = 15.0
VISION_DELAY_S = 1.0 / 15.0 + 0.008
FRAME_JITTER_S = 0.002

#: Postures of the joints that are held (rad). The left arm hangs away
#: from the right arm's workspace; everything else is at the URDF's zero.
HOLD_POSTURE = {
    "l_shoulder_pitch": -20 * DEG,
    "l_shoulder_roll": 30 * DEG,
    "l_elbow": 30 * DEG,
}
#: Initial posture of the right arm (rad): hanging, elbow bent.
ARM_REST = (-30 * DEG, 25 * DEG, 0.0, 50 * DEG)
#: Initial head configuration (rad): [vergence, yaw, pitch], the reaching
#: box's centre.
HEAD_REST = (18 * DEG, -32 * DEG, -24 * DEG)

#: Task boxes of head configurations [vergence, yaw, pitch] (rad), derived
#: by `workspace_head_samples` (docs/icub-pybullet.md, section Task boxes).
REACHING_BOX = (
    (np.array([16.0, -44.0, -34.0]) * DEG),
    (np.array([20.0, -20.0, -14.0]) * DEG),
)
REACHABLE_SPACE_BOX = (
    (np.array([13.0, -48.0, -38.0]) * DEG),
    (np.array([23.0, 0.0, 0.0]) * DEG),
)

#: Reachability tolerance (m): "reachable within 3 mm", as for james.
REACH_TOLERANCE = 0.003


def _check(name: str, value: Any, ok: bool, allowed: str) -> None:
    if not ok:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")


@contextlib.contextmanager
def _quiet_stdout():
    """Silence the C library's prints (URDF merge log) on file descriptor 1."""
    try:
        fd = os.dup(1)
    except OSError:  # no stdout at all
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(fd, 1)
        os.close(fd)


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix about a unit axis (Rodrigues)."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return np.array(
        [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
        ]
    )


def _pose(pos: Sequence[float], orn: Sequence[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.array(_p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    T[:3, 3] = pos
    return T


class _Chain:
    """Forward kinematics of a serial chain of URDF revolute joints, in numpy.

    Built from the engine's link frames at a reference posture q0. Each
    joint's axis (direction `axes[i]` through point `points[i]`, both in its
    child link's frame) is measured by turning the joint in the engine and
    reading the rigid motion of the link, so no convention of PyBullet's
    joint frames is assumed. Link i's pose is
    T_i(q) = T_{i-1}(q) inv(T0_{i-1}) T0_i Rot(axis_i through point_i, q_i - q0_i).
    """

    def __init__(self, base: np.ndarray, rel: List[np.ndarray], axes: List[np.ndarray], points: List[np.ndarray], q0: np.ndarray):
        self.base, self.rel, self.axes, self.points, self.q0 = base, rel, axes, points, q0

    def frames(self, q: Sequence[float]) -> List[np.ndarray]:
        out = []
        T = self.base
        for rel, axis, o, qi, q0 in zip(self.rel, self.axes, self.points, q, self.q0):
            T = T @ rel
            R = np.eye(4)
            R[:3, :3] = _rot(axis, qi - q0)
            R[:3, 3] = o - R[:3, :3] @ o
            T = T @ R
            out.append(T)
        return out


def _segment_numpy(rgb: np.ndarray) -> Dict[str, Optional[Tuple[float, float]]]:
    """Colour threshold and centroid: where the red and green balls are.

    Fallback for autoreach's own segmenter. Pixels are red (green) when that
    channel exceeds 60 and both others by 40 % and 30 levels; the centre is
    the mean of those pixels' centres (biased towards the visible part of a
    partly hidden ball), relative to the principal point (u right, v down).
    """
    img = rgb.astype(np.int32)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    out: Dict[str, Optional[Tuple[float, float]]] = {}
    for key, c, o1, o2 in (("target", r, g, b), ("hand", g, r, b)):
        mask = (c > 60) & (c > 1.4 * o1 + 30) & (c > 1.4 * o2 + 30)
        if mask.sum() < 4:  # a ball at 1 m covers about 100 px; fewer is noise
            out[key] = None
            continue
        vs, us = np.nonzero(mask)
        out[key] = (float(us.mean() + 0.5 - CX), float(vs.mean() + 0.5 - CY))
    return out


def segment(rgb: np.ndarray) -> Dict[str, Optional[Tuple[float, float]]]:
    """Find the hand marker (green) and the target (red) in one RGB image,
    in pixels from the principal point (u right, v down).

    Uses `autoreach.segment` (the attention system of the Rust simulator)
    when the installed extension has it, else the numpy fallback
    `_segment_numpy`.
    """
    try:
        from autoreach import _autoreach

        native = getattr(_autoreach, "segment", None)
    except ImportError:
        native = None
    if native is None:
        return _segment_numpy(rgb)
    found = native(np.ascontiguousarray(rgb, dtype=np.uint8), principal_point=(CX, CY))
    return {k: (None if found.get(k) is None else (float(found[k][0]), float(found[k][1]))) for k in ("hand", "target")}


class ICubPyBullet:
    """iCub (icub-models URDF) in PyBullet, driven as an autoreach body.

    Args:
        seed: seed of the body's RNG (pixel noise, frame jitter).
        vision: "projection" (project the balls' centres) or "render"
            (render both eyes with PyBullet's TinyRenderer and segment).
        model: an icub-models robot name.
        pixel_noise_px: s.d. of the Gaussian noise on each detection (px).
        vision_delay_s: exposure to `sense()` delay of a frame (s).
        frame_jitter_s: s.d. of the exposure times' jitter (s).
        marker_offset: the hand marker's position in the `r_forearm` link
            frame (m); default 4.5 cm from the wrist centre, on the wrist's
            visible side (docs/icub-pybullet.md, section The hand marker).
        fix_massless_links: give URDF links without `<inertial>` zero
            mass instead of PyBullet's default of 1 kg (see the doc).
    """

    def __init__(
        self,
        seed: int,
        vision: str = "projection",
        model: str = "iCubGazeboV2_5",
        pixel_noise_px: float = 0.5,
        vision_delay_s: float = VISION_DELAY_S,
        frame_jitter_s: float = FRAME_JITTER_S,
        marker_offset: Optional[Sequence[float]] = None,
        fix_massless_links: bool = True,
    ):
        if _p is None:
            raise ImportError("ICubPyBullet needs the optional extra: pip install 'autoreach[pybullet]'")
        import icub_models

        _check("seed", seed, isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0, "an integer >= 0")
        _check("vision", vision, vision in ("projection", "render"), 'one of "projection", "render"')
        models = sorted(icub_models.get_robot_names())
        _check("model", model, model in models, f"one of {models}")
        for name, val, hi in (("pixel_noise_px", pixel_noise_px, 20.0), ("vision_delay_s", vision_delay_s, 1.0), ("frame_jitter_s", frame_jitter_s, 0.01)):
            ok = isinstance(val, (int, float)) and math.isfinite(val) and 0.0 <= val <= hi
            _check(name, val, ok, f"in [0, {hi}]")
        self.seed = int(seed)
        self.vision_mode = vision
        self.model = model
        self.pixel_noise_px = float(pixel_noise_px)
        self.vision_delay_s = float(vision_delay_s)
        self.frame_jitter_s = float(frame_jitter_s)
        self.dt = 1.0 / 200.0
        self._rng = np.random.default_rng(self.seed)

        self._cid = _p.connect(_p.DIRECT)
        self._load(icub_models, model, fix_massless_links)
        self._setup_kinematics()
        if marker_offset is None:
            self._marker_base = self._default_marker()
        else:
            m = np.asarray(marker_offset, dtype=float)
            _check("marker_offset", marker_offset, m.shape == (3,) and np.all(np.isfinite(m)) and np.linalg.norm(m) < 0.3, "3 finite floats within 0.3 m")
            self._marker_base = m
        self._marker_shift = np.zeros(3)
        self._rotation = 0.0
        self._target: Optional[np.ndarray] = None
        self._vergence = HEAD_REST[0]
        self._tick = 0
        self._frame_index = 0
        self._next_exposure = self._draw_exposure(0)
        self._seq = 0
        self._pending: List[dict] = []
        self._latest: Optional[dict] = None
        self._balls = self._make_balls()
        self._reset_posture(ARM_REST, HEAD_REST)
        self._gaze_sign = self._derive_gaze_sign()
        self._synergies = self._derive_synergies()

    # ------------------------------------------------------------------ setup

    def _load(self, icub_models, model: str, fix_massless_links: bool) -> None:
        path = str(icub_models.get_model_file(model))
        share = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(path))))
        _p.setAdditionalSearchPath(share, physicsClientId=self._cid)
        flags = _p.URDF_USE_INERTIA_FROM_FILE | _p.URDF_MERGE_FIXED_LINKS
        with _quiet_stdout():
            if fix_massless_links:
                # PyBullet gives a link without <inertial> 1 kg; merged into
                # their parents, iCub's 174 frame-only links (skin patches,
                # sensor frames) add 172 kg, 25 kg to each forearm. The model
                # is patched in memory and loaded from a temporary file.
                tree = ET.parse(path)
                for link in tree.getroot().findall("link"):
                    if link.find("inertial") is None:
                        inertial = ET.SubElement(link, "inertial")
                        ET.SubElement(inertial, "mass", value="0")
                        ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")
                for mesh in tree.getroot().iter("mesh"):
                    fn = mesh.get("filename", "")
                    if fn.startswith("package://"):
                        mesh.set("filename", os.path.join(share, fn[len("package://"):]))
                with tempfile.TemporaryDirectory() as d:
                    tmp = os.path.join(d, "model.urdf")
                    tree.write(tmp)
                    self._robot = _p.loadURDF(tmp, useFixedBase=True, flags=flags, physicsClientId=self._cid)
            else:
                self._robot = _p.loadURDF(path, useFixedBase=True, flags=flags, physicsClientId=self._cid)
        # paint the robot light grey (the meshes' own colours include a dark
        # red the colour segmenter would take for the target)
        for link in range(-1, _p.getNumJoints(self._robot, physicsClientId=self._cid)):
            _p.changeVisualShape(self._robot, link, rgbaColor=[0.75, 0.75, 0.75, 1.0], physicsClientId=self._cid)
        _p.setGravity(0, 0, -9.81, physicsClientId=self._cid)
        _p.setTimeStep(1.0 / 200.0, physicsClientId=self._cid)
        self._joints: Dict[str, int] = {}
        self._info: Dict[int, tuple] = {}
        for j in range(_p.getNumJoints(self._robot, physicsClientId=self._cid)):
            info = _p.getJointInfo(self._robot, j, physicsClientId=self._cid)
            self._info[j] = info
            if info[2] == _p.JOINT_REVOLUTE:
                self._joints[info[1].decode()] = j
        needed = list(ARM_JOINTS) + [NECK_YAW, NECK_PITCH, NECK_ROLL, "r_wrist_prosup"]
        missing = [n for n in needed if n not in self._joints]
        _check("model", model, not missing, f"a model with the joints {needed} (missing {missing})")
        self._arm_ids = [self._joints[n] for n in ARM_JOINTS]
        self._neck_ids = [self._joints[NECK_YAW], self._joints[NECK_PITCH]]
        self._held = [j for n, j in self._joints.items() if j not in self._arm_ids and j not in self._neck_ids]
        self._hold_q = {j: self._clip_joint(j, HOLD_POSTURE.get(n, 0.0)) for n, j in self._joints.items() if j in self._held}
        self.arm_ranges = np.array([[self._info[j][8], self._info[j][9]] for j in self._arm_ids])
        yaw_r = [self._info[self._neck_ids[0]][8], self._info[self._neck_ids[0]][9]]
        pitch_r = [self._info[self._neck_ids[1]][8], self._info[self._neck_ids[1]][9]]
        self.head_ranges = np.array([list(VERGENCE_RANGE), yaw_r, pitch_r])
        self.arm_max_velocity = np.array(ARM_MAX_VELOCITY)
        self.head_max_velocity = np.array(HEAD_MAX_VELOCITY)
        # hold every other joint with stiff position motors
        held = list(self._hold_q)
        _p.setJointMotorControlArray(
            self._robot, held, _p.POSITION_CONTROL,
            targetPositions=[self._hold_q[j] for j in held], forces=[HOLD_FORCE] * len(held),
            physicsClientId=self._cid,
        )

    def _clip_joint(self, j: int, q: float) -> float:
        lo, hi = self._info[j][8], self._info[j][9]
        return float(min(max(q, lo), hi)) if lo <= hi else float(q)

    def _link_pose(self, j: int) -> np.ndarray:
        s = _p.getLinkState(self._robot, j, computeForwardKinematics=True, physicsClientId=self._cid)
        return _pose(s[4], s[5])

    def _setup_kinematics(self) -> None:
        """numpy chains of the arm and the neck, and the eyes on the head."""
        for j, q in self._hold_q.items():
            _p.resetJointState(self._robot, j, q, 0.0, physicsClientId=self._cid)
        for j in self._arm_ids + self._neck_ids:
            _p.resetJointState(self._robot, j, 0.0, 0.0, physicsClientId=self._cid)

        def chain(ids: List[int]) -> _Chain:
            parent = self._info[ids[0]][16]
            base = self._link_pose(parent)
            prev = base
            rel, axes, points, q0 = [], [], [], []
            for j in ids:
                T0 = self._link_pose(j)
                qj = _p.getJointState(self._robot, j, physicsClientId=self._cid)[0]
                _p.resetJointState(self._robot, j, qj + 0.5, 0.0, physicsClientId=self._cid)
                M = self._link_pose(j) @ np.linalg.inv(T0)  # rotation by 0.5 rad about the axis
                _p.resetJointState(self._robot, j, qj, 0.0, physicsClientId=self._cid)
                R, t = M[:3, :3], M[:3, 3]
                a = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
                a /= np.linalg.norm(a)
                o = np.linalg.lstsq(np.eye(3) - R, t, rcond=None)[0]  # a point on the axis
                rel.append(np.linalg.inv(prev) @ T0)
                axes.append(T0[:3, :3].T @ a)
                points.append(T0[:3, :3].T @ (o - T0[:3, 3]))
                q0.append(qj)
                prev = T0
            return _Chain(base, rel, axes, points, np.array(q0))

        prosup = self._joints["r_wrist_prosup"]
        # arm: the 4 joints, then the held pronosupination (its hold angle)
        self._arm_chain = chain(self._arm_ids + [prosup])
        self._prosup_q = self._hold_q[prosup]
        pitch, roll, yaw = self._joints[NECK_PITCH], self._joints[NECK_ROLL], self._joints[NECK_YAW]
        self._head_chain = chain([pitch, roll, yaw])
        self._neck_roll_q = self._hold_q[roll]
        # the eyes, from the head link's pose at neck (0, 0, 0)
        T_head = self._link_pose(yaw)
        T_pitch = self._link_pose(pitch)
        hc = self._head_chain
        a_p = T_pitch[:3, :3] @ hc.axes[0]
        a_y = T_head[:3, :3] @ hc.axes[2]
        o_p = T_pitch[:3, :3] @ hc.points[0] + T_pitch[:3, 3]
        o_y = T_head[:3, :3] @ hc.points[2] + T_head[:3, 3]
        # point of the yaw axis nearest the pitch axis
        w = o_y - o_p
        b = a_p @ a_y
        d, e = a_p @ w, a_y @ w
        t_y = (b * d - e) / (1.0 - b * b)
        on_yaw = o_y + t_y * a_y
        up = a_y if a_y[2] > 0 else -a_y
        forward = np.array([-1.0, 0.0, 0.0])  # root x points backwards
        forward = forward - (forward @ up) * up
        forward /= np.linalg.norm(forward)
        right = np.cross(up, forward)  # y: to the robot's right
        if right[1] < 0:
            right = -right
        cyc = on_yaw + H_C * up + E_C * forward
        Rh, ph = T_head[:3, :3], T_head[:3, 3]
        self._cyc_h = Rh.T @ (cyc - ph)
        self._fwd_h = Rh.T @ forward
        self._right_h = Rh.T @ right
        self._down_h = Rh.T @ (-up)
        self._neck_pitch_point = on_yaw  # for the closed-form initial guess
        self.eye_geometry = {
            "cyclopean_point_at_zero": cyc,
            "pitch_axis_point": on_yaw,
            "yaw_axis_height": H_C,
            "cyclopean_forward": E_C,
            "baseline": BASELINE,
        }

    def _default_marker(self) -> np.ndarray:
        """The marker's default position in the r_forearm frame: 4.5 cm from
        the wrist centre (the r_wrist_pitch joint's origin), towards what is
        forward and inward when the arm hangs at the zero posture. There the
        2 cm ball rests on the wrist's surface on the side the eyes see in
        reaching postures: its rendered centre is within 1 px of its
        projection (docs/icub-pybullet.md, section The hand marker)."""
        for j, q in self._hold_q.items():
            _p.resetJointState(self._robot, j, q, 0.0, physicsClientId=self._cid)
        for j in self._arm_ids:
            _p.resetJointState(self._robot, j, 0.0, 0.0, physicsClientId=self._cid)
        T_f = self._link_pose(self._joints["r_wrist_prosup"])
        T_w = self._link_pose(self._joints["r_wrist_pitch"])
        wrist = (np.linalg.inv(T_f) @ np.append(T_w[:3, 3], 1.0))[:3]
        side_w = np.array([-1.0, -1.0, 0.0]) / math.sqrt(2.0)  # root x back, y right
        return wrist + MARKER_DISTANCE * (T_f[:3, :3].T @ side_w)

    def _make_balls(self) -> Dict[str, int]:
        balls = {}
        for key, rgba in (("hand", [0.0, 1.0, 0.0, 1.0]), ("target", [1.0, 0.0, 0.0, 1.0])):
            vis = _p.createVisualShape(_p.GEOM_SPHERE, radius=BALL_RADIUS, rgbaColor=rgba, physicsClientId=self._cid)
            balls[key] = _p.createMultiBody(baseMass=0, baseVisualShapeIndex=vis, baseCollisionShapeIndex=-1, basePosition=[0, 0, -10], physicsClientId=self._cid)
        return balls

    def _reset_posture(self, q_arm: Sequence[float], q_head: Sequence[float]) -> None:
        for j, q in self._hold_q.items():
            _p.resetJointState(self._robot, j, q, 0.0, physicsClientId=self._cid)
        for j, q in zip(self._arm_ids, q_arm):
            _p.resetJointState(self._robot, j, float(q), 0.0, physicsClientId=self._cid)
        _p.resetJointState(self._robot, self._neck_ids[0], float(q_head[1]), 0.0, physicsClientId=self._cid)
        _p.resetJointState(self._robot, self._neck_ids[1], float(q_head[2]), 0.0, physicsClientId=self._cid)
        self._vergence = float(q_head[0])
        self._command(np.zeros(4), np.zeros(2))

    def _command(self, qd_arm: np.ndarray, qd_neck: np.ndarray) -> None:
        _p.setJointMotorControlArray(
            self._robot, self._arm_ids + self._neck_ids, _p.VELOCITY_CONTROL,
            targetVelocities=list(qd_arm) + list(qd_neck),
            forces=list(ARM_MAX_FORCE) + [NECK_MAX_FORCE] * 2,
            physicsClientId=self._cid,
        )

    def close(self) -> None:
        """Disconnect the physics client (also on garbage collection)."""
        if getattr(self, "_cid", None) is not None and _p is not None:
            with contextlib.suppress(Exception):
                _p.disconnect(physicsClientId=self._cid)
            self._cid = None

    def __del__(self):
        self.close()

    # ------------------------------------------------------------- kinematics

    def marker_position(self, q_arm: Optional[Sequence[float]] = None) -> np.ndarray:
        """The hand marker's centre (world, m): at `q_arm` on the numpy
        kinematics, or where the engine has it now."""
        p_f = np.append(self._marker_base + self._marker_shift, 1.0)
        if q_arm is None:
            T = self._link_pose(self._joints["r_wrist_prosup"])
        else:
            T = self._arm_chain.frames(list(q_arm) + [self._prosup_q])[-1]
        return (T @ p_f)[:3]

    def _marker_jacobian(self, q_arm: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
        frames = self._arm_chain.frames(list(q_arm) + [self._prosup_q])
        p = (frames[-1] @ np.append(self._marker_base + self._marker_shift, 1.0))[:3]
        J = np.empty((3, 4))
        for i in range(4):
            z = frames[i][:3, :3] @ self._arm_chain.axes[i]
            o = frames[i][:3, :3] @ self._arm_chain.points[i] + frames[i][:3, 3]
            J[:, i] = np.cross(z, p - o)
        return p, J

    def _head_pose(self, q_head: Optional[Sequence[float]]) -> np.ndarray:
        if q_head is None:
            return self._link_pose(self._joints[NECK_YAW])
        return self._head_chain.frames([q_head[2], self._neck_roll_q, q_head[1]])[-1]

    def cameras(self, q_head: Optional[Sequence[float]] = None) -> List[Tuple[np.ndarray, np.ndarray]]:
        """The two virtual cameras [(R, c)] (left, right): R's columns are the
        camera axes x (u), y (v), z (optical axis) in the world, c the centre.
        At `q_head` on the numpy kinematics, or the engine's head now."""
        T = self._head_pose(q_head)
        v = self._vergence if q_head is None else float(q_head[0])
        R = T[:3, :3]
        c = T[:3, :3] @ self._cyc_h + T[:3, 3]
        f, r, d = R @ self._fwd_h, R @ self._right_h, R @ self._down_h
        ch, sh = math.cos(v / 2), math.sin(v / 2)
        left = (np.column_stack([ch * r - sh * f, d, ch * f + sh * r]), c - BASELINE / 2 * r)
        right = (np.column_stack([ch * r + sh * f, d, ch * f - sh * r]), c + BASELINE / 2 * r)
        return [left, right]

    @staticmethod
    def _project(cam: Tuple[np.ndarray, np.ndarray], p: np.ndarray) -> Optional[Tuple[float, float]]:
        """Pinhole projection relative to the principal point; None behind."""
        R, c = cam
        x, y, z = R.T @ (p - c)
        if z <= 1e-6:
            return None
        return (FX * x / z, FY * y / z)

    @staticmethod
    def _in_image(uv: Optional[Tuple[float, float]]) -> bool:
        return uv is not None and -CX <= uv[0] < WIDTH - CX and -CY <= uv[1] < HEIGHT - CY

    def fixation_point(self, q_head: Sequence[float]) -> Optional[np.ndarray]:
        """The point both optical axes pass through (world, m), None when the
        vergence is not positive (parallel or diverging axes)."""
        v = float(q_head[0])
        if not v > 1e-4:
            return None
        T = self._head_pose(q_head)
        c = T[:3, :3] @ self._cyc_h + T[:3, 3]
        D = (BASELINE / 2) / math.tan(v / 2)
        return c + D * (T[:3, :3] @ self._fwd_h)

    def fixate(self, p: Sequence[float]) -> Optional[np.ndarray]:
        """Head configuration [v, yaw, pitch] whose fixation point is `p`
        (ignoring joint ranges), None if none. The closed form of an ideal
        neck (pitch axis parallel to y, yaw axis through it: iCubGazeboV2_5's
        to 1e-9 m), then Newton steps on the numpy kinematics for a model
        whose neck is not ideal."""
        p = np.asarray(p, dtype=float)
        d = p - self._neck_pitch_point
        X, Z = -d[0], d[2]
        rho = math.hypot(X, Z)
        if rho <= H_C:
            return None
        theta = math.atan2(Z, X) - math.asin(H_C / rho)
        f = np.array([-math.cos(theta), 0.0, math.sin(theta)])
        u_f, u_l = d @ f, -d[1]
        psi = math.atan2(u_l, u_f)
        D = math.hypot(u_f, u_l) - E_C
        if D <= 0:
            return None
        q = np.array([2 * math.atan(BASELINE / 2 / D), psi, theta])
        for _ in range(8):
            fp = self.fixation_point(q)
            if fp is None:
                return None
            err = p - fp
            if np.linalg.norm(err) < 1e-9:
                break
            J = np.empty((3, 3))
            for i in range(3):
                dq = np.zeros(3)
                dq[i] = 1e-6
                J[:, i] = (self.fixation_point(q + dq) - fp) / 1e-6
            q = q + np.linalg.solve(J, err)
        fp = self.fixation_point(q)
        if fp is None or np.linalg.norm(fp - p) > 1e-6:
            return None
        return q

    def triangulate(self, q_head: Sequence[float], left: Sequence[float], right: Sequence[float]) -> Optional[np.ndarray]:
        """The point seen at pixels `left`, `right` (relative to the principal
        point) with the head at `q_head`: midpoint of the common perpendicular
        of the two rays."""
        rays = []
        for cam, (u, v) in zip(self.cameras(q_head), (left, right)):
            R, c = cam
            d = R @ np.array([u / FX, v / FY, 1.0])
            rays.append((c, d / np.linalg.norm(d)))
        (p1, d1), (p2, d2) = rays
        w = p1 - p2
        a, b, c_ = d1 @ d1, d1 @ d2, d2 @ d2
        dd, e = d1 @ w, d2 @ w
        den = a * c_ - b * b
        if den < 1e-12:
            return None
        s = (b * e - c_ * dd) / den
        t = (a * e - b * dd) / den
        return 0.5 * (p1 + s * d1 + p2 + t * d2)

    def stereo(self, q_head: Optional[Sequence[float]], p: np.ndarray) -> List[Optional[Tuple[float, float]]]:
        """Noiseless projections of `p` into the left and right images."""
        return [self._project(cam, p) for cam in self.cameras(q_head)]

    @staticmethod
    def visual_state(left: Tuple[float, float], right: Tuple[float, float]) -> np.ndarray:
        """Paper eq. 2 (matrix form): x = [uL - uR, (uL + uR)/2, (vL + vR)/2]."""
        return np.array([left[0] - right[0], (left[0] + right[0]) / 2, (left[1] + right[1]) / 2])

    def ik(self, p: Sequence[float], q_start: Optional[Sequence[float]] = None, iterations: int = 60) -> Tuple[np.ndarray, float]:
        """Position-only inverse kinematics of the marker: damped least
        squares (damping 5 mm, steps capped at 0.5 rad, joints at a bound
        whose step points outwards frozen) from `q_start` and 8 postures
        spread over the joint box. Returns the best posture and its
        residual (m)."""
        goal = np.asarray(p, dtype=float)
        lo, hi = self.arm_ranges[:, 0], self.arm_ranges[:, 1]
        starts = [] if q_start is None else [np.clip(np.asarray(q_start, float), lo, hi)]
        for k in range(8):  # corners of a half-size box, fixed order
            frac = np.array([(k >> i) & 1 for i in range(4)], float) * 0.5 + 0.25
            if k & 8:
                frac = 1.0 - frac
            frac[3] = 0.25 + 0.5 * ((k * 5) % 8) / 7.0
            starts.append(lo + frac * (hi - lo))
        best_q, best_r = starts[0], float("inf")
        lam2 = 0.005 ** 2
        for q in starts:
            q = q.copy()
            for _ in range(iterations):
                x, J = self._marker_jacobian(q)
                e = goal - x
                r = float(np.linalg.norm(e))
                if r < 1e-5:
                    break
                free = np.ones(4, bool)
                for _pass in range(2):
                    Jf = J[:, free]
                    dq = np.zeros(4)
                    dq[free] = Jf.T @ np.linalg.solve(Jf @ Jf.T + lam2 * np.eye(3), e)
                    blocked = ((q <= lo + 1e-9) & (dq < 0)) | ((q >= hi - 1e-9) & (dq > 0))
                    if not blocked.any():
                        break
                    free &= ~blocked
                    if not free.any():
                        break
                m = np.abs(dq).max()
                if m < 1e-7:  # stalled: a local minimum or the boundary
                    break
                if m > 0.5:
                    dq *= 0.5 / m
                q = np.clip(q + dq, lo, hi)
            r = float(np.linalg.norm(goal - self.marker_position(q)))
            if r < best_r:
                best_q, best_r = q, r
            if best_r < REACH_TOLERANCE / 10:
                break
        return best_q, best_r

    # ---------------------------------------------------------------- derived

    def _derive_gaze_sign(self) -> List[float]:
        """Per head joint, the sign of the velocity that reduces the matching
        component of x (eq. 1's diagonal), measured: fixate a point at the
        reaching box's centre, move each joint a little, see which way that
        component of the point's visual state goes."""
        q = (REACHING_BOX[0] + REACHING_BOX[1]) / 2
        p = self.fixation_point(q)
        signs = []
        for i in range(3):
            dq = np.zeros(3)
            dq[i] = 1e-3
            left, right = self.stereo(q + dq, p)
            dx = self.visual_state(left, right)[i]
            signs.append(-1.0 if dx > 0 else 1.0)
        return signs

    def _derive_synergies(self) -> List[dict]:
        """The four a-priori arm postures (paper section 5.2): the ground-truth
        postures for the centres of the reaching box's four yaw x pitch
        quadrants at its mean vergence, from the rest posture, rounded to
        degrees; each keyed on the head configuration fixating its hand."""
        lo, hi = REACHING_BOX
        mid = (lo + hi) / 2
        out = []
        for fy in (0.25, 0.75):
            for fp in (0.25, 0.75):
                q_head = np.array([mid[0], lo[1] + fy * (hi[1] - lo[1]), lo[2] + fp * (hi[2] - lo[2])])
                q_arm, _ = self.ik(self.fixation_point(q_head), ARM_REST)
                q_arm = np.round(np.degrees(q_arm)) * DEG
                q_arm = np.clip(q_arm, self.arm_ranges[:, 0], self.arm_ranges[:, 1])
                key = self.fixate(self.marker_position(q_arm))
                out.append({"q_head": [float(x) for x in key], "q_arm": [float(x) for x in q_arm]})
        return out

    # ------------------------------------------------------------------ Body

    def info(self) -> dict:
        """The body's description (docs/python.md, The Body protocol)."""
        lo, hi = REACHABLE_SPACE_BOX
        search = []
        for i, fp in enumerate((0.2, 0.5, 0.8)):  # snake over the reachable-space box
            for fy in ((0.2, 0.5, 0.8) if i % 2 == 0 else (0.8, 0.5, 0.2)):
                search.append([float(lo[1] + fy * (hi[1] - lo[1])), float(lo[2] + fp * (hi[2] - lo[2]))])
        return {
            "name": f"icub-pybullet-{self.model}",
            "control_dt": self.dt,
            "arm_names": list(ARM_JOINTS),
            "arm_ranges": self.arm_ranges.tolist(),
            "arm_max_velocity": self.arm_max_velocity.tolist(),
            "head_ranges": self.head_ranges.tolist(),
            "head_max_velocity": self.head_max_velocity.tolist(),
            "image_size": (WIDTH, HEIGHT),
            "gaze_sign": list(self._gaze_sign),
            "synergies": [dict(s) for s in self._synergies],
            "search_points": search,
        }

    def time(self) -> float:
        """The body clock (s): ticks times 5 ms."""
        return self._tick * self.dt

    def joint_state(self) -> Tuple[np.ndarray, np.ndarray]:
        """Encoders now: (q_arm, q_head), rad."""
        states = _p.getJointStates(self._robot, self._arm_ids + self._neck_ids, physicsClientId=self._cid)
        q = [s[0] for s in states]
        return np.array(q[:4]), np.array([self._vergence, q[4], q[5]])

    def sense(self) -> dict:
        """Encoders now and the latest delivered stereo frame."""
        now = self.time()
        while self._pending and self._pending[0]["deliver"] <= now + 1e-9:
            self._latest = self._pending.pop(0)["frame"]
        q_arm, q_head = self.joint_state()
        return {"time": now, "q_arm": q_arm, "q_head": q_head, "vision": self._latest}

    def act(self, command: dict) -> None:
        """Hold the clamped joint velocities for one tick and step the engine.

        A malformed or non-finite command is refused: the body holds still
        for the tick, then `ValueError` names the field."""
        bad = None
        try:
            qa = np.asarray(command["qdot_arm"], dtype=float).reshape(-1)
            qh = np.asarray(command["qdot_head"], dtype=float).reshape(-1)
            if qa.shape != (4,) or not np.all(np.isfinite(qa)):
                bad = ("qdot_arm", "4 finite floats (rad/s)", command["qdot_arm"])
            elif qh.shape != (3,) or not np.all(np.isfinite(qh)):
                bad = ("qdot_head", "3 finite floats (rad/s)", command["qdot_head"])
        except (KeyError, TypeError, ValueError) as err:
            bad = ("command", "a dict with qdot_arm (4) and qdot_head (3)", repr(err))
        if bad is not None:
            qa, qh = np.zeros(4), np.zeros(3)
        self._step(qa, qh)
        if bad is not None:
            raise ValueError(f"{bad[0]} must be {bad[1]}, got {bad[2]!r}")

    def _step(self, qa: np.ndarray, qh: np.ndarray) -> None:
        q_arm, q_head = self.joint_state()
        qa = np.clip(qa, -self.arm_max_velocity, self.arm_max_velocity)
        qh = np.clip(qh, -self.head_max_velocity, self.head_max_velocity)
        # a joint at (or one tick from) its limit gets no velocity past it
        qa = np.clip(qa, (self.arm_ranges[:, 0] - q_arm) / self.dt, (self.arm_ranges[:, 1] - q_arm) / self.dt)
        qh = np.clip(qh, (self.head_ranges[:, 0] - q_head) / self.dt, (self.head_ranges[:, 1] - q_head) / self.dt)
        self._command(qa, qh[1:])
        _p.stepSimulation(physicsClientId=self._cid)
        self._vergence = float(np.clip(self._vergence + qh[0] * self.dt, *VERGENCE_RANGE))
        self._tick += 1
        if self.time() >= self._next_exposure - 1e-9:
            self._capture()

    def _draw_exposure(self, k: int) -> float:
        j = float(np.clip(self._rng.normal(0.0, self.frame_jitter_s), -3 * self.frame_jitter_s, 3 * self.frame_jitter_s)) if self.frame_jitter_s > 0 else 0.0
        return (k + 1) / FRAME_RATE_HZ + j

    # ----------------------------------------------------------------- vision

    def _detect_projection(self, cams, points: Dict[str, Optional[np.ndarray]]) -> Dict[str, dict]:
        out = {}
        for key in ("hand", "target"):
            p = points[key]
            det = {}
            for side, cam in zip(("left", "right"), cams):
                uv = None if p is None else self._project(cam, p)
                det[side] = uv if self._in_image(uv) else None
            out[key] = det
        return out

    def render(self, cams=None) -> List[np.ndarray]:
        """Both eyes' RGB images (H x W x 3 uint8) now, TinyRenderer."""
        if cams is None:
            cams = self.cameras()
        _p.resetBasePositionAndOrientation(self._balls["hand"], self.marker_position().tolist(), [0, 0, 0, 1], physicsClientId=self._cid)
        tgt = [0, 0, -10] if self._target is None else self._target.tolist()
        _p.resetBasePositionAndOrientation(self._balls["target"], tgt, [0, 0, 0, 1], physicsClientId=self._cid)
        proj = _p.computeProjectionMatrixFOV(fov=2 * math.degrees(math.atan(CY / FY)), aspect=WIDTH / HEIGHT, nearVal=0.01, farVal=5.0)
        images = []
        for R, c in cams:
            view = _p.computeViewMatrix(cameraEyePosition=c.tolist(), cameraTargetPosition=(c + R[:, 2]).tolist(), cameraUpVector=(-R[:, 1]).tolist())
            w, h, rgba, _, _ = _p.getCameraImage(WIDTH, HEIGHT, view, proj, renderer=_p.ER_TINY_RENDERER, physicsClientId=self._cid)
            images.append(np.reshape(np.asarray(rgba, dtype=np.uint8), (h, w, 4))[:, :, :3])
        return images

    def _detect_render(self, cams) -> Dict[str, dict]:
        found = [segment(img) for img in self.render(cams)]
        return {key: {"left": found[0][key], "right": found[1][key]} for key in ("hand", "target")}

    def _capture(self) -> None:
        """Expose a frame now; it reaches `sense()` `vision_delay_s` later."""
        cams = self.cameras()
        self._push_target()
        if self.vision_mode == "projection":
            det = self._detect_projection(cams, {"hand": self.marker_position(), "target": self._target})
        else:
            det = self._detect_render(cams)
        for key in ("hand", "target"):
            for side in ("left", "right"):
                uv = det[key][side]
                if uv is not None and self.pixel_noise_px > 0:
                    n = self._rng.normal(0.0, self.pixel_noise_px, 2)
                    uv = (uv[0] + n[0], uv[1] + n[1])
                det[key][side] = uv
            det[key] = self._rotate(det[key])
        self._seq += 1
        frame = {"time": self.time(), "seq": self._seq, "hand": det["hand"], "target": det["target"]}
        self._pending.append({"deliver": self.time() + self.vision_delay_s, "frame": frame})
        self._frame_index += 1
        self._next_exposure = self._draw_exposure(self._frame_index)

    def _push_target(self) -> None:
        """The hand pushes the target: where the two balls overlap, the
        target's centre moves along the line of centres until they touch
        (resolved at frame times, as james's render mode; docs/design.md,
        Cameras and vision). Without it the visual-only balls pass into
        each other and the nearer hides the other."""
        if self._target is None:
            return
        m = self.marker_position()
        d = self._target - m
        n = float(np.linalg.norm(d))
        if n >= 2 * BALL_RADIUS:
            return
        if n < 1e-9:  # concentric: push away from the eyes
            R, _ = self.cameras()[0]
            d, n = R[:, 2], 1.0
        self._target = m + d / n * (2 * BALL_RADIUS)

    def _rotate(self, det: dict) -> dict:
        """The visual rotation (docs/design.md, Perturbations): (x1, x2)
        rotated by the angle; both images shifted alike, so disparity stays;
        a point seen by one eye only is rotated about the principal point."""
        a = self._rotation
        if a == 0.0:
            return det
        c, s = math.cos(a), math.sin(a)
        L, R = det["left"], det["right"]
        if L is not None and R is not None:
            m = ((L[0] + R[0]) / 2, (L[1] + R[1]) / 2)
        else:
            m = L if L is not None else R
            if m is None:
                return det
        shift = (c * m[0] - s * m[1] - m[0], s * m[0] + c * m[1] - m[1])
        return {k: (None if uv is None else (uv[0] + shift[0], uv[1] + shift[1])) for k, uv in det.items()}

    # ------------------------------------------------------------------ world

    def target_region(self, name: str) -> Tuple[List[float], List[float]]:
        """Box of head configurations targets are drawn from (rad)."""
        boxes = {"reaching": REACHING_BOX, "reachable_space": REACHABLE_SPACE_BOX}
        _check("name", name, name in boxes, 'one of "reaching", "reachable_space"')
        lo, hi = boxes[name]
        return lo.tolist(), hi.tolist()

    def reachable(self, q_head: Sequence[float]) -> bool:
        """Ground truth: the marker can be brought within 3 mm of the point
        `q_head` fixates (numeric inverse kinematics, joint ranges)."""
        p = self.fixation_point(q_head)
        if p is None:
            return False
        # fixed starts only, so that the answer does not depend on the arm's
        # posture at the time of asking
        return self.ik(p)[1] < REACH_TOLERANCE

    def place_target(self, q_head: Sequence[float]) -> bool:
        """Put the target at the point `q_head` fixates; False if none."""
        p = self.fixation_point(q_head)
        if p is None:
            return False
        self._target = p
        return True

    def remove_target(self) -> None:
        """Take the target out of the scene."""
        self._target = None

    def in_clear_view(self, q_head: Sequence[float]) -> bool:
        """A target at `q_head`'s fixation point would not touch the marker
        (centres more than a ball diameter apart) and, seen from either eye
        with the head at `q_head`, its disc would not overlap the marker's."""
        p = self.fixation_point(q_head)
        if p is None:
            return False
        m = self.marker_position()
        if np.linalg.norm(p - m) <= 2 * BALL_RADIUS:
            return False
        for R, c in self.cameras(q_head):
            a, b = p - c, m - c
            if R[:, 2] @ b <= 0:
                continue  # the marker is behind this eye: it cannot overlap
            ang = math.acos(float(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1)))
            ra = math.asin(min(1.0, BALL_RADIUS / np.linalg.norm(a)))
            rb = math.asin(min(1.0, BALL_RADIUS / np.linalg.norm(b)))
            if ang < ra + rb:
                return False
        return True

    def visual_error_at(self, q_head: Sequence[float], q_arm: Sequence[float]) -> Optional[float]:
        """Ground truth |x| (px) of the marker at `q_arm` with the head at
        `q_head` (noiseless, also outside the images), None when it is
        behind a camera. The body does not move."""
        left, right = self.stereo(q_head, self.marker_position(q_arm))
        if left is None or right is None:
            return None
        return float(np.linalg.norm(self.visual_state(left, right)))

    def ballistic_probes(self) -> List[List[float]]:
        """Eight head configurations in the reaching box whose fixation points
        are reachable (like the paper's Table 1): the corners of the box
        shrunk to 60 % about its centre."""
        lo, hi = REACHING_BOX
        mid, half = (lo + hi) / 2, (hi - lo) / 2
        out = []
        for k in range(8):
            s = np.array([1.0 if (k >> i) & 1 else -1.0 for i in range(3)])
            out.append((mid + 0.6 * s * half).tolist())
        return out

    def prepare_closed_loop_probe(self) -> bool:
        """Head at the reaching box's centre, hand at its fixation point (by
        inverse kinematics), no target."""
        lo, hi = REACHING_BOX
        q_head = (lo + hi) / 2
        p = self.fixation_point(q_head)
        q_arm_now, _ = self.joint_state()
        q_arm, r = self.ik(p, q_arm_now)
        if r >= REACH_TOLERANCE:
            return False
        self._reset_posture(q_arm, q_head)
        self._target = None
        return True

    def perturb(self, p: dict) -> None:
        """Apply a scheduled perturbation: `marker_shift` (sets the marker's
        offset in the forearm frame, m) or `visual_rotation` (rad)."""
        kind = p.get("kind") if isinstance(p, dict) else None
        if kind == "marker_shift":
            v = np.asarray(p.get("shift_m"), dtype=float)
            _check("shift_m", p.get("shift_m"), v.shape == (3,) and np.all(np.isfinite(v)) and np.linalg.norm(v) <= 0.2, "3 finite floats within 0.2 m")
            self._marker_shift = v
        elif kind == "visual_rotation":
            a = p.get("angle_rad")
            ok = isinstance(a, (int, float)) and math.isfinite(a) and abs(a) <= math.pi
            _check("angle_rad", a, ok, "a float in [-pi, pi]")
            self._rotation = float(a)
        else:
            raise ValueError(f"perturbation kind {kind!r} is not supported by {type(self).__name__}: use marker_shift or visual_rotation")

    # ------------------------------------------------------------ checkpoints

    def save_state(self) -> bytes:
        """The whole body state as bytes (joint positions and velocities of
        every joint, vergence, clock, RNG, frame timers and queue, target,
        perturbations)."""
        ids = sorted(self._joints.values())
        states = _p.getJointStates(self._robot, ids, physicsClientId=self._cid)
        state = {
            "version": 1,
            "model": self.model,
            "joints": {j: (s[0], s[1]) for j, s in zip(ids, states)},
            "vergence": self._vergence,
            "tick": self._tick,
            "rng": self._rng.bit_generator.state,
            "frame_index": self._frame_index,
            "next_exposure": self._next_exposure,
            "seq": self._seq,
            "pending": self._pending,
            "latest": self._latest,
            "target": None if self._target is None else self._target.tolist(),
            "marker_shift": self._marker_shift.tolist(),
            "rotation": self._rotation,
        }
        return pickle.dumps(state)

    def load_state(self, data: bytes) -> None:
        """Restore a `save_state` snapshot (of a body built with the same
        model); Bullet's solver warm-start is not part of it."""
        state = pickle.loads(data)
        _check("state", state.get("model"), state.get("version") == 1 and state.get("model") == self.model, f"a version-1 snapshot of model {self.model}")
        for j, (q, qd) in state["joints"].items():
            _p.resetJointState(self._robot, int(j), q, qd, physicsClientId=self._cid)
        self._vergence = state["vergence"]
        self._tick = state["tick"]
        self._rng.bit_generator.state = state["rng"]
        self._frame_index = state["frame_index"]
        self._next_exposure = state["next_exposure"]
        self._seq = state["seq"]
        self._pending = state["pending"]
        self._latest = state["latest"]
        self._target = None if state["target"] is None else np.array(state["target"])
        self._marker_shift = np.array(state["marker_shift"])
        self._rotation = state["rotation"]


def workspace_head_samples(body: ICubPyBullet, n: int, seed: int) -> np.ndarray:
    """Head configurations [v, yaw, pitch] fixating the marker at `n` arm
    postures drawn uniformly over the joint box (rows of NaN where no
    fixation exists): the sample the task boxes were derived from."""
    rng = np.random.default_rng(seed)
    lo, hi = body.arm_ranges[:, 0], body.arm_ranges[:, 1]
    out = np.full((n, 3), np.nan)
    for i in range(n):
        q = lo + rng.random(4) * (hi - lo)
        h = body.fixate(body.marker_position(q))
        if h is not None:
            out[i] = h
    return out
