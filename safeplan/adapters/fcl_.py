"""Thin adapter around python-fcl: geometry construction, transforms, distances.

Convex hulls go to ``fcl.Convex`` (not ``BVHModel``): FCL's distances and witness
points are only right for primitives and convex shapes (see DEPS notes).

Curved shapes never reach FCL's signed distance. FCL finds penetration depths
by an expanding-polytope search that refines the curved surface to an absolute
tolerance, so its run time grows steeply with the radius (measured with
python-fcl 0.7: a 0.1 m box inside a sphere of radius 40 m took 0.04 s, 100 m
1-5 s, 1000 m did not return; a point on the axis of a cylinder of radius 10 m
took 15 s and of radius 100 m did not return; capsules like spheres). Objects
made by :func:`collision_object` for curved shapes carry a *proxy* that
:func:`distance` and :func:`signed_distance` measure instead:

- a sphere is a point grown by its radius and a capsule a segment grown by its
  radius; for convex ``A``, ``K`` and a ball ``B_r``, exactly,
  ``sd(A + B_r, K) = sd(A, K) - r`` (outside, the distance shrinks by ``r``;
  inside, the depth grows by ``r``, since the support function grows by ``r`` in
  every direction). The proxy is the point or the segment and the radius is
  subtracted: exact, and as fast as a polytope query.
- a cylinder or a cone is replaced by its circumscribed polytope: the shape's own
  ``hull_vertices()`` (:mod:`safeplan.geometry.circumscribe`, the one polygonisation
  rule, which the planner's pieces use too: a prism or a pyramid over a 32-gon whose
  edges touch the circle). The polytope contains the shape and lies within
  ``r (1 / cos(pi / 32) - 1)`` (0.48 % of the radius ``r``) of it, so the signed
  distance returned is at most that much *smaller* than the true one, never larger
  (FCL's own answer for curved shapes was up to ~1.5 % too large).

Geometry shapes (:mod:`safeplan.geometry`) become FCL objects here and nowhere else:
:func:`shape_geometry` (the exact primitive), :func:`shape_object` (a collision object
with its distance proxy) and :func:`polytope_pieces` (the planner's convex pieces).
Shapes are read by their ``kind`` and fields; only a bare FCL cylinder or cone
handed to :func:`collision_object` makes the geometry shape of its sizes for its
polytope (a lazy import of :mod:`safeplan.geometry.primitives`).

Collision tests (:func:`collide`) keep the real shapes: FCL's boolean test
returns at once for any size.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import fcl
import numpy as np
from scipy.spatial import ConvexHull

__all__ = [
    "DistanceResult",
    "box",
    "capsule",
    "collide",
    "collision_object",
    "cone",
    "convex",
    "cylinder",
    "describe",
    "distance",
    "is_geometry",
    "point_distances",
    "polytope_pieces",
    "set_pose",
    "set_transform",
    "shape_geometry",
    "shape_object",
    "signed_distance",
    "sphere",
]


# A request is a read-only input to FCL: one instance serves every query.
_COLLISION_REQUEST = fcl.CollisionRequest()
_DISTANCE_REQUEST = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=True)
# python-fcl copies the witness points and geometry wrappers into the result object
# only when the new distance beats ``result.min_distance``: at -inf it never does, so
# one shared, never-mutated result skips that work (a third of the call's cost).
_NO_WITNESS_RESULT = fcl.DistanceResult(-np.inf)
_UNSIGNED_REQUEST = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=False)
_WITNESS_REQUEST = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)


def box(size) -> fcl.CollisionGeometry:
    """FCL box with full side lengths ``size`` (3,), centred on its frame."""
    sx, sy, sz = (float(v) for v in size)
    return fcl.Box(sx, sy, sz)


def sphere(radius: float) -> fcl.CollisionGeometry:
    """FCL sphere of ``radius`` metres, centred on its frame."""
    return fcl.Sphere(float(radius))


def cylinder(radius: float, length: float) -> fcl.CollisionGeometry:
    """FCL cylinder along its frame's z axis, centred, total ``length``."""
    return fcl.Cylinder(float(radius), float(length))


def capsule(radius: float, length: float) -> fcl.CollisionGeometry:
    """FCL capsule along z, centred; ``length`` is the cylinder part (between caps)."""
    return fcl.Capsule(float(radius), float(length))


def convex(points) -> fcl.CollisionGeometry:
    """FCL ``Convex`` of the convex hull of ``points`` (k, 3), in the geometry frame."""
    return _convex_with_vertices(points)[0]


