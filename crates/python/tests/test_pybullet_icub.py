"""Tests of the iCub-in-PyBullet body (autoreach.bodies.pybullet_icub)."""

import itertools
import math
import time

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("icub_models")

from autoreach.bodies.pybullet_icub import (  # noqa: E402
    FX,
    REACH_TOLERANCE,
    REACHABLE_SPACE_BOX,
    REACHING_BOX,
    ICubPyBullet,
)

ZERO = {"qdot_arm": np.zeros(4), "qdot_head": np.zeros(3)}


def box_centre():
    return (REACHING_BOX[0] + REACHING_BOX[1]) / 2


def stream(body, ticks, rng):
    """Drive the body with seeded random commands; record every sense()."""
    out = []
    for _ in range(ticks):
        s = body.sense()
        out.append((s["time"], s["q_arm"].copy(), s["q_head"].copy(), repr(s["vision"])))
        body.act({"qdot_arm": rng.normal(0, 0.2, 4), "qdot_head": rng.normal(0, 0.1, 3)})
    return out


def same_stream(a, b, tol):
    return all(
        ta == tb and np.allclose(qa, qb, atol=tol, rtol=0) and np.allclose(ha, hb, atol=tol, rtol=0) and va == vb
        for (ta, qa, ha, va), (tb, qb, hb, vb) in zip(a, b)
    )


def test_pybullet_same_seed_same_sense_stream():
    # 400 ticks = 2 s: 30 frames with pixel noise and jitter drawn
    a, b, c = ICubPyBullet(7), ICubPyBullet(7), ICubPyBullet(8)
    for body in (a, b, c):
        body.place_target(box_centre() + np.array([0.0, 0.05, 0.05]))
    sa, sb, sc = (stream(x, 400, np.random.default_rng(3)) for x in (a, b, c))
    assert same_stream(sa, sb, 0.0)
    # another seed draws other noise: the frames differ (the test can fail)
    assert [v for *_, v in sa] != [v for *_, v in sc]
    assert sum(v != "None" for *_, v in sa) >= 25  # frames did arrive


def test_pybullet_velocity_moves_joint_and_stops_at_limit():
    body = ICubPyBullet(1)
    q0 = body.sense()["q_arm"]
    for _ in range(40):  # 0.2 s at +0.5 rad/s on the elbow
        body.act({"qdot_arm": [0, 0, 0, 0.5], "qdot_head": [0, 0, 0]})
    q1 = body.sense()["q_arm"]
    # the velocity motor follows within 1 % (measured: 0.02 %)
    assert abs((q1[3] - q0[3]) - 0.1) < 1e-3
    # other joints stay within 0.05 deg (gravity is on; measured 0.01 deg)
    assert np.all(np.abs((q1 - q0)[:3]) < math.radians(0.05))
    hi = body.arm_ranges[3, 1]
    for _ in range(600):  # 3 s at the 60 deg/s limit: far more than the range
        body.act({"qdot_arm": [0, 0, 0, 10.0], "qdot_head": [0, 0, 0]})
    q2 = body.sense()["q_arm"][3]
    assert q2 <= hi + 1e-3 and q2 > hi - math.radians(0.5)
    body.act({"qdot_arm": [0, 0, 0, 10.0], "qdot_head": [0, 0, 0]})
    assert abs(body.sense()["q_arm"][3] - q2) < 1e-4  # held at the limit
    # and it leaves the limit when asked to
    for _ in range(20):
        body.act({"qdot_arm": [0, 0, 0, -0.5], "qdot_head": [0, 0, 0]})
    assert body.sense()["q_arm"][3] < hi - 0.04
    # the virtual vergence stops at its range too
    for _ in range(400):
        body.act({"qdot_arm": [0, 0, 0, 0], "qdot_head": [10.0, 0, 0]})
    assert body.sense()["q_head"][0] == pytest.approx(body.head_ranges[0, 1])


