"""Monte Carlo re-check of a planned path: the object moved exactly, densely.

The certified validator works on inflated geometry. This module checks the
claim it supports from the other side, with no inflation and no linearisation:
for object poses the data allow (polytope vertices, interior samples, or poses
from the exact consistent set), the held object is placed at
``T_world_link(q) @ T_link_object(x)`` at many configurations along every edge
and tested against the scene with FCL.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["RecheckResult", "dense_configurations", "recheck_path"]


@dataclass(frozen=True)
class RecheckResult:
    """Outcome of :func:`recheck_path`.

    Attributes:
        collides: some sampled object pose collides somewhere along the path.
        colliding_poses: number of object poses that collide somewhere.
        poses: number of object poses checked.
        configurations: number of configurations checked per pose.
        min_distance_m: smallest object-obstacle distance seen (negative: penetration).
        first_collision: ``(pose index, configuration index, obstacle name)`` or None.
    """

    collides: bool
    colliding_poses: int
    poses: int
    configurations: int
    min_distance_m: float
    first_collision: tuple[int, int, str] | None


def dense_configurations(path: np.ndarray, step_rad: float = 0.005) -> np.ndarray:
    """Configurations along a joint path, no joint moving more than ``step_rad`` between two."""
    P = np.asarray(path, dtype=float)
    pts = [P[0]]
    for a, b in itertools.pairwise(P):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step_rad)))
        pts.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
    return np.array(pts)


def recheck_path(
    robot,
    link: str,
    shape,
    scene,
    path: np.ndarray,
    T_link_object_poses: Sequence[np.ndarray],
    step_rad: float = 0.005,
) -> RecheckResult:
    """Check the exact object at every given pose along a dense interpolation of ``path``.

    Args:
        robot: the :class:`~safeplan.planning.robot_model.RobotModel`.
        link: the holding frame.
        shape: the object's shape (object frame); non-convex meshes by convex pieces.
        scene: the scene (a collision-stage ``Scene``: its ``obstacles``' convex parts).
        path: (m, dof) joint path.
        T_link_object_poses: (4, 4) object poses in the link frame to test.
        step_rad: largest joint change between checked configurations.
    """
    from safeplan.adapters import fcl_
    from safeplan.geometry.shapes import Mesh

    Q = dense_configurations(path, step_rad)
    T_wl = np.array([robot.frame_pose(q, link) for q in Q])
    if shape.is_convex:
        obj = [fcl_.shape_object(shape)]
    else:
        obj = [fcl_.shape_object(Mesh.from_points(p)) for p in shape.convex_pieces()]
    obstacles = []
    for ob in scene.obstacles:
        for s, T in ob.convex_parts():
            obstacles.append((ob.name, fcl_.shape_object(s, T)))
    colliding = 0
    first = None
    dmin = np.inf
    for pi, T_lo in enumerate(T_link_object_poses):
        hit = False
        for ci, T in enumerate(T_wl):
            T_wo = T @ T_lo
            for o in obj:
                fcl_.set_transform(o, T_wo)
                for name, ob in obstacles:
                    d = fcl_.signed_distance(o, ob)
                    dmin = min(dmin, d)
                    # a Boolean collide as well: the re-check is the independent witness,
                    # so it does not rest on FCL's signed distance alone
                    if d <= 0.0 or fcl_.collide(o, ob):
                        hit = True
                        if first is None:
                            first = (pi, ci, name)
        colliding += hit
    return RecheckResult(
        colliding > 0, colliding, len(T_link_object_poses), len(Q), float(dmin), first
    )
