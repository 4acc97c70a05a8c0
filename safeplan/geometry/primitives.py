"""Primitive shapes: box, sphere, cylinder, cone, capsule, and the ``Shape`` base class.

Theory: "Margins and inflation" (docs/margins.md), the geometry the margin stage
works on. Every shape lives in its own frame, centred as FCL centres it:

- ``Box``: full side lengths ``size`` (3,), centred.
- ``Cylinder``: ``radius``, total ``length``, axis along z, centred.
- ``Cone``: ``radius`` of the base, total ``length``, base at ``z = -length / 2``,
  apex at ``z = +length / 2`` (FCL's and MoveIt's convention).
- ``Sphere``: ``radius``, centred.
- ``Capsule``: ``radius``, ``length`` of the cylindrical part (between the caps), along z.

Meshes are in :mod:`safeplan.geometry.meshes`, the spec parser in
:mod:`safeplan.geometry.spec`. Each shape offers its exact support function
``h(u) = max_{q in shape} u . q``, a polygonal hull that *contains* the shape (curved
primitives are circumscribed by :mod:`safeplan.geometry.circumscribe`, never
inscribed, so every use of the hull is on the safe side), ``radius_m`` (the largest
distance of a point from the frame origin), the Euclidean distance from points to
the shape, and FCL geometry through :mod:`safeplan.adapters.fcl_`.

Sizes are validated by the constructors through :mod:`safeplan.io.values`: numbers
only, within ``[TOL.min_size_m, TOL.max_size_m]`` (docs/formats.md, "Numbers and
limits"). Much larger geometry crashes or hangs FCL.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, cast

import numpy as np
from numpy.typing import ArrayLike

from safeplan.geometry.circumscribe import (
    CIRCLE_SIDES,
    SPHERE_POINTS,
    circumscribed_ball,
    circumscribed_polygon,
)
from safeplan.io.values import SIZE, at_field, read_number, read_vector

if TYPE_CHECKING:  # pragma: no cover
    from safeplan.geometry.meshes import Mesh

__all__ = ["Box", "Capsule", "Cone", "Cylinder", "Shape", "Sphere"]


def _as_directions(u: ArrayLike) -> tuple[np.ndarray, bool]:
    """(k, 3) float array from (3,) or (k, 3) input; flag whether it was a single vector."""
    arr = np.asarray(u, dtype=float)
    single = arr.ndim == 1
    return arr.reshape(-1, 3), single


def _out(values: np.ndarray, single: bool) -> float | np.ndarray:
    return float(values[0]) if single else values


def _set_sizes(shape: Shape, *names: str) -> None:
    """Validate the scalar size fields ``names`` of a frozen shape and store them as floats."""
    for name in names:
        value = read_number(getattr(shape, name), at_field(shape.kind, name), SIZE)
        object.__setattr__(shape, name, value)


class Shape(abc.ABC):
    """Base class of safeplan shapes (frozen dataclasses); see the module docstring.

    Subclasses implement ``radius_m``, ``support``, ``hull_vertices``,
    ``distance_to_points``, ``grown`` and ``to_spec``; ``fcl_geometry``,
    ``convex_pieces`` and ``is_convex`` have defaults for convex shapes.
    """

    kind: ClassVar[str] = ""
    #: whether every rotation about the frame origin maps the shape onto itself
    rotation_invariant: ClassVar[bool] = False

    @property
    @abc.abstractmethod
    def radius_m(self) -> float:
        """Largest distance of any point of the shape from its frame origin (metres)."""
        ...

    @abc.abstractmethod
    def support(self, u: ArrayLike) -> float | np.ndarray:
        """Exact support function ``max_{q in shape} u . q``.

        Args:
            u: (3,) or (k, 3) directions, shape frame (any length).

        Returns:
            a float for one direction, (k,) for many.
        """
        ...

    @abc.abstractmethod
    def hull_vertices(self) -> np.ndarray:
        """(k, 3) vertices of a convex polyhedron containing the shape, shape frame."""
        ...

    @abc.abstractmethod
    def distance_to_points(self, points: ArrayLike) -> np.ndarray:
        """(k,) Euclidean distance from each point (k, 3) to the shape's convex hull (0 inside)."""
        ...

    @abc.abstractmethod
    def grown(self, pad_m: float) -> Shape:
        """A shape of the same kind containing this one grown by ``pad_m`` in every direction.

        Exact (the Minkowski sum with a ball) for spheres and capsules; boxes and
        cylinders grow their sides by ``pad_m`` (which contains the rounded sum).
        """
        ...

    def fcl_geometry(self) -> Any:
        """FCL collision geometry of the shape (meshes: the ``Convex`` of their hull).

        Built by :func:`safeplan.adapters.fcl_.shape_geometry`; measure distances on
        :func:`safeplan.adapters.fcl_.shape_object`, which adds the proxies.
        """
        from safeplan.adapters import fcl_

        return fcl_.shape_geometry(self)

    def convex_pieces(self) -> tuple[np.ndarray, ...]:
        """Vertex sets (each (k, 3)) whose convex hulls together cover the shape.

        Convex primitives give one piece, their containing hull.
        """
        return (self.hull_vertices(),)

    @property
    def is_convex(self) -> bool:
        """Whether the shape equals its convex hull (meshes: checked by trimesh)."""
        return True

    @abc.abstractmethod
    def to_spec(self) -> dict[str, dict[str, Any]]:
        """The ``{kind: {fields}}`` spec that :func:`~safeplan.geometry.shape_from_spec` reads."""
        ...