def test_pybullet_gaze_sign_makes_eq1_fixate():
    body = ICubPyBullet(2)
    info = body.info()
    sign = np.array(info["gaze_sign"])
    rng = np.random.default_rng(4)
    lo, hi = REACHING_BOX
    for _ in range(3):
        target = lo + rng.random(3) * (hi - lo)
        body.place_target(target)
        start = body.sense()["q_head"]
        # eq. 1 with -G = sign * 2.5/s / focal (docs/design.md, Gaze): time
        # constant 0.4 s plus 75 ms of frame delay; 50 px to 2 px takes about
        # 1.3 s, so 4 s is ample, while a wrong sign diverges
        done_at = None
        for tick in range(800):
            s = body.sense()
            f = s["vision"]
            qd = np.zeros(3)
            if f is not None and f["target"]["left"] is not None and f["target"]["right"] is not None:
                x = body.visual_state(f["target"]["left"], f["target"]["right"])
                if np.linalg.norm(x) < 2.0 and done_at is None:
                    done_at = tick
                qd = sign * 2.5 / FX * x
            body.act({"qdot_arm": np.zeros(4), "qdot_head": qd})
        assert done_at is not None and done_at * body.dt < 4.0, (start, target)
        # and the head ends at the configuration that fixates the target
        # (2 px of disparity is about 0.5 deg of vergence)
        assert np.all(np.abs(body.sense()["q_head"] - target) < math.radians(0.5))


def test_pybullet_projection_then_triangulation_round_trip():
    body = ICubPyBullet(1)
    rng = np.random.default_rng(5)
    lo, hi = REACHABLE_SPACE_BOX
    for _ in range(50):
        q_head = lo + rng.random(3) * (hi - lo)
        p = body.fixation_point(q_head) + rng.normal(0, 0.03, 3)
        left, right = body.stereo(q_head, p)
        back = body.triangulate(q_head, left, right)
        assert np.linalg.norm(back - p) < 1e-3  # 1 mm: a tenth of the 3 mm reach tolerance
        # and fixate() inverts fixation_point()
        assert np.allclose(body.fixate(body.fixation_point(q_head)), q_head, atol=1e-7)


def test_pybullet_numpy_kinematics_match_engine():
    body = ICubPyBullet(1)
    rng = np.random.default_rng(6)
    lo, hi = body.arm_ranges[:, 0], body.arm_ranges[:, 1]
    for _ in range(10):
        q_arm = lo + rng.random(4) * (hi - lo)
        q_head = REACHABLE_SPACE_BOX[0] + rng.random(3) * (REACHABLE_SPACE_BOX[1] - REACHABLE_SPACE_BOX[0])
        body._reset_posture(q_arm, q_head)
        # the ground truth (numpy) and the engine agree to a micrometre
        assert np.linalg.norm(body.marker_position(q_arm) - body.marker_position()) < 1e-6
        for (Ra, ca), (Rb, cb) in zip(body.cameras(q_head), body.cameras()):
            assert np.allclose(Ra, Rb, atol=1e-6) and np.linalg.norm(ca - cb) < 1e-6


def test_pybullet_visual_error_at_leaves_body_unchanged():
    body = ICubPyBullet(1)
    for _ in range(30):
        body.act({"qdot_arm": [0.1, 0.1, 0.1, 0.1], "qdot_head": [0.05, 0.05, 0.05]})
    s0 = body.sense()
    before = body.save_state()
    rng = np.random.default_rng(7)
    lo, hi = REACHING_BOX
    vals = []
    for _ in range(20):
        q_head = lo + rng.random(3) * (hi - lo)
        q_arm = body.arm_ranges[:, 0] + rng.random(4) * np.diff(body.arm_ranges).ravel()
        vals.append(body.visual_error_at(q_head, q_arm))
    s1 = body.sense()
    assert body.save_state() == before
    assert np.array_equal(s0["q_arm"], s1["q_arm"]) and np.array_equal(s0["q_head"], s1["q_head"])
    assert any(v is not None and v > 10 for v in vals)  # it did compute errors
    # zero where the head fixates the hand
    q_arm = s1["q_arm"]
    assert body.visual_error_at(body.fixate(body.marker_position(q_arm)), q_arm) < 1e-6


def test_pybullet_reachable_at_marker_and_not_far_away():
    body = ICubPyBullet(1)
    for syn in body.info()["synergies"]:
        body._reset_posture(syn["q_arm"], syn["q_head"])
        here = body.fixate(body.marker_position())
        assert body.reachable(here)
    # vergence 3 deg fixates about 1.3 m away: beyond a 0.3 m arm
    assert not body.reachable([math.radians(3), -0.5, -0.4])
    # 0 vergence fixates no point at all
    assert not body.reachable([0.0, -0.5, -0.4])


