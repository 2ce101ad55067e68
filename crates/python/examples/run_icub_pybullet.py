"""Lifelong reaching on iCub in PyBullet (docs/icub-pybullet.md).

    python crates/python/examples/run_icub_pybullet.py [TRIALS] [SEED] [projection|render] [OUT]

Runs `autoreach.run` on `ICubPyBullet` (default 80 trials, seed 1,
projection vision, output folder icub-pybullet-out) and prints the success
rate and the RMS ballistic error (px) of the first and the last 20 trials.
"""

import csv
import math
import sys

import autoreach
from autoreach.bodies.pybullet_icub import ICubPyBullet


def block(rows):
    errors = [float(r["ballistic_error_px"]) for r in rows if r["ballistic_error_px"]]
    success = sum(r["success"] == "true" for r in rows) / len(rows)
    rms = math.sqrt(sum(e * e for e in errors) / len(errors)) if errors else float("nan")
    return success, rms


def main():
    trials = int(sys.argv[1]) if len(sys.argv) > 1 else 80
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    vision = sys.argv[3] if len(sys.argv) > 3 else "projection"
    out = sys.argv[4] if len(sys.argv) > 4 else "icub-pybullet-out"
    summary = autoreach.run(ICubPyBullet(seed, vision=vision), trials, seed=seed, out=out)
    with open(f"{out}/trials.csv") as f:
        rows = list(csv.DictReader(f))
    n = min(20, len(rows))
    for name, part in (("first", rows[:n]), ("last", rows[-n:])):
        success, rms = block(part)
        print(f"{name} {n} trials: success {success:.0%}, ballistic error RMS {rms:.1f} px")
    print(f"all {len(rows)}: success {summary['success_rate']:.1%}, {summary['wall_s']:.0f} s wall for {summary['body_time_s']:.0f} s of body time")


if __name__ == "__main__":
    main()
