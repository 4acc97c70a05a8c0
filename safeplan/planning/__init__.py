"""Planning stage: a Pinocchio arm holding an object, OMPL with certified edges.

Data flow: :class:`RobotModel` (URDF + SRDF) and the scene's :class:`Obstacle`
values, plus an optional :class:`AttachedObject` (the inflated held object),
make a :class:`SafetyChecker`; :func:`plan` runs an OMPL planner on it.

Importing this package is cheap; Pinocchio, FCL and OMPL load with the modules
that use them (``safeplan.planning.robot_model``, ``.validity``, ``.planner``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from safeplan._lazy import lazy_attributes

if TYPE_CHECKING:  # pragma: no cover
    from safeplan.planning.bodies import AttachedObject, Obstacle
    from safeplan.planning.hook import PathCertificate, SafetyChecker
    from safeplan.planning.motion import CertificationSettings
    from safeplan.planning.planner import PlanResult, PlanStatus, plan, planner_names
    from safeplan.planning.robot_model import RobotModel
    from safeplan.planning.robots import BUILTIN_ROBOTS, builtin_robot

__all__ = [
    "BUILTIN_ROBOTS",
    "AttachedObject",
    "CertificationSettings",
    "Obstacle",
    "PathCertificate",
    "PlanResult",
    "PlanStatus",
    "RobotModel",
    "SafetyChecker",
    "builtin_robot",
    "plan",
    "planner_names",
]

_HOME = {
    "AttachedObject": "bodies",
    "Obstacle": "bodies",
    "PathCertificate": "hook",
    "SafetyChecker": "hook",
    "CertificationSettings": "motion",
    "PlanResult": "planner",
    "PlanStatus": "planner",
    "plan": "planner",
    "planner_names": "planner",
    "RobotModel": "robot_model",
    "BUILTIN_ROBOTS": "robots",
    "builtin_robot": "robots",
}


__getattr__ = lazy_attributes(__name__, {k: f".{v}" for k, v in _HOME.items()})
