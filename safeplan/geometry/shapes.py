"""Object and obstacle shapes: exact support functions, containing hulls, FCL geometry.

Theory: "Margins and inflation" (docs/margins.md), the geometry the margin stage
works on. Every shape lives in its own frame, centred as FCL centres it:

- ``Box``: full side lengths ``size`` (3,), centred.
- ``Cylinder``: ``radius``, total ``length``, axis along z, centred.
- ``Cone``: ``radius`` of the base, total ``length``, base at ``z = -length / 2``,
  apex at ``z = +length / 2`` (FCL's and MoveIt's convention).
- ``Sphere``: ``radius``, centred.
- ``Capsule``: ``radius``, ``length`` of the cylindrical part (between the caps), along z.
- ``Mesh``: a triangle mesh (STL/OBJ/PLY through trimesh), in the file's frame.

Each shape offers its exact support function ``h(u) = max_{q in shape} u . q``
(meshes: of their convex hull), a polygonal hull that *contains* the shape
(curved primitives are circumscribed, never inscribed, so every use of the hull is
on the safe side), ``radius_m`` (the largest distance of a point from the frame
origin), the Euclidean distance from points to the (convex hull of the) shape,
and FCL geometry through :mod:`safeplan.adapters.fcl_`.

Sizes are validated where shapes are made (the constructors and
:func:`shape_from_spec`) by :mod:`safeplan.io.values`: numbers only, within
``[TOL.min_size_m, TOL.max_size_m]``; mesh vertices are finite, within
``TOL.max_coordinate_m`` of the origin and span at most ``TOL.max_size_m``
(docs/formats.md, "Numbers and limits"). Much larger geometry crashes or hangs FCL.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar, cast

import numpy as np
from numpy.typing import ArrayLike

from safeplan.errors import InvalidInputError, MissingExtraError
from safeplan.geometry.circumscribe import (
    CIRCLE_SIDES,
    GROW_POINTS,
    SPHERE_POINTS,
    circumscribed_ball,
    circumscribed_polygon,
)
from safeplan.io.files import is_file
from safeplan.io.values import (
    SCALE,
    SIZE,
    at_field,
    check_count,
    check_keys,
    describe,
    read_number,
    read_vector,
)
from safeplan.tolerances import TOL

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


def validate_mesh_vertices(vertices: np.ndarray, where: str, what: str = "the mesh") -> None:
    """Refuse mesh vertices (n, 3) that are too many, non-finite, too far or too large.

    Raises:
        InvalidInputError: more than ``TOL.max_mesh_vertices`` vertices, a non-finite
            coordinate, one beyond ``TOL.max_coordinate_m``, or an extent beyond
            ``TOL.max_size_m``.
    """
    V = np.asarray(vertices, dtype=float).reshape(-1, 3)
    check_count(V.shape[0], TOL.max_mesh_vertices, where, f"vertices in {what}")
    if not np.all(np.isfinite(V)):
        raise InvalidInputError(f"{what} has non-finite vertices", where=where)
    if V.size == 0:
        return
    far = float(np.max(np.abs(V)))
    if far > TOL.max_coordinate_m:
        raise InvalidInputError(
            f"{what} has a vertex coordinate of {far:g} m; at most {TOL.max_coordinate_m:g} m "
            "is accepted",
            where=where,
        )
    extent = float(np.max(V.max(axis=0) - V.min(axis=0)))
    if extent > TOL.max_size_m:
        raise InvalidInputError(
            f"{what} spans {extent:g} m; at most {TOL.max_size_m:g} m is accepted",
            where=where,
        )


def _declared_elements(file: Path) -> tuple[int, str, int] | None:
    """What a mesh file says it holds, read before the file is parsed.

    ``(count, what, limit)`` for binary STL (its triangle count, from the header), ASCII
    STL (``vertex`` lines / 3), OBJ (``v`` lines) and PLY / OFF (their header counts);
    None for other formats (trimesh counts them, the vertex limit applies after).
    A closed triangle mesh has about two triangles per vertex, hence the triangle limit.
    """
    import mmap

    tri_limit, v_limit = 2 * TOL.max_mesh_vertices, TOL.max_mesh_vertices
    size = file.stat().st_size
    if size == 0:
        return None
    with file.open("rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as m:
        head = m[:512]
        suffix = file.suffix.lower()
        if suffix == ".stl" and size >= 84:
            n = int.from_bytes(m[80:84], "little")
            if size == 84 + 50 * n:
                return n, "triangles", tri_limit
            if head.lstrip().lower().startswith(b"solid"):
                return _count(m, b"vertex") // 3, "triangles", tri_limit
            return None
        if suffix == ".obj":
            return _count(m, b"\nv ") + int(head.startswith(b"v ")), "vertices", v_limit
        if suffix == ".ply" and head.startswith(b"ply"):
            match = re.search(rb"element\s+vertex\s+(\d+)", head)
            return (int(match.group(1)), "vertices", v_limit) if match else None
        if suffix == ".off":
            fields = head.split()
            if len(fields) >= 2 and fields[0].upper() == b"OFF" and fields[1].isdigit():
                return int(fields[1]), "vertices", v_limit
    return None


def _count(m, token: bytes) -> int:
    """Occurrences of ``token`` in a memory-mapped file, without reading it into memory."""
    n, at = 0, m.find(token)
    while at >= 0:
        n += 1
        at = m.find(token, at + len(token))
    return n


def _hull_volume_ok(points: np.ndarray) -> bool:
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(points).volume > 0.0
    except (QhullError, ValueError):
        return False


class Shape:
    """Base class of safeplan shapes (frozen dataclasses); see the module docstring.

    Subclasses implement ``support``, ``hull_vertices``, ``radius_m``,
    ``distance_to_points``, ``grown``, ``fcl_geometry`` and ``to_spec``.
    """

    kind: ClassVar[str] = ""
    #: whether every rotation about the frame origin maps the shape onto itself
    rotation_invariant: ClassVar[bool] = False

    @property
    def radius_m(self) -> float:
        """Largest distance of any point of the shape from its frame origin (metres)."""
        raise NotImplementedError

    def support(self, u: ArrayLike) -> float | np.ndarray:
        """Exact support function ``max_{q in shape} u . q``.

        Args:
            u: (3,) or (k, 3) directions, shape frame (any length).

        Returns:
            a float for one direction, (k,) for many.
        """
        raise NotImplementedError

    def hull_vertices(self) -> np.ndarray:
        """(k, 3) vertices of a convex polyhedron containing the shape, shape frame."""
        raise NotImplementedError

    def distance_to_points(self, points: ArrayLike) -> np.ndarray:
        """(k,) Euclidean distance from each point (k, 3) to the shape's convex hull (0 inside)."""
        raise NotImplementedError

    def grown(self, pad_m: float) -> Shape:
        """A shape of the same kind containing this one grown by ``pad_m`` in every direction.

        Exact (the Minkowski sum with a ball) for spheres and capsules; boxes and
        cylinders grow their sides by ``pad_m`` (which contains the rounded sum).
        """
        raise NotImplementedError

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

    def to_spec(self) -> dict:
        """The ``{kind: {fields}}`` spec that :func:`shape_from_spec` reads back."""
        raise NotImplementedError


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
        pts = minkowski_ball(self.hull_vertices(), pad_m)
        return Mesh.from_points(pts, source=f"cone grown by {pad_m:g} m")

    def to_spec(self) -> dict:
        """``{"cone": {"radius": r, "length": l}}``."""
        return {"cone": {"radius": float(self.radius), "length": float(self.length)}}