@dataclass(frozen=True)
class Box(Shape):
    """Box with full side lengths ``size`` (3,), metres, centred on its frame."""

    size: tuple[float, float, float]
    kind: ClassVar[str] = "box"

    def __post_init__(self) -> None:
        size = read_vector(self.size, 3, 'box, field "size"', SIZE)
        object.__setattr__(self, "size", tuple(float(v) for v in size))

    @property
    def half(self) -> np.ndarray:
        """(3,) half side lengths."""
        return np.asarray(self.size, dtype=float) / 2.0

    @property
    def radius_m(self) -> float:
        """Half the box's diagonal."""
        return float(np.linalg.norm(self.half))

    def support(self, u: ArrayLike) -> float | np.ndarray:
        """``sum_i h_i |u_i|`` with ``h`` the half sides."""
        U, single = _as_directions(u)
        return _out(np.abs(U) @ self.half, single)

    def hull_vertices(self) -> np.ndarray:
        """The 8 corners."""
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
        return signs * self.half

    def distance_to_points(self, points: ArrayLike) -> np.ndarray:
        """Distance to the box (0 inside)."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.linalg.norm(np.maximum(np.abs(P) - self.half, 0.0), axis=1)

    def grown(self, pad_m: float) -> Box:
        """Box with every side pushed out by ``pad_m``."""
        return Box(
            cast("tuple[float, float, float]", tuple(float(s + 2.0 * pad_m) for s in self.size))
        )

    def to_spec(self) -> dict:
        """``{"box": {"size": [...]}}``."""
        return {"box": {"size": [float(s) for s in self.size]}}


@dataclass(frozen=True)
class Sphere(Shape):
    """Sphere of ``radius`` metres, centred on its frame."""

    radius: float
    kind: ClassVar[str] = "sphere"
    rotation_invariant: ClassVar[bool] = True

    def __post_init__(self) -> None:
        _set_sizes(self, "radius")

    @property
    def radius_m(self) -> float:
        """The radius."""
        return float(self.radius)

    def support(self, u: ArrayLike) -> float | np.ndarray:
        """``radius |u|``."""
        U, single = _as_directions(u)
        return _out(self.radius * np.linalg.norm(U, axis=1), single)

    def hull_vertices(self) -> np.ndarray:
        """A circumscribed polyhedron of ``SPHERE_POINTS`` vertices."""
        return self.radius * circumscribed_ball(SPHERE_POINTS)

    def distance_to_points(self, points: ArrayLike) -> np.ndarray:
        """``max(|p| - radius, 0)``."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.maximum(np.linalg.norm(P, axis=1) - self.radius, 0.0)

    def grown(self, pad_m: float) -> Sphere:
        """Sphere of radius ``radius + pad_m`` (exact)."""
        return Sphere(float(self.radius + pad_m))

    def to_spec(self) -> dict:
        """``{"sphere": {"radius": r}}``."""
        return {"sphere": {"radius": float(self.radius)}}


