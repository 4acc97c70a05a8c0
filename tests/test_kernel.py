"""The compiled planning kernels (safeplan/planning/kernel.py) against independent references.

- forward kinematics and broadphase bounds equal Pinocchio's and the numpy path's;
- the GJK distance bound never exceeds the true distance between two convex vertex
  sets (checked against the exact distance from a quadratic programme and against
  the closest vertex pair), is tight, and the hull-walking support equals a scan;
- the kernel's state check agrees with FCL (the numpy path) on random states;
- the compiled certifier accepts every edge the numpy certifier accepts, and every
  edge it accepts is free on a dense re-check at exactly sampled configurations.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from safeplan.adapters import numba_
from safeplan.planning import SafetyChecker, kernel
from safeplan.planning.motion import MotionCertifier

pytestmark = pytest.mark.skipif(not numba_.available(), reason=numba_.why_unavailable())


@pytest.fixture(scope="module")
def demo_checker():
    """The demo task's checker: arm6, table and shelf, the swept-inflated box."""
    from safeplan.cli.demo_cmd import demo_task_path
    from safeplan.io import load_task
    from safeplan.pipeline import prepare_grasp, scene_obstacles

    task = load_task(demo_task_path())
    grasp = prepare_grasp(task.grasp, "swept")
    return lambda: SafetyChecker(task.robot, scene_obstacles(task.scene), grasp.attached)


def _hull_distance(A: np.ndarray, B: np.ndarray) -> float:
    """Exact distance between hull(A) and hull(B): min |A^T x - B^T y|, x, y on simplices."""
    na, nb = len(A), len(B)

    def f(z):
        d = A.T @ z[:na] - B.T @ z[na:]
        return d @ d

    def g(z):
        d = A.T @ z[:na] - B.T @ z[na:]
        return np.concatenate([2 * A @ d, -2 * B @ d])

    cons = [
        {"type": "eq", "fun": lambda z: z[:na].sum() - 1.0},
        {"type": "eq", "fun": lambda z: z[na:].sum() - 1.0},
    ]
    z0 = np.concatenate([np.full(na, 1 / na), np.full(nb, 1 / nb)])
    res = minimize(
        f,
        z0,
        jac=g,
        bounds=[(0, 1)] * (na + nb),
        constraints=cons,
        method="SLSQP",
        options={"ftol": 1e-16, "maxiter": 500},
    )
    return float(np.sqrt(max(res.fun, 0.0)))


def _graph(P: np.ndarray):
    from safeplan.planning.validity import _edge_graphs

    return _edge_graphs([P], np.array([0, len(P)]))


@pytest.mark.parametrize("seed", range(12))
def test_gjk_bound_is_below_the_exact_distance_and_tight(seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(rng.integers(4, 40), 3)) * rng.uniform(0.02, 0.3)
    B = rng.normal(size=(rng.integers(4, 40), 3)) * rng.uniform(0.02, 0.3)
    B += rng.normal(size=3) * 0.3
    from scipy.spatial import ConvexHull

    A, B = A[ConvexHull(A).vertices], B[ConvexHull(B).vertices]
    exact = _hull_distance(A, B)
    eye = np.eye(4)[None]
    for climb in (False, True):
        ga, gb = _graph(A), _graph(B)
        state = np.zeros((1, 5))
        state[0, :3] = A.mean(axis=0) - B.mean(axis=0)
        lb = kernel.gjk_lower_bound(
            A, 0, len(A), ga[0], ga[1], climb and bool(ga[2][0]), eye, 0,
            B, 0, len(B), gb[0], gb[1], climb and bool(gb[2][0]), eye, 0, state, 0, np.inf,
        )  # fmt: skip
        if exact > 1e-6:
            assert lb <= exact + 1e-9, (lb, exact)
            assert lb >= exact - 1e-6, (lb, exact)  # SLSQP is good to about 1e-7
            vv = np.min(np.linalg.norm(A[:, None] - B[None], axis=2))
            assert lb <= vv + 1e-12
        else:
            assert lb <= 1e-6


