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

# your own OMPL SimpleSetup, with safeplan's checks installed (states and certified edges)
from ompl import base as ob  # noqa: E402
from ompl import geometric as og  # noqa: E402

n = task.robot.dof
space = ob.RealVectorStateSpace(n)
bounds = ob.RealVectorBounds(n)
for i in range(n):
    bounds.setLow(i, float(task.robot.lower[i]))
    bounds.setHigh(i, float(task.robot.upper[i]))
space.setBounds(bounds)
ss = og.SimpleSetup(space)
checker.install(ss)  # is_valid + the certified motion validator; the checker keeps them alive
start, goal = space.allocState(), space.allocState()
for i in range(n):
    start[i], goal[i] = float(task.start[i]), float(task.goal[i])
ss.setStartAndGoalStates(start, goal)
ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
if ss.solve(10.0):
    states = ss.getSolutionPath().getStates()
    own = np.array([s[0:n] for s in states])
    print(f"own SimpleSetup: {len(own)} waypoints, certified: {checker.certify_path(own).valid}")
