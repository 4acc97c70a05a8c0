"""The report's missing error study: both pose-bound methods against sensor error size.

For seeded random objects (boxes, faceted cylinders, a non-convex L-bracket;
apart from them a round cylinder sensed on its curved side, ``CURVED_OBJECTS``),
true poses and feature sets, each datum is perturbed inside its bounds and the
pose stage run once. Both polytopes are then built from the same data: the
report's first-order one (``PoseBounds.first_order_polytope``) and the guaranteed
one (``method="rigorous"``, the default). Keys prefixed ``fo_`` describe the first,
``rig_`` the second. Every trial records:

* ``fo_status``: ``"ok"``, ``"unbounded"`` (the data leave a pose direction free)
  or ``"empty"`` (the linearised prisms did not intersect);
  ``rig_status``: ``"ok"``, ``"unbounded"``, ``"refused"`` (the trust-region
  iteration did not close: :class:`~safeplan.errors.EnclosureError`) or
  ``"inconsistent"`` (:class:`~safeplan.errors.InconsistentDataError`); a refusal
  names the feature whose remainder grows fastest (``rig_refused_feature``);
* ``fo_covered``: the true pose lies in the first-order polytope within 1e-9 of each
  row's half-width (the report's claim itself); ``rig_covered``: the true pose (which
  is exactly consistent by construction) lies in the guaranteed polytope within
  floating-point rounding (``max(A x - b) <= 1e-12 (1 + |b|)``);
* ``*_covered_margin``: along 200 directions the true posed object reaches no
  further than the nominal one plus ``margin(d)`` of that method's polytope;
* ``ratio_rig_fo``: median over the six chart axes of the guaranteed extent width
  divided by the first-order one (both bounded and the iteration closed).

Tightness trials (a subset) also gather exactly consistent poses (every datum's
residual evaluated exactly, no linearisation, within its bound): the true pose,
SLSQP extremes along the +-chart axes and random chart directions, and rejection
samples around the first-order polytope grown 1.5x. For each method they record
the fraction of those poses inside the polytope (``*_exact_inside``, same rounding
rule; ``*_extremes_inside`` and ``*_samples_inside`` split it by origin), whether
all are (``*_exact_all``; ``*_exact_worst`` is the largest wall excess), whether
every posed object stays within nominal + margin (``*_margin_all``;
``*_margin_worst_m`` is the largest excess in metres), the extents against the
spread of the consistent poses (``*_extent_vs_spread``, median over axes) and the
margins against the largest consistent reach (``*_margin_ratio``, median over
directions). Any exactly consistent pose outside the guaranteed polytope or its
margins is a bug.

The round cylinder sensed with ``cylinder`` features on its side and ``face``
features on its caps leaves its spin free: both polytopes are unbounded along
it, and the guarantee covers the slice orthogonal to the free direction. Such
trials (``slice``: true) are measured on that slice: every pose (the true one,
the exact ones) is first spun about its own axis onto it
(:func:`~safeplan.pose.sampling.to_symmetry_slice`; the spin leaves every
residual and the occupied space unchanged), extents and margins are those of
the polytope pinned to it (:func:`~safeplan.margins.directional.pin_symmetries`),
and the SLSQP directions are taken orthogonal to the spin. The curved cells are
reported apart: the pooled per-level, target and per-feature-set summaries are
those of ``OBJECTS`` only, as before.
"""

from __future__ import annotations

import dataclasses
import traceback

import numpy as np

from safeplan.errors import (
    EnclosureError,
    InconsistentDataError,
    InvalidInputError,
    UnboundedError,
)
from safeplan.pose import Feature, compute_pose_bounds
from safeplan.pose.polytope import PosePolytope
from safeplan.pose.sampling import (
    extreme_consistent_poses,
    sample_consistent_poses,
    to_symmetry_slice,
)
from safeplan.pose.synthetic import (
    box_features,
    cylinder_features,
    l_bracket_mesh,
    polyhedron_features,
    random_pose,
)

__all__ = [
    "ALL_OBJECTS",
    "CURVED_OBJECTS",
    "ERROR_LEVELS_MM",
    "FEATURE_SETS",
    "METHOD_PREFIXES",
    "OBJECTS",
    "TARGETS",
    "error_trial",
    "feature_sets",
    "summarise",
    "trial_params",
]