def _point_triangle_distance(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> np.ndarray:
    """(k,) distance from points ``p`` to triangles ``(a, b, c)``, all (k, 3) (Ericson 5.1.5)."""

    def dot(u, v):
        return np.einsum("ij,ij->i", u, v)

    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = dot(ab, ap), dot(ac, ap)
    bp = p - b
    d3, d4 = dot(ab, bp), dot(ac, bp)
    cp = p - c
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        face = a + ab * (vb / denom)[:, None] + ac * (vc / denom)[:, None]
        on_ab = a + ab * (d1 / (d1 - d3))[:, None]
        on_ac = a + ac * (d2 / (d2 - d6))[:, None]
        w_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        on_bc = b + (c - b) * w_bc[:, None]
    conds = [
        (d1 <= 0) & (d2 <= 0),
        (d3 >= 0) & (d4 <= d3),
        (vc <= 0) & (d1 >= 0) & (d3 <= 0),
        (d6 >= 0) & (d5 <= d6),
        (vb <= 0) & (d2 >= 0) & (d6 <= 0),
        (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0),
    ]
    choices = [a, b, on_ab, c, on_ac, on_bc]
    q = face
    for cond, choice in zip(reversed(conds), reversed(choices), strict=True):
        q = np.where(cond[:, None], choice, q)
    return np.linalg.norm(p - q, axis=1)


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


def minkowski_ball(points: np.ndarray, pad_m: float) -> np.ndarray:
    """Vertices whose hull contains ``hull(points)`` grown by a ball of ``pad_m``."""
    if pad_m <= 0.0:
        return np.asarray(points, dtype=float)
    ball = pad_m * circumscribed_ball(GROW_POINTS)
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(points, dtype=float)
    try:
        pts = pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):
        pass  # flat or tiny input: keep every point
    return (pts[:, None, :] + ball[None, :, :]).reshape(-1, 3)


