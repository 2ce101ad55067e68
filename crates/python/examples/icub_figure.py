"""The figures of an iCub-in-PyBullet run (docs/icub-pybullet.md):

    python crates/python/examples/icub_figure.py RUN_DIR [RUN_DIR ...] [--out DIR]

For runs written by `autoreach.run` on `ICubPyBullet` (with `probes_at`),
writes `DIR/icub_learning.svg` (success rate per block of 50 trials and the
ballistic probe's RMSE at each stage, one line per run) and
`DIR/icub_scene.png` (the robot from the front, its hand at a target it
reached, beside what its two eyes see). Nothing but numpy and PyBullet.
"""

import argparse
import csv
import json
import math
import struct
import zlib
from pathlib import Path

import numpy as np


def write_png(path, rgb):
    """An 8-bit RGB PNG, without an imaging library."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(kind, data):
        c = kind + data
        return struct.pack(">I", len(data)) + c + struct.pack(">I", zlib.crc32(c) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    Path(path).write_bytes(png)


def run_series(run):
    rows = list(csv.DictReader(open(run / "trials.csv")))
    blocks = [rows[i:i + 50] for i in range(0, len(rows), 50)]
    success = [(50 * (k + 1), sum(r["success"] == "true" for r in b) / len(b)) for k, b in enumerate(blocks)]
    probes = json.loads((run / "probes.json").read_text())["ballistic"]
    rmse = [(p["trial"], p["rmse_px"]) for p in probes if p["rmse_px"] is not None]
    return success, rmse


def svg_panel(x0, y0, w, h, title, ylabel, ymax, xmax, series, colours, fmt):
    out = [f'<g transform="translate({x0},{y0})">',
           f'<text x="{w / 2}" y="-12" text-anchor="middle" font-size="15">{title}</text>',
           f'<rect x="0" y="0" width="{w}" height="{h}" fill="none" stroke="#444"/>',
           f'<text x="-48" y="{h / 2}" transform="rotate(-90 -48 {h / 2})" text-anchor="middle" font-size="13">{ylabel}</text>',
           f'<text x="{w / 2}" y="{h + 36}" text-anchor="middle" font-size="13">trials</text>']
    for k in range(5):
        v = ymax * k / 4
        y = h - h * k / 4
        out.append(f'<line x1="0" x2="{w}" y1="{y}" y2="{y}" stroke="#ddd"/>')
        out.append(f'<text x="-6" y="{y + 4}" text-anchor="end" font-size="12">{fmt(v)}</text>')
    for t in range(0, int(xmax) + 1, 300):
        x = w * t / xmax
        out.append(f'<text x="{x}" y="{h + 17}" text-anchor="middle" font-size="12">{t}</text>')
    for pts, colour in zip(series, colours):
        path = " ".join(f"{w * t / xmax:.1f},{h - h * min(v, ymax) / ymax:.1f}" for t, v in pts)
        out.append(f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="2"/>')
        for t, v in pts:
            out.append(f'<circle cx="{w * t / xmax:.1f}" cy="{h - h * min(v, ymax) / ymax:.1f}" r="3" fill="{colour}"/>')
    out.append("</g>")
    return out


def learning_svg(runs, path):
    colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"]
    data = [run_series(r) for r in runs]
    xmax = max(max(t for t, _ in s) for s, _ in data)
    ymax = max(max(v for _, v in r) for _, r in data)
    ymax = 5 * math.ceil(ymax / 5)
    parts = ['<svg xmlns="http://www.w3.org/2000/svg" width="900" height="310" font-family="DejaVu Sans, sans-serif">',
             '<rect width="900" height="310" fill="white"/>']
    parts += svg_panel(80, 40, 330, 220, "success per block of 50 trials", "success rate", 1.0, xmax,
                       [s for s, _ in data], colours, lambda v: f"{v:.2f}")
    parts += svg_panel(520, 40, 330, 220, "ballistic probe RMSE (8 head configurations)", "px", ymax, xmax,
                       [r for _, r in data], colours, lambda v: f"{v:.0f}")
    for k, run in enumerate(runs):
        parts.append(f'<text x="{520 + 250}" y="{40 + 18 + 16 * k}" font-size="12" fill="{colours[k]}">{run.name}</text>')
    parts.append("</svg>")
    Path(path).write_text("\n".join(parts) + "\n")


def scene_png(path):
    import pybullet as p
    from autoreach.bodies.pybullet_icub import ICubPyBullet

    body = ICubPyBullet(1)
    lo, hi = (np.asarray(b) for b in body.target_region("reaching"))
    q_head = lo + (hi - lo) * np.array([0.5, 0.35, 0.6])
    body.place_target(q_head)
    target = body.fixation_point(q_head)
    # the hand just beside the target, as at the end of a reach
    q_arm, _ = body.ik(target + np.array([0.0, -0.035, -0.01]))
    body._reset_posture(q_arm, q_head)
    eyes = body.render()
    view = p.computeViewMatrix(cameraEyePosition=[-0.85, 0.35, 0.45], cameraTargetPosition=[-0.05, 0.1, 0.28],
                               cameraUpVector=[0, 0, 1])
    proj = p.computeProjectionMatrixFOV(fov=36, aspect=640 / 480, nearVal=0.05, farVal=5.0)
    _, _, rgba, _, _ = p.getCameraImage(640, 480, view, proj, renderer=p.ER_TINY_RENDERER,
                                        physicsClientId=body._cid)
    front = np.reshape(np.asarray(rgba, dtype=np.uint8), (480, 640, 4))[:, :, :3]
    canvas = np.full((480, 640 + 8 + 320, 3), 255, np.uint8)
    canvas[:, :640] = front
    canvas[:240, 648:] = eyes[0]
    canvas[240:, 648:] = eyes[1]
    write_png(path, canvas)
    body.close()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, default=Path("."))
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    learning_svg(a.runs, a.out / "icub_learning.svg")
    scene_png(a.out / "icub_scene.png")
    print(f"wrote {a.out / 'icub_learning.svg'} and {a.out / 'icub_scene.png'}")


if __name__ == "__main__":
    main()
