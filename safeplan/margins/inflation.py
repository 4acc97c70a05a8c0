"""Inflated geometry: convex sets that contain the object at every pose of its polytope.

Theory: docs/margins.md, section "Inflated geometry".

The swept hull of a convex piece with hull vertices ``q`` is the hull of
``{R_nom q + dt_v + w_v x R_nom q}`` over the polytope's vertices ``(dt_v, w_v)`` (the
linearised pose map is bilinear in pose and point, so its image of
``polytope x piece`` lies in that hull), grown by the rotation remainder
``|w|_max^2 |q|_max / 2`` (a Minkowski sum with a circumscribed polyhedron of that
radius). Without a vertex set (the ``"lp"`` method) it is the intersection of the
half-spaces ``u . p <= h_swept(u) + remainder`` over a fixed set of directions, each
support value from LPs. Non-convex meshes are swept piece by piece (coacd pieces,
or the plain hull without the ``decomp`` extra).

Three inflation modes share one interface, each giving convex pieces and FCL
geometry in the object frame: ``none`` (the nominal object), ``padding`` (the object
grown by the scalar pad), ``swept`` (the swept hull, default).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from safeplan.errors import InvalidInputError
from safeplan.geometry.shapes import Mesh, Shape, minkowski_ball
from safeplan.margins.directional import (
    MarginModel,
    _hull_points,
    _linear_support_lp,
    _swept_cloud_hull,
    circumscribed_vertices,
    fibonacci_directions,
)
from safeplan.tolerances import TOL

__all__ = ["INFLATION_MODES", "InflatedGeometry", "SweptHull", "inflate", "swept_hull"]

#: the inflation modes, in order of growing safety
INFLATION_MODES = ("none", "padding", "swept")

# directions of the half-spaces bounding the swept hull when there is no vertex set
_LP_HULL_DIRECTIONS = 64


@dataclass(frozen=True, eq=False)
class SweptHull:
    """Convex pieces that together contain the object at every pose of the polytope.

    Attributes:
        pieces: vertex sets (each (k, 3)), object frame at the nominal pose; each
            piece's hull contains the matching convex piece of the object at every pose.
        remainder_m: per-piece rotation remainders added, metres.
        method: ``"vertices"`` or ``"lp"``.
    """

    pieces: tuple[np.ndarray, ...]
    remainder_m: tuple[float, ...]
    method: str

    @cached_property
    def _equations(self) -> tuple[np.ndarray, ...]:
        from scipy.spatial import ConvexHull

        return tuple(ConvexHull(p).equations for p in self.pieces)

    def contains(self, points: ArrayLike, tol: float | None = None) -> np.ndarray:
        """(k,) whether each point (k, 3), object frame, lies in some piece's hull.

        Args:
            points: (k, 3) points in the object frame.
            tol: slack in metres on the facet inequalities (default ``TOL.contains``).
        """
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        t = TOL.contains if tol is None else float(tol)
        inside = np.zeros(P.shape[0], dtype=bool)
        for eq in self._equations:
            step = max(1, 2_000_000 // len(eq))
            for i in range(0, P.shape[0], step):
                chunk = P[i : i + step] @ eq[:, :3].T + eq[:, 3]
                inside[i : i + step] |= np.all(chunk <= t, axis=1)
        return inside

    def support(self, u: ArrayLike) -> float | np.ndarray:
        """Support function of the union of the pieces, object frame."""
        U = np.asarray(u, dtype=float)
        vals = np.max(np.stack([np.max(U.reshape(-1, 3) @ p.T, axis=1) for p in self.pieces]), 0)
        return float(vals[0]) if U.ndim == 1 else vals

    @cached_property
    def _shapes(self) -> tuple[Mesh, ...]:
        return tuple(Mesh.from_points(p, source="swept hull") for p in self.pieces)

    def shapes(self) -> tuple[Mesh, ...]:
        """The pieces as convex :class:`~safeplan.geometry.Mesh` shapes."""
        return self._shapes


def swept_hull(model: MarginModel) -> SweptHull:
    """The swept hull of ``model.shape`` over ``model.polytope`` (see the module docstring).

    Raises:
        UnboundedError: the polytope is unbounded.
    """
    R = model.R_nominal
    shape = model.shape
    pieces = []
    rems = []
    for piece in shape.convex_pieces():
        piece = np.asarray(piece, dtype=float)
        # points of the true piece lie within both radii of the origin
        radius = min(shape.radius_m, float(np.max(np.linalg.norm(piece, axis=1))))
        rem = 0.5 * model.w_max_rad**2 * radius
        if piece.shape[0] > TOL.max_swept_object_vertices:
            # a containing polytope with fewer vertices (as for the margins): the swept
            # cloud has one point per piece vertex and polytope vertex
            piece = circumscribed_vertices(piece, TOL.max_swept_object_vertices // 2)
        r = piece @ R.T
        if model.method == "vertices":
            cloud = _swept_cloud_hull(r, model.vertex_data()[0])
            pts = minkowski_ball(cloud, rem)
        else:
            pts = _swept_by_halfspaces(model, r, rem)
        pieces.append(_hull_points(pts @ R))
        rems.append(float(rem))
    return SweptHull(tuple(pieces), tuple(rems), model.method)


def _swept_by_halfspaces(model: MarginModel, r: np.ndarray, rem: float) -> np.ndarray:
    """Vertices of ``{p : u . p <= h_swept(u) + rem}`` over fixed directions ``u``."""
    from scipy.spatial import HalfspaceIntersection

    if not model.polytope.bounded:
        from safeplan.margins.directional import _unbounded

        raise _unbounded("the swept hull", model.polytope)
    U = np.vstack([np.eye(3), -np.eye(3), fibonacci_directions(_LP_HULL_DIRECTIONS)])
    h = _linear_support_lp(model.polytope, r, U, rotations=not model.shape.rotation_invariant)
    x_c, _ = model.polytope.chebyshev
    c = r.mean(axis=0)
    w_c = np.zeros(3) if model.shape.rotation_invariant else x_c[3:]
    interior = c + x_c[:3] + np.cross(w_c, c)
    H = np.hstack([U, -(h + rem)[:, None]])
    return HalfspaceIntersection(H, interior).intersections


@dataclass(frozen=True, eq=False)
class InflatedGeometry:
    """Convex pieces covering the object in one inflation mode, object frame.

    Attributes:
        mode: ``"none"``, ``"padding"`` or ``"swept"``.
        pieces: convex shapes (primitives or convex meshes), object frame.
        pad_m: the scalar pad applied (``padding`` mode), else 0.
    """

    mode: str
    pieces: tuple[Shape, ...]
    pad_m: float = 0.0

    def fcl_geometries(self) -> list[Any]:
        """FCL geometry of every piece, object frame."""
        return [p.fcl_geometry() for p in self.pieces]

    def support(self, u: ArrayLike) -> float | np.ndarray:
        """Support function of the union of the pieces, object frame."""
        U = np.asarray(u, dtype=float)
        vals = np.max(
            np.stack([np.atleast_1d(p.support(U.reshape(-1, 3))) for p in self.pieces]), 0
        )
        return float(vals[0]) if U.ndim == 1 else vals


def _object_pieces(shape: Shape) -> tuple[Shape, ...]:
    if shape.is_convex:
        return (shape,)
    source = shape.source if isinstance(shape, Mesh) else type(shape).__name__
    return tuple(Mesh.from_points(p, source=f"piece of {source}") for p in shape.convex_pieces())


def inflate(model: MarginModel, mode: str = "swept") -> InflatedGeometry:
    """Geometry of the object for collision checks, inflated for its pose uncertainty.

    Args:
        model: the object, its polytope and nominal rotation.
        mode: ``"none"`` (nominal object), ``"padding"`` (grown by the scalar pad)
            or ``"swept"`` (the swept hull, default).

    Raises:
        InvalidInputError: unknown mode.
        UnboundedError: the polytope is unbounded (``padding`` and ``swept``).
    """
    if mode not in INFLATION_MODES:
        raise InvalidInputError(
            f'unknown inflation mode "{mode}" (accepted: {", ".join(INFLATION_MODES)})',
            where="mode",
        )
    if mode == "none":
        return InflatedGeometry("none", _object_pieces(model.shape))
    if mode == "padding":
        pad = model.padding.padding_m
        pieces = tuple(p.grown(pad) for p in _object_pieces(model.shape))
        return InflatedGeometry("padding", pieces, float(pad))
    return InflatedGeometry("swept", swept_hull(model).shapes())
