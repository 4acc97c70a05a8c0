"""Object and obstacle shapes (the geometry stage's values), in one namespace.

The shapes live by concept: :mod:`safeplan.geometry.primitives` (``Shape``, ``Box``,
``Sphere``, ``Cylinder``, ``Cone``, ``Capsule``), :mod:`safeplan.geometry.meshes`
(``Mesh``, hull growing, convex decomposition) and :mod:`safeplan.geometry.spec`
(``shape_from_spec``); curved shapes become polytopes by
:mod:`safeplan.geometry.circumscribe`. This module gathers them for the code (and
users) that import ``safeplan.geometry.shapes``.
"""

from __future__ import annotations

from safeplan.geometry.meshes import Mesh, minkowski_ball, validate_mesh_vertices
from safeplan.geometry.primitives import Box, Capsule, Cone, Cylinder, Shape, Sphere
from safeplan.geometry.spec import SHAPE_KINDS, shape_from_spec

__all__ = [
    "SHAPE_KINDS",
    "Box",
    "Capsule",
    "Cone",
    "Cylinder",
    "Mesh",
    "Shape",
    "Sphere",
    "minkowski_ball",
    "shape_from_spec",
    "validate_mesh_vertices",
]
