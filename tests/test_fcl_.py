"""The FCL adapter's fast distance path agrees with python-fcl's ordinary call."""

import fcl
import numpy as np
import pytest

from safeplan.adapters import fcl_
from safeplan.errors import InvalidInputError
from safeplan.geometry import Box, Cone, Cylinder, Mesh, Sphere
from safeplan.geometry.circumscribe import circle_excess


def test_signed_distance_matches_a_fresh_fcl_query_and_shares_nothing():
    rng = np.random.default_rng(5)
    a = fcl_.collision_object(fcl_.convex(Cylinder(0.05, 0.3).hull_vertices()))
    b = fcl_.collision_object(fcl_.box([0.3, 0.2, 0.05]))
    req = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=True)
    signs = set()
    for _ in range(300):
        fcl_.set_pose(a, np.eye(3), rng.uniform(-0.3, 0.3, 3))
        expected = fcl.distance(a, b, req, fcl.DistanceResult())
        got = fcl_.signed_distance(a, b)
        assert got == expected
        assert got == fcl_.distance(a, b).distance_m
        signs.add(got > 0)
    assert signs == {True, False}
    # The shared result must stay untouched, or witness copying would come back.
    assert fcl_._NO_WITNESS_RESULT.min_distance == -np.inf
    assert fcl_._NO_WITNESS_RESULT.o1 is None


def test_collide_agrees_with_the_sign_of_the_distance():
    rng = np.random.default_rng(6)
    a = fcl_.collision_object(fcl_.box([0.1, 0.1, 0.1]))
    b = fcl_.collision_object(fcl_.box([0.2, 0.1, 0.3]))
    for _ in range(300):
        fcl_.set_pose(a, np.eye(3), rng.uniform(-0.3, 0.3, 3))
        d = fcl_.signed_distance(a, b)
        if abs(d) > 1e-9:
            assert fcl_.collide(a, b) == (d < 0)


def _corners(half):
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
    return signs * half


def _sdf_origin(points):
    """Signed distance of the origin to the hull of ``points`` (negative inside)."""
    from scipy.spatial import ConvexHull

    from safeplan.geometry import Mesh

    top = float(np.max(ConvexHull(points).equations[:, 3]))
    if top <= 0.0:
        return top  # inside: minus the distance to the nearest facet plane
    return float(Mesh.from_points(points).distance_to_points(np.zeros((1, 3)))[0])


def _rigid(R, t):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def test_sphere_and_capsule_distances_are_exact_through_their_cores():
    # sd(core + ball_r, K) = sd(core, K) - r; the reference is the signed distance of the
    # origin to the Minkowski difference box - core (a polytope), for radii up to 1000 m
    from safeplan.pose.rotations import exp_so3

    rng = np.random.default_rng(40)
    for _ in range(150):
        half = rng.uniform(0.01, 0.2, 3)
        box = fcl_.collision_object(fcl_.box(2 * half))
        r, length = 10 ** rng.uniform(-3, 3, 2)
        R = exp_so3(rng.normal(size=3))
        c = rng.normal(size=3) * rng.choice([0.05, r, 2 * r])
        ends = c + np.outer([-0.5, 0.5], R[:, 2] * length)
        V = _corners(half)
        for geometry, core in ((fcl_.sphere(r), [c]), (fcl_.capsule(r, length), ends)):
            exact = _sdf_origin(np.vstack([V - p for p in core])) - r
            obj = fcl_.collision_object(geometry, _rigid(R, c))
            for a, b in ((obj, box), (box, obj)):
                res = fcl_.distance(a, b)
                assert res.distance_m == fcl_.signed_distance(a, b)
                assert res.distance_m == pytest.approx(exact, abs=1e-12 * max(1.0, r, length))
                # the witnesses are |d| apart
                gap = np.linalg.norm(res.point_a - res.point_b)
                assert gap == pytest.approx(abs(exact), abs=1e-9 * max(1.0, r, length))


def test_two_spheres_are_measured_centre_to_centre():
    rng = np.random.default_rng(41)
    for _ in range(200):
        r1, r2 = 10 ** rng.uniform(-3, 3, 2)
        c1, c2 = rng.normal(size=(2, 3)) * rng.choice([0.0, 0.1, 1000.0])
        a = fcl_.collision_object(fcl_.sphere(r1), _rigid(np.eye(3), c1))
        b = fcl_.collision_object(fcl_.sphere(r2), _rigid(np.eye(3), c2))
        exact = np.linalg.norm(c1 - c2) - r1 - r2
        assert fcl_.signed_distance(a, b) == pytest.approx(exact, abs=1e-9 * (1 + r1 + r2))


