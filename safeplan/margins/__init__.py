"""Margins and inflated geometry: how far the object can reach anywhere in its pose polytope.

Second stage after the pose core: :mod:`safeplan.margins.margin` (directional
margins, padding) and :mod:`safeplan.margins.inflate` (swept hull, inflation modes
giving FCL geometry in the object frame). Theory: docs/margins.md.
"""

from __future__ import annotations

from safeplan.margins.inflate import (
    INFLATION_MODES,
    InflatedGeometry,
    SweptHull,
    inflate,
    swept_hull,
)
from safeplan.margins.margin import (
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

__all__ = [
    "INFLATION_MODES",
    "METHODS",
    "InflatedGeometry",
    "MarginModel",
    "MarginReport",
    "Padding",
    "SweptHull",
    "describe_pose_direction",
    "fibonacci_directions",
    "inflate",
    "margin",
    "padding",
    "swept_hull",
    "unit_directions",
]
