"""autoreach.run drives a body written in Python with the Rust runtime."""

import csv
import json
import math
import os
import sys

import numpy as np
import pytest

import autoreach

sys.path.insert(0, os.path.dirname(__file__))
from toy_body import ToyBody, ToyRobot  # noqa: E402


@pytest.fixture
def toy_config(tmp_path):
    # the toy's eyes verge at about 14 deg on its reaching box
    p = tmp_path / "toy.toml"
    p.write_text("[gaze]\nsearch_vergence_deg = 14.0\n")
    return p


def rows(out):
    with open(out / "trials.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_the_runtime_learns_to_reach_on_a_python_body(tmp_path, toy_config):
    out = tmp_path / "run"
    summary = autoreach.run(
        ToyBody(3),
        trials=160,
        seed=17,
        out=out,
        config=toy_config,
        progress=False,
        probes_at=[10, 160],
        closed_loop_probe=True,
    )
    assert summary["trials"] == 160
    assert (out / "summary.json").exists() and json.loads((out / "summary.json").read_text()) == {
        k: v for k, v in summary.items() if k != "probes"
    }
    r = rows(out)
    assert len(r) == 160
    # Learning, not luck: the ballistic error with the learned forward map
    # (last block) must be well under that of the synergies (first block):
    # at least halved, the bar the Rust toy body meets.
    b = summary["ballistic_error_px_by_block"]
    assert b[-1] < 0.5 * b[0], b
    # the reaches succeed once the maps are learned: the humanoid's bar
    # (>= 0.95 from trial 100 on) holds for any body the agent fits
    late = [x["success"] == "true" for x in r[100:]]
    assert sum(late) / len(late) >= 0.95
    # the ground truth came from the body's own simulator-only methods
    assert all(x["target_reachable"] == "true" for x in r)
    # the probes: the ballistic probe's error falls as the forward map is
    # learned, and the closed-loop test movement ran and mostly arrived
    probes = json.loads((out / "probes.json").read_text())
    first, last = probes["ballistic"]
    assert (first["trial"], last["trial"]) == (10, 160)
    assert last["rmse_px"] < first["rmse_px"], probes["ballistic"]
    cl = probes["closed_loop"]
    # 16 movements (8 goals and back); half arriving within 4 s each is
    # well below what a learned inverse map does (all of them on james)
    assert cl["movements"] == 16 and cl["reached"] >= 8, cl
    assert 1.0 <= cl["median_straightness"] < 2.0, cl
    assert summary["probes"] == probes


def test_the_same_seed_gives_the_same_files(tmp_path, toy_config):
    for name in ("a", "b"):
        autoreach.run(ToyBody(5), trials=25, seed=2, out=tmp_path / name, config=toy_config, progress=False)
    a, b = (tmp_path / "a" / "trials.csv").read_bytes(), (tmp_path / "b" / "trials.csv").read_bytes()
    assert a == b


def test_a_robot_without_ground_truth_still_learns_what_it_is_shown(tmp_path, toy_config):
    summary = autoreach.run(ToyRobot(4), trials=30, out=tmp_path, config=toy_config, progress=False)
    r = rows(tmp_path)
    assert summary["trials"] == 30
    assert all(x["target_reachable"] == "" and x["ballistic_error_px"] == "" for x in r)
    # the targets it records are the ones it fixated
    assert any(x["target_yaw_deg"] != "" for x in r)
    assert any(x["success"] == "true" for x in r)
    with pytest.raises(ValueError, match="simulator-only"):
        autoreach.run(ToyRobot(4), trials=3, out=tmp_path / "p", probes_at=[2], progress=False)


def test_ctrl_c_stops_with_a_checkpoint_and_resume_gives_the_same_files(tmp_path, toy_config):
    whole = tmp_path / "whole"
    autoreach.run(ToyBody(6), trials=30, seed=3, out=whole, config=toy_config, progress=False)

    def ctrl_c_at_12(p):
        if p["trials_done"] == 12:
            raise KeyboardInterrupt

    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt, match="stopped after 12 of 30 trials.*resume=True"):
        autoreach.run(ToyBody(6), trials=30, seed=3, out=cut, config=toy_config, progress=ctrl_c_at_12)
    assert (cut / "checkpoint.bin").exists() and not (cut / "summary.json").exists()
    assert len(rows(cut)) == 12
    # the body's state comes back from the checkpoint (save_state/load_state)
    autoreach.run(ToyBody(99), out=cut, resume=True, progress=False)
    assert (cut / "trials.csv").read_bytes() == (whole / "trials.csv").read_bytes()
    assert not (cut / "checkpoint.bin").exists()
    wall = ("wall_s", "tick_us_p50", "tick_us_p99", "agent_us_p99", "body_us_p99")
    strip = lambda d: {k: v for k, v in d.items() if k not in wall}  # noqa: E731
    assert strip(json.loads((cut / "summary.json").read_text())) == strip(json.loads((whole / "summary.json").read_text()))
    with pytest.raises(ValueError, match="do not pass trials"):
        autoreach.run(ToyBody(6), trials=30, out=cut, resume=True)


def test_ctrl_c_inside_the_body_also_stops_cleanly(tmp_path, toy_config):
    # the interrupted tick's command is not applied (the body raised before
    # applying it); the run ends after that trial with a checkpoint
    with pytest.raises(KeyboardInterrupt, match="resume=True"):
        autoreach.run(ToyBody(6, interrupt_at_tick=5000), trials=30, out=tmp_path, config=toy_config, progress=False)
    assert (tmp_path / "checkpoint.bin").exists()
    assert 0 < len(rows(tmp_path)) < 30
    summary = autoreach.run(ToyBody(6), out=tmp_path, resume=True, progress=False)
    assert summary["trials"] == 30 and len(rows(tmp_path)) == 30