OBJECTS = ("box", "cylinder", "bracket")
FEATURE_SETS = {
    "faces": ["face"] * 5,
    "faces+edges": ["face"] * 3 + ["edge"] * 2,
    "vertices": ["vertex"] * 4,
    "mixed": ["face", "face", "edge", "vertex", "face_point", "edge_point"],
}
#: objects sensed on curved surfaces, each with its own feature sets (kinds of
#: :func:`~safeplan.pose.synthetic.cylinder_features`); their cells come after those
#: of ``OBJECTS`` (whose seeds they leave unchanged) and are kept out of the pooled
#: summaries. ``side+caps``: six points with normals on the side, a face on each
#: cap; ``3 side+2 caps``: three on the side, five features as ``faces`` has.
CURVED_OBJECTS = {
    "curved_cylinder": {
        "side+caps": ["cylinder"] * 6 + ["cap"] * 2,
        "3 side+2 caps": ["cylinder"] * 3 + ["cap"] * 2,
    }
}
#: every object of the study, in the order of its cells (and seeds)
ALL_OBJECTS = OBJECTS + tuple(CURVED_OBJECTS)
#: position error bounds (mm); tilt bounds are half as many degrees
ERROR_LEVELS_MM = (0.1, 0.3, 1.0, 3.0, 10.0)
#: issue targets: median (over trials) guaranteed / first-order extent ratio, per error (mm)
TARGETS = {1.0: 1.10, 10.0: 1.5}
#: result-key prefix of each method
METHOD_PREFIXES = {"first_order": "fo", "rigorous": "rig"}
_COVER_SLACK = 1e-9  # first-order true-pose rule, relative to each row's half-width
_ROUND = 1e-12  # exact-pose rule: floating-point rounding relative to (1 + |b|)
_N_DIRECTIONS = 200
_N_SAMPLES = 200  # rejection samples of the consistent set per tightness trial
_N_RANDOM_DIRECTIONS = 8  # SLSQP directions besides the +-axes


def feature_sets(obj: str) -> dict[str, list[str]]:
    """The feature sets (name -> kinds) the study senses object ``obj`` with.

    Raises:
        InvalidInputError: ``obj`` is not one of ``ALL_OBJECTS``.
    """
    if obj in OBJECTS:
        return FEATURE_SETS
    if obj in CURVED_OBJECTS:
        return CURVED_OBJECTS[obj]
    raise InvalidInputError(f"unknown error-study object {obj!r}; accepted: {ALL_OBJECTS}")


def _object(rng: np.random.Generator, kind: str):
    """(shape, mesh vertices, mesh faces or None) of a random object of ``kind``."""
    from safeplan.geometry.shapes import Box, Cylinder, Mesh

    if kind == "box":
        size = rng.uniform(0.03, 0.3, 3)
        return Box(tuple(size)), size, None
    if kind == "cylinder":
        from safeplan.adapters import trimesh_

        V, F = trimesh_.cylinder_mesh(
            float(rng.uniform(0.02, 0.1)), float(rng.uniform(0.05, 0.3)), sections=16
        )
        return Mesh(V, F, source="faceted cylinder"), V, F
    if kind == "curved_cylinder":  # the faceted one's size distribution, round
        radius, length = float(rng.uniform(0.02, 0.1)), float(rng.uniform(0.05, 0.3))
        return Cylinder(radius, length), None, None
    if kind == "bracket":
        s = float(rng.uniform(0.5, 2.0))
        V, F = l_bracket_mesh()
        V = V * s
        return Mesh(V, F, source="L-bracket"), V, F
    raise InvalidInputError(f"unknown error-study object {kind!r}; accepted: {ALL_OBJECTS}")