def test_walking_the_hull_gives_the_scanned_support():
    rng = np.random.default_rng(1)
    from safeplan.geometry.circumscribe import fibonacci_sphere

    P = fibonacci_sphere(400) * np.array([0.1, 0.05, 0.2])
    aoff, adj, climb = _graph(P)
    assert climb[0]
    T = np.eye(4)[None]
    for _ in range(300):
        u = rng.normal(size=3)
        start = int(rng.integers(len(P)))
        w1 = kernel._support(P, 0, len(P), T, 0, u[0], u[1], u[2], aoff, adj, True, start)[1:]
        w2 = kernel._support(P, 0, len(P), T, 0, u[0], u[1], u[2], aoff, adj, False, 0)[1:]
        assert np.dot(w1, u) == pytest.approx(np.dot(w2, u), abs=1e-15)


def test_kinematics_and_bounds_equal_the_numpy_path(demo_checker):
    checker = demo_checker()
    v, robot = checker.validity, checker.robot
    k = v.kernel
    assert k is not None
    rng = np.random.default_rng(0)
    J = np.empty((robot.dof + 1, 4, 4))
    bound = np.empty(v.n_pairs)
    for q in rng.uniform(robot.lower, robot.upper, (50, robot.dof)):
        kernel.node_eval(q, *k.pack, 0.0, J, bound)
        ref = robot.joint_placements(q).copy()
        np.testing.assert_allclose(J, ref, atol=1e-12)
        _, lb = v._place_bounds(q, ref)
        np.testing.assert_allclose(bound, lb, atol=1e-12)


def test_state_check_agrees_with_fcl(demo_checker):
    """The kernel's GJK bounds and FCL agree on which random states collide."""
    checker = demo_checker()
    v, robot = checker.validity, checker.robot
    k = v.kernel
    rng = np.random.default_rng(2)
    Q = rng.uniform(robot.lower, robot.upper, (400, robot.dof))
    kernel_free = [bool(kernel.is_free(q, *k.pack, 1e-9)) for q in Q]
    v.kernel = None
    try:
        fcl_free = [v.is_valid(q) for q in Q]
    finally:
        v.kernel = k
    assert kernel_free == fcl_free
    assert 0 < sum(kernel_free) < len(Q)


def test_compiled_certifier_agrees_with_the_numpy_one_and_is_sound(demo_checker):
    """On random edges near the demo's obstacles the compiled certifier accepts every
    edge the numpy one does (it may accept more: its test along a pair's direction
    settles pairs the distances alone leave open, so budgets run out later), and every
    edge it accepts is free.

    The dense re-check uses FCL collision tests at 400 configurations per accepted edge.
    """
    checker = demo_checker()
    v, robot = checker.validity, checker.robot
    numpy_checker = demo_checker()
    numpy_checker.validity.kernel = None
    numpy_checker.motion = MotionCertifier(numpy_checker.validity, checker.motion.settings)
    rng = np.random.default_rng(4)
    accepted = 0
    for _ in range(150):
        qa = rng.uniform(robot.lower, robot.upper)
        while not checker.is_valid_trusted(qa):
            qa = rng.uniform(robot.lower, robot.upper)
        qb = np.clip(qa + rng.normal(size=robot.dof) * 0.4, robot.lower, robot.upper)
        ours = checker.check_motion_trusted(qa, qb)
        theirs = numpy_checker.check_motion_trusted(qa, qb)
        assert ours or not theirs
        if ours:
            accepted += 1
            assert _free_by_fcl(v, qa, qb, 400)
    assert accepted > 10


def _free_by_fcl(v, qa: np.ndarray, qb: np.ndarray, n: int) -> bool:
    """Every one of ``n`` evenly spaced states of ``qa -> qb`` is free by FCL (no kernel)."""
    k = v.kernel
    v.kernel = None
    try:
        return all(v.is_valid(qa + t * (qb - qa)) for t in np.linspace(0.0, 1.0, n))
    finally:
        v.kernel = k


