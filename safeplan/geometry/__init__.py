"""Shapes of the held object and of scene obstacles (first stage of the margin pipeline).

See :mod:`safeplan.geometry.shapes`; ``shape_from_spec`` parses the scenario's
``"object"`` key and scene obstacles; :class:`Obstacle` (named shapes posed in a frame) is
the obstacle of scenes, clearance checks and the planner;
:mod:`safeplan.geometry.circumscribe` holds the one rule that turns curved shapes into
circumscribed polytopes.
"""

from __future__ import annotations

from safeplan.geometry.obstacle import Obstacle
from safeplan.geometry.shapes import (
    SHAPE_KINDS,
    Box,
    Capsule,
    Cone,
    Cylinder,
    Mesh,
    Shape,
    Sphere,
    shape_from_spec,
)

__all__ = [
    "SHAPE_KINDS",
    "Box",
    "Capsule",
    "Cone",
    "Cylinder",
    "Mesh",
    "Obstacle",
    "Shape",
    "Sphere",
    "shape_from_spec",
]
