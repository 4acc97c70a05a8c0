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


# ---------------------------------------------------------------------------------------
# The validator's lazy, cached work order must never change what it accepts.


@pytest.fixture(scope="module")
def demo_checker():
    """The demo task's checker: arm6, table and shelf, the swept-inflated box."""
    from safeplan.cli.demo_cmd import demo_task_path
    from safeplan.io import load_task
    from safeplan.pipeline import prepare_grasp, scene_obstacles

    task = load_task(demo_task_path())
    grasp = prepare_grasp(task.grasp, "swept")
    return lambda: SafetyChecker(task.robot, scene_obstacles(task.scene), grasp.attached)


def random_edges(checker, rng, n, scale):
    """Edges from valid states, of random direction and length up to ~``scale`` rad."""
    robot = checker.robot
    edges = []
    while len(edges) < n:
        qa = rng.uniform(robot.lower, robot.upper)
        if not checker.is_valid(qa):
            continue
        step = rng.normal(size=robot.dof) * rng.uniform(0.05, 1.0) * scale
        edges.append((qa, np.clip(qa + step, robot.lower, robot.upper)))
    return edges


def test_pair_weights_bound_relative_motion(robot):
    """Per pair, the two bodies move by <= W[p] . |dq| together, seen from their common frame.

    Distances do not depend on the frame: seen from the deepest joint that moves both
    bodies (the world for obstacles), only the joints that move one of them count.
    """
    checker = SafetyChecker(robot, table_scene(), held_box())
    v, W = checker.validity, checker.motion.weights
    nm = len(v.body_names)
    rng = np.random.default_rng(11)

    def chain(j):
        out = [j]
        while j != 0:
            j = robot.joints[j - 1].parent
            out.append(j)
        return out

    def points(q, body, frame_joint):
        J = robot.joint_placements(q).copy()
        T = np.linalg.inv(J[frame_joint]) @ J[v.body_joint[body]]
        return v.body_points[body] @ T[:3, :3].T + T[:3, 3]

    for _ in range(60):
        q = rng.uniform(robot.lower, robot.upper)
        q2 = np.clip(q + rng.normal(size=robot.dof) * 0.3, robot.lower, robot.upper)
        for p in range(v.n_pairs):
            a, b = int(v.pair_a[p]), int(v.pair_b[p])
            bodies = [a] if b >= nm else [a, b]
            common = 0
            if b < nm:
                up_b = set(chain(int(v.body_joint[b])))
                common = next(j for j in chain(int(v.body_joint[a])) if j in up_b)
            moved = sum(
                np.linalg.norm(points(q2, i, common) - points(q, i, common), axis=1).max()
                for i in bodies
            )
            bound = W[p] @ np.abs(q2 - q)
            assert moved <= bound + 1e-12, (v.pair_label(p), moved, bound)


@pytest.mark.parametrize("scale", [0.15, 1.0])
def test_demo_accepted_edges_are_free_on_dense_samples(demo_checker, scale):
    """Monte Carlo soundness on the real pipeline's geometry, short and long edges."""
    checker = demo_checker()
    rng = np.random.default_rng(17)
    accepted = rejected = 0
    for qa, qb in random_edges(checker, rng, 80, scale):
        if not checker.check_motion(qa, qb):
            rejected += 1
            continue
        accepted += 1
        n = int(np.ceil(np.abs(qb - qa).max() / 0.003)) + 1
        for t in np.linspace(0.0, 1.0, n):
            assert checker.is_valid(qa + t * (qb - qa))
    assert accepted >= 10 and rejected >= 5
    assert checker.motion.evaluations > 0  # bisection was exercised


def test_verdicts_do_not_depend_on_the_cache_or_direction(demo_checker):
    edges = random_edges(demo_checker(), np.random.default_rng(23), 60, 0.8)
    fresh = [demo_checker().check_motion(a, b) for a, b in edges]
    warm = demo_checker()
    first = [warm.check_motion(a, b) for a, b in edges]
    again = [warm.check_motion(b, a) for a, b in edges]
    assert fresh == first == again
    assert 0 < sum(fresh) < len(fresh)


