"""Clearance search over segments and paths (``MotionCertifier.path_min_clearance``).

The bracket ``[lower_m, upper_m]`` must hold the smallest signed distance along the
whole segment: ``lower_m`` below every distance FCL finds anywhere on it, ``upper_m``
within the tolerance of the minimum when the evaluation budget suffices. That holds
relative to FCL's distances, which the search trusts at its own samples: where FCL
overestimates one (last test), no bound built on it holds, the old search's neither.
"""

import itertools

import numpy as np
import pytest

from safeplan.planning import SafetyChecker

N_SAMPLES = 400
SEEDS = {0.15: 1, 1.0: 2}


@pytest.fixture(scope="module")
def demo_checker():
    """The demo task's checker factory: arm6, table and shelf, the swept-inflated box."""
    from safeplan.cli.demo_cmd import demo_task_path
    from safeplan.io import load_task
    from safeplan.pipeline import prepare_grasp, scene_obstacles

    task = load_task(demo_task_path())
    grasp = prepare_grasp(task.grasp, "swept")
    return lambda: SafetyChecker(task.robot, scene_obstacles(task.scene), grasp.attached)


def sampled(checker, qa, qb, n=N_SAMPLES):
    t = np.linspace(0.0, 1.0, n)
    return t, np.array([checker.clearance(qa + x * (qb - qa)) for x in t])


def near_edges(checker, rng, n, scale, near_m=0.03):
    """Edges of length ~``scale`` (rad) that pass within ``near_m`` of an obstacle inside them.

    Long edges start at valid states near an obstacle; a short edge is a piece of such a
    long edge around its sampled minimum, offset at random.
    """
    robot = checker.robot
    edges = []
    while len(edges) < n:
        qa = rng.uniform(robot.lower, robot.upper)
        if not checker.is_valid(qa) or checker.clearance(qa) > 5 * near_m:
            continue
        qb = np.clip(qa + rng.normal(size=robot.dof) * 0.6, robot.lower, robot.upper)
        t, d = sampled(checker, qa, qb, 41)
        k = int(np.argmin(d))
        if not (d[k] < near_m and 0 < k < 40):
            continue
        half = min(0.5 * scale / np.linalg.norm(qb - qa), 0.5)
        mid = t[k] + rng.uniform(-0.5, 0.5) * half
        lo, hi = max(mid - half, 0.0), min(mid + half, 1.0)
        edges.append((qa + lo * (qb - qa), qa + hi * (qb - qa)))
    return edges


@pytest.mark.parametrize("scale", [0.15, 1.0])
def test_segment_bracket_holds_the_sampled_minimum(demo_checker, scale):
    """Monte Carlo on short and long segments near obstacles (some of them crossing one)."""
    checker = demo_checker()
    mc = checker.motion
    tol = mc.settings.clearance_tol_m
    rng = np.random.default_rng(SEEDS[scale])
    for qa, qb in near_edges(checker, rng, 20, scale):
        before = mc.evaluations
        lo, up, pair = mc.min_clearance(qa, qb)
        spent = mc.evaluations - before
        t, d = sampled(checker, qa, qb)
        assert lo <= d.min() + 1e-12, (lo, d.min())
        assert lo <= up and pair >= 0
        assert spent < mc.settings.max_evaluations
        assert up - lo <= tol + 1e-12
        # a finer search around the sampled minimum: the bracket's top is within tol of it
        k = int(np.argmin(d))
        t0, t1 = t[max(k - 1, 0)], t[min(k + 1, N_SAMPLES - 1)]
        fine = sampled(checker, qa + t0 * (qb - qa), qa + t1 * (qb - qa), 401)[1]
        assert lo <= fine.min() + 1e-12
        assert up <= fine.min() + tol + 1e-12