def _convex_with_vertices(points) -> tuple[fcl.CollisionGeometry, np.ndarray]:
    """FCL ``Convex`` of the hull of ``points`` (k, 3) and the hull's (m, 3) vertices."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    hull = ConvexHull(pts)
    verts = pts[hull.vertices]
    remap = np.full(len(pts), -1, dtype=np.int64)
    remap[hull.vertices] = np.arange(len(hull.vertices))
    tri = remap[hull.simplices]
    # orient each triangle outward (qhull's simplices are unordered)
    a, b, c = verts[tri[:, 0]], verts[tri[:, 1]], verts[tri[:, 2]]
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), hull.equations[:, :3]) < 0.0
    tri[inward, 1], tri[inward, 2] = tri[inward, 2], tri[inward, 1].copy()
    faces = np.hstack([np.full((len(tri), 1), 3, dtype=np.int64), tri]).reshape(-1)
    return fcl.Convex(verts, len(tri), faces), verts


class _ProxiedObject(fcl.CollisionObject):
    """A curved-shape object that also carries the proxy its distances are measured on.

    Attributes (set by :func:`collision_object`):
        proxy: ``fcl.CollisionObject`` measured instead (a point, a segment or a
            circumscribed polytope); its pose is copied from this object before
            every distance query.
        radius_m: the radius subtracted from the proxy's signed distance.
    """


def _proxy_of(
    geometry: fcl.CollisionGeometry, polytope: np.ndarray | None
) -> tuple[fcl.CollisionGeometry, float] | None:
    """``(proxy geometry, radius)`` of a curved shape (see the module docstring), else None.

    ``polytope``: (k, 3) vertices of the circumscribed polytope of a cylinder or a cone.
    """
    if isinstance(geometry, fcl.Sphere) and geometry.radius > 0.0:
        return fcl.Sphere(0.0), float(geometry.radius)
    if isinstance(geometry, fcl.Capsule) and geometry.radius > 0.0:
        return fcl.Capsule(0.0, float(geometry.lz)), float(geometry.radius)
    if isinstance(geometry, fcl.Cylinder | fcl.Cone):
        if polytope is None:
            # a bare FCL primitive: the geometry shape of the same sizes has the polytope
            from safeplan.geometry.primitives import Cone, Cylinder

            cls = Cone if isinstance(geometry, fcl.Cone) else Cylinder
            polytope = cls(float(geometry.radius), float(geometry.lz)).hull_vertices()
        return convex(polytope), 0.0
    return None


def collision_object(
    geometry: fcl.CollisionGeometry, T=None, polytope: np.ndarray | None = None
) -> fcl.CollisionObject:
    """Wrap ``geometry`` in an ``fcl.CollisionObject`` at 4x4 pose ``T`` (identity default).

    Spheres, capsules, cylinders and cones get an object that also carries a
    proxy, so that :func:`distance` and :func:`signed_distance` never hand a
    curved shape to FCL's signed distance (see the module docstring). A cylinder's
    or a cone's proxy is ``polytope`` ((k, 3) vertices of a polytope containing it;
    :func:`shape_object` passes the shape's ``hull_vertices()``), by default the
    ``hull_vertices()`` of the geometry shape of the same sizes.

    Raises:
        InvalidInputError: a cylinder or a cone whose sizes no geometry shape accepts
            (``TOL.min_size_m`` to ``TOL.max_size_m``).
    """
    proxy = _proxy_of(geometry, polytope)
    if proxy is None:
        obj = fcl.CollisionObject(geometry, fcl.Transform())
    else:
        obj = _ProxiedObject(geometry, fcl.Transform())
        obj.proxy = fcl.CollisionObject(proxy[0], fcl.Transform())
        obj.radius_m = proxy[1]
    if T is not None:
        set_transform(obj, T)
    return obj


def shape_geometry(shape: Any) -> fcl.CollisionGeometry:
    """The FCL geometry of a convex geometry shape (:mod:`safeplan.geometry`).

    Boxes, spheres, cylinders, cones and capsules become FCL's primitives of the same
    sizes; a mesh becomes the ``Convex`` of its hull (FCL distances are wrong for
    ``BVHModel``).
    """
    kind = shape.kind
    if kind == "box":
        return box(shape.size)
    if kind == "sphere":
        return sphere(shape.radius)
    if kind == "cylinder":
        return cylinder(shape.radius, shape.length)
    if kind == "cone":
        return cone(shape.radius, shape.length)
    if kind == "capsule":
        return capsule(shape.radius, shape.length)
    return convex(shape.hull_vertices())


def shape_object(shape: Any, T=None) -> fcl.CollisionObject:
    """Collision object of a convex geometry shape at 4x4 pose ``T``.

    The real shape for :func:`collide`; distances through the proxies of the module
    docstring, a cylinder's and a cone's being the shape's own circumscribed polytope.
    """
    curved = shape.kind in ("cylinder", "cone")
    return collision_object(shape_geometry(shape), T, shape.hull_vertices() if curved else None)


def polytope_pieces(shape: Any) -> tuple[tuple[fcl.CollisionGeometry, np.ndarray], ...]:
    """The planner's convex pieces of a geometry shape: ``(FCL geometry, (k, 3) vertices)``.

    A box is FCL's box with its 8 corners. Every other shape is one ``fcl.Convex`` per
    convex piece (``shape.convex_pieces()``): for curved primitives their circumscribed
    polytope (the rule of :mod:`safeplan.geometry.circumscribe`, the one
    :func:`shape_object` measures cylinders and cones on), for meshes their hull or
    their convex decomposition. The vertices are those of each piece's hull.
    """
    if shape.kind == "box":
        return ((box(shape.size), np.asarray(shape.hull_vertices(), dtype=float)),)
    out = []
    for points in shape.convex_pieces():
        geometry, vertices = _convex_with_vertices(points)
        out.append((geometry, vertices))
    return tuple(out)


def _measured(obj: fcl.CollisionObject) -> tuple[fcl.CollisionObject, float]:
    """The object to measure and the radius to subtract (``obj`` itself and 0 if no proxy)."""
    if isinstance(obj, _ProxiedObject):
        obj.proxy.setTransform(obj.getTransform())
        return obj.proxy, obj.radius_m
    return obj, 0.0


def _proxied_distance(a: fcl.CollisionObject, b: fcl.CollisionObject) -> DistanceResult:
    """Signed distance and witnesses through the proxies: ``sd(proxy_a, proxy_b) - r_a - r_b``.

    The witness points move from the proxies along the unit direction ``n`` from
    ``a`` to ``b`` (``a``'s by ``+r_a n``, ``b``'s by ``-r_b n``); when the proxies
    just touch there is no direction and both witnesses are the contact point.
    """
    proxy_a, r_a = _measured(a)
    proxy_b, r_b = _measured(b)
    res = fcl.DistanceResult()
    d = float(fcl.distance(proxy_a, proxy_b, _WITNESS_REQUEST, res))
    p_a = np.array(res.nearest_points[0], float)
    p_b = np.array(res.nearest_points[1], float)
    # apart, b's witness lies ahead of a's along n; penetrating, FCL's witnesses are
    # the deepest points, a's inside b: then a's lies ahead along n
    diff = p_b - p_a if d > 0.0 else p_a - p_b
    length = float(np.linalg.norm(diff))
    if length > 0.0:
        n = diff / length
        p_a = p_a + r_a * n
        p_b = p_b - r_b * n
    return DistanceResult(d - r_a - r_b, p_a, p_b)


def set_transform(obj: fcl.CollisionObject, T) -> None:
    """Place ``obj`` at the 4x4 homogeneous transform ``T`` (world from geometry)."""
    T = np.asarray(T, dtype=float)
    obj.setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))


@dataclass(frozen=True)
class DistanceResult:
    """Signed distance between two FCL objects.

    Attributes:
        distance_m: signed distance (negative when penetrating).
        point_a: (3,) witness point on the first object, world frame.
        point_b: (3,) witness point on the second object, world frame.
    """

    distance_m: float
    point_a: np.ndarray
    point_b: np.ndarray


def distance(a: fcl.CollisionObject, b: fcl.CollisionObject) -> DistanceResult:
    """Signed distance and world-frame witness points between ``a`` and ``b``.

    Curved shapes (made by :func:`collision_object`) are measured through their
    proxies (see the module docstring): exact for spheres and capsules, at most
    0.48 % of the radius too small for cylinders and cones.
    """
    if isinstance(a, _ProxiedObject) or isinstance(b, _ProxiedObject):
        return _proxied_distance(a, b)
    res = fcl.DistanceResult()
    d = fcl.distance(a, b, _WITNESS_REQUEST, res)
    return DistanceResult(
        float(d), np.array(res.nearest_points[0], float), np.array(res.nearest_points[1], float)
    )


def cone(radius: float, length: float) -> fcl.CollisionGeometry:
    """FCL cone along z, centred: base of ``radius`` at ``-length/2``, apex at ``+length/2``."""
    return fcl.Cone(float(radius), float(length))


def collide(a: fcl.CollisionObject, b: fcl.CollisionObject) -> bool:
    """Whether ``a`` and ``b`` intersect (touching counts as intersecting)."""
    return fcl.collide(a, b, _COLLISION_REQUEST, fcl.CollisionResult()) > 0


def point_distances(geometry: fcl.CollisionGeometry, points) -> np.ndarray:
    """(k,) distance from each point (k, 3) to ``geometry`` at the identity pose (0 inside).

    A point is an FCL sphere of radius zero, measured against the real shape (no
    proxy) with FCL's unsigned distance: GJK only, which returns at once for any
    size; a point inside gives 0.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    target = fcl.CollisionObject(geometry, fcl.Transform())
    probe = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform())
    out = np.empty(pts.shape[0])
    for i, p in enumerate(pts):
        probe.setTranslation(p)
        out[i] = fcl.distance(target, probe, _UNSIGNED_REQUEST, fcl.DistanceResult())
    return np.maximum(out, 0.0)


