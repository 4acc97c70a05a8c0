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
    "distance",
    "point_distances",
    "set_transform",
    "sphere",
]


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
    return fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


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