@dataclass(frozen=True)
class Cylinder(Shape):
    """Cylinder of ``radius`` and total ``length`` (metres) along its frame's z axis, centred."""

    radius: float
    length: float
    kind: ClassVar[str] = "cylinder"

    def __post_init__(self) -> None:
        _set_sizes(self, "radius", "length")

    @property
    def radius_m(self) -> float:
        """Distance from the centre to a rim point."""
        return float(math.hypot(self.radius, self.length / 2.0))

    def support(self, u: ArrayLike) -> float | np.ndarray:
        """``radius |(u_x, u_y)| + (length / 2) |u_z|``."""
        U, single = _as_directions(u)
        val = self.radius * np.hypot(U[:, 0], U[:, 1]) + 0.5 * self.length * np.abs(U[:, 2])
        return _out(val, single)

    def hull_vertices(self) -> np.ndarray:
        """A circumscribed prism of ``CIRCLE_SIDES`` sides."""
        ring = self.radius * circumscribed_polygon(CIRCLE_SIDES)
        half = self.length / 2.0
        top = np.column_stack([ring, np.full(len(ring), half)])
        bottom = np.column_stack([ring, np.full(len(ring), -half)])
        return np.vstack([top, bottom])

    def distance_to_points(self, points: ArrayLike) -> np.ndarray:
        """Distance to the solid cylinder (0 inside)."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        d_rho = np.maximum(np.hypot(P[:, 0], P[:, 1]) - self.radius, 0.0)
        d_z = np.maximum(np.abs(P[:, 2]) - self.length / 2.0, 0.0)
        return np.hypot(d_rho, d_z)

    def grown(self, pad_m: float) -> Cylinder:
        """Cylinder with radius and both ends pushed out by ``pad_m``."""
        return Cylinder(float(self.radius + pad_m), float(self.length + 2.0 * pad_m))

    def to_spec(self) -> dict:
        """``{"cylinder": {"radius": r, "length": l}}``."""
        return {"cylinder": {"radius": float(self.radius), "length": float(self.length)}}


@dataclass(frozen=True)
class Cone(Shape):
    """Cone: base ``radius`` at ``z = -length/2``, apex at ``z = +length/2`` (metres)."""

    radius: float
    length: float
    kind: ClassVar[str] = "cone"

    def __post_init__(self) -> None:
        _set_sizes(self, "radius", "length")

    @property
    def radius_m(self) -> float:
        """Distance from the centre to a base rim point (never less than to the apex)."""
        return float(math.hypot(self.radius, self.length / 2.0))

    def support(self, u: ArrayLike) -> float | np.ndarray:
        """``max(l u_z, -l u_z + radius |(u_x, u_y)|)`` with ``l = length / 2``."""
        U, single = _as_directions(u)
        half = self.length / 2.0
        apex = half * U[:, 2]
        rim = -half * U[:, 2] + self.radius * np.hypot(U[:, 0], U[:, 1])
        return _out(np.maximum(apex, rim), single)

    def hull_vertices(self) -> np.ndarray:
        """The apex and a circumscribed base polygon of ``CIRCLE_SIDES`` sides."""
        ring = self.radius * circumscribed_polygon(CIRCLE_SIDES)
        half = self.length / 2.0
        base = np.column_stack([ring, np.full(len(ring), -half)])
        return np.vstack([[0.0, 0.0, half], base])

    def distance_to_points(self, points: ArrayLike) -> np.ndarray:
        """Distance to the solid cone: a 2-D distance to its (rho, z) triangle."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        rho = np.hypot(P[:, 0], P[:, 1])
        z = P[:, 2]
        half = self.length / 2.0
        q = np.stack([rho, z], axis=1)
        apex = np.array([0.0, half])
        rim = np.array([self.radius, -half])
        centre = np.array([0.0, -half])
        d_slant = _segment_distance_2d(q, rim, apex)
        d_base = _segment_distance_2d(q, centre, rim)
        # inside: below the slant line and above the base
        slant_n = np.array([2.0 * half, self.radius])  # outward normal of the slant edge
        inside = (z >= -half) & ((q - apex) @ slant_n <= 0.0)
        return np.where(inside, 0.0, np.minimum(d_slant, d_base))

    def grown(self, pad_m: float) -> Mesh:
        """The containing hull grown by ``pad_m`` (a cone grown is no cone)."""
        from safeplan.geometry.meshes import Mesh, minkowski_ball

        pts = minkowski_ball(self.hull_vertices(), pad_m)
        return Mesh.from_points(pts, source=f"cone grown by {pad_m:g} m")

    def to_spec(self) -> dict:
        """``{"cone": {"radius": r, "length": l}}``."""
        return {"cone": {"radius": float(self.radius), "length": float(self.length)}}


