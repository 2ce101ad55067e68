"""A small robot written in Python, to test the runtime on a body it did not
write: a telescopic 4-joint arm, a spherical head and two pinhole eyes
(the Python twin of the Rust test body in crates/runtime/tests/runtime/toy.rs).

Frame: x forward, y left, z up (m). Head encoders [vergence, yaw, pitch]
(rad): yaw positive to the right, pitch positive up, vergence the full
angle between the optical axes. Arm [azimuth, elevation, wrist roll,
extension]: the hand sits at S + L(q3) dir(q0, q1) plus a 3 cm wrist offset
turned by q2 (the redundant joint).
"""

import math
import pickle

import numpy as np

DT = 0.005
FRAME_TICKS = 13  # about 15 Hz
BASELINE = 0.07
FOCAL = 250.0
HALF_W, HALF_H = 160.0, 120.0
SHOULDER = np.array([0.0, -0.15, -0.2])
WRIST = 0.03
ARM_RANGES = np.radians([[-60, 40], [-20, 60], [-90, 90], [0, 70]])
HEAD_RANGES = np.radians([[6, 30], [-40, 60], [-50, 30]])
REACHING_BOX = (np.radians([12.0, 10.0, -30.0]), np.radians([16.0, 30.0, -10.0]))


def _dir(az, el):
    return np.array([math.cos(el) * math.cos(az), -math.cos(el) * math.sin(az), math.sin(el)])


def fixation(h):
    dist = (BASELINE / 2.0) / math.tan(h[0] / 2.0)
    return dist * _dir(h[1], h[2])


