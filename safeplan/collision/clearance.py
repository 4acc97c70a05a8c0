"""Clearance of an uncertain object in a scene: the grasped-part clearance check.

Theory: docs/margins.md, section "Clearance checks".

For each convex obstacle piece ``O`` and the object's convex hull ``K`` at its nominal
pose, FCL gives the signed distance and witness points, hence a direction ``n`` from
the object to the obstacle. The gap along ``n`` is recomputed exactly from support
functions, ``gap = min_{b in O} n . b - max_{a in K} n . a`` (so the test does not rest
on GJK's accuracy), and compared with the margin along ``n``: at every pose of the
polytope the object stays in ``{p : n . p <= h_K(n) + margin(n)}``, so
``gap > margin(n)`` proves the obstacle is never touched (the *directional* test, a
sufficient condition). Where it fails the swept hull is checked the same way (the
*swept* test). If the nominal object already touches the obstacle the verdict is
``colliding``; if neither test proves clearance it is ``unsafe``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from safeplan.collision.scene import Scene
from safeplan.collision.sensed import SensedObstacle
from safeplan.errors import InvalidInputError
from safeplan.geometry.shapes import Shape
from safeplan.io.values import read_transform
from safeplan.margins.directional import MarginModel
from safeplan.margins.inflation import SweptHull, inflate, swept_hull
from safeplan.tolerances import TOL

__all__ = ["STATUSES", "ClearanceReport", "ObstacleClearance", "check_clearance"]

#: verdicts per obstacle, best to worst
STATUSES = ("safe", "unsafe", "colliding")


@dataclass(frozen=True)
class ObstacleClearance:
    """Clearance of the uncertain object from one obstacle.

    Attributes:
        name: the obstacle's name.
        status: ``"safe"``, ``"unsafe"`` (clearance not proven) or ``"colliding"``
            (the nominal object touches the obstacle).
        decided_by: ``"directional"``, ``"swept"`` or ``"nominal"`` (colliding).
        distance_m: signed distance between the nominal object and the obstacle: FCL's,
            capped by the widest exact support gap found (never more than the truth).
        point_object: (3,) witness point on the object, world frame (None if colliding).
        point_obstacle: (3,) witness point on the obstacle, world frame (None if colliding).
        normal: (3,) unit separating direction from object to obstacle, world frame.
        gap_m: separation along ``normal`` from exact support functions.
        margin_m: the object's margin along ``normal``.
        slack_m: ``gap_m - margin_m`` (positive: the directional test passes).
        swept_distance_m: signed distance of the swept hull, capped the same way (None
            if not checked); for a sensed obstacle, between both swept hulls.
        obstacle_margin_m: for an obstacle located by sensing, its own margin along
            ``-normal`` (how much nearer it may come than at its nominal pose); the
            directional test then needs ``gap_m > margin_m + obstacle_margin_m``.
            None for a fixed obstacle.
        uncertainty: whose pose uncertainty weighs more along ``normal``:
            ``"object"`` (always so for a fixed obstacle) or ``"obstacle"`` (its margin
            is the larger); None when the nominal object already collides.
    """

    name: str
    status: str
    decided_by: str
    distance_m: float
    point_object: np.ndarray | None = None
    point_obstacle: np.ndarray | None = None
    normal: np.ndarray | None = None
    gap_m: float | None = None
    margin_m: float | None = None
    slack_m: float | None = None
    swept_distance_m: float | None = None
    obstacle_margin_m: float | None = None
    uncertainty: str | None = None

    def as_dict(self) -> dict:
        """JSON-ready dict (arrays as lists, missing values as None)."""

        def arr(v):
            return None if v is None else [float(x) for x in v]

        def num(v):
            return None if v is None else float(v)

        return {
            "name": self.name,
            "status": self.status,
            "decided_by": self.decided_by,
            "distance_m": float(self.distance_m),
            "point_object": arr(self.point_object),
            "point_obstacle": arr(self.point_obstacle),
            "normal": arr(self.normal),
            "gap_m": num(self.gap_m),
            "margin_m": num(self.margin_m),
            "slack_m": num(self.slack_m),
            "swept_distance_m": num(self.swept_distance_m),
            "obstacle_margin_m": num(self.obstacle_margin_m),
            "uncertainty": self.uncertainty,
        }


@dataclass(frozen=True)
class ClearanceReport:
    """Clearance of the object from every obstacle of a scene.

    Attributes:
        safe: True when every obstacle is ``safe``.
        obstacles: one entry per obstacle, in scene order.
        T_world_object: (4, 4) nominal object pose used.
    """

    safe: bool
    obstacles: tuple[ObstacleClearance, ...]
    T_world_object: np.ndarray = field(repr=False)

    @property
    def status(self) -> str:
        """The worst obstacle status."""
        return max((o.status for o in self.obstacles), key=STATUSES.index, default="safe")

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "safe": bool(self.safe),
            "status": self.status,
            "obstacles": [o.as_dict() for o in self.obstacles],
        }


def _support_world(shape: Shape, T: np.ndarray, N: np.ndarray) -> np.ndarray:
    """(k,) support of ``shape`` posed at ``T`` along world directions ``N`` (k, 3)."""
    return N @ T[:3, 3] + np.atleast_1d(shape.support(N @ T[:3, :3]))


def _points_support_world(points: np.ndarray, T: np.ndarray, N: np.ndarray) -> np.ndarray:
    return N @ T[:3, 3] + np.max((N @ T[:3, :3]) @ points.T, axis=1)


def _unit_rows(N: np.ndarray) -> np.ndarray:
    nrm = np.linalg.norm(N, axis=1)
    keep = nrm > TOL.zero
    return N[keep] / nrm[keep, None]


def _candidates(n_fcl: np.ndarray | None, T_a: np.ndarray, T_b: np.ndarray) -> np.ndarray:
    """Separating-direction candidates: FCL's, centre to centre, both frames' axes."""
    rows = [] if n_fcl is None else [n_fcl]
    rows.append(T_b[:3, 3] - T_a[:3, 3])
    rows.extend(T_b[:3, :3].T)
    rows.extend(-T_b[:3, :3].T)
    rows.extend(T_a[:3, :3].T)
    rows.extend(-T_a[:3, :3].T)
    return _unit_rows(np.array(rows))


def _best_direction(score, N0: np.ndarray) -> tuple[np.ndarray, float]:
    """Direction with the largest ``score`` among ``N0`` and a seeded local refinement.

    FCL's witness points can be off by a fraction of a millimetre (more for some
    primitive pairs), so its direction only starts the search; any direction gives
    a valid test, the best one the tightest.
    """
    vals = score(N0)
    k = int(np.argmax(vals))
    best, best_val = N0[k], float(vals[k])
    rng = np.random.default_rng(0)
    for spread in _REFINE_SPREADS_RAD:
        trial = _unit_rows(best + spread * rng.normal(size=(_REFINE_SAMPLES, 3)))
        tv = score(trial)
        j = int(np.argmax(tv))
        if tv[j] > best_val:
            best, best_val = trial[j], float(tv[j])
    return best, best_val


def _separation(fcl_, a, b) -> tuple[Any, np.ndarray | None]:
    """FCL distance and its unit direction from ``a`` to ``b`` (None when degenerate)."""
    res = fcl_.distance(a, b)
    diff = res.point_b - res.point_a
    nrm = float(np.linalg.norm(diff))
    if nrm <= TOL.zero:
        return res, None
    return res, (diff if res.distance_m > 0.0 else -diff) / nrm


# local refinement of separating directions: angular spreads (radians) and samples per spread
_REFINE_SPREADS_RAD = (0.1, 0.03, 0.01, 0.003, 0.001)
_REFINE_SAMPLES = 12


def check_clearance(
    model: MarginModel,
    T_world_object: ArrayLike,
    scene: Scene,
    swept: SweptHull | None = None,
) -> ClearanceReport:
    """Clearance report of the uncertain object at its nominal pose in ``scene``.

    Args:
        model: the object's margins (shape, pose polytope, nominal rotation in the
            reference frame).
        T_world_object: (4, 4) nominal object pose in the scene frame. The reference
            frame of the polytope is ``T_world_object @ inv(T_ref_object_nominal)``;
            directions are mapped accordingly.
        scene: the obstacles.
        swept: a precomputed ``swept_hull(model)`` (computed on demand otherwise).

    Returns:
        the report; ``safe`` is proven for every pose of the polytope (linearised
        pose map with its rigorous rotation remainder).

    Raises:
        InvalidInputError: ``T_world_object`` is not a rigid transform.
        UnboundedError: a margin needed is unbounded.
    """
    from safeplan.adapters import fcl_

    if not isinstance(model, MarginModel):
        raise InvalidInputError(
            f"expected a MarginModel, got {type(model).__name__}", "check_clearance(model)"
        )
    if not isinstance(scene, Scene):
        raise InvalidInputError(
            f"expected a Scene (safeplan.collision.load_scene), got {type(scene).__name__}",
            "check_clearance(scene)",
        )
    T_obj = read_transform(T_world_object, "T_world_object")
    # reference frame rotation: R_world_obj = R_world_ref R_nom
    R_ref_world = model.R_nominal @ T_obj[:3, :3].T
    shape = model.shape
    hull_geom = fcl_.shape_object(shape, T_obj)
    nominal_pieces: tuple[Shape, ...] = () if shape.is_convex else inflate(model, "none").pieces
    swept_cache: list[SweptHull] = [swept] if swept is not None else []

    def get_swept() -> SweptHull:
        if not swept_cache:
            swept_cache.append(swept_hull(model))
        return swept_cache[0]

    def gap_of_part(s: Shape, T: np.ndarray):
        def gap(N: np.ndarray) -> np.ndarray:
            return -_support_world(s, T, -N) - _support_world(shape, T_obj, N)

        return gap

    def slack_of(s: Shape, T: np.ndarray):
        def score(N: np.ndarray) -> np.ndarray:
            gap = -_support_world(s, T, -N) - _support_world(shape, T_obj, N)
            return gap - model.margin(N @ R_ref_world.T).margin_m

        return score

    for obstacle in scene.obstacles:
        if obstacle.opaque:
            raise InvalidInputError(
                "has an opaque FCL geometry; the clearance check needs geometry shapes "
                "(their support functions)",
                f"obstacle {obstacle.name!r}",
            )
    results = []
    for obstacle in scene.obstacles:
        sensed = scene.sensed_obstacle(obstacle.name)
        if sensed is not None:
            results.append(
                _sensed_clearance(sensed, model, T_obj, hull_geom, nominal_pieces, get_swept)
            )
            continue
        parts = [(s, T, fcl_.shape_object(s, T)) for s, T in obstacle.convex_parts()]
        best: ObstacleClearance | None = None
        failed = []
        colliding = False
        for s, T, geom in parts:
            res, n_fcl = _separation(fcl_, hull_geom, geom)
            n, slack = _best_direction(slack_of(s, T), _candidates(n_fcl, T_obj, T))
            gap = float(
                -_support_world(s, T, -n[None])[0] - _support_world(shape, T_obj, n[None])[0]
            )
            # the gap along any direction is at most the signed distance: the widest gap
            # caps FCL's answer, which GJK can overestimate (by 2 m at 700 m between a
            # box and a 2562-vertex hull, 1.8 mm at 0.96 m)
            _, widest = _best_direction(gap_of_part(s, T), _candidates(n_fcl, T_obj, T))
            dist = min(float(res.distance_m), widest)
            if gap <= 0.0 and (
                shape.is_convex
                or any(
                    fcl_.collide(fcl_.shape_object(p, T_obj), geom)
                    for p in nominal_pieces  # the convex pieces of a non-convex object
                )
            ):
                colliding = True
                failed.append((s, T, geom))
                entry = ObstacleClearance(obstacle.name, "colliding", "nominal", dist)
            else:
                if slack <= 0.0:
                    failed.append((s, T, geom))
                entry = ObstacleClearance(
                    obstacle.name,
                    "safe" if slack > 0.0 else "unsafe",
                    "directional",
                    dist,
                    res.point_a,
                    res.point_b,
                    n,
                    gap,
                    gap - slack,
                    slack,
                    uncertainty="object",
                )
            if best is None or _worse(entry, best):
                best = entry
        assert best is not None  # an obstacle has at least one part
        if colliding:
            results.append(_replace(best, status="colliding", decided_by="nominal"))
            continue
        if not failed:
            results.append(best)
            continue
        sw = get_swept()
        sw_min = np.inf
        proven = True
        for s, T, geom in failed:
            for piece_pts, piece in zip(sw.pieces, sw.shapes(), strict=True):
                res, n_fcl = _separation(fcl_, fcl_.shape_object(piece, T_obj), geom)

                def gap_of(N, s=s, T=T, piece_pts=piece_pts):
                    return -_support_world(s, T, -N) - _points_support_world(piece_pts, T_obj, N)

                _, gap = _best_direction(gap_of, _candidates(n_fcl, T_obj, T))
                sw_min = min(sw_min, float(res.distance_m), gap)
                if gap <= 0.0:
                    proven = False
        results.append(
            _replace(
                best,
                status="safe" if proven else "unsafe",
                decided_by="swept",
                swept_distance_m=float(sw_min),
            )
        )
    safe = all(r.status == "safe" for r in results)
    return ClearanceReport(safe, tuple(results), T_obj)


def _sensed_clearance(
    sensed: SensedObstacle,
    model: MarginModel,
    T_obj: np.ndarray,
    hull_geom: Any,
    nominal_pieces: tuple[Shape, ...],
    get_swept,
) -> ObstacleClearance:
    """Clearance of the uncertain object from an obstacle whose pose is uncertain too.

    Directional test: along a unit ``n`` from object to obstacle, every pose of the
    object stays in ``n . p <= h_K(n) + m_K(n)`` and every pose of the obstacle in
    ``n . p >= -h_O(-n) - m_O(-n)``; so ``gap(n) > m_K(n) + m_O(-n)`` proves that no
    pair of consistent poses touches (``h`` are the hulls' supports at the nominal
    poses, ``m`` the two margins). Where it fails, the two swept hulls are separated
    piece by piece from their exact support functions.
    """
    from safeplan.adapters import fcl_

    shape = model.shape
    o_shape = sensed.shape
    o_model = sensed.margins
    T_o = sensed.T_nominal
    R_ref_world = model.R_nominal @ T_obj[:3, :3].T
    R_ref_world_o = o_model.R_nominal @ T_o[:3, :3].T

    def gap(N: np.ndarray) -> np.ndarray:
        return -_support_world(o_shape, T_o, -N) - _support_world(shape, T_obj, N)

    def slack(N: np.ndarray) -> np.ndarray:
        m_obj = model.margin(N @ R_ref_world.T).margin_m
        m_obs = o_model.margin(-N @ R_ref_world_o.T).margin_m
        return gap(N) - m_obj - m_obs

    o_geom = fcl_.shape_object(o_shape, T_o)
    res, n_fcl = _separation(fcl_, hull_geom, o_geom)
    cands = _candidates(n_fcl, T_obj, T_o)
    n, best_slack = _best_direction(slack, cands)
    _, widest = _best_direction(gap, cands)
    dist = min(float(res.distance_m), widest)
    g = float(gap(n[None])[0])
    if widest <= 0.0:
        obj_pieces = (shape,) if shape.is_convex else nominal_pieces
        if any(
            fcl_.collide(fcl_.shape_object(p, T_obj), fcl_.shape_object(s, T))
            for p in obj_pieces
            for s, T in sensed.nominal.convex_parts()
        ):
            return ObstacleClearance(sensed.name, "colliding", "nominal", dist)
    m_obj = float(model.margin((n @ R_ref_world.T)[None]).margin_m[0])
    m_obs = float(o_model.margin((-n @ R_ref_world_o.T)[None]).margin_m[0])
    entry = ObstacleClearance(
        sensed.name,
        "safe" if best_slack > 0.0 else "unsafe",
        "directional",
        dist,
        res.point_a,
        res.point_b,
        n,
        g,
        m_obj,
        best_slack,
        obstacle_margin_m=m_obs,
        uncertainty="obstacle" if m_obs > m_obj else "object",
    )
    if best_slack > 0.0:
        return entry
    sw = get_swept()
    o_sw = sensed.swept
    sw_min = np.inf
    proven = True
    for pts, piece in zip(sw.pieces, sw.shapes(), strict=True):
        a = fcl_.shape_object(piece, T_obj)
        for o_pts, o_piece in zip(o_sw.pieces, sensed.swept_shapes, strict=True):
            r, n_ab = _separation(fcl_, a, fcl_.shape_object(o_piece, T_o))

            def gap_of(N, pts=pts, o_pts=o_pts):
                return -_points_support_world(o_pts, T_o, -N) - _points_support_world(pts, T_obj, N)

            _, gp = _best_direction(gap_of, _candidates(n_ab, T_obj, T_o))
            sw_min = min(sw_min, float(r.distance_m), gp)
            if gp <= 0.0:
                proven = False
    return _replace(
        entry,
        status="safe" if proven else "unsafe",
        decided_by="swept",
        swept_distance_m=float(sw_min),
    )


def _worse(a: ObstacleClearance, b: ObstacleClearance) -> bool:
    """Whether entry ``a`` should be reported instead of ``b`` (lower slack or distance)."""
    ka = (a.slack_m if a.slack_m is not None else -np.inf, a.distance_m)
    kb = (b.slack_m if b.slack_m is not None else -np.inf, b.distance_m)
    return ka < kb


def _replace(entry: ObstacleClearance, **changes) -> ObstacleClearance:
    from dataclasses import replace

    return replace(entry, **changes)
