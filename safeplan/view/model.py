"""A 3-D view as plain values: named triangle meshes on a tree of posed nodes, animated.

A :class:`ViewScene` is what a viewer backend draws (:mod:`safeplan.adapters.meshcat_`
writes it as a self-contained HTML page); the builders in :mod:`safeplan.view.build`
make one from a task, a plan or a scenario. Everything is numpy: no viewer type
appears here.

Nodes are ``/``-separated paths (``robot/link3``); a part hangs its mesh on a node,
in that node's frame; a node's pose is relative to its parent node, and an animated
node has one pose per frame. Small helpers make the meshes of markers (arrows,
discs, cones, balls) and of shapes (their triangles, or their convex hull).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from safeplan.errors import InvalidInputError
from safeplan.view.palette import PALETTE

__all__ = [
    "ViewEntry",
    "ViewPart",
    "ViewScene",
    "arrow_mesh",
    "ball_mesh",
    "cone_mesh",
    "convex_mesh",
    "disc_mesh",
    "merge_meshes",
    "shape_mesh",
    "tube_mesh",
]


@dataclass(frozen=True, eq=False)
class ViewPart:
    """One drawn mesh.

    Attributes:
        node: the node it hangs on (``robot/link3``); several parts may share one.
        name: its own name under the node (the scene graph's leaf).
        category: a key of :data:`~safeplan.view.palette.PALETTE` (its colour).
        vertices: (n, 3) float, node frame, metres.
        triangles: (m, 3) int vertex indices.
        label: what hovering it shows (default: ``name``).
    """

    node: str
    name: str
    category: str
    vertices: np.ndarray
    triangles: np.ndarray
    label: str = ""

    def __post_init__(self) -> None:
        if self.category not in PALETTE:
            raise InvalidInputError(
                f"unknown category {self.category!r}; known: {', '.join(PALETTE)}",
                where=f"view part {self.name!r}",
            )
        V = np.asarray(self.vertices, dtype=float).reshape(-1, 3)
        F = np.asarray(self.triangles, dtype=np.int64).reshape(-1, 3)
        object.__setattr__(self, "vertices", V)
        object.__setattr__(self, "triangles", F)
        object.__setattr__(self, "label", self.label or self.name)

    @property
    def path(self) -> str:
        """``node/name``."""
        return f"{self.node}/{self.name}"


@dataclass(frozen=True)
class ViewEntry:
    """One line of the view's side list: a named thing and what safeplan knows of it.

    Attributes:
        name: the object's name (as in the task, scene or scenario file).
        category: its palette key.
        detail: one short line (a distance, a slack, a bound), or "".
    """

    name: str
    category: str
    detail: str = ""


@dataclass(frozen=True, eq=False)
class ViewScene:
    """Everything one view shows.

    Attributes:
        title: the page title.
        parts: the meshes.
        poses: node -> (4, 4) pose in its parent node (identity when absent).
        times_s: (k,) animation times, or None for a still view.
        tracks: node -> (k, 4, 4) pose at each time (overrides ``poses`` when playing).
        entries: the side list.
        notes: lines shown above the list (the closest approach, the verdict, ...).
        closest_node: the node of the closest-approach marker, or "".
        camera: where the camera starts: the eye's offset from the target, in radii of
            the scene's bounding sphere (world frame, z up).
        target: the point (world frame) the camera looks at; None: the scene's centre.
    """

    title: str
    parts: tuple[ViewPart, ...]
    poses: Mapping[str, np.ndarray] = field(default_factory=dict)
    times_s: np.ndarray | None = None
    tracks: Mapping[str, np.ndarray] = field(default_factory=dict)
    entries: tuple[ViewEntry, ...] = ()
    notes: tuple[str, ...] = ()
    closest_node: str = ""
    camera: tuple[float, float, float] = (1.6, -1.9, 1.2)
    target: tuple[float, float, float] | None = None

    @property
    def categories(self) -> tuple[str, ...]:
        """The palette keys the view uses, in palette order."""
        used = {p.category for p in self.parts} | {e.category for e in self.entries}
        return tuple(c for c in PALETTE if c in used)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(3,) lower and upper corners of every part at its first pose, world frame."""
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for p in self.parts:
            if not len(p.vertices):
                continue
            T = self.world_pose(p.node, 0)
            W = p.vertices @ T[:3, :3].T + T[:3, 3]
            lo, hi = np.minimum(lo, W.min(axis=0)), np.maximum(hi, W.max(axis=0))
        if not np.all(np.isfinite(lo)):
            return np.zeros(3), np.zeros(3)
        return lo, hi

    def world_pose(self, node: str, frame: int | None = None) -> np.ndarray:
        """(4, 4) world pose of ``node`` (at animation ``frame`` if given and animated)."""
        T = np.eye(4)
        parts = node.split("/")
        for i in range(1, len(parts) + 1):
            key = "/".join(parts[:i])
            if frame is not None and key in self.tracks:
                T = T @ self.tracks[key][frame]
            elif key in self.poses:
                T = T @ self.poses[key]
        return T


# ---------------------------------------------------------------- marker meshes


def convex_mesh(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of ``points`` (k, 3) as vertices and outward-wound triangles."""
    from scipy.spatial import ConvexHull

    P = np.asarray(points, dtype=float).reshape(-1, 3)
    hull = ConvexHull(P)
    V = P[hull.vertices]
    remap = np.full(len(P), -1, dtype=np.int64)
    remap[hull.vertices] = np.arange(len(hull.vertices))
    F = remap[hull.simplices]
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    flip = np.einsum("ij,ij->i", n, hull.equations[:, :3]) < 0.0
    F[flip] = F[flip][:, [0, 2, 1]]
    return V, F


def shape_mesh(shape) -> tuple[np.ndarray, np.ndarray]:
    """A geometry shape's triangles in its frame: a mesh's own, else its convex hull.

    Curved primitives are drawn by the circumscribed polytope safeplan checks them as
    (``Shape.hull_vertices``), so the picture is the geometry the planner sees.
    """
    faces = getattr(shape, "faces", None)
    if faces is not None and len(faces):
        return np.asarray(shape.vertices, float), np.asarray(faces, np.int64)
    return convex_mesh(shape.hull_vertices())


def _frame(axis: np.ndarray) -> np.ndarray:
    """(3, 3) rotation whose z column is the unit ``axis``."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _frustum(r0: float, r1: float, length: float, sections: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed frustum along +z from 0 to ``length`` (radius r0 at 0, r1 at the top)."""
    a = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    ring = np.column_stack([np.cos(a), np.sin(a), np.zeros(sections)])
    bottom = ring * r0
    top = ring * r1 + [0.0, 0.0, length]
    V = np.vstack([bottom, top, [[0.0, 0.0, 0.0], [0.0, 0.0, length]]])
    c0, c1 = 2 * sections, 2 * sections + 1
    F = []
    for i in range(sections):
        j = (i + 1) % sections
        F += [[i, j, sections + j], [i, sections + j, sections + i]]
        F += [[c0, j, i], [c1, sections + i, sections + j]]
    return V, np.array(F, dtype=np.int64)


def _placed(
    V: np.ndarray, F: np.ndarray, origin: np.ndarray, axis: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    return V @ _frame(axis).T + origin, F


def tube_mesh(
    p0: np.ndarray, p1: np.ndarray, radius: float, sections: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """A thin cylinder from ``p0`` to ``p1`` (a line that stays visible at any zoom)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    length = float(np.linalg.norm(d))
    if length == 0.0:
        return ball_mesh(p0, radius)
    return _placed(*_frustum(radius, radius, length, sections), p0, d)


def cone_mesh(
    apex: np.ndarray, axis: np.ndarray, half_angle_rad: float, length: float, sections: int = 16
) -> tuple[np.ndarray, np.ndarray]:
    """A cone of ``half_angle_rad`` about ``axis`` with its apex at ``apex``."""
    r = length * float(np.tan(half_angle_rad))
    V, F = _frustum(0.0, r, length, sections)
    return _placed(V, F, np.asarray(apex, float), np.asarray(axis, float))


def disc_mesh(
    centre: np.ndarray, normal: np.ndarray, radius: float, thickness: float, sections: int = 20
) -> tuple[np.ndarray, np.ndarray]:
    """A thin disc of ``radius`` about ``centre``, facing ``normal``."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    V, F = _frustum(radius, radius, thickness, sections)
    return _placed(V, F, np.asarray(centre, float) - 0.5 * thickness * n, n)


def arrow_mesh(
    start: np.ndarray, vector: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """An arrow from ``start`` along ``vector`` (shaft and head)."""
    start, vector = np.asarray(start, float), np.asarray(vector, float)
    length = float(np.linalg.norm(vector))
    head = min(0.35 * length, 6.0 * radius)
    u = vector / length
    shaft = tube_mesh(start, start + (length - head) * u, radius)
    V, F = _frustum(2.5 * radius, 0.0, head, 12)
    tip = _placed(V, F, start + (length - head) * u, u)
    return merge_meshes([shaft, tip])


def ball_mesh(centre: np.ndarray, radius: float, rings: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """A small latitude-longitude ball."""
    sections = 2 * rings
    th = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    ph = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    ring_pts = [
        np.column_stack(
            [np.sin(t) * np.cos(ph), np.sin(t) * np.sin(ph), np.full(sections, np.cos(t))]
        )
        for t in th
    ]
    V = np.vstack([[[0.0, 0.0, 1.0]], *ring_pts, [[0.0, 0.0, -1.0]]])
    south = len(V) - 1
    F = []
    for j in range(sections):
        k = (j + 1) % sections
        F.append([0, 1 + j, 1 + k])
        last = 1 + (len(th) - 1) * sections
        F.append([south, last + k, last + j])
    for i in range(len(th) - 1):
        a, b = 1 + i * sections, 1 + (i + 1) * sections
        for j in range(sections):
            k = (j + 1) % sections
            F += [[a + j, b + j, b + k], [a + j, b + k, a + k]]
    return V * radius + np.asarray(centre, float), np.array(F, dtype=np.int64)


def cluster_mesh(V: np.ndarray, F: np.ndarray, cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A coarser mesh: vertices merged per grid cell of ``cell_m``, collapsed triangles dropped.

    Vertex clustering: each vertex moves to the mean of the vertices in its cell, so no
    point moves by more than a cell's diagonal. For drawing only (visual meshes).
    """
    V = np.asarray(V, float).reshape(-1, 3)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    if not len(V) or not len(F):
        return V, F
    keys = np.floor(V / cell_m).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    W = np.zeros((len(counts), 3))
    np.add.at(W, inverse, V)
    W /= counts[:, None]
    G = inverse[F]
    keep = (G[:, 0] != G[:, 1]) & (G[:, 1] != G[:, 2]) & (G[:, 0] != G[:, 2])
    G = G[keep]
    if len(G):
        _, first = np.unique(np.sort(G, axis=1), axis=0, return_index=True)
        G = G[np.sort(first)]
    used = np.unique(G)
    remap = np.full(len(W), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return W[used], remap[G]


def merge_meshes(meshes) -> tuple[np.ndarray, np.ndarray]:
    """Several ``(V, F)`` meshes as one (shells kept)."""
    Vs, Fs, offset = [], [], 0
    for V, F in meshes:
        Vs.append(np.asarray(V, float))
        Fs.append(np.asarray(F, np.int64) + offset)
        offset += len(V)
    if not Vs:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.vstack(Vs), np.vstack(Fs)