def _cover_triangles(pieces: list[np.ndarray], tris: np.ndarray) -> list[np.ndarray]:
    """Grow convex pieces so that every mesh triangle (k, 3, 3) lies inside one of them.

    Decomposition libraries return pieces that miss the surface by micrometres; each
    triangle not inside a piece joins the piece it sticks out of least.
    """
    from scipy.spatial import ConvexHull

    worst = np.empty((len(pieces), len(tris)))
    for i, p in enumerate(pieces):
        eq = ConvexHull(p).equations
        v = tris.reshape(-1, 3) @ eq[:, :3].T + eq[:, 3]
        worst[i] = np.max(v.reshape(len(tris), 3 * len(eq)), axis=1)
    owner = np.argmin(worst, axis=0)
    out = []
    for i, p in enumerate(pieces):
        extra = tris[(owner == i) & (worst[i] > 0.0)].reshape(-1, 3)
        out.append(_hull_points_of(np.vstack([p, extra])) if len(extra) else p)
    return out


# coacd's settings: its defaults, spelled out (they are part of the cached answer)
_COACD_SETTINGS = {"threshold": 0.05, "preprocess_mode": "auto", "max_ch_vertex": 256, "seed": 0}
# decompositions by content (vertices, faces, settings) within this process
_DECOMPOSITIONS: dict[str, tuple[np.ndarray, ...] | None] = {}


def _decompose(vertices: np.ndarray, faces: np.ndarray, what: str) -> tuple[np.ndarray, ...] | None:
    """The convex pieces (each (k, 3) vertices) coacd finds for a mesh, or None.

    coacd runs in a child process (:func:`_decompose_child`) with an address-space
    limit of ``TOL.decomposition_memory_bytes`` and is killed after
    ``TOL.decomposition_time_s``: it can loop, exhaust memory or crash on small
    non-convex meshes (measured: 10-60-triangle soups ran for minutes and 1.8 GB;
    some settings segfault). None when coacd is not installed, or with a
    :class:`~safeplan.errors.SafeplanWarning` when it did not finish; the caller
    then uses the hull. Results are cached by content within the process.
    """
    import hashlib
    import importlib.util

    # found without loading it: coacd's native code runs only in the child
    if importlib.util.find_spec("coacd") is None:
        return None
    V = np.ascontiguousarray(vertices, dtype=float)
    F = np.ascontiguousarray(faces, dtype=np.int64)
    digest = hashlib.sha256(V.tobytes() + b"|" + F.tobytes() + repr(_COACD_SETTINGS).encode())
    key = digest.hexdigest()
    if key not in _DECOMPOSITIONS:
        _DECOMPOSITIONS[key] = _decompose_in_child(V, F, what)
    return _DECOMPOSITIONS[key]


def _decompose_in_child(
    V: np.ndarray, F: np.ndarray, what: str, limit_s: float | None = None
) -> tuple[np.ndarray, ...] | None:
    """Pieces from coacd in a child process killed after ``limit_s`` (``TOL`` default)."""
    import io
    import subprocess
    import sys
    import warnings

    from safeplan.errors import SafeplanWarning

    payload = io.BytesIO()
    np.savez(payload, vertices=V, faces=F)
    code = "from safeplan.geometry.shapes import _decompose_child; _decompose_child()"
    limit_s = TOL.decomposition_time_s if limit_s is None else float(limit_s)
    budget = f"{limit_s:g} s and {TOL.decomposition_memory_bytes / 2**30:g} GiB"
    try:
        proc = subprocess.run(
            [sys.executable, "-c", code],
            input=payload.getvalue(),
            capture_output=True,
            timeout=limit_s,
            check=False,
        )
    except subprocess.TimeoutExpired:
        reason = f"it did not finish within {limit_s:g} s"
    except OSError as exc:
        reason = f"its process could not start ({exc})"
    else:
        pieces = _read_pieces(proc.stdout) if proc.returncode == 0 else None
        if pieces is not None:
            return pieces
        reason = _child_failure(proc, budget)
    warnings.warn(
        f"{what}: convex decomposition (coacd) failed: {reason}; using the mesh's convex "
        "hull instead, which contains the mesh (safe, but looser)",
        SafeplanWarning,
        stacklevel=2,
    )
    return None