def is_geometry(value) -> bool:
    """True when ``value`` is an FCL collision geometry (``fcl.Box``, ``fcl.Convex``, ...)."""
    return isinstance(value, fcl.CollisionGeometry)


def describe(geometry: fcl.CollisionGeometry) -> tuple[str, tuple[float, ...]]:
    """Plain description of an FCL geometry, for code that must not touch FCL types.

    Returns:
        ``(kind, params)``: ``("box", (sx, sy, sz))`` full side lengths,
        ``("sphere", (r,))``, ``("cylinder", (r, length))``, ``("capsule", (r, length))``
        (length between the caps), ``("cone", (r, length))``, ``("ellipsoid", (a, b, c))``
        semi-axes; ``("opaque", ())`` for anything whose shape FCL's Python API does
        not expose (``Convex``, ``BVHModel``, planes, octrees).
    """
    if isinstance(geometry, fcl.Box):
        return "box", tuple(float(v) for v in geometry.side)
    if isinstance(geometry, fcl.Sphere):
        return "sphere", (float(geometry.radius),)
    if isinstance(geometry, fcl.Cylinder):
        return "cylinder", (float(geometry.radius), float(geometry.lz))
    if isinstance(geometry, fcl.Capsule):
        return "capsule", (float(geometry.radius), float(geometry.lz))
    if isinstance(geometry, fcl.Cone):
        return "cone", (float(geometry.radius), float(geometry.lz))
    if isinstance(geometry, fcl.Ellipsoid):
        return "ellipsoid", tuple(float(v) for v in geometry.radii)
    return "opaque", ()


