"""Write the sensed-obstacle data: ``python tests/data/sensed/make_data.py`` (repository root).

- tests/data/sensed/fixture_contacts.json: a 0.20 x 0.15 x 0.10 m fixture block on the
  table, turned 20 deg about z, located by seven probe contacts (1 mm, 0.5 deg);
- tests/data/sensed/held_box.json: the demo's 0.12 x 0.08 x 0.05 m box 35 mm above it,
  known from six contacts, world frame;
- safeplan/data/tasks/probed_post.contacts.json: a 0.10 x 0.10 x 0.30 m post on the
  demo's table, in the demo path's way, located by seven probe contacts.
"""

import json
from pathlib import Path

import numpy as np

from safeplan.pose.charts import Pose
from safeplan.pose.rotations import exp_so3
from safeplan.pose.synthetic import box_features

HERE = Path("tests/data/sensed")
TASKS = Path("safeplan/data/tasks")
PROBE = ["face", "face", "face", "face_point", "face_point", "edge", "vertex"]


def write(path: Path, description: str, feats, obj=None) -> None:
    doc = {"space": "se3", "frame": "world", "description": description}
    if obj is not None:
        doc["object"] = obj
    doc["features"] = feats
    path.write_text(json.dumps(doc, indent=1) + "\n")


def main() -> None:
    rng = np.random.default_rng(7)
    size = [0.20, 0.15, 0.10]
    pose = Pose(exp_so3(np.array([0.0, 0.0, np.radians(20.0)])), np.array([0.60, 0.10, 0.45]))
    write(
        HERE / "fixture_contacts.json",
        "fixture block located by seven probe contacts (1 mm, 0.5 deg), world frame",
        box_features(rng, size, pose, PROBE, 1e-3, np.radians(0.5)),
        {"box": {"size": size}},
    )
    size = [0.12, 0.08, 0.05]
    pose = Pose(exp_so3(np.array([0.0, 0.0, np.radians(-10.0)])), np.array([0.60, 0.10, 0.56]))
    kinds = ["face"] * 3 + ["edge", "vertex", "face_point"]
    write(
        HERE / "held_box.json",
        "box held 0.56 m up: six contacts (1 mm, 0.5 deg), world frame",
        box_features(rng, size, pose, kinds, 1e-3, np.radians(0.5)),
        {"box": {"size": size}},
    )
    rng = np.random.default_rng(11)
    pose = Pose(exp_so3(np.array([0.0, 0.0, np.radians(15.0)])), np.array([0.50, 0.02, 0.55]))
    kinds = ["face"] * 4 + ["face_point", "edge", "vertex"]
    write(
        TASKS / "probed_post.contacts.json",
        "a post on the table located by seven probe contacts (1 mm, 0.5 deg), world frame",
        box_features(rng, [0.10, 0.10, 0.30], pose, kinds, 1e-3, np.radians(0.5)),
    )


if __name__ == "__main__":
    main()
