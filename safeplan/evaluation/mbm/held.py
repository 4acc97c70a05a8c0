"""The object the Panda holds in the MotionBenchMaker trials, and its sensing.

The held object (:func:`held_object`) is a box, or a can (a 16-sided prism),
between the Panda's open fingers in ``panda_hand_tcp``. Its true pose is a small
seeded perturbation of a nominal grasp; the sensed contacts (five faces, 1 mm
offset and 0.5 degree tilt bounds, in the ``panda_hand_tcp`` frame) are drawn
consistent with it by :mod:`safeplan.pose.synthetic`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from safeplan.errors import InvalidInputError

if TYPE_CHECKING:
    from safeplan.geometry.shapes import Shape

__all__ = [
    "HELD_LINK",
    "OBJECTS",
    "SENSOR_POSITION_ERROR_M",
    "SENSOR_TILT_ERROR_RAD",
    "TOUCHING",
    "HeldObject",
    "held_object",
]

#: Held objects :func:`held_object` can make.
OBJECTS = ("box", "can")
#: Frame that holds the object.
HELD_LINK = "panda_hand_tcp"
#: Links the object may touch: the fingers and the palm.
TOUCHING = ("panda_leftfinger", "panda_rightfinger", "panda_hand")
#: Sensor error bounds of every contact.
SENSOR_POSITION_ERROR_M = 1e-3
SENSOR_TILT_ERROR_RAD = float(np.radians(0.5))

# Held object in the panda_hand_tcp frame (z: approach, y: finger motion; the open
# fingers' inner faces are at y = +-0.04 m, the palm at z = -0.037 m). The object's
# long side runs along x, like a can grasped from the side.
_BOX_SIZE_M = (0.12, 0.065, 0.06)
_CAN_RADIUS_M, _CAN_LENGTH_M, _CAN_SIDES = 0.032, 0.12, 16
_NOMINAL_OFFSET_M = np.array([0.0, 0.0, 0.005])
# Bounds of the true pose's perturbation about the nominal grasp: rotation (rad)
# about x, y, z (it swings most about the finger axis y), translation (m).
_PERTURB_ROT_RAD = np.radians([2.0, 8.0, 2.0])
_PERTURB_POS_M = np.array([0.005, 0.003, 0.005])
_FEATURES = ("face",) * 5


@dataclass(frozen=True, eq=False)
class HeldObject:
    """A held object and its sensing, all in the :data:`HELD_LINK` frame.

    Attributes:
        kind: ``box`` or ``can``.
        shape: the object's :class:`~safeplan.geometry.shapes.Shape` (object frame).
        T_link_object: (4, 4) the true pose (unknown to the planner).
        features: sensed-feature dicts (scenario format), consistent with the true pose.
    """

    kind: str
    shape: Shape
    T_link_object: np.ndarray
    features: list

    def scenario(self) -> dict:
        """The scenario document of the sensing (the shape is given separately)."""
        return {"space": "se3", "frame": HELD_LINK, "features": self.features}


def held_object(
    rng: np.random.Generator,
    kind: str = "box",
    position_error_m: float = SENSOR_POSITION_ERROR_M,
    tilt_error_rad: float = SENSOR_TILT_ERROR_RAD,
) -> HeldObject:
    """A seeded held object between the Panda's open fingers (see the module docstring).

    ``position_error_m`` and ``tilt_error_rad`` bound every sensed contact.

    Raises:
        InvalidInputError: unknown ``kind``.
    """
    from safeplan.geometry.shapes import Box, Mesh
    from safeplan.pose.charts import Pose
    from safeplan.pose.rotations import exp_so3
    from safeplan.pose.synthetic import box_features, polyhedron_features

    if kind not in OBJECTS:
        raise InvalidInputError(f"unknown object {kind!r}; accepted: {OBJECTS}", where="object")
    w = rng.uniform(-1.0, 1.0, 3) * _PERTURB_ROT_RAD
    t = _NOMINAL_OFFSET_M + rng.uniform(-1.0, 1.0, 3) * _PERTURB_POS_M
    shape: Shape
    if kind == "box":
        shape = Box(_BOX_SIZE_M)
        R = exp_so3(w)
        feats = box_features(
            rng, _BOX_SIZE_M, Pose(R, t), _FEATURES, position_error_m, tilt_error_rad
        )
    else:
        V, F = _can_mesh()
        shape = Mesh(V, F, source="can (16-sided prism)")
        # the prism's axis (its z) along the hand's x, like the box's long side
        R = exp_so3(w) @ np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
        feats = polyhedron_features(
            rng, V, F, Pose(R, t), _FEATURES, position_error_m, tilt_error_rad
        )
    return HeldObject(kind, shape, Pose(R, t).homogeneous(), feats)


def _can_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A 16-sided prism (vertices (32, 3), triangles) standing for a can."""
    from safeplan.adapters import trimesh_

    return trimesh_.cylinder_mesh(_CAN_RADIUS_M, _CAN_LENGTH_M, _CAN_SIDES)
