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

__all__ = [
    "CIRCLE_SIDES",
    "GROW_POINTS",
    "SPHERE_POINTS",
    "circle_excess",
    "circumscribed_ball",
    "circumscribed_polygon",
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
