"""The FCL adapter's fast distance path agrees with python-fcl's ordinary call."""

import fcl
import numpy as np

from safeplan.adapters import fcl_
from safeplan.planning.bodies import shape_polytope


def test_signed_distance_matches_a_fresh_fcl_query_and_shares_nothing():
    rng = np.random.default_rng(5)
    a = fcl_.collision_object(fcl_.convex(shape_polytope("cylinder", [0.05, 0.3])))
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
