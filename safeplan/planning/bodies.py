"""Collision bodies of the planning stage: scene obstacles, the held object, their polytopes.

Every body the planner checks is a convex polytope with known vertices.
Boxes and hulls are used as they are. Curved primitives (spheres, cylinders,
capsules, cones, ellipsoids) are replaced by circumscribed polytopes, which
contain them: a check on the polytope is conservative for the shape. The reason
is FCL's GJK, which is exact to rounding between polytopes but overestimates
distances to curved shapes by up to ~1.5 % (measured against analytic
distances), and the certified motion validator must never overestimate a
distance. The vertices also give the bounding volumes (broadphase) and the
reach radii (certified edges).

Obstacles may also be opaque FCL geometries (``fcl.Convex`` made elsewhere):
they are checked as given and never culled by the broadphase.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import ConvexHull, QhullError

from safeplan.adapters import fcl_
from safeplan.errors import InvalidInputError
from safeplan.io.values import read_transform
from safeplan.tolerances import TOL

__all__ = [
    "POLYGON_SIDES",
    "SPHERE_POINTS",
    "AttachedObject",
    "Obstacle",
    "Piece",
    "as_obstacles",
    "scaled_padded_piece",
    "shape_polytope",
]

#: Sides of the circumscribed polygon that replaces a circle (cylinder, cone,
#: capsule): the polygon's corners lie 1/cos(pi/24) - 1 = 0.86 % outside the circle.
POLYGON_SIDES = 24

#: Slack accepted when checking that a 3x3 block is a rotation (orthonormal, det +1).

#: Points of the circumscribed polytope that replaces a sphere (Fibonacci
#: lattice): its vertices lie at most 3.9 % outside the sphere.
SPHERE_POINTS = 100


@dataclass(frozen=True, eq=False)
class Piece:
    """One convex piece of a body, ready for FCL.

    Attributes:
        geometry: the FCL geometry (a box or a ``Convex``; an opaque geometry for
            obstacles given that way).
        vertices: (k, 3) polytope vertices in the piece frame, or None if opaque.
        T_frame_piece: (4, 4) placement of the piece in its body's frame.
    """

    geometry: Any
    vertices: np.ndarray | None
    T_frame_piece: np.ndarray


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A static obstacle of the scene.

    Attributes:
        name: a name for reports.
        geometry: an FCL geometry (``safeplan.adapters.fcl_.box(...)`` etc.) or the
            (k, 3) vertices of a convex hull, in the obstacle frame.
        T_world: (4, 4) pose of the obstacle frame in the world (the robot's base) frame.
        group: the scene object this piece belongs to (a MoveIt object id, as the allowed
            collision matrix names it); defaults to ``name``.
    """

    name: str
    geometry: Any
    T_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    group: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world", _transform(self.T_world, f"obstacle {self.name!r}"))
        object.__setattr__(self, "group", str(self.group or self.name))


