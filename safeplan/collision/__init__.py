"""Collision stage: scenes of obstacles and FCL clearance checks of the uncertain object.

:mod:`safeplan.collision.scene` holds the :class:`Scene` values and reads safeplan scene
files (:func:`load_scene` hands MoveIt PlanningScenes to :mod:`safeplan.io.moveit`);
:mod:`safeplan.collision.clearance` runs the grasped-part clearance check;
:mod:`safeplan.collision.sensed` holds obstacles located by sensing (their pose bounds,
margins and swept hulls).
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
    AttachedBody,
    CollisionMatrix,
    Obstacle,
    RobotContent,
    Scene,
    load_scene,
    pose_matrix,
    scene_from_dict,
)
from safeplan.collision.sensed import SensedObstacle, sense_obstacle

__all__ = [
    "STATUSES",
    "AttachedBody",
    "ClearanceReport",
    "CollisionMatrix",
    "Obstacle",
    "ObstacleClearance",
    "RobotContent",
    "Scene",
    "SensedObstacle",
    "check_clearance",
    "load_scene",
    "pose_matrix",
    "scene_from_dict",
    "sense_obstacle",
]