def test_pieces_of_a_certified_edge_are_free_without_a_check(demo_checker):
    """An edge on a certified-free one (ends interpolated as OMPL does) is answered from
    the remembered segments: no GJK bound, no midpoint, no end evaluated; it is free on
    a dense FCL re-check. A piece pushed off the line by more than the tolerance, or
    reaching past the certified edge, is checked again; the tolerance moves no pair by
    more than a hundredth of the slack.
    """
    checker = demo_checker()
    v, robot, mc = checker.validity, checker.robot, checker.motion
    reach = mc.weights.sum(axis=1).max()
    tol = kernel.packed(mc._kpack, "params")[6]
    assert 0.0 < tol * reach <= 0.01 * mc.settings.distance_slack_m * (1 + 1e-12)
    rng = np.random.default_rng(11)

    def evaluated(q) -> bool:  # the kernel evaluated this edge end (state -1: not yet)
        return mc._kcache[q.tobytes()][-1] != -1.0

    edges = []
    while len(edges) < 4:
        qa = rng.uniform(robot.lower, robot.upper)
        qb = np.clip(qa + rng.normal(size=robot.dof) * 0.5, robot.lower, robot.upper)
        if checker.is_valid_trusted(qa) and checker.check_motion_trusted(qa, qb):
            edges.append((qa, qb))
    for qa, qb in edges:
        for _ in range(10):
            s, t = np.sort(rng.uniform(0.0, 1.0, 2))
            c, d = qa + s * (qb - qa), qa + t * (qb - qa)
            before = mc.kernel_stats.copy()
            assert checker.check_motion_trusted(d, c)
            assert np.array_equal(mc.kernel_stats, before), "the piece was checked again"
            assert not evaluated(c) and not evaluated(d)
            assert _free_by_fcl(v, c, d, 60)
        # off the line by 1e-7 rad in one joint, and past the far end: not from memory
        c = qa + 0.3 * (qb - qa)
        c[rng.integers(robot.dof)] += 1e-7
        beyond = qa + 1.2 * (qb - qa)
        for a, b in ((c, qa + 0.6 * (qb - qa)), (qa + 0.5 * (qb - qa), beyond)):
            if robot.limit_violation(b) is not None:
                continue
            checker.check_motion_trusted(a, b)
            assert evaluated(a) and evaluated(b)


RAIL_URDF = """<?xml version="1.0"?>
<robot name="rail">
  <link name="base"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="carriage">
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.2 0.1"/></geometry></collision>
  </link>
  <link name="arm">
    <collision><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.06 0.06"/></geometry></collision>
  </link>
  <link name="tool">
    <collision><origin xyz="0 0 -0.1"/><geometry><box size="0.05 0.05 0.2"/></geometry></collision>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="base"/><child link="carriage"/><origin xyz="0 0 0.1"/>
    <axis xyz="1 0 0"/><limit lower="-1.0" upper="1.0" effort="1" velocity="1"/>
  </joint>
  <joint name="turn" type="revolute">
    <parent link="carriage"/><child link="arm"/><origin xyz="0 0 0.2"/>
    <axis xyz="0 0 1"/><limit lower="-3.0" upper="3.0" effort="1" velocity="1"/>
  </joint>
  <joint name="lift" type="prismatic">
    <parent link="arm"/><child link="tool"/><origin xyz="0.45 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-0.2" upper="0.1" effort="1" velocity="1"/>
  </joint>
</robot>
"""


