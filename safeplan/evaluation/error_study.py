"""The report's missing error study: coverage and tightness against sensor error size.

For seeded random objects (boxes, faceted cylinders, a non-convex L-bracket),
true poses and feature sets, each datum is perturbed inside its bounds and the
pose stage run. A trial records:

* ``covered``: the true pose lies in the linearised polytope (``A x <= b`` within
  1e-9 of each row's half-width) — the first-order claim itself;
* ``covered_margin``: along 200 directions the true posed object reaches no
  further than the nominal one plus ``margin(d)`` (linear part + rotation
  remainder) — the claim the collision checks rely on;
* ``empty``: the linearised prisms did not intersect (counted as not covered);
* tightness (a subset of trials): polytope extents against the spread of poses
  sampled from the exact (non-linearised) consistent set, and margins against
  the largest sampled reach.
"""

from __future__ import annotations

import numpy as np

from safeplan.errors import InconsistentDataError
from safeplan.pose import Feature, compute_pose_bounds
from safeplan.pose.sampling import sample_consistent_poses
from safeplan.pose.synthetic import (
    box_features,
    l_bracket_mesh,
    polyhedron_features,
    random_pose,
)

__all__ = ["ERROR_LEVELS_MM", "FEATURE_SETS", "OBJECTS", "error_trial", "summarise", "trial_params"]

OBJECTS = ("box", "cylinder", "bracket")
FEATURE_SETS = {
    "faces": ["face"] * 5,
    "faces+edges": ["face"] * 3 + ["edge"] * 2,
    "vertices": ["vertex"] * 4,
    "mixed": ["face", "face", "edge", "vertex", "face_point", "edge_point"],
}
#: position error bounds (mm); tilt bounds are half as many degrees
ERROR_LEVELS_MM = (0.1, 0.3, 1.0, 3.0, 10.0)
_COVER_SLACK = 1e-9
_N_DIRECTIONS = 200


def _object(rng: np.random.Generator, kind: str):
    """(shape, mesh vertices, mesh faces or None) of a random object of ``kind``."""
    from safeplan.geometry.shapes import Box, Mesh

    if kind == "box":
        size = rng.uniform(0.03, 0.3, 3)
        return Box(tuple(size)), size, None
    if kind == "cylinder":
        import trimesh

        m = trimesh.creation.cylinder(
            radius=float(rng.uniform(0.02, 0.1)), height=float(rng.uniform(0.05, 0.3)), sections=16
        )
        return Mesh(m.vertices, m.faces, source="faceted cylinder"), m.vertices, m.faces
    if kind == "bracket":
        s = float(rng.uniform(0.5, 2.0))
        V, F = l_bracket_mesh()
        V = V * s
        return Mesh(V, F, source="L-bracket"), V, F
    raise ValueError(f"unknown object {kind!r}; accepted: {OBJECTS}")


def trial_params(trials: int, tightness_trials: int, levels=ERROR_LEVELS_MM) -> list[dict]:
    """Every trial's parameters; the seed is unique per trial and fixes it entirely."""
    out = []
    seed = 0
    for obj in OBJECTS:
        for fs in FEATURE_SETS:
            for err in levels:
                for t in range(trials):
                    out.append(
                        {
                            "object": obj,
                            "features": fs,
                            "error_mm": float(err),
                            "seed": seed,
                            "tightness": t < tightness_trials,
                        }
                    )
                    seed += 1
    return out


def _reach(shape, R, t, D) -> np.ndarray:
    """Support of the posed shape along unit directions D (k, 3)."""
    return np.atleast_1d(shape.support(D @ R)) + D @ t


