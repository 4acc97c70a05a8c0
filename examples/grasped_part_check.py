"""Stand-alone clearance check of a part known from a few noisy contacts.

Run from the repository root:  python examples/grasped_part_check.py
"""

from pathlib import Path

import numpy as np

from safeplan.collision import check_clearance, scene_from_dict
from safeplan.io import scenario_from_dict
from safeplan.margins import MarginModel
from safeplan.pose import Pose, box_features, compute_pose_bounds

# 1. a box (20 x 10 x 6 cm) lying on a table, touched at three faces and a corner
rng = np.random.default_rng(4)
size = [0.2, 0.1, 0.06]
true_pose = Pose(np.eye(3), np.array([0.5, 0.0, 0.33]))
features = box_features(
    rng, size, true_pose, ["face", "face", "face", "vertex"], 1e-3, np.radians(0.5)
)
doc = {"space": "se3", "object": {"box": {"size": size}}, "features": features}

scenario = scenario_from_dict(doc, Path("."))
bounds = compute_pose_bounds(scenario)
print("nominal position [mm]:", ", ".join(f"{v:.2f}" for v in bounds.nominal.position * 1000))
print(
    "extents (deviation) dx dy dz [mm]:",
    np.round(bounds.deviation_extents()[:3] * 1000, 2).tolist(),
)

# 2. directional margins against a scalar pad
model = MarginModel.build(bounds.polytope, scenario.object_shape, bounds.nominal.rotation)
up = model.margin([0, 0, 1])
print(
    f"margin straight up: {up.margin_m[0] * 1000:.2f} mm; "
    f"scalar padding: {model.padding.padding_m * 1000:.2f} mm"
)

# 3. is a shelf board 2 mm above the part's nominal top clear for every pose the data allow?
top = float(bounds.nominal.position[2] + model.nominal_support([[0, 0, 1]])[0])
scene = scene_from_dict(
    {
        "obstacles": [
            {
                "name": "shelf",
                "box": {"size": [0.6, 0.4, 0.02]},
                "position": [0.5, 0.0, top + 0.002 + 0.01],
            }
        ]
    }
)
report = check_clearance(model, bounds.nominal.homogeneous(), scene)
for ob in report.obstacles:
    print(
        f"{ob.name}: gap {ob.gap_m * 1000:.2f} mm, margin {ob.margin_m * 1000:.2f} mm "
        f"-> {ob.status} (decided by the {ob.decided_by} test)"
    )
print("SAFE" if report.safe else "NOT PROVEN SAFE")