def test_pybullet_task_boxes():
    body = ICubPyBullet(1)

    def frac(lo, hi, n):
        grid = itertools.product(*(np.linspace(lo[i], hi[i], n[i]) for i in range(3)))
        return np.mean([body.reachable(q) for q in grid])

    # the paper's reaching experiment draws only reachable targets: at least
    # 95 % of the reaching box (measured 99.75 % on a 5 x 9 x 9 grid)
    assert frac(*REACHING_BOX, (3, 5, 5)) >= 0.95
    # the reachable-space box must hold both (measured 64 % on 6 x 11 x 11)
    assert 0.4 <= frac(*REACHABLE_SPACE_BOX, (3, 5, 5)) <= 0.85
    lo, hi = body.target_region("reaching")
    assert np.allclose(lo, REACHING_BOX[0]) and np.allclose(hi, REACHING_BOX[1])
    # both boxes are inside the head's ranges (the gaze can fixate them)
    for lo, hi in (REACHING_BOX, REACHABLE_SPACE_BOX):
        assert np.all(lo >= body.head_ranges[:, 0]) and np.all(hi <= body.head_ranges[:, 1])
    with pytest.raises(ValueError, match="name"):
        body.target_region("elsewhere")


def test_pybullet_probes_and_synergies():
    body = ICubPyBullet(1)
    probes = body.ballistic_probes()
    assert len(probes) == 8
    for q in probes:
        assert np.all(q >= REACHING_BOX[0]) and np.all(q <= REACHING_BOX[1])
        assert body.reachable(q)
    info = body.info()
    assert len(info["synergies"]) == 4
    for syn in info["synergies"]:
        # each synergy's key fixates its hand (0.01 px: numerical noise only)
        assert body.visual_error_at(syn["q_head"], syn["q_arm"]) < 1e-2
    assert body.prepare_closed_loop_probe()
    s = body.sense()
    assert np.allclose(s["q_head"], box_centre(), atol=1e-9)
    # hand at the fixation point within the 3 mm IK tolerance: under 5 px
    assert body.visual_error_at(s["q_head"], s["q_arm"]) < 5.0
    assert body._target is None


def test_pybullet_perturbations():
    body = ICubPyBullet(1)
    q = body.sense()["q_arm"]
    m0 = body.marker_position(q)
    body.perturb({"kind": "marker_shift", "shift_m": [0.0, 0.06, 0.0]})
    assert abs(np.linalg.norm(body.marker_position(q) - m0) - 0.06) < 1e-9
    body.perturb({"kind": "marker_shift", "shift_m": [0.0, 0.0, 0.0]})
    assert np.linalg.norm(body.marker_position(q) - m0) < 1e-12
    # the visual rotation turns (x1, x2) and keeps the disparity x0
    body.place_target(box_centre() + np.array([0.0, 0.1, 0.05]))
    plain = ICubPyBullet(1, pixel_noise_px=0.0)
    rot = ICubPyBullet(1, pixel_noise_px=0.0)
    for b in (plain, rot):
        b.place_target(box_centre() + np.array([0.0, 0.1, 0.05]))
    rot.perturb({"kind": "visual_rotation", "angle_rad": math.pi / 4})
    for _ in range(40):
        plain.act(ZERO)
        rot.act(ZERO)
    fa, fb = plain.sense()["vision"]["target"], rot.sense()["vision"]["target"]
    xa, xb = plain.visual_state(fa["left"], fa["right"]), rot.visual_state(fb["left"], fb["right"])
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    assert xb[0] == pytest.approx(xa[0], abs=1e-9)
    assert np.allclose(xb[1:], [c * xa[1] - s * xa[2], s * xa[1] + c * xa[2]], atol=1e-9)
    with pytest.raises(ValueError, match="recalibration"):
        body.perturb({"kind": "recalibration", "seed": 1, "sigma": 0.1})
    with pytest.raises(ValueError, match="shift_m"):
        body.perturb({"kind": "marker_shift", "shift_m": [0.0, float("nan"), 0.0]})


def test_pybullet_save_load_state_resumes_the_same_stream():
    body = ICubPyBullet(3)
    body.place_target(box_centre())
    stream(body, 100, np.random.default_rng(1))
    snap = body.save_state()
    a = stream(body, 200, np.random.default_rng(2))
    other = ICubPyBullet(3)  # a fresh body, as in a resumed process
    other.load_state(snap)
    b = stream(other, 200, np.random.default_rng(2))
    # joint states restored exactly; Bullet's solver warm start is not in
    # the snapshot, so allow 1e-6 rad (measured: equal)
    assert same_stream(a, b, 1e-6)


