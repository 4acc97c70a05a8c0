"""Seeded synthetic sensing of a box: true pose -> perturbed feature data.

Used by the tests, the benchmarks, the error study and the shipped demo
scenario. Every datum is perturbed inside its bounds and checked exactly
against the true pose, so the true pose is consistent with the data by
construction. Bounds are one number per group (docs/formats.md): tilts are drawn
uniformly in the cone, edge offsets in the disk, vertex errors in the ball.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from safeplan.pose.charts import Pose
from safeplan.pose.features import Feature, group_features
from safeplan.pose.rotations import exp_so3, tilt_axes

__all__ = [
    "CURVED_KINDS",
    "FEATURE_KINDS",
    "box_features",
    "cylinder_features",
    "l_bracket_mesh",
    "polyhedron_elements",
    "polyhedron_features",
    "random_pose",
    "sphere_features",
]

#: kind names accepted by :func:`box_features`
FEATURE_KINDS = ("face", "face_point", "edge", "edge_point", "vertex")

#: kind names accepted by :func:`cylinder_features` (``cap``: a face on an end) and
#: :func:`sphere_features` (``sphere``, ``sphere_point``)
CURVED_KINDS = ("cylinder", "cylinder_point", "cap", "cap_point", "sphere", "sphere_point")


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


def _in_ball(rng, dim: int, radius: float) -> np.ndarray:
    """A point uniform in the ``dim``-ball of ``radius``."""
    d = rng.normal(size=dim)
    return d / np.linalg.norm(d) * radius * rng.uniform() ** (1.0 / dim)


def _perturb_dir(rng, n, eps_tilt):
    """``n`` tilted by an angle uniform in the cone of half-angle ``eps_tilt`` (by area)."""
    e1, e2 = tilt_axes(n[None])
    a = _in_ball(rng, 2, eps_tilt)
    return exp_so3(-(a[0] * e1[0] + a[1] * e2[0])) @ n


def box_features(
    rng: np.random.Generator,
    size: Sequence[float] | np.ndarray,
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
        fill: errors are drawn uniformly in the cone / disk / ball of ``fill * bound``
            (offsets of faces in ``+-fill * bound``).

    Returns:
        Feature dicts whose data are consistent with ``pose`` within their bounds.
    """
    size = np.asarray(size, float)
    faces, edges, verts = _box_elements(size)
    # faces and edges along distinct axes first, so that a few features fix the pose
    axes = rng.permutation(3)
    signs = rng.integers(0, 2, 3)
    f_first = [2 * a + s for a, s in zip(axes, signs, strict=True)]
    f_order = f_first + [2 * a + 1 - s for a, s in zip(axes, signs, strict=True)]
    e_order = [4 * a + int(rng.integers(0, 4)) for a in axes]
    e_order += [int(i) for i in rng.permutation(12) if int(i) not in e_order]
    v_order = rng.permutation(8)

    def pick(slot: str, count: int):
        if slot == "f":
            m, d, ax = faces[f_order[count % 6]]
            q = rng.uniform(-0.4, 0.4, 3) * size
            q[ax] = d * m[ax]
            return m, d, q
        if slot == "e":
            u, m, half = edges[e_order[count % 12]]
            return u, m, u + rng.uniform(-0.8, 0.8) * half * m
        return (verts[v_order[count % 8]],)

    return _sensed_features(rng, kinds, pick, pose, position_error_m, tilt_error_rad, fill)


_SLOT = {"face": "f", "face_point": "f", "edge": "e", "edge_point": "e", "vertex": "v"}


