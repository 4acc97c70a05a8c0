import numpy as np
import pytest

from safeplan.adapters import fcl_
from safeplan.adapters.ompl_ import JointSpaceProblem
from safeplan.planning import CertificationSettings, Obstacle, SafetyChecker
from safeplan.planning.motion import reach_radii
from tests.planning_helpers import arm6, held_box, pose, table_scene

SHOULDER = np.array([0.0, 0.0, 0.30])  # shoulder_lift axis passes here, along y


@pytest.fixture(scope="module")
def robot():
    return arm6()


def thin_wall_case(robot):
    """An edge of shoulder_lift only, and a 4 mm wall between two of OMPL's samples."""
    qa = np.array([0.0, -0.5, 0.0, 0.0, 0.0, 0.0])
    qb = np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    free = SafetyChecker(robot)
    discrete = JointSpaceProblem(robot.lower, robot.upper, free.is_valid_trusted)
    n = discrete.segment_count(qa, qb)
    k = n // 2
    theta = qa[1] + (k + 0.5) * (qb[1] - qa[1]) / n  # midway between samples k and k+1
    radial = np.array([np.sin(theta), 0.0, np.cos(theta)])
    T = pose(*(SHOULDER + 0.91 * radial), rot_y=theta)  # box z axis along the arm
    wall = Obstacle("wall", fcl_.box([0.004, 0.4, 0.18]), T)
    return qa, qb, wall


def test_thin_wall_discrete_misses_it_certified_rejects_it(robot):
    qa, qb, wall = thin_wall_case(robot)
    checker = SafetyChecker(robot, [wall])
    discrete = JointSpaceProblem(robot.lower, robot.upper, checker.is_valid_trusted)
    # OMPL's default discrete validator (resolution 0.01) passes the edge ...
    assert discrete.check_motion(qa, qb)
    # ... although the straight segment does cross the wall,
    ts = np.linspace(0.0, 1.0, 2001)
    assert not all(checker.is_valid(qa + t * (qb - qa)) for t in ts)
    # and the certified validator rejects it.
    assert not checker.check_motion(qa, qb)
    # Through OMPL (as a Python MotionValidator subclass) the verdict is the same.
    certified = JointSpaceProblem(
        robot.lower, robot.upper, checker.is_valid_trusted, checker.check_motion_trusted
    )
    assert not certified.check_motion(qa, qb)


def test_certified_accepts_the_free_edge(robot):
    qa, qb, _ = thin_wall_case(robot)
    assert SafetyChecker(robot, table_scene()).check_motion(qa, qb)


def test_reach_radii_bound_point_motion(robot):
    """Every vertex of every body moves at most R[b] . |dq| for random joint steps."""
    checker = SafetyChecker(robot, attached=held_box())
    v = checker.validity
    R = reach_radii(robot, v.body_joint, v.body_points, v.body_pad)
    rng = np.random.default_rng(3)

    def world_points(q):
        J = robot.joint_placements(q).copy()
        return [
            pts @ J[j][:3, :3].T + J[j][:3, 3]
            for j, pts in zip(v.body_joint, v.body_points, strict=True)
        ]

    for _ in range(200):
        q = rng.uniform(robot.lower, robot.upper)
        dq = rng.normal(size=robot.dof) * rng.uniform(0.001, 0.3)
        q2 = np.clip(q + dq, robot.lower, robot.upper)
        bound = R @ np.abs(q2 - q)
        for b, (p1, p2) in enumerate(zip(world_points(q), world_points(q2), strict=True)):
            moved = np.linalg.norm(p2 - p1, axis=1).max()
            assert moved <= bound[b] + 1e-12, (v.body_names[b], moved, bound[b])


def test_accepted_edges_are_free_on_dense_samples(robot):
    """Monte Carlo soundness: no accepted edge has a colliding sample."""
    checker = SafetyChecker(robot, table_scene(), held_box())
    rng = np.random.default_rng(7)
    accepted = rejected = 0
    while accepted < 40:
        qa = rng.uniform(robot.lower, robot.upper)
        if not checker.is_valid(qa):
            continue
        qb = np.clip(qa + rng.normal(size=robot.dof) * 0.4, robot.lower, robot.upper)
        if not checker.check_motion(qa, qb):
            rejected += 1
            continue
        accepted += 1
        for t in np.linspace(0.0, 1.0, 301):
            assert checker.is_valid(qa + t * (qb - qa))
    assert rejected > 0  # the scene is not trivially empty


def test_edge_with_colliding_end_is_rejected(robot):
    checker = SafetyChecker(robot, table_scene())
    q_free = np.zeros(6)
    q_hit = np.array([0.0, 1.2, 0.9, 0.0, 0.0, 0.0])  # folds the arm into the table
    assert checker.is_valid(q_free)
    assert not checker.is_valid(q_hit)
    assert not checker.check_motion(q_free, q_hit)
    assert not checker.check_motion(q_hit, q_free)


def test_evaluation_budget_rejects(robot):
    """An edge that needs bisection is rejected when no evaluation is allowed."""
    qa, qb, _ = thin_wall_case(robot)
    beside = Obstacle("beside", fcl_.box([0.4, 0.02, 0.4]), pose(0.0, 0.12, 1.1))
    assert SafetyChecker(robot, [beside]).check_motion(qa, qb)
    tight = SafetyChecker(robot, [beside], settings=CertificationSettings(max_evaluations=0))
    assert not tight.check_motion(qa, qb)
