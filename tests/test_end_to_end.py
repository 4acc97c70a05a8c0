"""End to end: the demo task's plan is safe for every pose the data allow (Monte Carlo).

The object is moved exactly (no linearisation, no inflation) to polytope vertices,
random interior points, and poses from the exact consistent set, at a dense
interpolation of the returned path, and checked against the scene with FCL.
"""

from __future__ import annotations

import numpy as np
import pytest

from safeplan.cli.demo_cmd import demo_task_path
from safeplan.io import load_task
from safeplan.pipeline import run_task
from safeplan.planning.recheck import recheck_path
from safeplan.pose.sampling import sample_consistent_poses, sample_polytope


@pytest.fixture(scope="module")
def task():
    return load_task(demo_task_path())


def _poses(run, rng, n_poly=60, n_exact=30):
    pb = run.grasp.bounds
    chart = pb.chart("local")
    X = sample_polytope(pb.polytope, n_poly, rng)
    poses = [chart.pose(x).homogeneous() for x in X]
    poses += [p.homogeneous() for p in sample_consistent_poses(pb, n_exact, rng)]
    return poses


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_swept_plan_is_collision_free_for_sampled_object_poses(task, seed):
    run = run_task(task, inflation="swept", seed=seed)
    r = run.result
    assert r.status.value == "exact" and r.certified
    assert run.checker.certify_path(r.path).valid
    rc = recheck_path(
        task.robot,
        task.grasp.link,
        task.grasp.shape,
        task.scene,
        r.path,
        _poses(run, np.random.default_rng(seed)),
    )
    assert not rc.collides, rc.first_collision
    assert rc.configurations > 200


def test_nominal_only_plan_collides_for_some_pose_where_swept_does_not(task):
    """On the demo task, seed 1: the nominal-only path passes within 0.4 mm of the shelf."""
    rng = np.random.default_rng(0)
    none = run_task(task, inflation="none", seed=1)
    swept = run_task(task, inflation="swept", seed=1)
    assert none.result.certified and swept.result.certified
    poses = _poses(swept, rng)
    rc_none = recheck_path(
        task.robot, task.grasp.link, task.grasp.shape, task.scene, none.result.path, poses
    )
    rc_swept = recheck_path(
        task.robot, task.grasp.link, task.grasp.shape, task.scene, swept.result.path, poses
    )
    assert rc_none.collides, "expected the nominal-only plan to hit for some allowed pose"
    assert not rc_swept.collides


def test_padding_plan_is_safe_too(task):
    run = run_task(task, inflation="padding", seed=1)
    assert run.result.certified
    assert run.grasp.inflated.pad_m == pytest.approx(run.grasp.margins.padding.padding_m)
    rc = recheck_path(
        task.robot,
        task.grasp.link,
        task.grasp.shape,
        task.scene,
        run.result.path,
        _poses(run, np.random.default_rng(5), 40, 0),
    )
    assert not rc.collides