class ToyBody:
    """The toy robot with the simulator-only methods (see ``ToyRobot`` for one without)."""

    def __init__(self, seed, show_targets=False, fail_at_tick=None, interrupt_at_tick=None):
        self.arm = np.array([-0.2, 0.3, 0.0, 0.5])
        self.head = np.array([math.radians(14.0), 0.0, 0.0])
        self.target = None
        self.marker_shift = 0.0
        self.tick = 0
        self.latest = None
        self.rng = np.random.default_rng(seed)
        self.fail_at_tick = fail_at_tick
        self.interrupt_at_tick = interrupt_at_tick
        self._show = show_targets
        self._capture()

    # --- kinematics ---
    def hand_at(self, q):
        d = _dir(q[0], q[1])
        e1 = _dir(q[0] + math.pi / 2, 0.0)
        e2 = np.cross(d, e1)
        length = 0.18 + 0.25 * q[3]
        return SHOULDER + length * d + (WRIST + self.marker_shift) * (math.cos(q[2]) * e1 + math.sin(q[2]) * e2)

    def _project(self, p, head):
        f = fixation(head)
        right = np.array([-math.sin(head[1]), -math.cos(head[1]), 0.0])
        out = []
        for s in (-1.0, 1.0):
            e = s * BASELINE / 2.0 * right
            z = f - e
            z /= np.linalg.norm(z)
            x = right - right.dot(z) * z
            x /= np.linalg.norm(x)
            y = np.cross(z, x)
            v = p - e
            cz = z.dot(v)
            if cz <= 0:
                out.append(None)
                continue
            u, w = FOCAL * x.dot(v) / cz, FOCAL * y.dot(v) / cz
            out.append((u, w) if abs(u) < HALF_W and abs(w) < HALF_H else None)
        return {"left": out[0], "right": out[1]}

    def _noisy(self, s):
        out = {}
        for k in ("left", "right"):
            p = s[k]
            if p is None:
                out[k] = None
            else:
                n = self.rng.standard_normal(2)
                out[k] = (p[0] + 0.5 * n[0], p[1] + 0.5 * n[1])
        return out

    def _capture(self):
        hand = self._noisy(self._project(self.hand_at(self.arm), self.head))
        target = (
            self._noisy(self._project(self.target, self.head))
            if self.target is not None
            else {"left": None, "right": None}
        )
        seq = 0 if self.latest is None else self.latest["seq"] + 1
        self.latest = {"time": self.tick * DT, "seq": seq, "hand": hand, "target": target}

    def solve(self, p):
        """Ground-truth IK by damped least squares; posture and residual (m)."""
        best = (None, math.inf)
        for start in ([-0.2, 0.3, 0.0, 0.5], [0.3, 0.6, 1.0, 0.8]):
            q = np.array(start)
            for _ in range(60):
                h = self.hand_at(q)
                e = p - h
                if np.linalg.norm(e) < 1e-5:
                    break
                j = np.empty((3, 4))
                for k in range(4):
                    dq = q.copy()
                    dq[k] += 1e-6
                    j[:, k] = (self.hand_at(dq) - h) / 1e-6
                q = q + j.T @ np.linalg.solve(j @ j.T + 1e-4 * np.eye(3), e)
                q = np.clip(q, ARM_RANGES[:, 0], ARM_RANGES[:, 1])
            err = float(np.linalg.norm(p - self.hand_at(q)))
            if err < best[1]:
                best = (q, err)
        return best

    # --- the Body protocol ---
    def info(self):
        lo, hi = REACHING_BOX
        mid = (lo + hi) / 2
        synergies = []
        for a, b in ((0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)):
            h = np.array([mid[0], lo[1] + a * (hi[1] - lo[1]), lo[2] + b * (hi[2] - lo[2])])
            q, _ = self.solve(fixation(h))
            synergies.append({"q_head": h, "q_arm": np.radians(np.round(np.degrees(q)))})
        return {
            "name": "python-toy",
            "control_dt": DT,
            "arm_names": ["azimuth", "elevation", "roll", "extension"],
            "arm_ranges": ARM_RANGES.tolist(),
            "arm_max_velocity": [1.0] * 4,
            "head_ranges": HEAD_RANGES.tolist(),
            "head_max_velocity": [1.7] * 3,
            "image_size": (320, 240),
            # yaw right and pitch up are positive: x1 (right) and x2 (down)
            "gaze_sign": [1.0, 1.0, -1.0],
            "synergies": synergies,
            "search_points": np.radians([[20, -20], [10, -30], [30, -10]]).tolist(),
        }

    def sense(self):
        t = self.tick * DT
        return {"time": t, "q_arm": self.arm.copy(), "q_head": self.head.copy(), "vision": self.latest}

    def act(self, command):
        if self.fail_at_tick is not None and self.tick >= self.fail_at_tick:
            raise RuntimeError("toy driver: connection lost")
        if self.interrupt_at_tick is not None and self.tick == self.interrupt_at_tick:
            self.interrupt_at_tick = None
            raise KeyboardInterrupt
        qa, qh = np.asarray(command["qdot_arm"]), np.asarray(command["qdot_head"])
        if not (np.all(np.isfinite(qa)) and np.all(np.isfinite(qh))):
            raise ValueError("command must be finite")
        self.arm = np.clip(self.arm + np.clip(qa, -1.0, 1.0) * DT, ARM_RANGES[:, 0], ARM_RANGES[:, 1])
        self.head = np.clip(self.head + np.clip(qh, -1.7, 1.7) * DT, HEAD_RANGES[:, 0], HEAD_RANGES[:, 1])
        self.tick += 1
        if self._show and self.tick % int(6.0 / DT) == 1:
            lo, hi = REACHING_BOX
            self.target = fixation(lo + (hi - lo) * self.rng.random(3))
        if self.tick % FRAME_TICKS == 0:
            self._capture()

    def time(self):
        return self.tick * DT

    # --- the simulator-only methods ---
    def target_region(self, name):
        return REACHING_BOX

    def reachable(self, q_head):
        return self.solve(fixation(q_head))[1] < 0.003

    def place_target(self, q_head):
        self.target = fixation(q_head)
        return True

    def visual_error_at(self, q_head, q_arm):
        s = self._project(self.hand_at(np.asarray(q_arm)), np.asarray(q_head))
        if s["left"] is None or s["right"] is None:
            return None
        (ul, vl), (ur, vr) = s["left"], s["right"]
        return math.sqrt((ul - ur) ** 2 + ((ul + ur) / 2) ** 2 + ((vl + vr) / 2) ** 2)

    def perturb(self, p):
        if p["kind"] != "marker_shift":
            raise ValueError(f"the toy has only marker_shift, got {p['kind']}")
        self.marker_shift = float(np.linalg.norm(p["shift_m"]))

    def ballistic_probes(self):
        lo, hi = REACHING_BOX
        return [lo + (hi - lo) * np.array(f) for f in ([0.5, 0.2, 0.2], [0.5, 0.8, 0.2], [0.5, 0.2, 0.8], [0.5, 0.8, 0.8])]

    def prepare_closed_loop_probe(self):
        lo, hi = REACHING_BOX
        self.head = (lo + hi) / 2
        q, err = self.solve(fixation(self.head))
        self.arm = q
        self.target = None
        self._capture()
        return err < 0.003

    def save_state(self):
        return pickle.dumps({k: v for k, v in self.__dict__.items()})

    def load_state(self, state):
        self.__dict__.update(pickle.loads(state))


class ToyRobot:
    """The same robot as a real one: the three protocol methods only, no
    ground truth; an experimenter shows it a new object every 6 s."""

    def __init__(self, seed):
        self._body = ToyBody(seed, show_targets=True)

    def info(self):
        return self._body.info()

    def sense(self):
        return self._body.sense()

    def act(self, command):
        self._body.act(command)