def _spec(rng, kind: str, element, R, t, ep: float, et: float, fill: float) -> dict:
    """One sensed-feature dict: the model element seen at the true pose, perturbed."""
    if kind in ("face", "face_point"):
        m, d, q = element
        n_true = R @ m
        p = R @ q + t + rng.uniform(-fill, fill) * ep * n_true
        spec = {"kind": "face", "model": {"normal": m.tolist(), "offset": float(d)}}
        spec["point"] = p.tolist()
        if kind == "face":
            spec["normal"] = _perturb_dir(rng, n_true, fill * et).tolist()
            spec["bounds"] = {"offset": ep, "tilt": et}
        else:
            spec["bounds"] = {"offset": ep}
        return spec
    if kind in ("edge", "edge_point"):
        u, m, q = element
        n_true = R @ m
        e1, e2 = tilt_axes(n_true[None])
        off = _in_ball(rng, 2, fill * ep)
        p = R @ q + t + off[0] * e1[0] + off[1] * e2[0]
        spec = {"kind": "edge", "model": {"point": u.tolist(), "direction": m.tolist()}}
        spec["point"] = p.tolist()
        if kind == "edge":
            spec["direction"] = _perturb_dir(rng, n_true, fill * et).tolist()
            spec["bounds"] = {"position": ep, "tilt": et}
        else:
            spec["bounds"] = {"position": ep}
        return spec
    (u,) = element
    p = R @ u + t + _in_ball(rng, 3, fill * ep)
    return {
        "kind": "vertex",
        "model": {"point": u.tolist()},
        "point": p.tolist(),
        "bounds": {"position": ep},
    }


def _sensed_features(rng, kinds, pick, pose: Pose, ep: float, et: float, fill: float) -> list[dict]:
    """Feature dicts for ``kinds``; ``pick(slot, count)`` chooses the model elements.

    Each datum is redrawn (up to 50 times) until the true pose satisfies its bounds
    exactly, so the true pose is consistent with the data by construction.
    """
    R, t = pose.rotation, pose.position
    used = {"f": 0, "e": 0, "v": 0}
    out = []
    for kind in kinds:
        if kind not in _SLOT:
            raise ValueError(f"unknown feature kind {kind!r}; accepted: {FEATURE_KINDS}")
        slot = _SLOT[kind]
        element = lambda k=kind, s=slot: _spec(rng, k, pick(s, used[s]), R, t, ep, et, fill)  # noqa: E731
        out.append(_checked(element, pose))
        used[slot] += 1
    return out


def polyhedron_elements(vertices, faces, sharp_deg: float = 20.0):
    """Planar faces, sharp straight edges and corner vertices of a triangle mesh.

    Args:
        vertices: (v, 3) mesh vertices, object frame.
        faces: (f, 3) triangle indices.
        sharp_deg: dihedral angle above which a mesh edge counts as a model edge.

    Returns:
        ``(planes, edges, corners)``: planes as ``(normal, offset, triangles (t, 3, 3))``,
        edges as ``(point, unit direction, length)``, corners as (c, 3) points.
    """
    from safeplan.adapters import trimesh_

    mesh = trimesh_.topology(np.asarray(vertices, float), np.asarray(faces, int))
    groups = [list(f) for f in mesh.facets]
    grouped = {int(i) for g in groups for i in g}
    groups += [[i] for i in range(len(mesh.faces)) if i not in grouped]  # lone triangles
    planes = []
    for g in groups:
        n = mesh.face_normals[g[0]]
        tri = mesh.triangles[g]
        planes.append((n, float(n @ tri[0, 0]), tri))
    edges = []
    sharp = mesh.adjacency_angles > np.radians(sharp_deg)
    for a, b in mesh.adjacency_edges[sharp]:
        p0, p1 = mesh.vertices[a], mesh.vertices[b]
        length = float(np.linalg.norm(p1 - p0))
        if length > 1e-9:
            edges.append((p0, (p1 - p0) / length, length))
    # corners: vertices where three or more distinct plane normals meet
    normals_at: dict[int, list[np.ndarray]] = {}
    for n, _, tri in planes:
        for t in tri:
            for q in t:
                i = int(np.argmin(np.linalg.norm(mesh.vertices - q, axis=1)))
                normals_at.setdefault(i, []).append(n)
    corners = []
    for i, ns in normals_at.items():
        distinct = np.unique(np.round(np.array(ns), 6), axis=0)
        if len(distinct) >= 3 and np.linalg.matrix_rank(distinct, tol=1e-3) == 3:
            corners.append(mesh.vertices[i])
    return planes, edges, np.array(corners).reshape(-1, 3)


