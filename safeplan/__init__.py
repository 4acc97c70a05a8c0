"""safeplan: collision-safe motion planning under sensed object-pose uncertainty.

Pipeline (one stage per subpackage, data flows one way):
``pose`` (sensed features -> nominal pose -> pose polytope) -> ``margins``
(directional margins, inflated geometry) -> ``collision`` (FCL clearance) ->
``planning`` (Pinocchio + OMPL, certified edges). ``io`` reads the files,
``pipeline`` runs the stages on a task (docs/architecture.md).

Importing ``safeplan`` is cheap: heavy backends are imported by the modules that use them.
"""

from __future__ import annotations

from safeplan._lazy import lazy_attributes
from safeplan.errors import (
    InconsistentDataError,
    InvalidInputError,
    MissingExtraError,
    PlanningError,
    SafeplanError,
    SingularChartError,
    UnboundedError,
)

__version__ = "0.1.0"

#: public entry points, imported on first use (keeps ``import safeplan`` light)
_LAZY = {
    "compute_pose_bounds": "safeplan.pose.estimate",
    "PoseBounds": "safeplan.pose.estimate",
    "PosePolytope": "safeplan.pose.polytope",
    "Feature": "safeplan.pose.features",
    "Pose": "safeplan.pose.charts",
    "load_scenario": "safeplan.io.scenario",
    "MarginModel": "safeplan.margins",
    "inflate": "safeplan.margins",
    "load_scene": "safeplan.collision.scene",
    "check_clearance": "safeplan.collision.clearance",
    "SafetyChecker": "safeplan.planning.hook",
    "plan": "safeplan.planning.planner",
    "load_task": "safeplan.io.task",
    "run_task": "safeplan.pipeline",
}

__all__ = [
    "Feature",
    "InconsistentDataError",
    "InvalidInputError",
    "MarginModel",
    "MissingExtraError",
    "PlanningError",
    "Pose",
    "PoseBounds",
    "PosePolytope",
    "SafeplanError",
    "SafetyChecker",
    "SingularChartError",
    "UnboundedError",
    "__version__",
    "check_clearance",
    "compute_pose_bounds",
    "inflate",
    "load_scenario",
    "load_scene",
    "load_task",
    "plan",
    "run_task",
]


__getattr__ = lazy_attributes(__name__, _LAZY)
