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


def as_boxes(specs: list[dict], rng: np.random.Generator) -> list[dict]:
    """The specs with their cone / disk / ball bounds widened to boxes about random axes.

    Each box's half-widths are 1 and 1.5 times the norm bound, so data drawn in the
    cone / disk / ball stay consistent.
    """
    out = []
    for s in specs:
        s = {**s, "bounds": dict(s["bounds"])}
        for name, field in (("tilt", "tilt_axis"), ("position", "offset_axis")):
            e = s["bounds"].get(name)
            if e is None:
                continue
            if s["kind"] == "vertex":
                s["bounds"][name] = [e, 1.5 * e, 1.2 * e]
            else:
                s["bounds"][name] = [e, 1.5 * e]
                s[field] = rng.normal(size=3).tolist()
        out.append(s)
    return out


def random_box_case(seed: int, kinds, err_m=1e-3, err_rad=HALF_DEGREE, boxes: bool = False):
    """(true pose, features, box size) of a seeded random box sensed at ``kinds``.

    ``boxes``: bounds as boxes about random named axes (:func:`as_boxes`), not norms.
    """
    rng = np.random.default_rng(seed)
    size = rng.uniform(0.03, 0.3, 3)
    pose = random_pose(rng)
    specs = box_features(rng, size, pose, kinds, err_m, err_rad)
    if boxes:
        specs = as_boxes(specs, rng)
    return pose, [Feature.from_dict(s, i) for i, s in enumerate(specs)], size


def bounds_for(seed: int, kinds, **kw):
    pose, feats, size = random_box_case(seed, kinds, **kw)
    pb = compute_pose_bounds(feats, length_scale=float(np.linalg.norm(size) / 2))
    return pose, pb