def trial_params(
    trials: int,
    tightness_trials: int,
    levels: tuple[float, ...] = ERROR_LEVELS_MM,
    cells: tuple[str, ...] | None = None,
) -> list[dict]:
    """Every trial's parameters; the seed is unique per trial and fixes it entirely.

    Args:
        trials: trials per (object, feature set, error) cell.
        tightness_trials: how many of them also gather exactly consistent poses.
        levels: position error bounds (mm).
        cells: only these cells, each ``"object"`` (all its feature sets) or
            ``"object:features"`` (default: every cell of ``ALL_OBJECTS``); a cell's
            seeds are those it has in the whole study.

    Raises:
        InvalidInputError: an object or feature set is not the study's.
    """
    for cell in cells or ():
        obj, _, fs = cell.partition(":")
        if fs and fs not in feature_sets(obj):
            raise InvalidInputError(
                f"unknown feature set {fs!r} of {obj!r} in cell {cell!r}; accepted: "
                f"{list(feature_sets(obj))}"
            )
        feature_sets(obj)  # refuses an unknown object
    out = []
    seed = 0
    for obj in ALL_OBJECTS:
        for fs in feature_sets(obj):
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
    if cells is None:
        return out
    return [p for p in out if p["object"] in cells or f"{p['object']}:{p['features']}" in cells]


