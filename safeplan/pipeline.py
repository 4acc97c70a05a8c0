"""The pipeline: a task's grasp through the pose and margins stages, then planning.

This is where the stages meet (the only module that imports all of them)::

    sensing (link frame) --pose stage--> nominal grasp + polytope
        --margins stage--> inflated geometry (none / padding / swept)
        --> AttachedObject on the link --> SafetyChecker --> OMPL plan

A task comes from :func:`safeplan.io.load_task` (file format: :mod:`safeplan.io.task`);
:func:`run_task` plans it, :func:`prepare_grasp` stops before planning (for a planner
of your own: pass ``PreparedGrasp.attached`` to :class:`~safeplan.planning.SafetyChecker`).
Planning itself knows only robots and geometry shapes; it takes the scene's
obstacles (:class:`~safeplan.geometry.Obstacle`, the same values the clearance check
reads) as they are. docs/architecture.md shows the layers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from safeplan.io.task import Grasp, Task
from safeplan.margins import MarginModel, inflate
from safeplan.pose import compute_pose_bounds

if TYPE_CHECKING:
    from safeplan.margins.inflation import InflatedGeometry
    from safeplan.planning.bodies import AttachedObject
    from safeplan.planning.hook import SafetyChecker
    from safeplan.planning.planner import PlanResult
    from safeplan.pose.estimate import PoseBounds

__all__ = ["PreparedGrasp", "TaskRun", "prepare_grasp", "run_task", "scene_obstacles"]


@dataclass(frozen=True, eq=False)
class PreparedGrasp:
    """The grasp after the pose and margins stages.

    Attributes:
        bounds: :class:`~safeplan.pose.PoseBounds` of the object in the link frame.
        margins: the :class:`~safeplan.margins.MarginModel`.
        inflated: the :class:`~safeplan.margins.InflatedGeometry` used.
        attached: the :class:`~safeplan.planning.AttachedObject` given to the checker.
        times_s: wall time of each step (``bounds``: the pose polytope; ``inflation``:
            margins and inflated geometry), seconds.
    """

    bounds: PoseBounds
    margins: MarginModel
    inflated: InflatedGeometry
    attached: AttachedObject
    times_s: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class TaskRun:
    """A planned task.

    Attributes:
        task: the task.
        result: the :class:`~safeplan.planning.PlanResult`.
        grasp: the prepared grasp (None without one).
        checker: the :class:`~safeplan.planning.SafetyChecker` that certified it.
        inflation: the inflation mode used.
        stage_times_s: wall time of each stage, seconds, in pipeline order: ``bounds``,
            ``inflation`` (with a grasp), ``checker`` (set-up), ``solve``, ``simplify``,
            ``certify`` and ``other`` (the rest of the planning call: OMPL set-up, checks
            of start and goal, clearance of the path).
    """

    task: Task
    result: PlanResult
    grasp: PreparedGrasp | None
    checker: SafetyChecker
    inflation: str
    stage_times_s: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The ``safeplan plan --json`` document."""
        r = self.result
        doc = {
            "status": r.status.value,
            "joint_names": list(r.joint_names),
            "path": r.path.tolist(),
            "planning_time_s": r.planning_time_s,
            "total_time_s": r.total_time_s,
            "min_clearance_m": r.min_clearance_m,
            "min_clearance_upper_m": r.min_clearance_upper_m,
            "certified": bool(r.certified),
            "message": r.message,
            "planner": r.planner,
            "state_checks": r.state_checks,
            "motion_checks": r.motion_checks,
            "inflation": self.inflation,
            "stage_times_s": dict(self.stage_times_s),
            "guarantee": None,
            "object_pose_in_link": None,
            "sensed_obstacles": [
                s.as_dict() for s in (self.task.scene.sensed if self.task.scene is not None else ())
            ],
        }
        if self.grasp is not None:
            assert self.task.grasp is not None  # a prepared grasp comes from the task's
            doc["guarantee"] = self.grasp.margins.polytope.guarantee
            nom = self.grasp.bounds.nominal
            doc["object_pose_in_link"] = {
                "link": self.task.grasp.link,
                "position": nom.position.tolist(),
                "rotation": nom.rotation.tolist(),
            }
            doc["padding_m"] = float(self.grasp.margins.padding.padding_m)
        return doc


def scene_obstacles(scene) -> tuple:
    """The obstacles of a scene (or ``()`` for None), as the planner takes them.

    Kept for callers written before :class:`~safeplan.planning.SafetyChecker` took a
    ``Scene`` itself: both see the same :class:`~safeplan.geometry.Obstacle` values.
    """
    return () if scene is None else tuple(scene.obstacles)


def prepare_grasp(
    grasp: Grasp, inflation: str = "swept", method: str | None = None
) -> PreparedGrasp:
    """Pose stage + margins stage for a grasp: the object ready to attach.

    Args:
        grasp: the held object.
        inflation: ``none``, ``padding`` or ``swept``.
        method: pose-bound method (default: the sensing scenario's, else ``"rigorous"``).

    Raises:
        InconsistentDataError: contradicting sensing data.
        UnboundedError: the sensing leaves a pose direction free (no finite inflation).
    """
    from safeplan.planning import AttachedObject

    t0 = time.perf_counter()
    pb = compute_pose_bounds(
        grasp.scenario, length_scale=float(grasp.shape.radius_m), method=method
    )
    polytope = pb.polytope  # built lazily: here, so that its time is the bounds'
    t1 = time.perf_counter()
    model = MarginModel.build(polytope, grasp.shape, pb.nominal.rotation)
    geo = inflate(model, inflation)
    attached = AttachedObject(
        grasp.link,
        pb.nominal.homogeneous(),
        list(geo.pieces),
        touching=grasp.touching,
    )
    times = {"bounds": t1 - t0, "inflation": time.perf_counter() - t1}
    return PreparedGrasp(pb, model, geo, attached, times)


def run_task(
    task: Task,
    inflation: str | None = None,
    edge_checking: str = "certified",
    time_limit_s: float | None = None,
    seed: int | None = None,
    method: str | None = None,
) -> TaskRun:
    """Plan ``task`` (optionally overriding its inflation mode, time limit, seed or method)."""
    from safeplan.planning import SafetyChecker, plan

    mode = inflation or task.inflation
    method = method or task.method
    grasp = prepare_grasp(task.grasp, mode, method) if task.grasp is not None else None
    times = dict(grasp.times_s) if grasp is not None else {}
    t0 = time.perf_counter()
    # obstacles located by sensing take the same inflation mode as the held object
    scene = task.scene.with_inflation(mode) if task.scene is not None else None
    checker = SafetyChecker(task.robot, scene, grasp.attached if grasp else None)
    times["checker"] = time.perf_counter() - t0
    result = plan(
        checker,
        task.start,
        task.goal,
        planner=task.planner,
        time_limit_s=time_limit_s or task.time_limit_s,
        seed=seed if seed is not None else task.seed,
        simplify=task.simplify,
        edge_checking=edge_checking,
    )
    times["solve"] = result.planning_time_s
    times["simplify"] = result.simplification_time_s
    times["certify"] = result.certification_time_s
    times["other"] = max(
        result.total_time_s - times["solve"] - times["simplify"] - times["certify"], 0.0
    )
    return TaskRun(task, result, grasp, checker, mode, times)