def test_an_exception_in_the_body_ends_the_run_at_once_and_is_raised(tmp_path, toy_config):
    body = ToyBody(7, fail_at_tick=700)
    with pytest.raises(RuntimeError, match="connection lost"):
        autoreach.run(body, trials=100, out=tmp_path, config=toy_config, progress=False)
    # stopped at the failing tick: nothing more was asked of the body
    assert body.tick == 700


class Broken(ToyBody):
    def __init__(self, seed, info=None, sense=None):
        super().__init__(seed)
        self._info_patch, self._sense_patch = info or {}, sense or {}

    def info(self):
        d = super().info()
        for k, v in self._info_patch.items():
            if v is None:
                del d[k]
            else:
                d[k] = v
        return d

    def sense(self):
        d = super().sense()
        d.update(self._sense_patch)
        return d


@pytest.mark.parametrize(
    "info, message",
    [
        ({"arm_ranges": None}, r"info\(\) has no key 'arm_ranges'"),
        ({"control_dt": -1.0}, r"info\(\)\['control_dt'\] must be in \(0, 1\] s, got -1"),
        ({"gaze_sign": [1, 0.5, -1]}, r"info\(\)\['gaze_sign'\]\[1\] must be 1 or -1, got 0.5"),
        ({"arm_max_velocity": [1, 1, 1]}, r"info\(\)\['arm_max_velocity'\] must have 4 elements, got 3"),
        ({"head_ranges": [[0, 1], [1, 0], [0, 1]]}, r"info\(\)\['head_ranges'\]\[1\]"),
        ({"synergies": []}, r"info\(\)\['synergies'\] must hold at least one posture"),
        ({"arm_max_velocity": [1, 1, float("nan"), 1]}, r"\[2\] must be finite, got NaN"),
    ],
)
def test_a_malformed_info_is_refused_with_what_and_why(tmp_path, info, message):
    with pytest.raises(autoreach.BodyProtocolError, match=message):
        autoreach.run(Broken(1, info=info), trials=2, out=tmp_path, progress=False)
    assert not (tmp_path / "trials.csv").exists()


def test_a_malformed_observation_ends_the_run_with_what_and_why(tmp_path, toy_config):
    with pytest.raises(autoreach.BodyProtocolError, match=r"sense\(\)\['q_arm'\] must have 4 elements, got 3"):
        autoreach.run(Broken(1, sense={"q_arm": [0.0, 0.0, 0.0]}), trials=2, out=tmp_path, config=toy_config, progress=False)


def test_bad_arguments_are_refused_before_anything_runs(tmp_path):
    with pytest.raises(TypeError, match=r"object has no info\(\), sense\(\), act\(\)"):
        autoreach.run(object(), out=tmp_path)
    with pytest.raises(ValueError, match='targets must be "reaching" or "reachable_space", got "far"'):
        autoreach.run(ToyBody(1), targets="far", out=tmp_path)
    with pytest.raises(ValueError, match="learner must be one of"):
        autoreach.run(ToyBody(1), learner="svm", out=tmp_path)
    with pytest.raises(ValueError, match="trials must be at least 1"):
        autoreach.run(ToyBody(1), trials=0, out=tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text("[gaze]\nbandwidth = -3\n")
    with pytest.raises(ValueError, match="invalid config"):
        autoreach.run(ToyBody(1), config=bad, out=tmp_path)


def test_progress_reaches_a_callback(tmp_path, toy_config):
    seen = []
    autoreach.run(ToyBody(2), trials=5, out=tmp_path, config=toy_config, progress=seen.append)
    assert [s["trials_done"] for s in seen] == [1, 2, 3, 4, 5]
    assert all(s["trials"] == 5 and 0 <= s["success_rate"] <= 1 for s in seen)


def disc(img, c, r, rgb):
    h, w, _ = img.shape
    yy, xx = np.mgrid[0:h, 0:w]
    img[(xx + 0.5 - c[0]) ** 2 + (yy + 0.5 - c[1]) ** 2 <= r * r] = rgb


def test_segment_finds_both_balls_relative_to_the_principal_point():
    img = np.full((240, 320, 3), 110, dtype=np.uint8)
    disc(img, (100.3, 80.7), 12, (30, 200, 40))
    disc(img, (220.0, 150.0), 15, (210, 30, 30))
    found = autoreach.segment(img)
    # a whole disc's centre comes back to within a pixel's quantisation
    assert math.dist(found["hand"], (100.3 - 160, 80.7 - 120)) < 0.5, found
    assert math.dist(found["target"], (220.0 - 160, 150.0 - 120)) < 0.5, found
    rgba = np.concatenate([img, np.full((240, 320, 1), 255, np.uint8)], axis=2)
    assert autoreach.segment(rgba, principal_point=(0.0, 0.0))["target"] == pytest.approx((220.0, 150.0), abs=0.5)
    assert autoreach.segment(np.full((240, 320, 3), 110, np.uint8)) == {"hand": None, "target": None}
    with pytest.raises(ValueError, match=r"shape \(height, width, 3 or 4\), got \[240, 320, 2\]"):
        autoreach.segment(np.zeros((240, 320, 2), np.uint8))