def _reach(shape, R: np.ndarray, t: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Support of the posed shape along unit directions D (k, 3)."""
    return np.atleast_1d(shape.support(D @ R)) + D @ t


def _outside(P: PosePolytope, X: np.ndarray) -> np.ndarray:
    """(k,) largest wall excess of chart points X (k, 6); > 0 means outside P."""
    return np.max(X @ P.A.T - P.b - _ROUND * (1.0 + np.abs(P.b)), axis=1)


def _widths(P: PosePolytope) -> np.ndarray:
    """(6,) extent widths of a bounded polytope per chart axis."""
    ext = P.extents()
    return ext[:, 1] - ext[:, 0]


def _canonical(chart, X: np.ndarray) -> np.ndarray:
    """Chart coordinates of the poses at X, with the rotation vector of norm < pi."""
    R, t = chart.poses(X)
    return chart.coords(R, t)


def _exact_poses(
    pb,
    fo_bounded: bool,
    x_true: np.ndarray,
    rng: np.random.Generator,
    free: np.ndarray | None = None,
) -> dict:
    """Exactly consistent poses: SLSQP extremes, rejection samples and the true pose.

    Args:
        pb: the pose bounds (method ``"rigorous"``).
        fo_bounded: whether the first-order polytope is bounded (on the slice, if
            ``free``; rejection samples are drawn about it, else about the
            guaranteed one).
        x_true: (6,) local-chart coordinates of the true pose.
        rng: the trial's generator.
        free: (f, 6) free directions that only turn the object onto itself, or
            None: the SLSQP directions are taken orthogonal to them and every pose
            is moved by that symmetry onto the slice orthogonal to them.

    Returns:
        ``{"X": (k, 6) canonical local-chart coordinates, "n_extremes", "n_samples"}``.
    """
    chart = pb.chart("local")
    C = np.vstack([np.eye(6), -np.eye(6), rng.normal(size=(_N_RANDOM_DIRECTIONS, 6))])
    if free is not None:
        C = C - (C @ free.T) @ free  # along the spin the data do not bound the pose
    X_ext = extreme_consistent_poses(pb, C, start=x_true)
    if fo_bounded:
        # candidates about the first-order polytope grown 1.5x: the consistent set is
        # about its size (the guaranteed polytope is a looser region to reject from)
        S = sample_consistent_poses(
            dataclasses.replace(pb, method="first_order"), _N_SAMPLES, rng, grow=1.5
        )
    else:
        S = sample_consistent_poses(pb, _N_SAMPLES, rng, grow=1.3)
    if S:
        X_s = chart.coords(np.array([q.rotation for q in S]), np.array([q.position for q in S]))
    else:
        X_s = np.zeros((0, 6))
    X = _canonical(chart, np.vstack([X_ext, X_s, x_true[None]]))
    if free is not None:
        X = to_symmetry_slice(pb, X, free)
    return {"X": X, "n_extremes": len(X_ext), "n_samples": len(X_s)}


def _features(p: dict):
    """(shape, true pose, features) of trial ``p``, and its generator for what follows."""
    rng = np.random.default_rng(p["seed"])
    shape, V, F = _object(rng, p["object"])
    true = random_pose(rng)
    kinds = feature_sets(p["object"])[p["features"]]
    err_m = p["error_mm"] * 1e-3
    err_rad = np.radians(p["error_mm"] * 0.5)
    if p["object"] in CURVED_OBJECTS:
        specs = cylinder_features(rng, shape.radius, shape.length, true, kinds, err_m, err_rad)
    elif F is None:
        specs = box_features(rng, V, true, kinds, err_m, err_rad)
    else:
        specs = polyhedron_features(rng, V, F, true, kinds, err_m, err_rad)
    return rng, shape, true, [Feature.from_dict(s, i) for i, s in enumerate(specs)]


def _first_order(pb, x_true: np.ndarray, pin) -> tuple[PosePolytope | None, dict]:
    """The first-order polytope (None when empty) and its status and true-pose coverage.

    ``pin`` maps a polytope to the one pinned to the slice of its symmetric free
    directions (the identity without them); the pinned polytope is returned.
    """
    try:
        P = pb.first_order_polytope
    except InconsistentDataError:
        return None, {"fo_status": "empty", "fo_covered": False}
    half = np.abs(P.b - P.A @ P.x_nominal)
    violation = float(np.max((P.A @ x_true - P.b) / half))
    P = pin(P)
    return P, {
        "fo_status": "ok" if P.bounded else "unbounded",
        "fo_covered": violation <= _COVER_SLACK,
        "fo_violation": violation,
    }


def _rigorous(pb, x_true: np.ndarray, pin) -> tuple[PosePolytope | None, dict]:
    """The guaranteed polytope (None when refused or inconsistent) and its coverage.

    ``pin`` as for :func:`_first_order`.
    """
    try:
        P = pb.polytope
    except EnclosureError as exc:
        return None, {"rig_status": "refused", "rig_refused_feature": exc.feature}
    except InconsistentDataError:
        return None, {"rig_status": "inconsistent"}
    excess = float(_outside(P, x_true[None])[0])
    P = pin(P)
    return P, {
        "rig_status": "ok" if P.bounded else "unbounded",
        "rig_covered": excess <= 0.0,
        "rig_excess": excess,
    }


def _symmetric_free(pb, shape) -> np.ndarray | None:
    """(f, 6) free directions of the data that only turn ``shape`` onto itself, or None.

    Those of the guaranteed polytope (the first-order one's when it is refused);
    None when nothing is free, a free direction moves the shape, or there is no
    polytope. Shapes without symmetries (boxes, meshes) are not even asked.
    """
    from safeplan.margins.directional import pin_symmetries, symmetry_directions

    R_nom = pb.nominal.rotation
    if not symmetry_directions(shape, R_nom).shape[0]:
        return None
    for name in ("polytope", "first_order_polytope"):
        try:
            P = getattr(pb, name)
        except (EnclosureError, InconsistentDataError):
            continue
        F = P.free_directions
        if F.shape[0] and pin_symmetries(P, shape, R_nom).bounded:
            return F
        return None
    return None


def error_trial(p: dict) -> dict:
    """One seeded trial of the error study (see the module docstring).

    An unexpected exception (a library failure, not a measured outcome) does not
    stop the study: the trial is returned with ``error`` (the exception and where
    it was raised) and no measurements, and :func:`summarise` lists it.

    Args:
        p: a dict of :func:`trial_params`.

    Returns:
        A JSON-ready dict of the trial's parameters and measurements.
    """
    out = {k: p[k] for k in ("object", "features", "error_mm", "seed")}
    out["tightness"] = bool(p.get("tightness"))
    notes: list[str] = []
    try:
        _measure(p, out, notes)
    except Exception as exc:  # recorded, listed by summarise: the study goes on
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        out = {k: out[k] for k in ("object", "features", "error_mm", "seed", "tightness")}
        out["error"] = f"{type(exc).__name__}: {exc} ({frame.filename}:{frame.lineno})"
    if notes:
        out["notes"] = notes
    return out


def _measure(p: dict, out: dict, notes: list[str]) -> None:
    """The measurements of :func:`error_trial`, added to ``out``."""
    from safeplan.margins import MarginModel, fibonacci_directions
    from safeplan.margins.directional import pin_symmetries

    rng, shape, true, feats = _features(p)
    pb = compute_pose_bounds(feats, length_scale=float(shape.radius_m), method="rigorous")
    x_true = pb.chart("local").coords(true.rotation[None], true.position[None])[0]
    free = _symmetric_free(pb, shape)

    def pin(P: PosePolytope) -> PosePolytope:
        return P if free is None else pin_symmetries(P, shape, pb.nominal.rotation)

    if free is not None:  # measured on the slice of the guarantee (module docstring)
        out["slice"] = True
        x_true = to_symmetry_slice(pb, x_true[None], free)[0]
    P_fo, res = _first_order(pb, x_true, pin)
    out.update(res)
    P_rig, res = _rigorous(pb, x_true, pin)
    out.update(res)
    bounded = {
        m: P
        for m, P in (("fo", P_fo), ("rig", P_rig))
        if P is not None and out[f"{m}_status"] == "ok"
    }
    widths = {m: _widths(P) for m, P in bounded.items()}
    if len(bounded) == 2:
        out["ratio_rig_fo"] = float(np.median(widths["rig"] / np.maximum(widths["fo"], 1e-15)))
    # margins of each bounded polytope: the claim the collision checks rely on
    D = fibonacci_directions(_N_DIRECTIONS)
    nom = _reach(shape, pb.nominal.rotation, pb.nominal.position, D)
    reach_true = _reach(shape, true.rotation, true.position, D) - nom
    margins = {}
    P: PosePolytope | None  # None below: a method that gave no polytope
    for m, P in bounded.items():
        try:
            model = MarginModel.build(P, shape, pb.nominal.rotation)
            margins[m] = model.margin(D).margin_m
        except UnboundedError as exc:  # a solver failure on a bounded polytope
            notes.append(f"{P.guarantee} margins failed: {exc}")
            continue
        out[f"{m}_covered_margin"] = bool(np.all(reach_true <= margins[m] + 1e-12))
        out[f"{m}_padding_m"] = float(model.padding.padding_m)
    if not out["tightness"] or not bounded:
        return
    exact = _exact_poses(pb, "fo" in bounded, x_true, rng, free)
    X = exact["X"]
    out["n_exact"] = len(X)
    out["n_extremes"] = exact["n_extremes"]
    out["n_samples"] = exact["n_samples"]
    R, t = pb.chart("local").poses(X)
    reach = np.array([_reach(shape, Ri, ti, D) for Ri, ti in zip(R, t, strict=True)]) - nom
    sampled = reach.max(axis=0)
    spread = X.max(axis=0) - X.min(axis=0)
    for m, P in (("fo", P_fo), ("rig", P_rig)):
        if P is None:
            continue
        excess = _outside(P, X)
        out[f"{m}_exact_inside"] = float(np.mean(excess <= 0.0))
        n_e, n_s = exact["n_extremes"], exact["n_samples"]
        out[f"{m}_extremes_inside"] = float(np.mean(excess[:n_e] <= 0.0)) if n_e else None
        out[f"{m}_samples_inside"] = float(np.mean(excess[n_e : n_e + n_s] <= 0.0)) if n_s else None
        out[f"{m}_exact_all"] = bool(np.all(excess <= 0.0))
        out[f"{m}_exact_worst"] = float(np.max(excess))
        if m not in margins:
            continue
        exceeded = reach > margins[m] + 1e-12
        out[f"{m}_margin_all"] = not bool(np.any(exceeded))
        out[f"{m}_margin_exceeded"] = int(np.sum(np.any(exceeded, axis=1)))
        out[f"{m}_margin_worst_m"] = float(np.max(reach - margins[m]))
        out[f"{m}_extent_vs_spread"] = float(np.median(widths[m] / np.maximum(spread, 1e-15)))
        ok = sampled > 1e-6
        out[f"{m}_margin_ratio"] = (
            float(np.median(margins[m][ok] / sampled[ok])) if ok.any() else None
        )


def _median(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def _quantile(values: list, q: float) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.quantile(vals, q)) if vals else None


def _frac(num: int, den: int) -> float | None:
    return num / den if den else None


def _group(rs: list[dict]) -> dict:
    """Both methods' measurements pooled over trials ``rs`` (one cell or one error level).

    Trials that failed (``error``) are counted and otherwise left out.
    """
    n_all = len(rs)
    rs = [r for r in rs if "error" not in r]
    n = len(rs)
    fo_b = [r for r in rs if r["fo_status"] != "unbounded"]
    fo_ok = [r for r in rs if r["fo_status"] == "ok"]
    rig_ok = [r for r in rs if r["rig_status"] == "ok"]
    rig_cl = [r for r in rs if r["rig_status"] in ("ok", "unbounded")]
    tight = [r for r in rs if r.get("n_exact")]
    out = {
        "trials": n_all,
        "errors": n_all - n,
        "fo_unbounded": _frac(n - len(fo_b), n),
        "fo_empty": _frac(sum(r["fo_status"] == "empty" for r in rs), n),
        # unbounded trials carry no bounded claim and are left out of the coverage
        "fo_coverage": _frac(sum(r["fo_covered"] for r in fo_b), len(fo_b)),
        "fo_coverage_margin": _frac(
            sum(r["fo_covered_margin"] for r in fo_ok if "fo_covered_margin" in r),
            sum("fo_covered_margin" in r for r in fo_ok),
        ),
        "rig_closed": _frac(len(rig_cl), n),
        "rig_refused": _frac(sum(r["rig_status"] == "refused" for r in rs), n),
        "rig_inconsistent": _frac(sum(r["rig_status"] == "inconsistent" for r in rs), n),
        "rig_unbounded": _frac(sum(r["rig_status"] == "unbounded" for r in rs), n),
        "rig_coverage": _frac(sum(r["rig_covered"] for r in rig_cl), len(rig_cl)),
        "rig_coverage_margin": _frac(
            sum(r["rig_covered_margin"] for r in rig_ok if "rig_covered_margin" in r),
            sum("rig_covered_margin" in r for r in rig_ok),
        ),
        "ratio_trials": sum(r.get("ratio_rig_fo") is not None for r in rs),
        "ratio_rig_fo_median": _median([r.get("ratio_rig_fo") for r in rs]),
        "ratio_rig_fo_p90": _quantile([r.get("ratio_rig_fo") for r in rs], 0.9),
        "ratio_rig_fo_max": max(
            (r["ratio_rig_fo"] for r in rs if r.get("ratio_rig_fo") is not None), default=None
        ),
        "tightness_trials": len(tight),
        "exact_poses": sum(r["n_exact"] for r in tight),
        "extremes": sum(r["n_extremes"] for r in tight),
        "samples": sum(r["n_samples"] for r in tight),
        "slice_trials": sum(bool(r.get("slice")) for r in rs),
    }
    for m in ("fo", "rig"):
        tm = [r for r in tight if f"{m}_exact_inside" in r]
        n_pts = sum(r["n_exact"] for r in tm)
        inside = sum(r[f"{m}_exact_inside"] * r["n_exact"] for r in tm)
        out[f"{m}_exact_coverage"] = inside / n_pts if n_pts else None
        out[f"{m}_exact_missed"] = round(n_pts - inside) if n_pts else None
        for part, count in (("extremes", "n_extremes"), ("samples", "n_samples")):
            num = sum((r[f"{m}_{part}_inside"] or 0.0) * r[count] for r in tm)
            den = sum(r[count] for r in tm)
            out[f"{m}_{part}_coverage"] = num / den if den else None
        out[f"{m}_exact_all"] = _frac(sum(r[f"{m}_exact_all"] for r in tm), len(tm))
        mm = [r for r in tm if f"{m}_margin_all" in r]
        out[f"{m}_margin_all"] = _frac(sum(r[f"{m}_margin_all"] for r in mm), len(mm))
        out[f"{m}_margin_exceeded"] = sum(not r[f"{m}_margin_all"] for r in mm)
        out[f"{m}_margin_worst_m"] = max((r[f"{m}_margin_worst_m"] for r in mm), default=None)
        out[f"{m}_exact_worst"] = max((r[f"{m}_exact_worst"] for r in tm), default=None)
        out[f"{m}_extent_vs_spread_median"] = _median([r.get(f"{m}_extent_vs_spread") for r in tm])
        out[f"{m}_margin_ratio_median"] = _median([r.get(f"{m}_margin_ratio") for r in tm])
    return out


def _violations(results: list[dict]) -> list[dict]:
    """Trials where an exactly consistent pose escaped the guaranteed polytope or margins."""
    bad = []
    for r in results:
        if "error" in r:
            continue
        why = []
        if r["rig_status"] in ("ok", "unbounded") and not r["rig_covered"]:
            why.append(f"true pose outside by {r['rig_excess']:.3g}")
        if r.get("rig_covered_margin") is False:
            why.append("true posed object beyond the margin")
        if r.get("rig_exact_all") is False:
            why.append(
                f"{1 - r['rig_exact_inside']:.1%} of {r['n_exact']} exact poses outside "
                f"(worst {r['rig_exact_worst']:.3g})"
            )
        if r.get("rig_margin_all") is False:
            why.append(f"{r['rig_margin_exceeded']} exact poses beyond the margin")
        if why:
            bad.append(
                {k: r[k] for k in ("object", "features", "error_mm", "seed")}
                | {"why": "; ".join(why)}
            )
    return bad


def summarise(results: list[dict]) -> dict:
    """Both methods side by side per cell and per error level, the targets and any bug.

    Args:
        results: the :func:`error_trial` results.

    Returns:
        ``{"cells", "levels", "targets", "by_features", "first_below_99_9_mm",
        "violations", "errors", "notes"}``: per (object, feature set, error) cell (the
        curved objects' too), per error level (the objects of ``OBJECTS`` and their
        feature sets pooled) and per feature set and error level (``OBJECTS`` pooled)
        the measurements of :func:`_group`; per targeted error level the
        pooled median guaranteed / first-order extent ratio against its target; per
        feature set the error at which first-order true-pose coverage first drops
        below 99.9 %; every trial where the guaranteed bounds missed an exactly
        consistent pose (must be empty); the trials that failed with an unexpected
        exception; and the trials with notes (e.g. an LP fallback).
    """
    cells: dict[tuple, list[dict]] = {}
    levels: dict[float, list[dict]] = {}
    for r in results:
        cells.setdefault((r["object"], r["features"], r["error_mm"]), []).append(r)
        if r["object"] in OBJECTS:  # the curved objects are reported apart
            levels.setdefault(r["error_mm"], []).append(r)
    rows = [
        {"object": obj, "features": fs, "error_mm": err, "error_deg": err * 0.5} | _group(rs)
        for (obj, fs, err), rs in sorted(cells.items())
    ]
    per_level = [
        {"error_mm": err, "error_deg": err * 0.5} | _group(rs) for err, rs in sorted(levels.items())
    ]
    targets = {}
    for err, target in TARGETS.items():
        lv = next((g for g in per_level if g["error_mm"] == err), None)
        if lv is None:
            continue
        med = lv["ratio_rig_fo_median"]
        targets[f"{err:g}"] = {
            "error_mm": err,
            "target": target,
            "median_ratio": med,
            "met": med is not None and med <= target,
            "trials": lv["ratio_trials"],
            "refused": lv["rig_refused"],
        }
    by_features = {
        fs: {
            f"{err:g}": {"error_mm": err} | _group([r for r in rs if r["features"] == fs])
            for err, rs in sorted(levels.items())
        }
        for fs in FEATURE_SETS
    }
    breakdown = {}
    for fs, groups in by_features.items():
        breakdown[fs] = next(
            (
                g["error_mm"]
                for g in groups.values()
                if g["fo_coverage"] is not None and g["fo_coverage"] < 0.999
            ),
            None,
        )
    return {
        "cells": rows,
        "levels": per_level,
        "targets": targets,
        "by_features": by_features,
        "first_below_99_9_mm": breakdown,
        "violations": _violations(results),
        "errors": [
            {k: r[k] for k in ("object", "features", "error_mm", "seed", "error")}
            for r in results
            if "error" in r
        ],
        "notes": [
            {k: r[k] for k in ("object", "features", "error_mm", "seed", "notes")}
            for r in results
            if r.get("notes")
        ],
    }
