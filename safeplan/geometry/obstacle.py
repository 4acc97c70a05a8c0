"""Obstacles: named static bodies made of geometry shapes posed in one frame.

The one obstacle value of safeplan: scenes (:mod:`safeplan.collision.scene`, MoveIt
scenes), the clearance check and the planner all take it. An obstacle is a name, its
shape parts (each posed in the obstacle frame) and the obstacle frame's pose in the
scene (world) frame.

Non-convex meshes are split into convex pieces by :meth:`Obstacle.convex_parts`
(coacd when installed, else the hull, which covers the mesh: the safe side).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from safeplan.errors import InvalidInputError
from safeplan.geometry.meshes import Mesh
from safeplan.geometry.primitives import Box, Shape, Sphere, axial_shape
from safeplan.io.values import read_transform

__all__ = ["Obstacle", "shape_of_geometry"]


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A named obstacle made of one or more shapes.

    Made as ``Obstacle(name, parts)`` with ``(shape, T_frame_part)`` pairs, or as
    ``Obstacle(name, shape, T_world)`` for one shape. Besides :class:`Shape` values a
    part may be (k, 3) convex-hull vertices (k >= 4; kept as a convex :class:`Mesh`)
    or an FCL geometry: FCL's primitives become shapes of the same sizes; any other
    FCL geometry (``Convex``, ``BVHModel``) is *opaque*, kept apart in ``opaque``,
    checked by the planner as given and refused by the clearance check.

    Attributes:
        name: unique name in its scene (MoveIt: the object ``id``).
        parts: ``(shape, T_frame_part)`` pairs, each (4, 4) pose in the obstacle frame.
        T_world: (4, 4) pose of the obstacle frame in the scene (world) frame.
        group: the scene object it belongs to, as a MoveIt allowed collision matrix
            names it; defaults to ``name``.
        opaque: ``(fcl_geometry, T_frame_part)`` pairs of opaque FCL geometry.
    """

    name: str
    parts: Any
    T_world: Any = None
    group: str = ""
    opaque: tuple[tuple[Any, np.ndarray], ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        where = f"obstacle {self.name!r}"
        object.__setattr__(self, "name", str(self.name))
        T_world = np.eye(4) if self.T_world is None else read_transform(self.T_world, where)
        T_world.flags.writeable = False
        object.__setattr__(self, "T_world", T_world)
        object.__setattr__(self, "group", str(self.group or self.name))
        shapes: list[tuple[Shape, np.ndarray]] = []
        opaque = list(self.opaque)
        for i, (item, T) in enumerate(_pairs(self.parts)):
            at = f"{where}, part {i}"
            T_part = read_transform(T, at)
            T_part.flags.writeable = False
            shape = shape_of_geometry(item, at)
            if shape is None:
                opaque.append((item, T_part))
            else:
                shapes.append((shape, T_part))
        if not shapes and not opaque:
            raise InvalidInputError("an obstacle needs at least one shape", where=where)
        object.__setattr__(self, "parts", tuple(shapes))
        object.__setattr__(self, "opaque", tuple(opaque))

    def world_parts(self) -> tuple[tuple[Shape, np.ndarray], ...]:
        """``(shape, T_world_part)`` pairs: the parts posed in the scene frame."""
        return tuple((s, self.T_world @ T) for s, T in self.parts)

    def convex_parts(self) -> tuple[tuple[Shape, np.ndarray], ...]:
        """Convex ``(shape, T_world_part)`` pieces covering the obstacle, scene frame.

        Non-convex meshes are split by coacd when installed, else replaced by their
        hull (which covers them: the safe side).
        """
        out = []
        for shape, T in self.world_parts():
            if shape.is_convex:
                out.append((shape, T))
            else:
                for piece in shape.convex_pieces():
                    out.append((Mesh.from_points(piece, source=f"piece of {self.name}"), T))
        return tuple(out)


def _pairs(parts: Any) -> list[tuple[Any, Any]]:
    """The ``(item, T)`` pairs of an obstacle's ``parts`` (one item at the identity)."""
    if isinstance(parts, tuple | list) and not parts:
        return []
    if isinstance(parts, Sequence) and not isinstance(parts, str | np.ndarray):
        if all(isinstance(p, tuple) and len(p) == 2 and np.shape(p[1]) == (4, 4) for p in parts):
            return list(parts)
    return [(parts, np.eye(4))]


def shape_of_geometry(item: Any, where: str) -> Shape | None:
    """A geometry shape for an obstacle or attached part, or None for opaque FCL geometry.

    Args:
        item: a :class:`Shape` (returned as is), (k, 3) convex-hull vertices (a convex
            :class:`Mesh`), or an FCL geometry (its primitive as a shape; an FCL
            ellipsoid as the linear image of the circumscribed ball polytope).
        where: where the item sits, for messages.

    Raises:
        InvalidInputError: anything else, vertices that are not (k, 3) with k >= 4,
            non-finite or degenerate, a primitive of invalid sizes.
    """
    if isinstance(item, Shape):
        return item
    from safeplan.adapters import fcl_

    if fcl_.is_geometry(item):
        kind, params = fcl_.describe(item)
        if kind == "opaque":
            return None
        try:
            return _primitive(kind, params)
        except InvalidInputError as exc:
            raise InvalidInputError(
                f"{kind} with invalid parameters {params}: {exc}", where=where
            ) from exc
    try:
        pts = np.asarray(item, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            "expected a shape, an FCL geometry or (k, 3) hull vertices", where=where
        ) from exc
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 4:
        raise InvalidInputError(
            f"expected (k, 3) hull vertices with k >= 4, got shape {pts.shape}", where=where
        )
    if not np.all(np.isfinite(pts)):
        raise InvalidInputError("hull vertices must be finite", where=where)
    from scipy.spatial import QhullError

    try:
        return Mesh.from_points(pts, source=where)
    except (QhullError, ValueError) as exc:
        raise InvalidInputError(
            "hull vertices are degenerate (flat or too few)", where=where
        ) from exc


def _primitive(kind: str, params: tuple[float, ...]) -> Shape:
    """The geometry shape of an FCL primitive described as ``(kind, params)``."""
    if kind == "box":
        return Box((params[0], params[1], params[2]))
    if kind == "sphere":
        return Sphere(params[0])
    if kind == "ellipsoid":
        from safeplan.geometry.circumscribe import circumscribed_ball

        if not all(np.isfinite(v) and v > 0.0 for v in params):
            raise InvalidInputError("semi-axes must be positive and finite")
        return Mesh.from_points(
            circumscribed_ball() * np.asarray(params[:3]), source="FCL ellipsoid"
        )
    return axial_shape(kind, params[0], params[1])
