"""Shared helpers for the tests: seeded synthetic scenarios."""

from __future__ import annotations

import numpy as np

from safeplan.pose import Feature, compute_pose_bounds
from safeplan.pose.synthetic import box_features, random_pose

FEATURE_SETS = {
    "faces": ["face"] * 6,
    "faces+edges": ["face"] * 3 + ["edge"] * 3,
    "vertices": ["vertex"] * 4,
    "mixed": ["face", "face", "edge", "vertex", "face_point", "edge_point"],
}


HALF_DEGREE = np.radians(0.5)


def random_box_case(seed: int, kinds, err_m=1e-3, err_rad=HALF_DEGREE):
    """(true pose, features, box size) of a seeded random box sensed at ``kinds``."""
    rng = np.random.default_rng(seed)
    size = rng.uniform(0.03, 0.3, 3)
    pose = random_pose(rng)
    specs = box_features(rng, size, pose, kinds, err_m, err_rad)
    return pose, [Feature.from_dict(s, i) for i, s in enumerate(specs)], size


def bounds_for(seed: int, kinds, **kw):
    pose, feats, size = random_box_case(seed, kinds, **kw)
    pb = compute_pose_bounds(feats, length_scale=float(np.linalg.norm(size) / 2))
    return pose, pb
