import itertools

import numpy as np
import pytest

from safeplan.adapters import fcl_
from safeplan.errors import InvalidInputError
from safeplan.planning import Obstacle, PlanStatus, RobotModel, SafetyChecker, plan, planner_names
from tests.planning_helpers import arm6, held_box, pose, table_scene

START = np.zeros(6)
# Over the table, the box held low in front of the arm.
GOAL = np.array([0.2, 1.4, -0.1, 0.8, -0.8, 0.7])


@pytest.fixture(scope="module")
def robot():
    return arm6()


@pytest.fixture(scope="module")
def checker(robot):
    scene = [*table_scene(), Obstacle("wall", fcl_.box([0.05, 0.6, 0.5]), pose(0.45, 0.0, 0.75))]
    return SafetyChecker(robot, scene, held_box())


def dense_free(checker, path, step=0.005):
    for a, b in itertools.pairwise(path):
        n = int(np.ceil(np.abs(b - a).max() / step)) + 1
        for t in np.linspace(0, 1, n):
            if not checker.is_valid(a + t * (b - a)):
                return False
    return True


def test_plan_around_a_wall_with_the_held_box(checker):
    assert checker.is_valid(START) and checker.is_valid(GOAL)
    assert not checker.check_motion(START, GOAL)  # the straight line hits the wall
    res = plan(checker, START, GOAL, seed=1, time_limit_s=20.0)
    assert res.status is PlanStatus.EXACT and res.solved
    assert res.certified
    np.testing.assert_allclose(res.path[0], START)
    np.testing.assert_allclose(res.path[-1], GOAL)
    assert res.path.shape[1] == 6 and len(res.path) >= 3
    assert res.min_clearance_m is not None and res.min_clearance_m > 0
    assert res.state_checks > 0 and res.motion_checks > 0
    assert res.planning_time_s > 0 and res.total_time_s >= res.planning_time_s
    assert res.joint_names == checker.joint_names
    assert dense_free(checker, res.path)
    assert checker.certify_path(res.path).valid


def test_seed_reproduces_the_path(checker):
    a = plan(checker, START, GOAL, seed=5, simplify=False)
    b = plan(checker, START, GOAL, seed=5, simplify=False)
    assert a.status is PlanStatus.EXACT
    np.testing.assert_array_equal(a.path, b.path)


def test_other_planner_and_discrete_mode(checker):
    easy = np.array([1.0, 0.3, 0.3, 0.0, 0.3, 0.0])
    for name in ("RRT", "BKPIECE1"):
        res = plan(checker, START, easy, planner=name, seed=2, time_limit_s=5.0)
        assert res.status is PlanStatus.EXACT and res.certified and res.planner == name
    res = plan(checker, START, GOAL, edge_checking="discrete", seed=2)
    assert res.status is PlanStatus.EXACT and res.edge_checking == "discrete"
    assert res.motion_checks > 0


def test_invalid_start_and_goal_are_statuses(checker):
    folded = [0.0, 1.2, 0.9, 0.0, 0.0, 0.0]
    res = plan(checker, folded, GOAL)
    assert res.status is PlanStatus.INVALID_START and res.path.shape == (0, 6)
    assert "start: in collision" in res.message and "table" in res.message
    res = plan(checker, START, [0.0, 0.0, 3.0, 0.0, 0.0, 0.0])
    assert res.status is PlanStatus.INVALID_GOAL
    assert "goal: joint 'elbow' = 3 outside its limits" in res.message
    assert not res.solved and res.min_clearance_m is None


def test_bad_requests_raise(checker):
    with pytest.raises(InvalidInputError, match=r"start: expected 6 joint values, got 5"):
        plan(checker, [0, 0, 0, 0, 0], GOAL)
    with pytest.raises(InvalidInputError, match=r"goal: joint values must be finite"):
        plan(checker, START, [0, 0, np.nan, 0, 0, 0])
    with pytest.raises(InvalidInputError, match=r"planner: unknown planner 'Magic'.*RRTConnect"):
        plan(checker, START, GOAL, planner="Magic")
    with pytest.raises(InvalidInputError, match=r"time_limit"):
        plan(checker, START, GOAL, time_limit_s=0)
    with pytest.raises(InvalidInputError, match=r"seed"):
        plan(checker, START, GOAL, seed=0)
    with pytest.raises(InvalidInputError, match=r"edge_checking"):
        plan(checker, START, GOAL, edge_checking="sampled")
    assert "RRTConnect" in planner_names() and "PRM" in planner_names()


def test_unreachable_goal_times_out_as_status(tmp_path):
    # one revolute joint, a post in the way: the goal is free but cannot be reached
    urdf = tmp_path / "one.urdf"
    urdf.write_text("""<robot name="one">
  <link name="base"/>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
  <link name="arm"><collision><origin xyz="0.3 0 0"/>
    <geometry><box size="0.6 0.04 0.04"/></geometry>
  </collision></link>
</robot>""")
    robot = RobotModel.from_urdf(urdf)
    checker = SafetyChecker(robot, [Obstacle("post", fcl_.box([0.05, 0.05, 0.5]), pose(0.4, 0, 0))])
    assert checker.is_valid([-1.0]) and checker.is_valid([1.0])
    res = plan(checker, [-1.0], [1.0], time_limit_s=0.3, seed=3)
    assert res.status in (PlanStatus.NONE, PlanStatus.APPROXIMATE)
    if res.status is PlanStatus.NONE:
        assert res.path.shape == (0, 1) and "no path found within 0.3 s" in res.message
        assert res.min_clearance_m is None
    else:
        assert res.certified and res.path[-1][0] < 0.0


def test_an_invalid_start_names_the_held_object_in_words():
    from safeplan.planning.planner import _body_words

    assert "<attached>" not in _body_words("<attached>_0")
    assert "held object" in _body_words("<attached>_3")
    assert _body_words("shelf") == '"shelf"'
