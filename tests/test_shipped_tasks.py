"""The task files shipped under safeplan/data/tasks load, start and goal are free, they plan."""

from importlib import resources
from pathlib import Path

import pytest

from safeplan.io import load_task
from safeplan.pipeline import prepare_grasp, run_task, scene_obstacles
from safeplan.planning import SafetyChecker

TASKS = Path(str(resources.files("safeplan") / "data" / "tasks"))
NAMES = ["narrow_shelf", "divider", "probed_post", "slot"]


@pytest.fixture(scope="module", params=NAMES)
def task(request):
    return load_task(TASKS / f"{request.param}.yaml")


@pytest.mark.parametrize("mode", ["none", "padding", "swept"])
def test_start_and_goal_are_free_in_every_inflation_mode(task, mode):
    grasp = prepare_grasp(task.grasp, mode)
    checker = SafetyChecker(task.robot, scene_obstacles(task.scene), grasp.attached)
    assert checker.is_valid(task.start) and checker.is_valid(task.goal)
    assert not checker.check_motion(task.start, task.goal)  # the straight line is blocked


def test_it_plans_a_certified_path(task):
    r = run_task(task, seed=1).result
    assert r.solved and r.certified and r.min_clearance_m > 0