def polyhedron_features(
    rng: np.random.Generator,
    vertices,
    faces,
    pose: Pose,
    kinds: Sequence[str],
    position_error_m: float = 1e-3,
    tilt_error_rad: float = np.radians(0.5),
    fill: float = 0.95,
) -> list[dict]:
    """Sensed-feature dicts of any polyhedral mesh at the true ``pose``.

    Like :func:`box_features`, for a triangle mesh: faces are its planar facets
    (largest first, then distinct normals preferred), edges its sharp straight
    edges, vertices its corners. Data are perturbed inside ``fill`` of the bounds
    and checked exactly against ``pose``.
    """
    planes, edges, corners = polyhedron_elements(vertices, faces)
    area = [
        float(np.sum(np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)))
        for _, _, t in planes
    ]
    order_p = list(np.argsort(area)[::-1])
    # prefer planes whose normals are far from those already chosen
    chosen: list[int] = []
    pool = list(order_p)
    while pool:
        if not chosen:
            nxt = pool[0]
        else:
            ns = np.array([planes[c][0] for c in chosen])
            nxt = max(
                pool, key=lambda i: float(np.min(1 - np.abs(ns @ planes[i][0]))) + 1e-3 * area[i]
            )
        chosen.append(nxt)
        pool.remove(nxt)
    chosen += [i for i in order_p if i not in chosen]
    order_e = list(np.argsort([e[2] for e in edges])[::-1])
    order_v = list(rng.permutation(len(corners)))

    def pick(slot: str, count: int):
        if slot == "f":
            m, d, tris = planes[chosen[count % len(chosen)]]
            tri = tris[rng.integers(len(tris))]
            return m, d, rng.dirichlet(np.ones(3) * 3) @ tri
        if slot == "e":
            if not edges:
                raise ValueError("the mesh has no sharp straight edge")
            u, m, length = edges[order_e[count % len(edges)]]
            return u, m, u + rng.uniform(0.1, 0.9) * length * m
        if len(corners) == 0:
            raise ValueError("the mesh has no corner vertex")
        return (corners[order_v[count % len(corners)]],)

    return _sensed_features(rng, kinds, pick, pose, position_error_m, tilt_error_rad, fill)


def l_bracket_mesh(
    length: float = 0.1, height: float = 0.08, thickness: float = 0.02, depth: float = 0.06
) -> tuple[np.ndarray, np.ndarray]:
    """A non-convex L-shaped bracket: the L polygon in x-y extruded along z, centred.

    Returns:
        ``(vertices (12, 3), faces (20, 3))``, outward-facing triangles.
    """
    poly = np.array(
        [
            [0, 0],
            [length, 0],
            [length, thickness],
            [thickness, thickness],
            [thickness, height],
            [0, height],
        ],
        float,
    )
    poly -= poly.mean(axis=0)
    k = len(poly)
    lo = np.column_stack([poly, np.full(k, -depth / 2)])
    hi = np.column_stack([poly, np.full(k, depth / 2)])
    V = np.vstack([lo, hi])
    F = []
    for i in range(1, k - 1):  # caps: a fan from corner 0 (the L is star-shaped from it)
        F.append([0, i + 1, i])
        F.append([k, k + i, k + i + 1])
    for i in range(k):  # sides
        j = (i + 1) % k
        F.append([i, j, k + j])
        F.append([i, k + j, k + i])
    return V, np.array(F)


def _curved_spec(rng, kind, model, q, normal, pose: Pose, ep, et, fill) -> dict:
    """A point (and normal) on a curved surface: moved along the normal, the normal tilted."""
    R, t = pose.rotation, pose.position
    n_true = R @ normal
    p = R @ q + t + rng.uniform(-fill, fill) * ep * n_true
    spec = {"kind": kind, "model": model, "point": p.tolist(), "bounds": {"offset": ep}}
    if et is not None:
        spec["normal"] = _perturb_dir(rng, n_true, fill * et).tolist()
        spec["bounds"]["tilt"] = et
    return spec


