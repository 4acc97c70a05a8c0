"""Circumscribed polytopes of curved shapes: the one polygonisation rule of safeplan.

Theory: "Margins and inflation" (docs/margins.md). Wherever a curved surface must
become a polytope (a hull for the margin stage, a convex piece for the planner, the
distance proxy of a cylinder or a cone in FCL), it is replaced by a polytope that
*contains* it, built here:

- a circle of radius ``r`` by the regular ``CIRCLE_SIDES``-gon whose edges touch it
  (corners at ``r / cos(pi / n)``: at most ``r (1 / cos(pi / 32) - 1) = 0.48 % r``
  outside the circle, 32 sides);
- a ball of radius ``r`` by ``SPHERE_POINTS`` Fibonacci points on a sphere, scaled so
  that the nearest facet of their hull touches the ball (vertices at most
  ``0.75 % r`` outside it, 500 points);
- a ball grown around hull vertices by a small pad (:func:`minkowski_ball` of the
  shapes) by ``GROW_POINTS`` points (at most ``9.6 %`` of the pad outside it, 42
  points: the pad is small, the vertex count multiplies).

Containment is exact by construction (every facet plane is at distance >= r from the
centre), not a sampling claim. The counts were chosen by measurement: FCL's signed
distance between a box and a 32-gon prism or a 1000-vertex capsule hull costs
6.8-8.1 us, against 6.5-7.3 us for the 24-gon / 200-vertex pieces the planner used
before, so the finer rule costs the planner almost nothing.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from safeplan.tolerances import TOL

__all__ = [
    "CIRCLE_SIDES",
    "GROW_POINTS",
    "SPHERE_POINTS",
    "circle_excess",
    "circumscribed_ball",
    "circumscribed_polygon",
    "circumscribed_vertices",
    "fibonacci_sphere",
]

#: sides of the polygon circumscribing a circle (cylinders, cones): corners 0.48 % out
CIRCLE_SIDES = 32
#: points of the polyhedron circumscribing a ball (spheres, capsule caps): vertices 0.75 % out
SPHERE_POINTS = 500
#: points of the polyhedron that grows a hull by a small pad: vertices 9.6 % of the pad out
GROW_POINTS = 42


def circle_excess(sides: int = CIRCLE_SIDES) -> float:
    """``1 / cos(pi / sides) - 1``: how far the polygon's corners stick out, per unit radius."""
    return 1.0 / math.cos(math.pi / sides) - 1.0


@lru_cache(maxsize=8)
def circumscribed_polygon(sides: int = CIRCLE_SIDES) -> np.ndarray:
    """(sides, 2) corners of the regular polygon whose edges touch the unit circle.

    The corners sit at angles ``(k + 1/2) 2 pi / sides`` and radius ``1 / cos(pi / sides)``.
    Read-only (cached); scale it by the radius.
    """
    ang = (np.arange(sides) + 0.5) * (2.0 * np.pi / sides)
    pts = np.stack([np.cos(ang), np.sin(ang)], axis=1) / math.cos(math.pi / sides)
    pts.setflags(write=False)
    return pts


@lru_cache(maxsize=8)
def fibonacci_sphere(points: int) -> np.ndarray:
    """(points, 3) Fibonacci lattice on the unit sphere (read-only, cached).

    Point ``i`` has ``z = 1 - (2 i + 1) / points`` and azimuth ``(i + 1/2) pi (3 - sqrt 5)``
    (the golden angle): near-uniform spacing, the same set on every call.
    """
    i = np.arange(points) + 0.5
    z = 1.0 - 2.0 * i / points
    rho = np.sqrt(1.0 - z * z)
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    pts = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)
    pts.setflags(write=False)
    return pts


@lru_cache(maxsize=8)
def circumscribed_ball(points: int = SPHERE_POINTS) -> np.ndarray:
    """(points, 3) vertices of a polyhedron containing the unit ball (read-only, cached).

    :func:`fibonacci_sphere` scaled by ``1 / d``, ``d`` the distance of its hull's
    nearest facet plane from the centre: every facet then lies at distance >= 1, so
    the hull contains the ball. A linear map ``A`` of it contains the ellipsoid ``A B``.
    """
    from scipy.spatial import ConvexHull

    pts = np.array(fibonacci_sphere(points))
    inradius = float(np.min(-ConvexHull(pts).equations[:, 3]))
    pts = pts / inradius
    pts.setflags(write=False)
    return pts


# rows of a points x directions product held at once (bounds memory, not results)
_CLOUD_CHUNK = 400_000


def _hull_points(P: np.ndarray) -> np.ndarray:
    """Vertices of the hull of ``P`` (all unique points when the hull is flat)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return P[ConvexHull(P).vertices]
    except (QhullError, ValueError):
        return np.unique(P, axis=0)


def circumscribed_vertices(points: np.ndarray, k: int) -> np.ndarray:
    """Vertices of a convex polytope that contains the hull of ``points``, with few vertices.

    The intersection of about ``k`` supporting half-spaces of the hull: its ``k / 2``
    largest facets (coplanar triangles merged), which keep a part's flat faces, edges
    and corners exact, and ``k / 2`` planes ``u . x <= h(u)`` with normals spread over
    the sphere (:func:`fibonacci_sphere`) and offsets the points' supports, which
    bound the curved rest (there the polytope reaches past the hull by a second-order
    amount in the spacing of the normals: measured 0.16 % of the radius of a
    164k-vertex sphere at ``k = 4000``, nothing on boxes and faceted cylinders). Every
    plane supports the hull, so the intersection contains it; offsets are pushed out by
    a rounding allowance. The hull's own vertices are returned when they are fewer.

    Args:
        points: (n, 3) points whose hull has volume.
        k: number of half-spaces (at least 8).
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    k = max(int(k), 8)
    centre = points.mean(axis=0)
    scale = max(float(np.max(np.abs(points - centre))), 1.0)
    hull = ConvexHull(points)
    P = hull.points[hull.vertices]
    # facets: merge coplanar triangles, keep the largest planes
    eq = hull.equations  # rows (n, c): n . x + c <= 0 inside, n unit
    tri = hull.points[hull.simplices]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    key = np.round(np.hstack([eq[:, :3], eq[:, 3:] / scale]), 7)
    _, group = np.unique(key, axis=0, return_inverse=True)
    group = group.reshape(-1)
    total = np.bincount(group, weights=area)
    first = np.full(total.shape[0], -1)
    first[group[::-1]] = np.arange(len(group))[::-1]
    best = np.argsort(-total, kind="stable")[: k // 2]
    N_f = eq[first[best], :3]
    N = np.vstack([N_f, fibonacci_sphere(k - len(best))])
    # supports along every normal (the facets' too: exact, not the rounded planes), in
    # blocks of points against all normals (one BLAS product each: blocks of a few
    # normals against all points cost 100 s on a 200k-vertex hull), so that a large
    # hull never needs a points x normals matrix
    step = max(1, 5 * _CLOUD_CHUNK // len(N))
    h = np.full(len(N), -np.inf)
    for i in range(0, len(P), step):
        np.maximum(h, np.max(P[i : i + step] @ N.T, axis=0), out=h)
    h = h + TOL.lp_feasibility * scale  # rounding must not cut the hull
    # qhull's convention: rows [A | -b] for A x <= b
    hs = HalfspaceIntersection(np.hstack([N, -h[:, None]]), centre)
    out = _hull_points(hs.intersections)
    return out if len(out) < len(P) else P
