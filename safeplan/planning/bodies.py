"""Collision bodies of the planning stage: scene obstacles, the held object, their polytopes.

Every body the planner checks is a convex polytope with known vertices. Bodies are
geometry shapes (:mod:`safeplan.geometry`); :func:`safeplan.adapters.fcl_.polytope_pieces`
makes their FCL pieces. Boxes and hulls are used as they are. Curved primitives
(spheres, cylinders, capsules, cones) are replaced by their circumscribed polytopes
(:mod:`safeplan.geometry.circumscribe`, the rule the clearance check uses too), which
contain them: a check on the polytope is conservative for the shape. The reason
is FCL's GJK, which is meant to be exact between polytopes (it is not always: see
``ValidityChecker._fcl_lower_bound``; the planner's own GJK bounds are) but overestimates
distances to curved shapes by up to ~1.5 % (measured against analytic
distances), and the certified motion validator must never overestimate a
distance. The vertices also give the bounding volumes (broadphase) and the
reach radii (certified edges).

Obstacles and attached objects may also be opaque FCL geometries (``fcl.Convex`` made
elsewhere), an escape hatch for API users: they are checked as given and never culled
by the broadphase. safeplan itself passes shapes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from safeplan.adapters import fcl_
from safeplan.errors import InvalidInputError
from safeplan.geometry.obstacle import Obstacle, shape_of_geometry
from safeplan.geometry.shapes import Box, Capsule, Cylinder, Mesh, Shape, Sphere, minkowski_ball
from safeplan.io.values import read_transform
from safeplan.tolerances import TOL

__all__ = [
    "AttachedObject",
    "Obstacle",
    "Piece",
    "SceneLike",
    "as_obstacles",
    "obstacle_pieces",
    "scaled_padded_piece",
    "shape_pieces",
]


class SceneLike(Protocol):
    """What the planner reads of a scene (``safeplan.collision.Scene``): its obstacles."""

    @property
    def obstacles(self) -> Sequence[Obstacle]:
        """The scene's obstacles."""
        ...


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
class AttachedObject:
    """An object held by the robot, rigidly attached to one of its frames.

    Attributes:
        link: the frame (URDF link) that holds the object, e.g. ``"tool0"``.
        T_link_object: (4, 4) pose of the object frame in the link frame.
        geometries: the object's geometry in the object frame, as a sequence whose items
            are geometry shapes (:mod:`safeplan.geometry`), (k, 3) convex-hull vertex
            arrays, FCL geometries centred on the object frame, or ``(item,
            T_object_geometry)`` pairs of those.
        radius_m: largest distance of any geometry point from the object frame origin.
            Computed when every geometry is a shape, a vertex array or an FCL primitive;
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
        if isinstance(self.geometries, np.ndarray | Shape) or fcl_.is_geometry(self.geometries):
            raise InvalidInputError("expected a sequence of geometries", where="geometries")
        items = tuple(self.geometries)
        if not items:
            raise InvalidInputError("at least one geometry is needed", where="geometries")
        pieces = tuple(
            piece for i, item in enumerate(items) for piece in _pieces(item, f"geometries[{i}]")
        )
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


def as_obstacles(items: SceneLike | Sequence[Any] | None) -> tuple[Obstacle, ...]:
    """Normalise a scene to its obstacles.

    Accepted: a ``Scene`` (anything with ``obstacles``), None (no obstacles), or a
    sequence of :class:`Obstacle` values or ``(name, geometry, T_world)`` triples. Any
    object with ``name``, ``geometry`` and ``T_world`` attributes is accepted too.

    Raises:
        InvalidInputError: an item of another form.
    """
    if items is None:
        return ()
    seq: Sequence[Any] = items.obstacles if hasattr(items, "obstacles") else items
    out = []
    for i, item in enumerate(seq):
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


def obstacle_pieces(obstacle: Obstacle) -> tuple[tuple[str, Piece], ...]:
    """``(name, piece)`` for each convex piece of an obstacle, placed in the world frame.

    The first piece is named as the obstacle, the others ``name#i`` (``i`` counting
    the obstacle's convex parts, then its opaque geometries).
    """
    pieces: list[Piece] = []
    for shape, T in obstacle.convex_parts():
        pieces.extend(_placed(p, T) for p in shape_pieces(shape))
    for geometry, T in obstacle.opaque:
        pieces.append(Piece(geometry, None, obstacle.T_world @ T))
    return tuple(
        (obstacle.name if i == 0 else f"{obstacle.name}#{i}", p) for i, p in enumerate(pieces)
    )


def shape_pieces(shape: Shape) -> tuple[Piece, ...]:
    """The FCL pieces of a geometry shape, in the shape frame (one per convex piece)."""
    return tuple(
        Piece(geometry, vertices, np.eye(4)) for geometry, vertices in fcl_.polytope_pieces(shape)
    )


def scaled_padded_piece(
    shape: Shape,
    scale: float = 1.0,
    padding_m: float = 0.0,
    centre: ArrayLike | None = None,
) -> Piece:
    """FCL piece of a convex shape scaled, then grown, as MoveIt's link scale and padding do.

    MoveIt (``scaleAndPadd``) scales a primitive about its own origin (box sides, radii
    and lengths times ``scale``) and a mesh about the mean of its vertices (``centre``),
    then pads: sides and lengths ``+ 2 padding``, radii ``+ padding``. The piece returned
    contains the scaled shape grown by a ball of ``padding_m`` (the Minkowski sum), which
    contains MoveIt's padded shape: boxes, spheres, cylinders and capsules grow as
    primitives; cones and hulls by :func:`safeplan.geometry.shapes.minkowski_ball` over
    their (circumscribed) vertices.

    Args:
        shape: a convex geometry shape (a non-convex mesh: one of its convex pieces).
        scale: positive scale factor.
        padding_m: non-negative padding.
        centre: (3,) centre of scaling for a mesh (default: the mean of its vertices).
    """
    s, pad = float(scale), float(padding_m)
    grown: Shape
    if isinstance(shape, Box):
        grown = Box(_triple([v * s + 2.0 * pad for v in shape.size]))
    elif isinstance(shape, Sphere):
        grown = Sphere(shape.radius * s + pad)
    elif isinstance(shape, Cylinder):
        grown = Cylinder(shape.radius * s + pad, shape.length * s + 2.0 * pad)
    elif isinstance(shape, Capsule):
        grown = Capsule(shape.radius * s + pad, shape.length * s)
    else:
        pts = np.asarray(shape.hull_vertices(), dtype=float)
        if isinstance(shape, Mesh):
            c = pts.mean(axis=0) if centre is None else np.asarray(centre, dtype=float)
        else:
            c = np.zeros(3)
        grown = Mesh.from_points(minkowski_ball(c + s * (pts - c), pad), source=shape.kind)
    (piece,) = shape_pieces(grown)
    return piece


def _triple(values: Sequence[float]) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))


def _placed(piece: Piece, T: np.ndarray) -> Piece:
    return Piece(piece.geometry, piece.vertices, T @ piece.T_frame_piece)


def _pieces(item: Any, where: str) -> tuple[Piece, ...]:
    """The pieces of one attached geometry item (see :class:`AttachedObject`)."""
    if isinstance(item, tuple) and len(item) == 2 and np.shape(item[1]) == (4, 4):
        T = _transform(item[1], where)
        return tuple(_placed(p, T) for p in _pieces(item[0], where))
    shape = shape_of_geometry(item, where)
    if shape is None:
        return (Piece(item, None, np.eye(4)),)
    return shape_pieces(shape)


def _transform(T: ArrayLike, where: str) -> np.ndarray:
    """``T`` as a read-only rigid transform (:func:`safeplan.io.values.read_transform`)."""
    T = read_transform(T, where)
    T.flags.writeable = False
    return T
