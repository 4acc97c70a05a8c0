"""Shared scenes for the planning tests: the arm6 among boxes."""

from __future__ import annotations

import numpy as np

from safeplan.adapters import fcl_
from safeplan.planning import AttachedObject, Obstacle, RobotModel


def pose(x=0.0, y=0.0, z=0.0, rot_y=0.0) -> np.ndarray:
    """4x4 pose: translation and a rotation about y (rad)."""
    T = np.eye(4)
    c, s = np.cos(rot_y), np.sin(rot_y)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = [x, y, z]
    return T


def arm6() -> RobotModel:
    return RobotModel.builtin("arm6")


def table_scene() -> list[Obstacle]:
    """A table in front of the arm, a post beside it, a shelf behind and the floor."""
    return [
        Obstacle("table", fcl_.box([0.5, 1.0, 0.3]), pose(0.75, 0.0, 0.15)),
        Obstacle("post", fcl_.box([0.1, 0.1, 0.8]), pose(0.0, 0.55, 0.4)),
        Obstacle("shelf", fcl_.box([0.4, 0.3, 0.02]), pose(-0.5, 0.3, 0.9)),
        Obstacle("floor", fcl_.box([3.0, 3.0, 0.1]), pose(0.0, 0.0, -0.05)),
    ]


def held_box(size=(0.12, 0.08, 0.05)) -> AttachedObject:
    """A box clamped between arm6's fingers, centred on tool0."""
    return AttachedObject(
        "tool0", np.eye(4), [fcl_.box(size)], touching=("finger_left", "finger_right")
    )