def test_pybullet_bad_input_is_refused():
    with pytest.raises(ValueError, match="vision"):
        ICubPyBullet(1, vision="lidar")
    with pytest.raises(ValueError, match="seed"):
        ICubPyBullet(-1)
    with pytest.raises(ValueError, match="model"):
        ICubPyBullet(1, model="nao")
    with pytest.raises(ValueError, match="pixel_noise_px"):
        ICubPyBullet(1, pixel_noise_px=-0.5)
    body = ICubPyBullet(1)
    t0 = body.time()
    q0 = body.sense()["q_arm"]
    with pytest.raises(ValueError, match="qdot_arm"):
        body.act({"qdot_arm": [float("nan"), 0, 0, 0], "qdot_head": [0, 0, 0]})
    # the refused command held the body still for the tick
    assert body.time() == pytest.approx(t0 + body.dt)
    assert np.allclose(body.sense()["q_arm"], q0, atol=1e-5)


def test_pybullet_render_agrees_with_projection(capsys):
    body = ICubPyBullet(1, vision="render")
    t = time.perf_counter()
    rng = np.random.default_rng(5)
    lo, hi = REACHING_BOX
    for _ in range(4):
        q_head = lo + rng.random(3) * (hi - lo)
        q_arm, r = body.ik(body.fixation_point(q_head))
        assert r < REACH_TOLERANCE
        body._reset_posture(q_arm, q_head)
        body.place_target(q_head + np.array([0.0, 0.25, 0.2]))
        found = body._detect_render(body.cameras())
        for key, p in (("hand", body.marker_position()), ("target", body._target)):
            for side, uv in zip(("left", "right"), body.stereo(None, p)):
                got = found[key][side]
                # 3 px: the renderer's half-pixel convention and the centroid
                # of a shaded, partly occluded disc (measured: < 1.8 px)
                assert got is not None and math.hypot(got[0] - uv[0], got[1] - uv[1]) < 3.0, (key, side)
    with capsys.disabled():
        print(f"\nICubPyBullet render mode: {(time.perf_counter() - t) / 4 * 1e3:.0f} ms per stereo frame (with IK)")


def test_pybullet_step_cost_report(capsys):
    body = ICubPyBullet(1)
    body.place_target(box_centre())
    n = 400
    t = time.perf_counter()
    for _ in range(n):
        body.sense()
        body.act(ZERO)
    dt = (time.perf_counter() - t) / n
    with capsys.disabled():
        print(f"\nICubPyBullet projection mode: {dt * 1e3:.3f} ms per tick (sense + act)")
    assert body.time() == pytest.approx(n * body.dt)  # every act advanced one tick


def run_rows(out):
    import csv

    with open(out / "trials.csv") as f:
        return list(csv.DictReader(f))


def rms_ballistic(rows):
    e = [float(r["ballistic_error_px"]) for r in rows if r["ballistic_error_px"]]
    return math.sqrt(sum(x * x for x in e) / len(e))


def test_pybullet_autoreach_run_learns(tmp_path):
    import autoreach

    summary = autoreach.run(ICubPyBullet(1), trials=80, seed=1, out=tmp_path, progress=False)
    rows = run_rows(tmp_path)
    assert summary["trials"] == 80 and len(rows) == 80
    first, last = rows[:20], rows[-20:]
    # measured on seeds 1-3: the last 20 trials all succeed and their RMS
    # ballistic error is 0.32-0.46 of the first 20's (31-34 px -> 11-14 px);
    # 0.6 and 90 % leave room for another machine's floating point
    assert sum(r["success"] == "true" for r in last) >= 18
    assert rms_ballistic(last) < 0.6 * rms_ballistic(first)
    # ground truth columns come from the body's world methods
    assert all(r["target_reachable"] == "true" for r in rows[:10])


def test_pybullet_autoreach_run_resumes_to_the_same_files(tmp_path):
    import autoreach

    whole, cut = tmp_path / "whole", tmp_path / "cut"
    autoreach.run(ICubPyBullet(4), trials=16, seed=4, out=whole, progress=False)

    def ctrl_c_at_8(p):
        if p["trials_done"] == 8:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        autoreach.run(ICubPyBullet(4), trials=16, seed=4, out=cut, progress=ctrl_c_at_8)
    # the body's state comes back from the checkpoint (save_state/load_state),
    # not from its constructor: another seed gives the same files
    autoreach.run(ICubPyBullet(99), out=cut, resume=True, progress=False)
    assert (cut / "trials.csv").read_bytes() == (whole / "trials.csv").read_bytes()