def test_a_small_budget_widens_the_bracket_but_it_still_holds(demo_checker):
    checker = demo_checker()
    mc = checker.motion
    rng = np.random.default_rng(47)
    wider = 0
    for qa, qb in near_edges(checker, rng, 6, 1.0):
        _, d = sampled(checker, qa, qb)
        for budget in (0, 1, 3):
            before = mc.evaluations
            lo, up, _ = mc.min_clearance(qa, qb, budget=budget)
            assert mc.evaluations - before <= budget
            assert lo <= d.min() + 1e-12 and lo <= up
            wider += up - lo > mc.settings.clearance_tol_m
    assert wider > 0


def test_path_bracket_agrees_with_its_edges_and_leaves_the_cache_alone(demo_checker):
    """A path searched at once brackets the same minimum as its edges searched one by one.

    The waypoints' nodes come from ``check_motion``'s end cache (certify_path ran first),
    copied: the search never changes what that cache holds.
    """
    checker = demo_checker()
    mc = checker.motion
    tol = mc.settings.clearance_tol_m
    rng = np.random.default_rng(53)
    edges = near_edges(checker, rng, 3, 0.4)
    for qa, qb in edges:
        # a three-edge path through qa and qb, certified first (it may be rejected)
        P = np.array([qa + 0.3 * (qa - qb), qa, qb, qb + 0.2 * (qb - qa)])
        P = np.clip(P, checker.robot.lower, checker.robot.upper)
        checker.certify_path(P)
        cached = {k: (n.bound.copy(), n.exact.copy()) for k, n in mc._cache.items()}
        pc = checker.path_clearance(P)
        for k, (bound, exact) in cached.items():
            assert np.array_equal(mc._cache[k].bound, bound)
            assert np.array_equal(mc._cache[k].exact, exact)
        per_edge = [mc.min_clearance(a, b) for a, b in itertools.pairwise(P)]
        lows, ups = [x[0] for x in per_edge], [x[1] for x in per_edge]
        assert pc.lower_m <= min(ups) + 1e-12 and min(lows) <= pc.upper_m + 1e-12
        assert pc.upper_m - pc.lower_m <= tol + 1e-12
        dense = min(sampled(checker, a, b, 200)[1].min() for a, b in itertools.pairwise(P))
        assert pc.lower_m <= dense + 1e-12
        assert pc.pair is not None


@pytest.mark.parametrize("compiled", [True, False])
def test_pair_distances_are_lower_bounds_where_fcl_overestimates(demo_checker, compiled):
    """Two configurations 2e-4 rad apart where python-fcl 0.7's GJK overestimates.

    The true distance (a QP over the two hulls) is 0.013922 m at ``q0`` and 0.013963 m at
    ``q1``; FCL answers 0.014499 m at ``q0``. safeplan's pair distances are lower bounds
    on both paths: the kernels' GJK bound, and FCL capped by the vertex gap along its
    witness direction (``compiled=False``, looser where FCL's direction is off). The
    kernels' bounds are tight, so they also respect the motion bound.
    """
    checker = demo_checker()
    v = checker.validity
    if not compiled:
        v.kernel = None
    elif v.kernel is None:
        pytest.skip("the compiled kernels are off")
    p = next(p for p in range(v.n_pairs) if v.pair_label(p) == ("forearm_link_1", "table"))
    q0 = np.array([-2.40531699, -1.48444079, 0.98933297, 2.5207836, 0.36453362, -1.90515664])
    q1 = np.array([-2.40534021, -1.48421914, 0.98927563, 2.52093104, 0.36517517, -1.90529303])
    (d0,), (d1,) = v.pair_distances([p], q0), v.pair_distances([p], q1)
    assert d0 <= 0.013922 + 1e-7 and d1 <= 0.013963 + 1e-7
    if compiled:  # tight (to GJK's 1e-10 relative gap), so within what the pair can move
        assert d0 >= 0.013922 - 1e-7
        assert abs(d0 - d1) <= checker.motion.weights[p] @ np.abs(q1 - q0)
