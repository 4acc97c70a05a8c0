"""Seeded synthetic sensing of a box: true pose -> perturbed feature data.

Used by the tests, the benchmarks, the error study and the shipped demo
scenario. Every datum is perturbed inside its bounds and checked exactly
against the true pose, so the true pose is consistent with the data by
construction.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from safeplan.pose.charts import Pose
from safeplan.pose.features import Feature
from safeplan.pose.rotations import exp_so3, tilt_axes

__all__ = ["FEATURE_KINDS", "box_features", "random_pose"]

#: kind names accepted by :func:`box_features`
FEATURE_KINDS = ("face", "face_point", "edge", "edge_point", "vertex")


def random_pose(rng: np.random.Generator, position_scale: float = 0.5) -> Pose:
    """A random pose: uniform rotation, position in a cube of half-side ``position_scale``."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    return Pose(R, rng.uniform(-position_scale, position_scale, 3))


def _box_elements(size: np.ndarray):
    h = np.asarray(size, float) / 2.0
    faces = []
    for ax in range(3):
        for sgn in (1.0, -1.0):
            m = np.zeros(3)
            m[ax] = sgn
            faces.append((m, h[ax], ax))
    edges = []
    for ax in range(3):
        o = [i for i in range(3) if i != ax]
        for s1 in (1.0, -1.0):
            for s2 in (1.0, -1.0):
                u = np.zeros(3)
                u[o[0]] = s1 * h[o[0]]
                u[o[1]] = s2 * h[o[1]]
                m = np.zeros(3)
                m[ax] = 1.0
                edges.append((u, m, h[ax]))
    verts = [np.array([sx, sy, sz]) * h for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)]
    return faces, edges, verts


def _perturb_dir(rng, n, eps_tilt):
    e1, e2 = tilt_axes(n[None])
    a = rng.uniform(-1, 1, 2) * eps_tilt
    return exp_so3(-(a[0] * e1[0] + a[1] * e2[0])) @ n


def box_features(
    rng: np.random.Generator,
    size: Sequence[float],
    pose: Pose,
    kinds: Sequence[str],
    position_error_m: float = 1e-3,
    tilt_error_rad: float = np.radians(0.5),
    fill: float = 0.95,
) -> list[dict]:
    """Sensed-feature dicts (scenario format) of a box at the true ``pose``.

    Args:
        rng: seeded generator.
        size: (3,) box side lengths, metres; the box is centred on its frame.
        pose: true pose of the box (object -> reference frame).
        kinds: one entry per feature: a name of :data:`FEATURE_KINDS`. Distinct
            faces / edges / vertices are used in turn.
        position_error_m: bound on every offset / position error.
        tilt_error_rad: bound on every tilt.
        fill: errors are drawn uniformly in ``+-fill * bound``.

    Returns:
        Feature dicts whose data are consistent with ``pose`` within their bounds.
    """
    faces, edges, verts = _box_elements(np.asarray(size, float))
    # faces and edges along distinct axes first, so that a few features fix the pose
    axes = rng.permutation(3)
    signs = rng.integers(0, 2, 3)
    f_first = [2 * a + s for a, s in zip(axes, signs, strict=True)]
    f_order = f_first + [2 * a + 1 - s for a, s in zip(axes, signs, strict=True)]
    e_order = [4 * a + int(rng.integers(0, 4)) for a in axes]
    e_order += [int(i) for i in rng.permutation(12) if int(i) not in e_order]
    order = {"f": f_order, "e": e_order, "v": rng.permutation(8)}
    used = {"f": 0, "e": 0, "v": 0}
    R, t = pose.rotation, pose.position
    ep, et = position_error_m, tilt_error_rad
    out = []
    for kind in kinds:
        for _ in range(50):
            if kind in ("face", "face_point"):
                m, d, ax = faces[order["f"][used["f"] % 6]]
                q = rng.uniform(-0.4, 0.4, 3) * np.asarray(size, float)
                q[ax] = d * m[ax]
                n_true = R @ m
                p = R @ q + t + rng.uniform(-fill, fill) * ep * n_true
                spec = {
                    "kind": "face",
                    "model": {"normal": m.tolist(), "offset": float(d)},
                    "point": p.tolist(),
                }
                if kind == "face":
                    spec["normal"] = _perturb_dir(rng, n_true, fill * et).tolist()
                    spec["bounds"] = {"offset": ep, "tilt": [et, et]}
                else:
                    spec["bounds"] = {"offset": ep}
            elif kind in ("edge", "edge_point"):
                u, m, half = edges[order["e"][used["e"] % 12]]
                q = u + rng.uniform(-0.8, 0.8) * half * m
                n_true = R @ m
                e1, e2 = tilt_axes(n_true[None])
                off = rng.uniform(-fill, fill, 2) * ep
                p = R @ q + t + off[0] * e1[0] + off[1] * e2[0]
                spec = {
                    "kind": "edge",
                    "model": {"point": u.tolist(), "direction": m.tolist()},
                    "point": p.tolist(),
                }
                if kind == "edge":
                    spec["direction"] = _perturb_dir(rng, n_true, fill * et).tolist()
                    spec["bounds"] = {"position": [ep, ep], "tilt": [et, et]}
                else:
                    spec["bounds"] = {"position": [ep, ep]}
            elif kind == "vertex":
                u = verts[order["v"][used["v"] % 8]]
                p = R @ u + t + rng.uniform(-fill, fill, 3) * ep
                spec = {
                    "kind": "vertex",
                    "model": {"point": u.tolist()},
                    "point": p.tolist(),
                    "bounds": {"position": [ep, ep, ep]},
                }
            else:
                raise ValueError(f"unknown feature kind {kind!r}; accepted: {FEATURE_KINDS}")
            f = Feature.from_dict(spec)
            data = {"p": f.point[None]}
            if f.direction is not None:
                data["n"] = f.direction[None]
            for key in ("m", "u", "d"):
                if key in f.model:
                    data[key] = np.asarray(f.model[key])[None]
            r = f.model_kind.residual(data, R, t)[0] / f.eps
            if np.all(np.abs(r) <= 1.0):
                break
        used[
            {"face": "f", "face_point": "f", "edge": "e", "edge_point": "e", "vertex": "v"}[kind]
        ] += 1
        out.append(spec)
    return out
