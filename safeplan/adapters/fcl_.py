"""Thin adapter around python-fcl: geometry construction, transforms, distances.

Convex hulls go to ``fcl.Convex`` (not ``BVHModel``): FCL's distances and witness
points are only right for primitives and convex shapes (see DEPS notes).
"""

from __future__ import annotations

from dataclasses import dataclass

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
    "set_pose",
    "set_transform",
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
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    hull = ConvexHull(pts)
    verts = pts[hull.vertices]
    remap = {int(v): i for i, v in enumerate(hull.vertices)}
    faces = []
    for simplex, eq in zip(hull.simplices, hull.equations, strict=True):
        i, j, k = (remap[int(v)] for v in simplex)
        # orient each triangle outward (qhull's simplices are unordered)
        nrm = np.cross(verts[j] - verts[i], verts[k] - verts[i])
        if float(nrm @ eq[:3]) < 0.0:
            j, k = k, j
        faces.extend((3, i, j, k))
    return fcl.Convex(verts, len(hull.simplices), np.asarray(faces, dtype=np.int64))


def collision_object(geometry: fcl.CollisionGeometry, T=None) -> fcl.CollisionObject:
    """Wrap ``geometry`` in an ``fcl.CollisionObject`` at 4x4 pose ``T`` (identity default)."""
    obj = fcl.CollisionObject(geometry, fcl.Transform())
    if T is not None:
        set_transform(obj, T)
    return obj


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
    """Signed distance and world-frame witness points between ``a`` and ``b``."""
    req = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    res = fcl.DistanceResult()
    d = fcl.distance(a, b, req, res)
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

    A point is an FCL sphere of radius zero; penetration depths are clipped to 0.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    target = collision_object(geometry)
    probe = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform())
    req = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=True)
    out = np.empty(pts.shape[0])
    for i, p in enumerate(pts):
        probe.setTranslation(p)
        out[i] = fcl.distance(target, probe, req, fcl.DistanceResult())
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

    Exact to rounding for polytopes (boxes, ``Convex``); FCL's GJK overestimates the
    distance to curved shapes (spheres, cylinders) by up to ~1.5 % (measured), so
    callers that need a bound should use polytopes.
    """
    return fcl.distance(a, b, _DISTANCE_REQUEST, _NO_WITNESS_RESULT)