def _read_pieces(data: bytes) -> tuple[np.ndarray, ...] | None:
    """The pieces a child wrote (an ``.npz`` of ``p0, p1, ...``), None if unreadable."""
    import io
    import zipfile

    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            pieces = [np.asarray(z[f"p{i}"], dtype=float) for i in range(int(z["count"]))]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None
    pieces = [p.reshape(-1, 3) for p in pieces]
    pieces = [
        p for p in pieces if p.shape[0] >= 4 and np.all(np.isfinite(p)) and _hull_volume_ok(p)
    ]
    return tuple(pieces) if pieces else None


def _child_failure(proc, budget: str) -> str:
    """One phrase saying why the decomposition child failed."""
    import signal

    if proc.returncode < 0:
        try:
            name = signal.Signals(-proc.returncode).name
        except ValueError:
            name = f"signal {-proc.returncode}"
        return f"its process ended with {name} (limits: {budget})"
    if proc.returncode == 0:
        return "it returned no usable piece"
    last = proc.stderr.decode(errors="replace").strip().splitlines()
    detail = f": {last[-1][:200]}" if last else ""
    return f"its process exited with status {proc.returncode} (limits: {budget}){detail}"


def _decompose_child() -> None:
    """Child-process entry: read an ``.npz`` mesh on stdin, write coacd's pieces to stdout.

    The address space is limited first, so an allocation past the budget fails in
    the child; coacd's own printing is sent to stderr, away from the result.
    """
    import io
    import os
    import resource
    import sys

    limit = int(TOL.decomposition_memory_bytes)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    with np.load(io.BytesIO(sys.stdin.buffer.read()), allow_pickle=False) as z:
        V, F = np.asarray(z["vertices"], float), np.asarray(z["faces"], np.int64)
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(V, F), **_COACD_SETTINGS)
    result = io.BytesIO()
    arrays: dict[str, Any] = {f"p{i}": np.asarray(v, dtype=float) for i, (v, _) in enumerate(parts)}
    np.savez(result, count=len(parts), **arrays)
    out.write(result.getvalue())
    out.flush()


# most point-facet pairs held in memory at once by the distance queries
_PAIR_CHUNK = 2_000_000


