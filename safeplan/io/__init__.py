"""File formats: the shared JSON/YAML reader, the strict number reader and the loaders.

Two layers. :mod:`safeplan.io.files` parses every input file (size, nesting, duplicate
keys, one YAML number rule through :mod:`safeplan.io.yaml_`) and :mod:`safeplan.io.values`
reads the numbers in them; both import only :mod:`safeplan.errors` and
:mod:`safeplan.tolerances`, so every stage may use them. The loaders sit after the stage
whose values they build: :mod:`safeplan.io.scenario` (sensing scenarios, after the pose
stage), :mod:`safeplan.io.moveit` (MoveIt PlanningScenes, after collision) and
:mod:`safeplan.io.task` (task files and MoveIt MotionPlanRequests, after planning).
docs/architecture.md has the full table.

The names below load their module on first use, so ``import safeplan.io`` stays light
and the stages can use the readers without importing the loaders.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from safeplan._lazy import lazy_attributes

if TYPE_CHECKING:  # pragma: no cover
    from safeplan.io.files import read_document
    from safeplan.io.moveit import scene_from_moveit
    from safeplan.io.scenario import Scenario, load_scenario, scenario_from_dict
    from safeplan.io.task import (
        Grasp,
        MotionRequest,
        Task,
        load_motion_request,
        load_task,
        read_motion_request,
        task_from_dict,
    )

__all__ = [
    "Grasp",
    "MotionRequest",
    "Scenario",
    "Task",
    "load_motion_request",
    "load_scenario",
    "load_task",
    "read_document",
    "read_motion_request",
    "scenario_from_dict",
    "scene_from_moveit",
    "task_from_dict",
]

_HOME = {
    "read_document": "files",
    "scene_from_moveit": "moveit",
    "Scenario": "scenario",
    "load_scenario": "scenario",
    "scenario_from_dict": "scenario",
    "Grasp": "task",
    "MotionRequest": "task",
    "Task": "task",
    "load_motion_request": "task",
    "load_task": "task",
    "read_motion_request": "task",
    "task_from_dict": "task",
}


__getattr__ = lazy_attributes(__name__, {k: f".{v}" for k, v in _HOME.items()})
