"""One MotionBenchMaker trial: plan a placement in one mode, then re-check the path.

:func:`mbm_trial` runs one problem in one mode, always through
:func:`safeplan.pipeline.run_task` (so :func:`safeplan.planning.planner.plan`):

* ``none`` / ``padding`` / ``swept``: the inflation mode of the held object,
  certified edges (evaluation issue, section 2);
* ``discrete``: ``none`` inflation with OMPL's discrete motion validator at its
  default resolution (section 3); ``plan()`` then reports the shortcut path as
  OMPL returns it and certifies it only to record whether it passes.

Every solved path is re-checked twice: (a) the exact object at poses sampled from
the exact (non-linearised) consistent set and at the generator's true pose,
moved along a dense interpolation of the path, against the scene
(:func:`safeplan.planning.recheck.recheck_path`); (b) the planning model itself
(robot links and the attached geometry the plan was made with) at a denser
interpolation, with the state checker. (b) is what separates discrete from
certified edges.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import Any

import numpy as np

from safeplan.errors import SafeplanError
from safeplan.evaluation.mbm.held import HELD_LINK, SENSOR_POSITION_ERROR_M, TOUCHING, held_object
from safeplan.evaluation.mbm.problems import placement_scene

__all__ = ["SIMPLIFY_TIME_S", "PlacementTask", "mbm_trial", "placement_task"]

#: Shortcutting budget (s) of every mode: :func:`safeplan.planning.planner.plan`'s
#: default, which :func:`safeplan.pipeline.run_task` uses.
SIMPLIFY_TIME_S = 1.0


@functools.lru_cache(maxsize=1)
def _panda():
    """The Panda model, loaded once per process (trials in one worker share it)."""
    from safeplan.planning.robot_model import RobotModel

    return RobotModel.builtin("panda")


@dataclasses.dataclass(frozen=True, eq=False)
class PlacementTask:
    """One MotionBenchMaker problem read as a placement with a held object.

    Attributes:
        task: the :class:`~safeplan.io.Task` (Panda, scene without the target, grasp).
        held: the held object (its true pose and sensing).
        target: name of the scene object removed (where the held object goes).
        usable: the robot alone, target removed, has a valid start and goal.
    """

    task: Any
    held: Any
    target: str
    usable: bool


def placement_task(p: dict) -> PlacementTask:
    """The task of one trial's parameters (``scene``, ``request``, ``seed``, ``object``...).

    Args:
        p: one entry of :func:`safeplan.evaluation.mbm.problems.trial_params`.
    """
    from safeplan.collision.scene import load_scene
    from safeplan.io import Grasp, Task, read_motion_request
    from safeplan.io.scenario import scenario_from_dict
    from safeplan.planning.hook import SafetyChecker

    robot = _panda()
    # The benchmark's own collision matrix is not applied: trials use the robot's SRDF
    # pairs, as every planner compared here does (docs/evaluation.md, section 2).
    full_scene = load_scene(p["scene"], with_robot=True)
    start, goal = read_motion_request(p["request"], robot.joint_names)
    scene, target = placement_scene(full_scene, robot, goal)
    bare = SafetyChecker(robot, scene)
    usable = bool(bare.is_valid(start) and bare.is_valid(goal))
    rng = np.random.default_rng(p["seed"])
    err_mm = p.get("error_mm", SENSOR_POSITION_ERROR_M * 1e3)
    # position bound in mm, tilt bound half as many degrees (as in the error study)
    held = held_object(rng, p["object"], err_mm * 1e-3, float(np.radians(0.5 * err_mm)))
    grasp = Grasp(HELD_LINK, held.shape, scenario_from_dict(held.scenario()), TOUCHING)
    task = Task(robot, scene, grasp, start, goal, "RRTConnect", p["time_limit_s"], p["seed"])
    return PlacementTask(task, held, target, usable)


def mbm_trial(p: dict) -> dict:
    """Plan one problem in one mode and re-check the path (see the module docstring).

    Args:
        p: one entry of :func:`safeplan.evaluation.mbm.problems.trial_params`.

    Returns:
        A JSON-ready dict: the parameters' identity fields, ``usable`` (the robot
        alone, target removed, has a valid start and goal), the plan's status and
        times, and for exact paths ``recheck`` (object at sampled true poses vs the
        scene) and ``dense`` (planning model along a dense interpolation). A problem
        safeplan refuses to plan (inconsistent sensing, the object overlapping a link
        that holds it, ...) gets status ``error`` and the error's message, so that one
        such problem does not end a long campaign.
    """
    from safeplan.pipeline import run_task

    t0 = time.perf_counter()
    mode = p["mode"]
    out: dict = {k: p[k] for k in ("family", "index", "mode", "seed", "object")}
    placement = placement_task(p)
    task, held = placement.task, placement.held
    out["target"] = placement.target
    out["usable"] = placement.usable
    discrete = mode == "discrete"
    try:
        run = run_task(
            task,
            inflation="none" if discrete else mode,
            edge_checking="discrete" if discrete else "certified",
        )
    except SafeplanError as exc:
        out.update(status="error", solved=False, certified=False, message=str(exc))
        out.update(planning_time_s=0.0, simplification_time_s=0.0, certification_time_s=0.0)
        out["trial_time_s"] = time.perf_counter() - t0
        return out
    r = run.result
    assert run.grasp is not None  # the task holds an object
    out.update(
        status=r.status.value,
        solved=r.status.value == "exact",
        certified=bool(r.certified),
        message=r.message,
        planning_time_s=r.planning_time_s,
        simplification_time_s=r.simplification_time_s,
        certification_time_s=r.certification_time_s,
        state_checks=r.state_checks,
        motion_checks=r.motion_checks,
        waypoints=len(r.path),
        padding_m=float(run.grasp.margins.padding.padding_m),
    )
    if out["solved"]:
        out["recheck"] = _recheck_sampled_poses(p, run, held)
        out["dense"] = _recheck_planning_model(p, run)
    out["trial_time_s"] = time.perf_counter() - t0
    return out


def _recheck_sampled_poses(p: dict, run, held) -> dict:
    """Re-check (a): the exact object at the true pose and at sampled consistent poses."""
    from safeplan.planning.recheck import recheck_path
    from safeplan.pose.sampling import sample_consistent_poses

    t1 = time.perf_counter()
    robot, scene, path = run.task.robot, run.task.scene, run.result.path
    pose_rng = np.random.default_rng([p["seed"], 1])  # same poses in every mode
    sampled = sample_consistent_poses(run.grasp.bounds, p["poses"], pose_rng)
    T_poses = [held.T_link_object, *(q.homogeneous() for q in sampled)]
    step = p["recheck_step_rad"]
    true_rc = recheck_path(robot, HELD_LINK, held.shape, scene, path, T_poses[:1], step_rad=step)
    rc = recheck_path(robot, HELD_LINK, held.shape, scene, path, T_poses[1:], step_rad=step)
    return {
        "poses": rc.poses,
        "colliding_poses": rc.colliding_poses,
        "collides": rc.collides,
        "true_pose_collides": true_rc.collides,
        "min_distance_m": min(rc.min_distance_m, true_rc.min_distance_m),
        "configurations": rc.configurations,
        "first_collision": list(rc.first_collision) if rc.first_collision else None,
        "time_s": time.perf_counter() - t1,
    }


def _recheck_planning_model(p: dict, run) -> dict:
    """Re-check (b): the planning model's state checker along a dense interpolation."""
    from safeplan.planning.recheck import dense_configurations
    from safeplan.planning.validity import ATTACHED_NAME

    t2 = time.perf_counter()
    checker = run.checker
    Q = dense_configurations(run.result.path, p["dense_step_rad"])
    valid = checker.validity.is_valid
    bad = [i for i, q in enumerate(Q) if not valid(q)]
    first = None
    robot_hit = object_hit = False
    deepest = np.inf
    for i in bad:
        pair, d = _colliding_pair(checker, Q[i])
        deepest = min(deepest, d)
        attached = [n.startswith(ATTACHED_NAME) for n in pair]
        object_hit |= any(attached)
        robot_hit |= any(
            n in checker.validity.body_names and not att
            for n, att in zip(pair, attached, strict=True)
        )
        first = first or [i, *pair]
    return {
        "configurations": len(Q),
        "invalid_configurations": len(bad),
        "collides": bool(bad),
        "robot_collides": robot_hit,
        "object_collides": object_hit,
        "first_collision": first,
        "min_distance_m": float(deepest) if bad else None,
        "time_s": time.perf_counter() - t2,
    }


def _colliding_pair(checker, q: np.ndarray) -> tuple[tuple[str, str], float]:
    """The deepest overlapping pair at ``q`` (a configuration the checker rejects), its distance."""
    v = checker.validity
    st = v.state(q)
    cand = np.flatnonzero(st.lower_bounds <= 0.0).tolist()
    d = v.distances(st, cand)
    k = int(np.argmin(d))
    return v.pair_label(cand[k]), float(d[k])