def error_trial(p: dict) -> dict:
    """One seeded trial of the error study (see the module docstring)."""
    from safeplan.margins.margin import MarginModel, fibonacci_directions

    rng = np.random.default_rng(p["seed"])
    shape, V, F = _object(rng, p["object"])
    true = random_pose(rng)
    kinds = FEATURE_SETS[p["features"]]
    err_m = p["error_mm"] * 1e-3
    err_rad = np.radians(p["error_mm"] * 0.5)
    if F is None:
        specs = box_features(rng, V, true, kinds, err_m, err_rad)
    else:
        specs = polyhedron_features(rng, V, F, true, kinds, err_m, err_rad)
    feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]
    out = {k: p[k] for k in ("object", "features", "error_mm", "seed")}
    try:
        # the study measures the report's first-order polytope (its coverage is the
        # question); the guaranteed one is checked in tests/test_enclosure.py
        pb = compute_pose_bounds(
            feats, length_scale=float(shape.radius_m), method=p.get("method", "first_order")
        )
        P = pb.polytope
    except InconsistentDataError:
        out.update(empty=True, covered=False, covered_margin=False)
        return out
    x = pb.chart("local").coords(true.rotation[None], true.position[None])[0]
    half = np.abs(P.b - P.A @ P.x_nominal)
    violation = float(np.max((P.A @ x - P.b) / half))
    out.update(empty=False, covered=violation <= _COVER_SLACK, violation=violation)
    if not P.bounded:
        # the data leave a pose direction free: reported as such, not scored as coverage
        out.update(covered_margin=False, unbounded=True)
        return out
    model = MarginModel.build(P, shape, pb.nominal.rotation)
    D = fibonacci_directions(_N_DIRECTIONS)
    rep = model.margin(D)
    nom = _reach(shape, pb.nominal.rotation, pb.nominal.position, D)
    reach = _reach(shape, true.rotation, true.position, D) - nom
    out["covered_margin"] = bool(np.all(reach <= rep.margin_m + 1e-12))
    out["covered_linear_margin"] = bool(np.all(reach <= rep.linear_m + 1e-12))
    out["padding_m"] = float(model.padding.padding_m)
    if p.get("tightness"):
        poses = sample_consistent_poses(pb, 200, rng)
        if len(poses) >= 20:
            R = np.array([q.rotation for q in poses])
            t = np.array([q.position for q in poses])
            X = pb.chart("local").coords(R, t)
            width = X.max(0) - X.min(0)
            ext = P.extents()
            ext_w = ext[:, 1] - ext[:, 0]
            out["extent_ratio"] = float(np.median(ext_w / np.maximum(width, 1e-15)))
            sampled = np.max(
                [_reach(shape, q.rotation, q.position, D) - nom for q in poses], axis=0
            )
            ok = sampled > 1e-6
            out["margin_ratio"] = (
                float(np.median(rep.margin_m[ok] / sampled[ok])) if ok.any() else None
            )
            out["margin_exceeded"] = bool(np.any(sampled > rep.margin_m + 1e-12))
    return out


def summarise(results: list[dict]) -> dict:
    """Per (object, feature set, error) cell: coverage, tightness; and the breakdown errors."""
    cells: dict[tuple, list[dict]] = {}
    for r in results:
        cells.setdefault((r["object"], r["features"], r["error_mm"]), []).append(r)
    rows = []
    for (obj, fs, err), rs_all in sorted(cells.items()):
        # trials whose data leave a direction free are counted apart (no bounded claim)
        rs = [r for r in rs_all if not r.get("unbounded")]
        n = max(len(rs), 1)
        row = {
            "object": obj,
            "features": fs,
            "error_mm": err,
            "error_deg": err * 0.5,
            "trials": len(rs_all),
            "unbounded": (len(rs_all) - len(rs)) / len(rs_all),
            "coverage": sum(r["covered"] for r in rs) / n,
            "coverage_margin": sum(bool(r.get("covered_margin")) for r in rs) / n,
            "empty": sum(bool(r.get("empty")) for r in rs) / n,
        }
        er = [r["extent_ratio"] for r in rs if r.get("extent_ratio") is not None]
        mr = [r["margin_ratio"] for r in rs if r.get("margin_ratio") is not None]
        row["extent_ratio_median"] = float(np.median(er)) if er else None
        row["margin_ratio_median"] = float(np.median(mr)) if mr else None
        row["margin_exceeded"] = sum(bool(r.get("margin_exceeded")) for r in rs)
        rows.append(row)
    breakdown = {}
    for fs in FEATURE_SETS:
        first = None
        for err in sorted({r["error_mm"] for r in rows}):
            sel = [r for r in rows if r["features"] == fs and r["error_mm"] == err]
            if not sel:
                continue
            w = [r["trials"] * (1 - r["unbounded"]) for r in sel]
            cov = sum(r["coverage"] * wi for r, wi in zip(sel, w, strict=True)) / max(sum(w), 1)
            if cov < 0.999:
                first = err
                break
        breakdown[fs] = first
    return {"cells": rows, "first_below_99_9_mm": breakdown}
