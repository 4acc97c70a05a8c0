"""Collision stage: scene files and FCL clearance checks of the uncertain object.

:mod:`safeplan.collision.scene` reads scenes (safeplan JSON/YAML, MoveIt PlanningScene
YAML); :mod:`safeplan.collision.clearance` runs the grasped-part clearance check.
Theory: docs/margins.md.
"""

from __future__ import annotations

from safeplan.collision.clearance import (
    STATUSES,
    ClearanceReport,
    ObstacleClearance,
    check_clearance,
)
from safeplan.collision.scene import (
    Obstacle,
    Scene,
    load_scene,
    pose_matrix,
    scene_from_dict,
    scene_from_moveit,
)

__all__ = [
    "STATUSES",
    "ClearanceReport",
    "Obstacle",
    "ObstacleClearance",
    "Scene",
    "check_clearance",
    "load_scene",
    "pose_matrix",
    "scene_from_dict",
    "scene_from_moveit",
]
