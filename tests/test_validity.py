import fcl
import numpy as np
import pytest

from safeplan.adapters import fcl_
from safeplan.errors import InvalidInputError, PlanningError
from safeplan.planning import AttachedObject, Obstacle, SafetyChecker
from tests.planning_helpers import arm6, held_box, pose, table_scene


@pytest.fixture(scope="module")
def robot():
    return arm6()


@pytest.fixture(scope="module")
def checker(robot):
    return SafetyChecker(robot, table_scene(), held_box())


def brute_force(v, q):
    """Every pair through FCL, no broadphase: (any collision, min distance)."""
    st = v.state(q)
    d = np.array(v.distances(st, range(v.n_pairs)))
    return bool((d <= 0).any()), float(d.min())


def test_home_is_free_and_folding_into_the_table_is_not(checker):
    assert checker.is_valid(np.zeros(6))
    assert not checker.is_valid([0.0, 1.2, 0.9, 0.0, 0.0, 0.0])


def test_broadphase_agrees_with_brute_force(robot, checker):
    v = checker.validity
    rng = np.random.default_rng(0)
    n_invalid = 0
    for q in rng.uniform(robot.lower, robot.upper, (300, robot.dof)):
        hit, dmin = brute_force(v, q)
        assert v.is_valid(q) == (not hit)
        st = v.state(q)
        exact = np.array(v.distances(st, range(v.n_pairs)))
        assert np.all(st.lower_bounds <= np.maximum(exact, 0.0) + 1e-12)
        assert v.clearance(q)[0] == pytest.approx(dmin, abs=1e-12)
        n_invalid += hit
    assert 0 < n_invalid < 300


def test_self_collision_is_detected_and_srdf_pairs_are_not_checked(robot):
    free = SafetyChecker(robot)  # no scene: only self-collision
    assert free.is_valid(np.zeros(6))
    # elbow folded back hard: the wrist comes down onto the upper arm's base
    assert not free.is_valid([0.0, 0.0, 2.6, 0.0, 2.1, 0.0])
    labels = {free.validity.pair_label(p) for p in range(free.validity.n_pairs)}
    assert ("upper_arm_link_0", "shoulder_link_0") not in labels
    assert ("shoulder_link_0", "upper_arm_link_0") not in labels


def test_held_object_collides_with_scene_but_not_with_its_fingers(robot):
    big = AttachedObject("tool0", np.eye(4), [fcl_.box([0.12, 0.08, 0.05])])
    with pytest.raises(PlanningError, match=r"finger_left.*touching"):
        SafetyChecker(robot, attached=big)  # fingers clamp it: must be declared touching
    checker = SafetyChecker(robot, table_scene(), held_box())
    q = np.array([0.0, 1.2, 0.9, 0.0, 0.5, 0.0])
    no_object = SafetyChecker(robot, table_scene())
    # find a configuration where only the held object hits the table
    rng = np.random.default_rng(1)
    found = False
    for qq in rng.uniform(robot.lower, robot.upper, (3000, 6)):
        if no_object.is_valid(qq) and not checker.is_valid(qq):
            d, pair = checker.closest_pair(qq)
            assert d <= 0 and "<attached>" in pair[0]
            found = True
            break
    assert found, q


def test_held_object_overlapping_a_rigid_link_is_an_error(robot):
    tall = AttachedObject(
        "tool0", np.eye(4), [fcl_.box([0.05, 0.05, 0.1])], touching=("finger_left", "finger_right")
    )
    with pytest.raises(PlanningError, match=r"gripper_base"):
        SafetyChecker(robot, attached=tall)


def test_attached_object_input_errors(robot):
    with pytest.raises(InvalidInputError, match=r"touching: .*no link 'thumb'"):
        SafetyChecker(
            robot,
            attached=AttachedObject("tool0", np.eye(4), [fcl_.sphere(0.01)], touching=("thumb",)),
        )
    with pytest.raises(InvalidInputError, match=r"link: .*no link or frame 'hand'"):
        SafetyChecker(robot, attached=AttachedObject("hand", np.eye(4), [fcl_.sphere(0.01)]))
    opaque = fcl_.convex(np.random.default_rng(0).normal(size=(20, 3)) * 0.01)
    with pytest.raises(InvalidInputError, match=r"radius_m"):
        AttachedObject("tool0", np.eye(4), [opaque])
    with pytest.raises(InvalidInputError, match=r"radius_m: .*smaller"):
        AttachedObject("tool0", np.eye(4), [fcl_.box([0.1, 0.1, 0.1])], radius_m=0.01)
    with pytest.raises(InvalidInputError, match=r"geometries\[0\]: .*degenerate"):
        AttachedObject(
            "tool0", np.eye(4), [np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])]
        )
    with pytest.raises(InvalidInputError, match=r"T_link_object"):
        AttachedObject("tool0", np.ones((4, 4)), [fcl_.sphere(0.01)])
    obj = AttachedObject("tool0", np.eye(4), [fcl_.box([0.02, 0.04, 0.06])])
    assert obj.radius_m == pytest.approx(np.linalg.norm([0.01, 0.02, 0.03]))


def test_obstacle_forms(robot):
    pts = np.array([[x, y, z] for x in (0, 0.2) for y in (-0.1, 0.1) for z in (0.0, 0.3)])
    opaque = fcl.Convex(pts, 0, np.zeros(0, dtype=np.int64)) if False else fcl_.convex(pts)
    scenes = [
        [Obstacle("hull", pts, pose(0.5, 0.0, 0.0))],
        [Obstacle("opaque", opaque, pose(0.5, 0.0, 0.0))],
        [("triple", fcl_.box([0.2, 0.2, 0.3]), pose(0.6, 0.0, 0.15))],
    ]
    for scene in scenes:
        c = SafetyChecker(robot, scene)
        assert c.is_valid(np.zeros(6))
        assert not c.is_valid([0.0, 1.2, 0.9, 0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match=r"obstacles\[0\]"):
        SafetyChecker(robot, ["table"])


def test_curved_obstacles_are_conservative(robot):
    """A sphere obstacle is checked as a polytope that contains it."""
    tool = robot.frame_pose(np.zeros(6), "tool0")[:3, 3]
    r = 0.05
    for gap in (0.002, 0.05):
        T = pose(*(tool + np.array([0.0, 0.0475, 0.03 + r + gap])))  # above finger_left's flat tip
        c = SafetyChecker(robot, [Obstacle("ball", fcl_.sphere(r), T)])
        d = c.clearance(np.zeros(6))
        assert d <= gap + 1e-12  # never more than the true gap to the finger tips
        assert d > gap - 0.04 * r  # and not much less (polytope 3.9 % larger at most)