def _cylinder_sdf(P, r, length):
    rho = np.hypot(P[:, 0], P[:, 1])
    q = np.stack([rho - r, np.abs(P[:, 2]) - length / 2], axis=1)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return np.where(np.any(q > 0, axis=1), outside, np.max(q, axis=1))


def test_cylinder_distances_never_exceed_the_truth():
    # the proxy is the cylinder's circumscribed 32-gon prism: at most r (1 / cos(pi / 32) - 1)
    # too small
    rng = np.random.default_rng(42)
    slack = circle_excess()
    for _ in range(300):
        r, length = 10 ** rng.uniform(-2, 3, 2)
        cyl = fcl_.shape_object(Cylinder(r, length))
        ball_r = 10 ** rng.uniform(-3, 2)
        c = rng.normal(size=3) * rng.choice([0.01, r, length])
        ball = fcl_.collision_object(fcl_.sphere(ball_r), _rigid(np.eye(3), c))
        exact = float(_cylinder_sdf(c[None], r, length)[0]) - ball_r
        got = fcl_.signed_distance(ball, cyl)
        assert exact - slack * r - 1e-9 * (r + length) <= got <= exact + 1e-9 * (r + length)


def test_curved_proxies_are_the_shapes_own_polytopes():
    # one rule: the distance proxy of a cylinder or a cone is its hull_vertices(), the
    # polytope the planner's piece of the same shape has
    for shape in (Cylinder(0.05, 0.3), Cone(0.04, 0.1)):
        obj = fcl_.shape_object(shape)
        ((_, planner_vertices),) = fcl_.polytope_pieces(shape)
        probe = fcl_.collision_object(fcl_.box([0.01, 0.01, 0.01]))
        proxy = fcl_.collision_object(fcl_.convex(planner_vertices))
        for t in ([0.2, 0.0, 0.0], [0.07, 0.07, 0.05], [0.0, 0.0, 0.4]):
            fcl_.set_pose(probe, np.eye(3), np.array(t))
            assert fcl_.signed_distance(probe, obj) == fcl_.signed_distance(probe, proxy)
        assert sorted(map(tuple, planner_vertices)) == sorted(map(tuple, shape.hull_vertices()))


def test_a_bare_fcl_cylinder_gets_the_same_proxy_as_the_shape():
    probe = fcl_.collision_object(fcl_.box([0.01, 0.01, 0.01]))
    fcl_.set_pose(probe, np.eye(3), np.array([0.08, 0.05, 0.02]))
    for bare, shape in (
        (fcl_.cylinder(0.1, 0.2), Cylinder(0.1, 0.2)),
        (fcl_.cone(0.1, 0.2), Cone(0.1, 0.2)),
    ):
        d_bare = fcl_.signed_distance(probe, fcl_.collision_object(bare))
        assert d_bare == fcl_.signed_distance(probe, fcl_.shape_object(shape))
    with pytest.raises(InvalidInputError, match="radius"):
        fcl_.collision_object(fcl_.cylinder(0.0, 0.2))


def test_polytope_pieces_of_a_box_and_a_sphere():
    ((geometry, corners),) = fcl_.polytope_pieces(Box((0.1, 0.2, 0.3)))
    assert fcl_.describe(geometry) == ("box", (0.1, 0.2, 0.3))
    assert np.allclose(np.abs(corners), [0.05, 0.1, 0.15])
    ((_, vertices),) = fcl_.polytope_pieces(Sphere(0.1))
    assert len(vertices) == len(Sphere(0.1).hull_vertices())
    assert fcl_.describe(fcl_.shape_geometry(Mesh.from_points(corners)))[0] == "opaque"


def test_a_plain_sphere_probe_is_not_proxied():
    # radius 0 is already a point; point_distances measures the real shape
    assert type(fcl_.collision_object(fcl_.sphere(0.0))) is fcl.CollisionObject
    d = fcl_.point_distances(fcl_.cylinder(1.0, 2.0), [[2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert d == pytest.approx([1.0, 0.0], abs=1e-6)