def _checked(make, pose: Pose) -> dict:
    """``make()`` drawn (up to 50 times) until the true pose meets the datum exactly."""
    for _ in range(50):
        spec = make()
        f = Feature.from_dict(spec)
        r = f.bound_ratios(
            f.model_kind.residual(group_features([f])[0].data, pose.rotation, pose.position)[0]
        )
        if np.all(r <= 1.0):
            break
    return spec


def cylinder_features(
    rng: np.random.Generator,
    radius: float,
    length: float,
    pose: Pose,
    kinds: Sequence[str],
    position_error_m: float = 1e-3,
    tilt_error_rad: float = np.radians(0.5),
    fill: float = 0.95,
) -> list[dict]:
    """Sensed-feature dicts of a solid cylinder (axis z, centred) at the true ``pose``.

    Args:
        rng: seeded generator.
        radius: cylinder radius, metres.
        length: cylinder length along its z axis, metres.
        pose: true pose (object -> reference frame).
        kinds: per feature: ``cylinder`` (a point and normal on the side),
            ``cylinder_point`` (a side point), ``cap`` / ``cap_point`` (a face
            feature on an end cap, the two ends in turn).
        position_error_m: bound on every offset.
        tilt_error_rad: bound on every tilt (a cone).
        fill: errors are drawn within ``fill`` of the bounds.

    Returns:
        Feature dicts whose data are consistent with ``pose`` within their bounds.
    """
    model = {"point": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 1.0], "radius": float(radius)}

    def make(kind: str, sign: float) -> dict:
        et = tilt_error_rad if kind in ("cylinder", "cap") else None
        if kind in ("cylinder", "cylinder_point"):
            th = rng.uniform(0.0, 2.0 * np.pi)
            nq = np.array([np.cos(th), np.sin(th), 0.0])
            q = radius * nq + np.array([0.0, 0.0, rng.uniform(-0.45, 0.45) * length])
            return _curved_spec(rng, "cylinder", model, q, nq, pose, position_error_m, et, fill)
        m = np.array([0.0, 0.0, sign])
        a = rng.uniform(0.0, 2.0 * np.pi)
        q = 0.7 * radius * np.sqrt(rng.uniform()) * np.array([np.cos(a), np.sin(a), 0.0])
        q[2] = sign * length / 2
        face = {"normal": m.tolist(), "offset": length / 2}
        return _curved_spec(rng, "face", face, q, m, pose, position_error_m, et, fill)

    out = []
    caps = 0
    for kind in kinds:
        if kind not in CURVED_KINDS[:4]:
            raise ValueError(
                f"unknown cylinder feature kind {kind!r}; accepted: {CURVED_KINDS[:4]}"
            )
        sign = 1.0 if caps % 2 == 0 else -1.0
        caps += kind in ("cap", "cap_point")
        out.append(_checked(lambda kind=kind, sign=sign: make(kind, sign), pose))
    return out


def sphere_features(
    rng: np.random.Generator,
    radius: float,
    pose: Pose,
    kinds: Sequence[str],
    position_error_m: float = 1e-3,
    tilt_error_rad: float = np.radians(0.5),
    fill: float = 0.95,
    centre: Sequence[float] = (0.0, 0.0, 0.0),
) -> list[dict]:
    """Sensed-feature dicts of a sphere of ``radius`` about ``centre`` (object frame).

    ``kinds``: per feature ``sphere`` (point and normal) or ``sphere_point``; the
    other arguments as for :func:`cylinder_features`.
    """
    c = np.asarray(centre, float)
    model = {"centre": c.tolist(), "radius": float(radius)}
    out = []
    for kind in kinds:
        if kind not in ("sphere", "sphere_point"):
            raise ValueError(
                f"unknown sphere feature kind {kind!r}; accepted: sphere, sphere_point"
            )

        def make(normal=kind == "sphere"):
            nq = rng.normal(size=3)
            nq /= np.linalg.norm(nq)
            return _curved_spec(
                rng, "sphere", model, c + radius * nq, nq, pose, position_error_m,
                tilt_error_rad if normal else None, fill,
            )  # fmt: skip

        out.append(_checked(make, pose))
    return out