def set_pose(obj: fcl.CollisionObject, R: np.ndarray, t: np.ndarray) -> None:
    """Place ``obj`` at rotation ``R`` (3, 3) and translation ``t`` (3,), world frame.

    Twice as fast as :func:`set_transform` (no ``fcl.Transform`` is built): the
    planning stage's hot path.
    """
    obj.setRotation(R)
    obj.setTranslation(t)


def signed_distance(a: fcl.CollisionObject, b: fcl.CollisionObject) -> float:
    """Signed distance between ``a`` and ``b`` (negative when they penetrate), no witnesses.

    Meant to be exact for polytopes (boxes, ``Convex``) and, for objects made by
    :func:`collision_object`, for spheres and capsules (measured through a point or
    a segment); cylinders and cones are measured on circumscribed polytopes, at most
    0.48 % of the radius too small (see the module docstring). But python-fcl 0.7's
    GJK is sometimes wrong, in both directions: measured 0.58 mm and 3 cm too large
    between hulls of arm links, 1.5 mm between a 628-vertex hull and a link, 0.178 m
    instead of 0.097 m (or a penetration of 0.073 m) between two axis-aligned boxes.
    Code that must not overestimate takes the answer as a hint only: the planner uses
    its own GJK bounds (``planning.kernel``) or caps FCL's answer by the vertex gap along
    FCL's witness direction; the clearance check caps it by the widest support gap.
    """
    if type(a) is _ProxiedObject or type(b) is _ProxiedObject:
        return _proxied_distance(a, b).distance_m
    return fcl.distance(a, b, _DISTANCE_REQUEST, _NO_WITNESS_RESULT)