def _segment_distance_2d(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((q - a) @ ab) / float(ab @ ab), 0.0, 1.0)
    return np.linalg.norm(q - (a + t[:, None] * ab), axis=1)


@dataclass(frozen=True)
class Capsule(Shape):
    """Capsule of ``radius`` with a cylindrical part of ``length`` (metres) along z, centred."""

    radius: float
    length: float
    kind: ClassVar[str] = "capsule"

    def __post_init__(self) -> None:
        _set_sizes(self, "radius", "length")

    @property
    def radius_m(self) -> float:
        """Distance from the centre to a cap's tip."""
        return float(self.length / 2.0 + self.radius)

    def support(self, u: ArrayLike) -> float | np.ndarray:
        """``(length / 2) |u_z| + radius |u|``."""
        U, single = _as_directions(u)
        val = 0.5 * self.length * np.abs(U[:, 2]) + self.radius * np.linalg.norm(U, axis=1)
        return _out(val, single)

    def hull_vertices(self) -> np.ndarray:
        """The circumscribed sphere polyhedron swept along the axis segment."""
        ball = self.radius * circumscribed_ball(SPHERE_POINTS)
        shift = np.array([0.0, 0.0, self.length / 2.0])
        return np.vstack([ball + shift, ball - shift])

    def distance_to_points(self, points: ArrayLike) -> np.ndarray:
        """Distance to the axis segment minus the radius (0 inside)."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        half = self.length / 2.0
        axial = np.clip(P[:, 2], -half, half)
        d = np.linalg.norm(P - np.column_stack([np.zeros((len(P), 2)), axial]), axis=1)
        return np.maximum(d - self.radius, 0.0)

    def grown(self, pad_m: float) -> Capsule:
        """Capsule of radius ``radius + pad_m`` (exact)."""
        return Capsule(float(self.radius + pad_m), float(self.length))

    def to_spec(self) -> dict:
        """``{"capsule": {"radius": r, "length": l}}``."""
        return {"capsule": {"radius": float(self.radius), "length": float(self.length)}}


def axial_shape(kind: str, radius: float, length: float) -> Cylinder | Cone | Capsule:
    """The ``"cylinder"``, ``"cone"`` or ``"capsule"`` of ``radius`` and ``length`` (metres)."""
    if kind == "cylinder":
        return Cylinder(radius, length)
    if kind == "cone":
        return Cone(radius, length)
    if kind == "capsule":
        return Capsule(radius, length)
    raise ValueError(f"not an axial shape kind: {kind!r}")
