"""The one polygonisation rule: circumscribed polytopes contain the curved shapes, closely."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from safeplan.geometry import Capsule, Cone, Cylinder, Sphere
from safeplan.geometry.circumscribe import (
    CIRCLE_SIDES,
    GROW_POINTS,
    SPHERE_POINTS,
    circle_excess,
    circumscribed_ball,
    circumscribed_polygon,
    fibonacci_sphere,
)
from safeplan.planning.bodies import shape_pieces


def _dense_surface(shape, rng, n=200_000) -> np.ndarray:
    """Points on the true surface (rim circles and apex included), shape frame."""
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    ang = rng.uniform(0.0, 2.0 * np.pi, n)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    if isinstance(shape, Sphere):
        return shape.radius * u
    if isinstance(shape, Capsule):
        ends = np.where(u[:, 2:] >= 0.0, 0.5, -0.5) * shape.length
        return shape.radius * u + np.column_stack([np.zeros((n, 2)), ends])
    half = shape.length / 2.0
    z = rng.uniform(-half, half, n)
    if isinstance(shape, Cylinder):
        side = np.column_stack([shape.radius * ring, z])
        rims = np.column_stack([shape.radius * ring, np.sign(z) * half])
        return np.vstack([side, rims])
    # cone: slant surface from the base rim to the apex, the base rim itself, the apex
    t = rng.uniform(0.0, 1.0, n)
    slant = np.column_stack([(1.0 - t)[:, None] * shape.radius * ring, -half + t * 2.0 * half])
    rim = np.column_stack([shape.radius * ring, np.full(n, -half)])
    return np.vstack([slant, rim, [[0.0, 0.0, half]]])


SHAPES = [Sphere(0.07), Cylinder(0.05, 0.3), Cone(0.04, 0.1), Capsule(0.03, 0.2)]


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.kind)
def test_every_surface_point_lies_inside_the_polytope(shape):
    # dense samples of the true surface (rims and apex included) satisfy every facet
    # inequality of the circumscribed polytope: the polytope contains the shape
    pts = _dense_surface(shape, np.random.default_rng(11))
    eq = ConvexHull(shape.hull_vertices()).equations
    worst = float(np.max(pts @ eq[:, :3].T + eq[:, 3]))
    assert worst <= 1e-12 * shape.radius_m


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.kind)
def test_the_planner_pieces_are_the_same_polytope(shape):
    # a cylinder obstacle (clearance, scene) and a cylinder link (planner) get one polytope
    ((piece,),) = [shape_pieces(shape)]
    V = shape.hull_vertices()
    hull = V[ConvexHull(V).vertices]
    assert sorted(map(tuple, piece.vertices)) == sorted(map(tuple, hull))


def test_the_stated_excesses():
    # the docstring's numbers: circle corners 0.48 % out, ball vertices 0.75 %, grow 9.6 %
    corners = np.linalg.norm(circumscribed_polygon(CIRCLE_SIDES), axis=1)
    assert np.allclose(corners, 1.0 + circle_excess())
    assert circle_excess() == pytest.approx(0.0048, abs=5e-5)
    ball = np.max(np.linalg.norm(circumscribed_ball(SPHERE_POINTS), axis=1)) - 1.0
    assert ball == pytest.approx(0.0075, abs=5e-5)
    grow = np.max(np.linalg.norm(circumscribed_ball(GROW_POINTS), axis=1)) - 1.0
    assert grow == pytest.approx(0.096, abs=5e-4)


@pytest.mark.parametrize("points", [GROW_POINTS, 100, SPHERE_POINTS])
def test_the_ball_polytope_has_every_facet_at_least_one_out(points):
    eq = ConvexHull(circumscribed_ball(points)).equations
    assert np.min(-eq[:, 3]) == pytest.approx(1.0, abs=1e-12)
    assert np.all(-eq[:, 3] >= 1.0 - 1e-12)


def test_fibonacci_points_are_unit_and_spread():
    pts = fibonacci_sphere(SPHERE_POINTS)
    assert np.allclose(np.linalg.norm(pts, axis=1), 1.0)
    assert np.allclose(pts.mean(axis=0), 0.0, atol=1e-2)
    # cached and read-only: callers scale copies
    assert fibonacci_sphere(SPHERE_POINTS) is pts
    with pytest.raises(ValueError):
        pts[0, 0] = 0.0


def test_polygon_edges_touch_the_circle():
    P = circumscribed_polygon(CIRCLE_SIDES)
    mid = 0.5 * (P + np.roll(P, -1, axis=0))
    assert np.allclose(np.linalg.norm(mid, axis=1), 1.0)
    assert len(P) == CIRCLE_SIDES
    assert math.isclose(np.linalg.norm(P[0]), 1.0 / math.cos(math.pi / CIRCLE_SIDES))