def _hull_axes(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Face normals and edge directions of hull(P) (triangulated: a superset of both)."""
    from scipy.spatial import ConvexHull

    h = ConvexHull(P)
    edges = np.array([P[t[i]] - P[t[(i + 1) % 3]] for t in h.simplices for i in range(3)])
    return h.equations[:, :3], edges


def _separated(PA, PB, axes_a, axes_b) -> bool:
    """Exact separating-axis test of two convex vertex sets (world frame), independent of
    FCL and GJK: the hulls' face normals and the cross products of their edges."""
    (na, ea), (nb, eb) = axes_a, axes_b
    cross = np.cross(ea[:, None, :], eb[None, :, :]).reshape(-1, 3)
    cross = cross[np.linalg.norm(cross, axis=1) > 1e-12]
    N = np.vstack([na, nb, cross])
    a, b = PA @ N.T, PB @ N.T
    return bool(np.any((a.max(axis=0) < b.min(axis=0)) | (b.max(axis=0) < a.min(axis=0))))


def test_prismatic_joints_kinematics_and_edges(tmp_path):
    """A rail robot (slide, turn, lift): the kernels' FK, and accepted edges free.

    The re-check is an exact separating-axis test on every checked pair's vertices at 120
    configurations per accepted edge. (On this robot python-fcl's box-box distance is
    wrong: 0.178 m or -0.073 m for two axis-aligned boxes 0.097 m apart.)
    """
    from safeplan.adapters import fcl_
    from safeplan.planning import Obstacle, RobotModel
    from tests.planning_helpers import pose

    urdf = tmp_path / "rail.urdf"
    urdf.write_text(RAIL_URDF)
    robot = RobotModel.from_urdf(urdf)
    scene = [
        Obstacle("pillar", fcl_.box([0.1, 0.1, 1.0]), pose(0.3, 0.6, 0.5)),
        Obstacle("bench", fcl_.box([0.6, 0.3, 0.1]), pose(-0.4, -0.5, 0.15)),
    ]
    checker = SafetyChecker(robot, scene)
    v = checker.validity
    k = v.kernel
    assert k is not None
    arrays = k.arrays

    nm = len(v.body_names)
    obst = [arrays["overts"][arrays["ooff"][i] : arrays["ooff"][i + 1]] for i in range(2)]
    local = [_hull_axes(p) for p in v.body_points]
    obst_axes = [_hull_axes(o) for o in obst]

    def free(q) -> bool:
        J = robot.joint_placements(q)
        R = [J[j][:3, :3] for j in v.body_joint]
        P = [p @ r.T + J[j][:3, 3] for p, r, j in zip(v.body_points, R, v.body_joint, strict=True)]
        axes = [(n @ r.T, e @ r.T) for (n, e), r in zip(local, R, strict=True)]
        for a, b in zip(v.pair_a.tolist(), v.pair_b.tolist(), strict=True):
            B, axes_b = (P[b], axes[b]) if b < nm else (obst[b - nm], obst_axes[b - nm])
            if not _separated(P[a], B, axes[a], axes_b):
                return False
        return True

    rng = np.random.default_rng(7)
    J = np.empty((robot.dof + 1, 4, 4))
    bound = np.empty(v.n_pairs)
    accepted = rejected = 0
    for _ in range(150):
        q = rng.uniform(robot.lower, robot.upper)
        kernel.node_eval(q, *k.pack, 0.0, J, bound)
        np.testing.assert_allclose(J, robot.joint_placements(q), atol=1e-12)
        qa = rng.uniform(robot.lower, robot.upper)
        qb = np.clip(qa + rng.normal(size=robot.dof), robot.lower, robot.upper)
        if not (checker.is_valid_trusted(qa) and checker.is_valid_trusted(qb)):
            continue
        ours = checker.check_motion_trusted(qa, qb)
        accepted += ours
        rejected += not ours
        if ours:
            for t in np.linspace(0.0, 1.0, 120):
                assert free(qa + t * (qb - qa))
    assert accepted > 5 and rejected > 2


def test_a_borrowed_view_is_the_array_itself_in_compiled_code():
    """``borrow`` (no reference counting) reads and writes the array it views."""

    @numba_.jit
    def scale_rows(a, k):
        b = numba_.borrow(a)
        for i in range(b.shape[0]):
            for j in range(b.shape[1]):
                b[i, j] *= k
        return b.shape[0] * b.shape[1], b[-1, -1]

    a = np.arange(12.0).reshape(3, 4)[:, 1:]  # a strided view
    n, last = scale_rows(a, 2.0)
    assert n == 9 and last == 22.0
    assert np.array_equal(a, 2.0 * np.arange(12.0).reshape(3, 4)[:, 1:])