def test_a_colliding_end_is_rejected_after_it_was_seen_free_elsewhere(robot):
    """The end cache is keyed by the configuration: a colliding end is never reused as free."""
    checker = SafetyChecker(robot, table_scene())
    q_free = np.zeros(6)
    q_near = np.array([0.3, 0.2, 0.2, 0.0, 0.2, 0.0])
    q_hit = np.array([0.0, 1.2, 0.9, 0.0, 0.0, 0.0])
    assert checker.check_motion(q_free, q_near)
    assert not checker.check_motion(q_near, q_hit)
    assert not checker.check_motion(q_hit, q_free)
    assert checker.check_motion(q_near, q_free)


def _vertex_paths(robot, v, lo, hi, samples: int = 121) -> list:
    """World vertices of every body at ``samples`` configurations from ``lo`` to ``hi``.

    ``X[t][b]``: body ``b``'s vertices (k, 3) at the ``t``-th configuration.
    """
    X = []
    for t in np.linspace(0.0, 1.0, samples):
        Jt = robot.joint_placements(lo + t * (hi - lo))
        X.append(
            [
                v.body_points[b] @ Jt[j, :3, :3].T + Jt[j, :3, 3]
                for b, j in enumerate(v.body_joint.tolist())
            ]
        )
    return X


def _intervals(robot, rng, per_scale: int):
    """Random intervals ``(q0, midpoint, q1)``, ``per_scale`` of each length 0.02, 0.1, 0.5 rad."""
    for scale in (0.02, 0.1, 0.5):
        for _ in range(per_scale):
            q0 = rng.uniform(robot.lower, robot.upper)
            q1 = np.clip(q0 + rng.normal(size=robot.dof) * scale, robot.lower, robot.upper)
            yield q0, 0.5 * (q0 + q1), q1


def test_local_motion_bounds_the_sampled_motion_of_every_body(robot):
    """The midpoint (first-order + remainder) bound holds for every body-vs-scene pair.

    Over either half of random intervals (short ones, where the bound is used, and
    long ones), the arc length of every vertex of the pair's body, summed over fine
    samples, never exceeds the bound.
    """
    checker = SafetyChecker(robot, table_scene(), held_box())
    v, mc = checker.validity, checker.motion
    nm = len(v.body_names)
    static = np.flatnonzero(v.pair_b >= nm)
    rng = np.random.default_rng(5)
    tighter = 0
    for q0, qm, q1 in _intervals(robot, rng, 8):
        J = robot.joint_placements_batch(qm[None])
        at = np.zeros(static.size, dtype=np.intp)
        bound = mc._local_motion(J, (q1 - q0)[None], at, static)
        tighter += int(np.sum(bound < 0.5 * mc.weights[static] @ np.abs(q1 - q0)))
        for lo, hi in ((q0, qm), (qm, q1)):
            X = _vertex_paths(robot, v, lo, hi)
            for k, p in enumerate(static.tolist()):
                a = int(v.pair_a[p])
                path = np.array([x[a] for x in X])  # (t, points, 3)
                arc = np.linalg.norm(np.diff(path, axis=0), axis=2).sum(axis=0).max()
                assert arc <= bound[k] + 1e-12, (v.pair_label(p), arc, bound[k])
    assert tighter > 0  # on short intervals it beats the reach radii


