"""Shapes of the held object and of scene obstacles (first stage of the margin pipeline).

See :mod:`safeplan.geometry.shapes`; ``shape_from_spec`` parses the scenario's
``"object"`` key and scene obstacles.
"""

from __future__ import annotations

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
    "Shape",
    "Sphere",
    "shape_from_spec",
]
