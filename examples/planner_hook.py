"""Use safeplan as a safety hook for a planner of your own, then compare with OMPL.

Run from the repository root:  python examples/planner_hook.py
"""

from importlib import resources
from pathlib import Path

import numpy as np

from safeplan.io import load_task
from safeplan.pipeline import prepare_grasp, run_task
from safeplan.planning import SafetyChecker

# the shipped demo: arm6, table + shelf, a box known from 6 contacts
task = load_task(Path(str(resources.files("safeplan") / "data" / "demo" / "task.yaml")))
grasp = prepare_grasp(task.grasp, "swept")  # pose bounds -> margins -> swept hull
checker = SafetyChecker(task.robot, task.scene, grasp.attached)

# a deliberately naive planner: straight line, else one random via-point at a time
rng = np.random.default_rng(0)
path = [task.start, task.goal]
if not checker.check_motion(task.start, task.goal):
    for _ in range(2000):
        via = rng.uniform(task.robot.lower, task.robot.upper)
        if (
            checker.is_valid(via)
            and checker.check_motion(task.start, via)
            and checker.check_motion(via, task.goal)
        ):
            path = [task.start, via, task.goal]
            break
cert = checker.certify_path(np.array(path))
print(f"naive planner: {len(path)} waypoints, certified: {cert.valid} {cert.message}")
print(f"clearance at the via-point: {checker.clearance(path[len(path) // 2]) * 1000:.1f} mm")

# the same checker inside OMPL (RRTConnect, certified edges)
run = run_task(task, seed=2)
print(
    f"OMPL: {run.result.status.value}, {len(run.result.path)} waypoints, "
    f"certified: {run.result.certified}"
)
