"""Regenerate the shared pose-scenario fixtures of this folder (seeded, deterministic).

Run from the repository root: ``python tests/data/pose/generate.py``. The files
are small and checked in; the tests never run this script.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from safeplan.pose.charts import Pose
from safeplan.pose.rotations import exp_so3
from safeplan.pose.synthetic import box_features, random_pose

HERE = Path(__file__).resolve().parent
SIZE = [0.12, 0.08, 0.05]


def _rounded(obj):
    if isinstance(obj, float):
        return round(float(obj), 10)
    if isinstance(obj, list):
        return [_rounded(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _rounded(v) for k, v in obj.items()}
    return obj


def _write_json(name: str, doc: dict) -> None:
    (HERE / name).write_text(json.dumps(_rounded(doc), indent=1) + "\n", encoding="utf-8")


def _planar() -> dict:
    """A 0.12 x 0.08 rectangle at (0.5, 0.2), 0.3 rad, sensed by vertices and edges (se2)."""
    rng = np.random.default_rng(7)
    th = 0.3
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    t = np.array([0.5, 0.2])
    e = 1e-3
    feats = []
    for u in ([0.06, 0.04], [-0.06, 0.04]):
        p = R @ np.array(u) + t + rng.uniform(-0.5, 0.5, 2) * e
        spec = {"kind": "vertex", "model": {"point": u}, "point": p.tolist()}
        feats.append({**spec, "bounds": {"position": [e, e]}})  # a box, as drawn
    # bottom edge y = -0.04 with direction x (sensed direction exact), right edge point-only
    u, m = np.array([0.0, -0.04]), np.array([1.0, 0.0])
    p = R @ (u + 0.02 * m) + t
    feats.append(
        {
            "kind": "edge",
            "model": {"point": u.tolist(), "direction": m.tolist()},
            "point": p.tolist(),
            "direction": (R @ m).tolist(),
            "bounds": {"position": e, "tilt": 0.01},
        }
    )
    u, m = np.array([0.06, 0.0]), np.array([0.0, 1.0])
    p = R @ (u - 0.01 * m) + t
    feats.append(
        {
            "kind": "edge",
            "model": {"point": u.tolist(), "direction": m.tolist()},
            "point": p.tolist(),
            "bounds": {"position": e},
        }
    )
    return {"space": "se2", "features": feats}


def main() -> None:
    # seed 0: a redundant set whose least-squares nominal fits every datum (no warning)
    rng = np.random.default_rng(0)
    pose = random_pose(rng)
    box = box_features(rng, SIZE, pose, ["face"] * 6 + ["edge"] * 2)
    doc = {"space": "se3", "chart": "local", "object": {"box": {"size": SIZE}}, "features": box}
    _write_json("box_faces_edges.json", doc)
    (HERE / "box_faces_edges.yaml").write_text(
        yaml.safe_dump(_rounded(doc), sort_keys=False), encoding="utf-8"
    )

    rng = np.random.default_rng(1)
    mixed = box_features(rng, SIZE, random_pose(rng), ["face", "edge", "vertex", "face_point"])
    _write_json("box_mixed.json", {"object": {"box": {"size": SIZE}}, "features": mixed})

    # a single top face sensed exactly level: dz, wx, wy bounded; dx, dy, wz free
    single = {
        "kind": "face",
        "model": {"normal": [0, 0, 1], "offset": 0.025},
        "point": [0.0, 0.0, 0.225],
        "normal": [0, 0, 1],
        "bounds": {"offset": 0.001, "tilt": [0.01, 0.01]},  # a box about x and y
        "tilt_axis": [0, 1, 0],
    }
    _write_json("single_face.json", {"features": [single]})

    # orientation 1 degree from the identity: euler_zyz theta ~ 1 deg (near its singularity)
    rng = np.random.default_rng(2)
    near = Pose(exp_so3(np.array([0.0, np.radians(1.0), 0.0])), np.array([0.4, 0.0, 0.3]))
    feats = box_features(rng, SIZE, near, ["face"] * 3 + ["edge", "vertex"])
    _write_json("euler_near_singular.json", {"chart": "euler_zyz", "features": feats})

    # two parallel faces of a 5 cm thick box sensed 10 cm apart with 1 mm bounds
    top = {
        "kind": "face",
        "model": {"normal": [0, 0, 1], "offset": 0.025},
        "point": [0.0, 0.0, 0.125],
        "normal": [0, 0, 1],
        "bounds": {"offset": 0.001, "tilt": 0.01},
    }
    bottom = {
        "kind": "face",
        "model": {"normal": [0, 0, -1], "offset": 0.025},
        "point": [0.0, 0.0, 0.025],
        "normal": [0, 0, -1],
        "bounds": {"offset": 0.001, "tilt": 0.01},
    }
    _write_json("inconsistent_parallel_faces.json", {"features": [top, bottom]})

    _write_json("planar.json", _planar())


if __name__ == "__main__":
    main()
