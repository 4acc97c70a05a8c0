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


def _dense_min(checker, a, b, n):
    t = np.linspace(0.0, 1.0, n)
    return min(checker.clearance(a + (b - a) * x) for x in t)


def test_path_clearance_brackets_the_minimum_between_samples(checker):
    tol = checker.motion.settings.clearance_tol_m
    rng = np.random.default_rng(11)
    robot = checker.robot
    checked = 0
    while checked < 4:
        a, b = rng.uniform(0.5 * robot.lower, 0.5 * robot.upper, (2, 6))
        if not checker.check_motion(a, b):
            continue
        checked += 1
        pc = checker.path_clearance([a, b])
        assert pc.lower_m <= pc.upper_m <= pc.lower_m + tol + 1e-12
        assert pc.pair is not None and all(isinstance(n, str) for n in pc.pair)
        # every configuration on the edge is at least lower_m clear, and the endpoints'
        # clearances bound the minimum from above
        dense = _dense_min(checker, a, b, 2001)
        assert pc.lower_m <= dense + 1e-12
        assert pc.upper_m <= min(checker.clearance(a), checker.clearance(b)) + 1e-12
        # the bracket holds the minimum a much finer search finds near the argmin
        t = np.linspace(0.0, 1.0, 401)
        d = np.array([checker.clearance(a + (b - a) * x) for x in t])
        k = int(np.argmin(d))
        lo, hi = t[max(k - 1, 0)], t[min(k + 1, 400)]
        fine = min(checker.clearance(a + (b - a) * x) for x in np.linspace(lo, hi, 801))
        assert pc.lower_m <= fine + 1e-12
        assert fine >= pc.upper_m - tol - 1e-9


def test_path_clearance_is_below_a_sampled_minimum_that_misses_the_dip(checker):
    # a swing past the table: samples every 0.02 rad step over the minimum
    path = np.array([[0.0, 0.9, 0.6, 0.0, 0.0, 0.0], [0.0, 0.3, 0.3, 0.0, 0.3, 0.0]])
    if not checker.certify_path(path).valid:
        pytest.skip("the reference swing is not free with this fixture")
    pc = checker.path_clearance(path)
    _, d = checker.clearance_profile(path, 0.02)
    assert pc.lower_m <= d.min() + 1e-12
    single = checker.path_clearance(path[:1])
    assert single.lower_m == single.upper_m == pytest.approx(checker.clearance(path[0]))


def test_path_clearance_input_errors(checker):
    with pytest.raises(InvalidInputError, match=r"path: expected an \(m, 6\) array"):
        checker.path_clearance(np.zeros((2, 5)))
    empty = SafetyChecker(arm6(), (), None)
    pc = empty.path_clearance(np.zeros((2, 6)))
    assert pc.lower_m <= pc.upper_m


def _user_setup(robot, dim=None):
    """A SimpleSetup written the way an OMPL user writes one (not safeplan's adapter)."""
    from ompl import base as ob
    from ompl import geometric as og

    n = robot.dof if dim is None else dim
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(robot.lower[i % robot.dof]))
        bounds.setHigh(i, float(robot.upper[i % robot.dof]))
    space.setBounds(bounds)
    return space, og.SimpleSetup(space)


def test_install_makes_a_users_simple_setup_plan_certified_paths(checker):
    from ompl import geometric as og
    from ompl import util as ou

    robot = checker.robot
    space, ss = _user_setup(robot)
    checker.install(ss)
    start, goal = space.allocState(), space.allocState()
    q0 = np.array([0.0, -0.3, 0.9, 0.0, 0.3, 0.0])
    q1 = np.array([1.2, -0.2, 0.8, 0.1, 0.2, 0.4])
    assert checker.is_valid(q0) and checker.is_valid(q1)
    for i in range(robot.dof):
        start[i], goal[i] = float(q0[i]), float(q1[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    ou.RNG.setSeed(3)
    assert ss.solve(5.0)
    ss.simplifySolution(0.5)
    path = np.array([s[0 : robot.dof] for s in ss.getSolutionPath().getStates()])
    cert = checker.certify_path(path)
    assert cert.valid, cert.message
    # OMPL asked the certified validator, not its discrete one
    mv = ss.getSpaceInformation().getMotionValidator()
    assert type(mv).__name__ == "_MotionValidator"
    assert checker.motion_checks > 0


def test_install_refuses_other_spaces(checker):
    _, ss = _user_setup(checker.robot, dim=checker.robot.dof + 1)
    with pytest.raises(InvalidInputError, match="RealVectorStateSpace of the robot's 6 joints"):
        checker.install(ss)
    with pytest.raises(InvalidInputError, match="SimpleSetup"):
        checker.install(object())
