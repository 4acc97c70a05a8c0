"""Margins and inflated geometry: how far the object can reach anywhere in its pose polytope.

Second stage after the pose core: :mod:`safeplan.margins.directional` (directional
margins, padding), :mod:`safeplan.margins.inflation` (swept hull, inflation modes
giving FCL geometry in the object frame) and :mod:`safeplan.margins.export` (the
inflated pieces as triangle meshes in a chosen frame). Theory: docs/margins.md.
"""

from __future__ import annotations

from safeplan.margins.directional import (
    METHODS,
    MarginModel,
    MarginReport,
    Padding,
    describe_pose_direction,
    fibonacci_directions,
    margin,
    padding,
    unit_directions,
)
from safeplan.margins.export import ExportedGeometry, HullMesh, export_geometry
from safeplan.margins.inflation import (
    INFLATION_MODES,
    InflatedGeometry,
    SweptHull,
    inflate,
    swept_hull,
)

__all__ = [
    "INFLATION_MODES",
    "METHODS",
    "ExportedGeometry",
    "HullMesh",
    "InflatedGeometry",
    "MarginModel",
    "MarginReport",
    "Padding",
    "SweptHull",
    "describe_pose_direction",
    "export_geometry",
    "fibonacci_directions",
    "inflate",
    "margin",
    "padding",
    "swept_hull",
    "unit_directions",
]