@dataclass(frozen=True, eq=False)
class AttachedObject:
    """An object held by the robot, rigidly attached to one of its frames.

    Attributes:
        link: the frame (URDF link) that holds the object, e.g. ``"tool0"``.
        T_link_object: (4, 4) pose of the object frame in the link frame.
        geometries: the object's geometry in the object frame, as a sequence whose items
            are (k, 3) convex-hull vertex arrays, FCL geometries centred on the object
            frame, or ``(fcl_geometry, T_object_geometry)`` pairs.
        radius_m: largest distance of any geometry point from the object frame origin.
            Computed when every geometry is a vertex array or an FCL primitive;
            required when one is an opaque FCL object; if given, it must not be smaller
            than the computed value.
        touching: links allowed to touch the object (e.g. the fingers): the object is
            not checked against them, nor against ``link``.
    """

    link: str
    T_link_object: np.ndarray
    geometries: Sequence[Any]
    radius_m: float | None = None
    touching: tuple[str, ...] = ()
    # the FCL-ready pieces, set in __post_init__ (see :attr:`pieces`)
    _pieces: tuple[Piece, ...] = field(init=False, repr=False, compare=False, default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_link_object", _transform(self.T_link_object, "T_link_object"))
        if isinstance(self.geometries, np.ndarray) or fcl_.is_geometry(self.geometries):
            raise InvalidInputError("expected a sequence of geometries", where="geometries")
        items = tuple(self.geometries)
        if not items:
            raise InvalidInputError("at least one geometry is needed", where="geometries")
        pieces = tuple(_piece(item, f"geometries[{i}]") for i, item in enumerate(items))
        object.__setattr__(self, "geometries", items)
        object.__setattr__(self, "touching", tuple(str(t) for t in self.touching))
        computed = 0.0
        for piece in pieces:
            if piece.vertices is not None:
                pts = piece.vertices @ piece.T_frame_piece[:3, :3].T + piece.T_frame_piece[:3, 3]
                computed = max(computed, float(np.max(np.linalg.norm(pts, axis=1))))
        opaque = any(p.vertices is None for p in pieces)
        if self.radius_m is None:
            if opaque:
                raise InvalidInputError(
                    "required when a geometry is an opaque FCL object", where="radius_m"
                )
            object.__setattr__(self, "radius_m", computed)
        else:
            radius = float(self.radius_m)
            if not np.isfinite(radius) or radius < computed * (1.0 - TOL.unit):
                raise InvalidInputError(
                    f"{radius} is smaller than the geometry's extent {computed:.6g} m",
                    where="radius_m",
                )
            object.__setattr__(self, "radius_m", radius)
        object.__setattr__(self, "_pieces", pieces)

    @property
    def pieces(self) -> tuple[Piece, ...]:
        """The geometries as FCL-ready convex pieces in the object frame."""
        return self._pieces


def as_obstacles(items: Sequence[Any]) -> tuple[Obstacle, ...]:
    """Normalise a scene: :class:`Obstacle` values or ``(name, geometry, T_world)`` triples.

    Any object with ``name``, ``geometry`` and ``T_world`` attributes is accepted too.

    Raises:
        InvalidInputError: an item of another form.
    """
    out = []
    for i, item in enumerate(items):
        if isinstance(item, Obstacle):
            out.append(item)
        elif all(hasattr(item, a) for a in ("name", "geometry", "T_world")):
            group = str(getattr(item, "group", "") or "")
            out.append(Obstacle(str(item.name), item.geometry, item.T_world, group))
        elif isinstance(item, tuple) and len(item) == 3:
            out.append(Obstacle(str(item[0]), item[1], item[2]))
        else:
            raise InvalidInputError(
                "expected an Obstacle or a (name, geometry, T_world) triple",
                where=f"obstacles[{i}]",
            )
    return tuple(out)


def obstacle_piece(obstacle: Obstacle) -> Piece:
    """The convex piece of an obstacle, in the obstacle frame."""
    return _piece(obstacle.geometry, f"obstacle {obstacle.name!r}", allow_opaque=True)


def shape_pieces(kind: str, params: Sequence[float], vertices: ArrayLike | None) -> Piece:
    """FCL piece of a described shape (``kind`` as in ``fcl_.describe``, or ``"convex"``)."""
    if kind == "box":
        pts = shape_polytope("box", params)
        return Piece(fcl_.box(params), pts, np.eye(4))
    if kind == "convex":
        pts = _hull(np.asarray(vertices, dtype=float), "convex geometry")
    else:
        pts = shape_polytope(kind, params)
    return Piece(fcl_.convex(pts), pts, np.eye(4))


def scaled_padded_piece(
    kind: str,
    params: Sequence[float],
    vertices: ArrayLike | None,
    scale: float = 1.0,
    padding_m: float = 0.0,
    centre: ArrayLike | None = None,
) -> Piece:
    """FCL piece of a shape scaled, then grown, as MoveIt's link scale and padding do.

    MoveIt (``scaleAndPadd``) scales a primitive about its own origin (box sides, radii
    and lengths times ``scale``) and a mesh about the mean of its vertices (``centre``),
    then pads: sides and lengths ``+ 2 padding``, radii ``+ padding``. The piece returned
    contains the scaled shape grown by a ball of ``padding_m`` (the Minkowski sum), which
    contains MoveIt's padded shape: boxes, spheres, cylinders and capsules grow as
    primitives; cones and hulls by :func:`safeplan.geometry.shapes.minkowski_ball` over
    their (circumscribed) vertices.

    Args:
        kind: as in :func:`shape_pieces` (``"convex"`` with ``vertices``).
        params: the shape's parameters (see :func:`shape_polytope`).
        vertices: (k, 3) hull vertices for ``"convex"``, else None.
        scale: positive scale factor.
        padding_m: non-negative padding.
        centre: (3,) centre of scaling for ``"convex"`` (default: the vertices' mean).
    """
    from safeplan.geometry.shapes import minkowski_ball

    s, pad = float(scale), float(padding_m)
    p = [float(v) for v in params]
    if kind == "box":
        return shape_pieces("box", [v * s + 2.0 * pad for v in p], None)
    if kind == "sphere":
        return shape_pieces("sphere", [p[0] * s + pad], None)
    if kind == "cylinder":
        return shape_pieces("cylinder", [p[0] * s + pad, p[1] * s + 2.0 * pad], None)
    if kind == "capsule":
        return shape_pieces("capsule", [p[0] * s + pad, p[1] * s], None)
    if kind == "convex":
        pts = np.asarray(vertices, dtype=float)
        c = pts.mean(axis=0) if centre is None else np.asarray(centre, dtype=float)
    else:
        pts = shape_polytope(kind, p)
        c = np.zeros(3)
    pts = c + s * (pts - c)
    return shape_pieces("convex", (), minkowski_ball(pts, pad))


def shape_polytope(kind: str, params: Sequence[float]) -> np.ndarray:
    """Vertices of a convex polytope that contains the shape (exact for a box).

    Args:
        kind: ``"box"`` (full sizes), ``"sphere"`` (r), ``"cylinder"``/``"capsule"``/
            ``"cone"`` (r, length along z, centred; a capsule's length excludes the caps),
            ``"ellipsoid"`` (semi-axes).
        params: the shape's parameters, metres.

    Returns:
        (k, 3) vertices in the shape frame.
    """
    p = [float(v) for v in params]
    if kind == "box":
        hx, hy, hz = (0.5 * v for v in p)
        return np.array(
            [[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        )
    if kind == "sphere":
        return _unit_sphere_polytope() * p[0]
    if kind == "ellipsoid":
        return _unit_sphere_polytope() * np.asarray(p[:3])
    if kind in ("cylinder", "cone"):
        ring = _circle_polygon(p[0])
        h = 0.5 * p[1]
        bottom = np.c_[ring, np.full(len(ring), -h)]
        if kind == "cone":
            return np.vstack([bottom, [[0.0, 0.0, h]]])
        return np.vstack([bottom, np.c_[ring, np.full(len(ring), h)]])
    if kind == "capsule":
        ball = _unit_sphere_polytope() * p[0]
        h = 0.5 * p[1]
        offset = np.array([0.0, 0.0, h])
        return np.vstack([ball - offset, ball + offset])
    raise InvalidInputError(f"unsupported shape kind {kind!r}")


def _piece(item: Any, where: str, allow_opaque: bool = True) -> Piece:
    if isinstance(item, tuple) and len(item) == 2 and np.shape(item[1]) == (4, 4):
        inner = _piece(item[0], where, allow_opaque)
        T = _transform(item[1], where)
        return Piece(inner.geometry, inner.vertices, T @ inner.T_frame_piece)
    if fcl_.is_geometry(item):
        kind, params = fcl_.describe(item)
        if kind == "opaque":
            if not allow_opaque:
                raise InvalidInputError("opaque FCL geometry is not accepted here", where=where)
            return Piece(item, None, np.eye(4))
        if any(not np.isfinite(v) or v < 0 for v in params):
            raise InvalidInputError(f"{kind} with invalid parameters {params}", where=where)
        return shape_pieces(kind, params, None)
    try:
        pts = np.asarray(item, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            "expected an FCL geometry or (k, 3) hull vertices", where=where
        ) from exc
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 4:
        raise InvalidInputError(
            f"expected (k, 3) hull vertices with k >= 4, got shape {pts.shape}", where=where
        )
    if not np.all(np.isfinite(pts)):
        raise InvalidInputError("hull vertices must be finite", where=where)
    hull = _hull(pts, where)
    return Piece(fcl_.convex(hull), hull, np.eye(4))


def _hull(points: np.ndarray, where: str) -> np.ndarray:
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError) as exc:
        raise InvalidInputError(
            "hull vertices are degenerate (flat or too few)", where=where
        ) from exc
    return points[hull.vertices]


def _circle_polygon(radius: float) -> np.ndarray:
    n = POLYGON_SIDES
    angles = 2.0 * np.pi * np.arange(n) / n
    outer = radius / np.cos(np.pi / n)
    return np.c_[outer * np.cos(angles), outer * np.sin(angles)]


def _unit_sphere_polytope() -> np.ndarray:
    """Fibonacci points scaled so that every face of their hull is >= 1 from the centre."""
    n = SPHERE_POINTS
    i = np.arange(n) + 0.5
    polar = np.arccos(1.0 - 2.0 * i / n)
    azimuth = np.pi * (1.0 + 5.0**0.5) * i
    pts = np.c_[np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)]
    inradius = float(np.min(-ConvexHull(pts).equations[:, 3]))
    return pts / inradius


def _transform(T: ArrayLike, where: str) -> np.ndarray:
    """``T`` as a read-only rigid transform (:func:`safeplan.io.values.read_transform`)."""
    T = read_transform(T, where)
    T.flags.writeable = False
    return T