class _FacetIndex:
    """Spatial index of a convex hull's triangles for exact point distances.

    For a point ``p`` outside the hull, the distance ``d_v`` to the nearest hull
    vertex bounds the distance to the hull, so the nearest hull point lies on a
    triangle within ``d_v`` of ``p``, whose centroid is within ``d_v + rho`` of
    ``p`` (``rho``: the triangle's largest centroid-to-corner distance). Triangles
    are found with a KD-tree over centroids; the few triangles much larger than
    the typical one are tested against every point instead, so one huge facet does
    not widen every query. ``p`` is outside exactly when it violates the plane of
    some triangle found (inside, it violates none; outside, it violates one
    containing its nearest hull point), and its distance is the smallest
    point-triangle distance over the violated ones.
    """

    def __init__(self, vertices: np.ndarray, hull) -> None:
        from scipy.spatial import cKDTree

        self.eq = hull.equations
        self.tri = vertices[hull.simplices]
        centroid = self.tri.mean(axis=1)
        rho = np.max(np.linalg.norm(self.tri - centroid[:, None, :], axis=2), axis=1)
        cut = 4.0 * float(np.median(rho))
        small = rho <= cut
        self.small = np.nonzero(small)[0]
        self.large = np.nonzero(~small)[0]
        self.rho_small = float(np.max(rho[small])) if self.small.size else 0.0
        self.centroids = cKDTree(centroid[self.small]) if self.small.size else None
        self.corners = cKDTree(vertices[hull.vertices])

    def distances(self, P: np.ndarray) -> np.ndarray:
        """(k,) distances of points (k, 3) to the hull (0 inside)."""
        best = np.full(P.shape[0], np.inf)
        if P.shape[0] == 0:
            return np.zeros(0)
        if self.centroids is not None:
            reach = self.corners.query(P)[0] + self.rho_small
            # batches of points with at most _PAIR_CHUNK candidate triangles together
            counts = self.centroids.query_ball_point(P, reach, return_length=True)
            cum = np.cumsum(counts)
            start = 0
            while start < P.shape[0]:
                base = cum[start - 1] if start else 0
                stop = max(start + 1, int(np.searchsorted(cum, base + _PAIR_CHUNK, "right")))
                near = self.centroids.query_ball_point(P[start:stop], reach[start:stop])
                ip = np.repeat(np.arange(start, stop), counts[start:stop])
                flat = np.fromiter(itertools.chain.from_iterable(near), np.int64, ip.size)
                self._measure(P, ip, self.small[flat], best)
                start = stop
        if self.large.size:
            rows = max(1, _PAIR_CHUNK // self.large.size)
            for i in range(0, P.shape[0], rows):
                ip = np.repeat(np.arange(i, min(i + rows, P.shape[0])), self.large.size)
                it = np.tile(self.large, ip.size // self.large.size)
                self._measure(P, ip, it, best)
        return np.where(np.isfinite(best), best, 0.0)

    def _measure(self, P: np.ndarray, ip: np.ndarray, it: np.ndarray, best: np.ndarray) -> None:
        """Lower ``best[ip]`` to the distances to triangles ``it`` whose plane is violated."""
        viol = np.einsum("ij,ij->i", P[ip], self.eq[it, :3]) + self.eq[it, 3] > 0.0
        ip, it = ip[viol], it[viol]
        if ip.size:
            tri = self.tri[it]
            d = _point_triangle_distance(P[ip], tri[:, 0], tri[:, 1], tri[:, 2])
            np.minimum.at(best, ip, d)


def _reindex(hull) -> np.ndarray:
    """Hull triangles indexing the hull's vertex list (``points[hull.vertices]``)."""
    remap = np.full(hull.points.shape[0], -1, dtype=np.int64)
    remap[hull.vertices] = np.arange(len(hull.vertices))
    return remap[hull.simplices]


def _hull_points_of(points: np.ndarray) -> np.ndarray:
    from scipy.spatial import ConvexHull

    return points[ConvexHull(points).vertices]


@dataclass(frozen=True, eq=False)
class Mesh(Shape):
    """Triangle mesh in its file's frame (metres after ``scale``).

    Attributes:
        vertices: (nv, 3) vertex positions, already scaled.
        faces: (nf, 3) vertex indices of the triangles (may be empty for a point set).
        source: where the mesh came from (file path or a description), for messages.
        scale: (3,) scale factors applied to the file's coordinates.
    """

    vertices: np.ndarray
    faces: np.ndarray
    source: str = ""
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    kind: ClassVar[str] = "mesh"
    _path: str | None = field(default=None, repr=False)
    _convex: bool | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        V = np.array(self.vertices, dtype=float).reshape(-1, 3)
        F = np.array(self.faces, dtype=np.int64).reshape(-1, 3)
        V.setflags(write=False)
        F.setflags(write=False)
        object.__setattr__(self, "vertices", V)
        object.__setattr__(self, "faces", F)

    @classmethod
    def from_points(cls, points: ArrayLike, source: str = "") -> Mesh:
        """Convex mesh: the hull of ``points`` (k, 3)."""
        from scipy.spatial import ConvexHull

        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        hull = ConvexHull(pts)
        return cls(pts[hull.vertices], _reindex(hull), source=source, _convex=True)

    @classmethod
    def load(
        cls,
        path: str | Path,
        base_dir: Path | None = None,
        scale: ArrayLike | float = 1.0,
        where: str = "mesh",
    ) -> Mesh:
        """Load a mesh file (STL, OBJ, PLY, ... through trimesh).

        Args:
            path: file path, relative paths resolve against ``base_dir``.
            base_dir: folder relative paths start from (the current folder if None).
            scale: a scalar or (3,) scale factors.
            where: where the reference sits, for error messages.

        Raises:
            InvalidInputError: missing or unreadable file, non-finite or flat mesh.
        """
        file = Path(path)
        if not file.is_absolute() and base_dir is not None:
            file = Path(base_dir) / file
        if not is_file(file):
            raise InvalidInputError(f'mesh file "{path}" not found (looked at {file})', where=where)
        s = read_vector(scale, 3, at_field(where, "scale"), SCALE, scalar=True)
        size = file.stat().st_size
        if size > TOL.max_file_bytes:
            raise InvalidInputError(
                f'mesh file "{path}" has {size / 1e6:.1f} MB; files over '
                f"{TOL.max_file_bytes / 1e6:.0f} MB are refused",
                where=where,
            )
        declared = _declared_elements(file)
        if declared is not None:
            count, what, limit = declared
            if count > limit:
                raise InvalidInputError(
                    f'mesh file "{path}" declares {count} {what}; at most {limit} are '
                    f"accepted ({TOL.max_mesh_vertices} vertices, about twice as many "
                    "triangles; TOL.max_mesh_vertices)",
                    where=where,
                )
        try:
            import trimesh
        except ImportError as exc:  # pragma: no cover - trimesh is a core dependency
            raise MissingExtraError("loading meshes", "mesh") from exc
        try:
            mesh = trimesh.load(str(file), force="mesh", process=True)
        except Exception as exc:
            raise InvalidInputError(f'cannot read mesh file "{path}": {exc}', where=where) from exc
        V = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=float)
        F = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
        if V.shape[0] < 4:
            raise InvalidInputError(
                f'mesh file "{path}" has {V.shape[0]} vertices; a solid needs at least 4',
                where=where,
            )
        V = V * s
        validate_mesh_vertices(V, where, f'mesh file "{path}"')
        if not _hull_volume_ok(V):
            raise InvalidInputError(
                f'mesh file "{path}" is flat (its hull has no volume)', where=where
            )
        return cls(
            V,
            F,
            source=str(path),
            scale=cast("tuple[float, float, float]", tuple(float(v) for v in s)),
            _path=str(path),
        )

    @cached_property
    def _hull(self):
        from scipy.spatial import ConvexHull

        return ConvexHull(self.vertices)

    @property
    def radius_m(self) -> float:
        """Largest vertex distance from the frame origin."""
        return float(np.max(np.linalg.norm(self.vertices, axis=1)))

    def support(self, u: ArrayLike) -> float | np.ndarray:
        """Largest ``u . v`` over the hull vertices."""
        U, single = _as_directions(u)
        H = self.hull_vertices()
        out = np.empty(U.shape[0])
        step = max(1, 1_000_000 // H.shape[0])
        for i in range(0, U.shape[0], step):
            out[i : i + step] = np.max(U[i : i + step] @ H.T, axis=1)
        return _out(out, single)

    def hull_vertices(self) -> np.ndarray:
        """Vertices of the mesh's convex hull."""
        return self.vertices[self._hull.vertices]

    @cached_property
    def _hull_equations(self) -> np.ndarray:
        return self._hull.equations

    @cached_property
    def _facet_index(self) -> _FacetIndex:
        return _FacetIndex(self.vertices, self._hull)

    def distance_to_points(self, points: ArrayLike) -> np.ndarray:
        """Exact distance to the mesh's convex hull (0 inside).

        The nearest hull point of an outside point lies on a facet whose plane the
        point violates, within the distance to the nearest hull vertex: only the
        triangles that near are measured (memory and time grow with the points
        times the triangles nearby, not times all triangles; see :class:`_FacetIndex`).
        """
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        return self._facet_index.distances(P)

    def grown(self, pad_m: float) -> Mesh:
        """Convex mesh containing the hull grown by ``pad_m``."""
        return Mesh.from_points(minkowski_ball(self.hull_vertices(), pad_m), source=self.source)

    @cached_property
    def is_convex(self) -> bool:
        """Whether the mesh is its own hull (a watertight convex triangle mesh)."""
        if self._convex is not None:
            return self._convex
        if self.faces.shape[0] == 0:
            return True
        hull_volume = float(self._hull.volume)
        try:
            import trimesh

            tm = trimesh.Trimesh(self.vertices, self.faces, process=False)
            vol = abs(float(tm.volume)) if tm.is_watertight else 0.0
        except Exception:
            return False
        return vol > 0.0 and abs(vol - hull_volume) <= TOL.contains * hull_volume

    @cached_property
    def _pieces(self) -> tuple[np.ndarray, ...]:
        if self.is_convex:
            return (self.hull_vertices(),)
        pieces = _decompose(self.vertices, self.faces, self.source or "mesh")
        if not pieces:
            return (self.hull_vertices(),)
        return tuple(_cover_triangles(list(pieces), self.vertices[self.faces]))

    def convex_pieces(self) -> tuple[np.ndarray, ...]:
        """Convex pieces covering the mesh: coacd's, else the mesh's convex hull.

        coacd (``pip install 'safeplan[decomp]'``) runs in a child process bounded
        by ``TOL.decomposition_time_s`` and ``TOL.decomposition_memory_bytes``: on
        small non-convex meshes it has run for minutes, taken gigabytes and crashed.
        Without coacd, or when it fails or runs out of its budget (a
        :class:`~safeplan.errors.SafeplanWarning` says so), the one piece is the
        hull, which contains the mesh: conservative for an obstacle and for the
        held object alike, only looser.
        """
        return self._pieces

    def to_spec(self) -> dict:
        """``{"mesh": {"path": ..., "scale": [...]}}`` (only for meshes loaded from files)."""
        if self._path is None:
            raise InvalidInputError(f"mesh {self.source!r} was not loaded from a file: no spec")
        return {"mesh": {"path": self._path, "scale": list(self.scale)}}


SHAPE_KINDS: dict[str, tuple[str, ...]] = {
    "box": ("size",),
    "sphere": ("radius",),
    "cylinder": ("radius", "length"),
    "cone": ("radius", "length"),
    "capsule": ("radius", "length"),
    "mesh": ("path", "scale"),
}
_REQUIRED = {"mesh": ("path",)}


def shape_from_spec(spec: Any, where: str, base_dir: Path | None = None) -> Shape:
    """Parse a shape spec such as ``{"box": {"size": [0.12, 0.08, 0.05]}}``.

    The spec has exactly one key naming the kind: ``box`` (``size``: 3 full side
    lengths), ``sphere`` (``radius``), ``cylinder`` / ``cone`` / ``capsule``
    (``radius``, ``length``), ``mesh`` (``path`` relative to ``base_dir``, optional
    ``scale``: a number or 3 numbers). Lengths are metres.

    Args:
        spec: the parsed JSON/YAML value.
        where: where the spec sits (e.g. ``'obstacle "shelf"'``), for messages.
        base_dir: folder that mesh paths are relative to.

    Returns:
        the shape.

    Raises:
        InvalidInputError: not a one-key mapping, unknown kind or field, missing
            field, non-positive or non-finite size, unreadable mesh.
    """
    kinds = ", ".join(SHAPE_KINDS)
    if not isinstance(spec, Mapping) or len(spec) != 1:
        raise InvalidInputError(
            f"a shape is a mapping with exactly one key naming its kind ({kinds}), "
            f"got {describe(spec)}",
            where=where,
        )
    ((kind, fields),) = spec.items()
    if kind not in SHAPE_KINDS:
        raise InvalidInputError(f'unknown shape kind "{kind}" (accepted: {kinds})', where=where)
    where_k = f"{where}, {kind}"
    if not isinstance(fields, Mapping):
        raise InvalidInputError(
            f"the fields of a {kind} must be a mapping, got {describe(fields)}", where=where_k
        )
    allowed = SHAPE_KINDS[kind]
    check_keys(fields, allowed, where_k)
    required = _REQUIRED.get(kind, allowed)
    missing = [k for k in required if k not in fields]
    if missing:
        raise InvalidInputError(f'missing field "{missing[0]}"', where=where_k)
    if kind == "box":
        return Box(tuple(read_vector(fields["size"], 3, at_field(where_k, "size"), SIZE)))
    if kind == "sphere":
        return Sphere(read_number(fields["radius"], at_field(where_k, "radius"), SIZE))
    if kind in ("cylinder", "cone", "capsule"):
        cls = {"cylinder": Cylinder, "cone": Cone, "capsule": Capsule}[kind]
        return cls(
            read_number(fields["radius"], at_field(where_k, "radius"), SIZE),
            read_number(fields["length"], at_field(where_k, "length"), SIZE),
        )
    path = fields["path"]
    if not isinstance(path, str) or not path:
        raise InvalidInputError(
            f"expected a file path, got {describe(path)}", where=at_field(where_k, "path")
        )
    scale = read_vector(fields.get("scale", 1.0), 3, at_field(where_k, "scale"), SCALE, scalar=True)
    return Mesh.load(path, base_dir=base_dir, scale=scale, where=where_k)
