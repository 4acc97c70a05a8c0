import numpy as np
import pytest

import safeplan.planning as planning
from safeplan.errors import InvalidInputError
from safeplan.planning import SafetyChecker
from tests.planning_helpers import arm6, held_box, table_scene


@pytest.fixture(scope="module")
def checker():
    return SafetyChecker(arm6(), table_scene(), held_box())


def test_public_names_resolve():
    for name in planning.__all__:
        assert getattr(planning, name) is not None


def test_input_errors(checker):
    with pytest.raises(InvalidInputError, match=r"q: expected 6 joint values, got 7"):
        checker.is_valid(np.zeros(7))
    with pytest.raises(InvalidInputError, match=r"q2: joint values must be finite"):
        checker.check_motion(np.zeros(6), [0, 0, np.inf, 0, 0, 0])
    with pytest.raises(InvalidInputError, match=r"path: expected an \(m, 6\) array"):
        checker.certify_path(np.zeros((3, 5)))
    with pytest.raises(InvalidInputError, match=r"step_rad"):
        checker.clearance_profile(np.zeros((2, 6)), step_rad=0)


def test_out_of_limits(checker):
    q = np.zeros(6)
    q[2] = 3.0
    assert not checker.is_valid(q)
    assert not checker.check_motion(np.zeros(6), q)
    cert = checker.certify_path([np.zeros(6), q])
    assert not cert.valid and "waypoint 1: joint 'elbow'" in cert.message


def test_certify_path(checker):
    good = np.array([[0.0] * 6, [0.5, 0.3, 0.3, 0.0, 0.3, 0.0], [1.0, 0.3, 0.3, 0.0, 0.3, 0.0]])
    cert = checker.certify_path(good)
    assert cert.valid and cert.edges == 2 and cert.first_invalid_edge is None
    bad = np.vstack([good, [[0.0, 1.2, 0.9, 0.0, 0.0, 0.0]]])  # last edge ends in the table
    cert = checker.certify_path(bad)
    assert not cert.valid and cert.first_invalid_edge == 2 and "edge 2" in cert.message
    assert checker.certify_path(good[:1]).valid
    assert not checker.certify_path(bad[-1:]).valid


def test_check_motion_is_symmetric(checker):
    rng = np.random.default_rng(4)
    robot = checker.robot
    for _ in range(30):
        a, b = rng.uniform(robot.lower, robot.upper, (2, 6))
        assert checker.check_motion(a, b) == checker.check_motion(b, a)


def test_clearance(checker):
    d, pair = checker.closest_pair(np.zeros(6))
    assert d == checker.clearance(np.zeros(6)) > 0
    assert pair is not None
    s, dd = checker.clearance_profile([[0.0] * 6, [1.0, 0.3, 0.3, 0.0, 0.3, 0.0]], step_rad=0.1)
    assert len(s) == len(dd) == 11 and s[0] == 0.0 and np.all(np.diff(s) > 0)
    assert dd[0] == pytest.approx(d)
    assert np.all(dd > 0)
    assert SafetyChecker(arm6()).clearance(np.zeros(6)) > 0  # self pairs only
    checker.reset_counters()
    checker.is_valid(np.zeros(6))
    assert checker.state_checks == 1 and checker.motion_checks == 0