def test_motion_along_a_direction_bounds_the_sampled_motion_of_every_body(robot):
    """The compiled kernel's bound along a direction holds for every body-vs-scene pair.

    ``kernel._directional_half`` bounds how far any point of a body moves along a unit
    ``n`` over either half of an interval (what the certificate along a pair's GJK
    direction needs). Over both halves of random intervals and for random directions
    and the axes, the summed motion along ``n`` of every vertex of the body, over fine
    samples, never exceeds it; and it is below the isotropic local bound.
    """
    from safeplan.planning import kernel

    checker = SafetyChecker(robot, table_scene(), held_box())
    v, mc = checker.validity, checker.motion
    if v.kernel is None:
        pytest.skip(f"no compiled kernels: {kernel.__name__} needs numba")
    arrays = v.kernel.arrays
    G, H = mc._local_arrays
    anc = np.ascontiguousarray(mc._anc, dtype=np.int64)
    loc = (np.ascontiguousarray(arrays["axes"], dtype=float), anc, G, H)
    body_joint = np.ascontiguousarray(arrays["body_joint"], dtype=np.int64)
    centre = np.ascontiguousarray(arrays["centre"], dtype=float)
    radius = np.ascontiguousarray(arrays["radius"], dtype=float)
    nm = len(v.body_names)
    bodies = np.unique(v.pair_a[v.pair_b >= nm]).astype(np.int64)
    rng = np.random.default_rng(8)
    N = rng.normal(size=(12, 3))
    N = np.vstack([np.eye(3), N / np.linalg.norm(N, axis=1, keepdims=True)])
    smaller = 0
    for q0, qm, q1 in _intervals(robot, rng, 6):
        J = np.ascontiguousarray(robot.joint_placements(qm), dtype=float)
        out, parts = np.empty(nm), np.empty((nm, 7))
        kernel._body_motion(
            J, q1 - q0, loc, body_joint, centre, radius, bodies, len(bodies), out, parts
        )
        paths = [_vertex_paths(robot, v, lo, hi) for lo, hi in ((q0, qm), (qm, q1))]
        for b in bodies.tolist():
            for n in N:
                half = kernel._directional_half(parts, b, radius[b], n[0], n[1], n[2])
                assert half <= out[b] + 1e-12
                smaller += int(half < 0.9 * out[b])
                for X in paths:
                    along = np.array([x[b] @ n for x in X])  # (t, points)
                    moved = np.abs(np.diff(along, axis=0)).sum(axis=0).max()
                    assert moved <= half + 1e-12, (v.body_names[b], moved, half)
    assert smaller > 0  # along some directions it beats the isotropic bound


def test_vectorised_pieces_agree_with_the_scalar_ones(demo_checker):
    """Batched FK, states and pair distances give what one configuration at a time gives."""
    checker = demo_checker()
    v, robot = checker.validity, checker.robot
    rng = np.random.default_rng(3)
    Q = rng.uniform(robot.lower, robot.upper, (30, robot.dof))
    J = robot.joint_placements_batch(Q)
    assert robot._batch_ok
    for i, q in enumerate(Q):
        assert np.allclose(J[i], robot.joint_placements(q), atol=1e-12)
    for st, q in zip(v.states(Q), Q, strict=True):
        one = v.state(q)
        assert np.allclose(st.lower_bounds, one.lower_bounds, atol=1e-12)
        assert np.allclose(st.T_world_body, one.T_world_body, atol=1e-12)
    at = rng.integers(0, len(Q), 50)
    pairs = rng.integers(0, v.n_pairs, 50)
    d = v.pair_distances_batch(J, at, pairs)
    for e in range(50):
        (ref,) = v.pair_distances([int(pairs[e])], Q[at[e]])
        assert abs(d[e] - ref) <= 1e-9


def test_near_contact_edges_are_certified_like_the_scalar_bisection(demo_checker):
    """Edges that pass close to an obstacle (deep bisection, vectorised) keep their verdicts.

    Accepted ones are free on a dense re-check; the verdicts equal those of the
    one-interval-at-a-time bisection (``_WIDE_LEVEL`` raised out of reach).
    """
    import safeplan.planning.motion as motion

    checker = demo_checker()
    rng = np.random.default_rng(29)
    edges = []
    while len(edges) < 16:
        qa, qb = random_edges(checker, rng, 1, 0.6)[0]
        before = checker.motion.evaluations
        checker.check_motion(qa, qb)
        if checker.motion.evaluations - before >= 30:
            edges.append((qa, qb))
    fast = demo_checker()
    verdicts = [fast.check_motion(a, b) for a, b in edges]
    wide = motion._WIDE_LEVEL
    try:
        motion._WIDE_LEVEL = 10**9
        slow = demo_checker()
        assert verdicts == [slow.check_motion(a, b) for a, b in edges]
    finally:
        motion._WIDE_LEVEL = wide
    assert sum(verdicts) > 0
    for (qa, qb), ok in zip(edges, verdicts, strict=True):
        if ok:
            n = int(np.ceil(np.abs(qb - qa).max() / 0.003)) + 1
            assert all(fast.is_valid(qa + t * (qb - qa)) for t in np.linspace(0.0, 1.0, n))
