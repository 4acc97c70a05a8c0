"""Triangle meshes: ``Mesh``, its hull and distances, convex decomposition, hull growing.

Theory: "Margins and inflation" (docs/margins.md). A ``Mesh`` (STL/OBJ/PLY through
:mod:`safeplan.adapters.trimesh_`) lives in its file's frame. Its support function and
distances are those of its convex hull; a non-convex mesh is covered by convex pieces
(coacd through :mod:`safeplan.adapters.coacd_`, else the hull). :func:`minkowski_ball`
grows a hull by a pad.

Mesh vertices are validated where meshes enter (:meth:`Mesh.load`,
:func:`validate_mesh_vertices`): finite, within ``TOL.max_coordinate_m`` of the origin,
spanning at most ``TOL.max_size_m``, at most ``TOL.max_mesh_vertices`` of them
(docs/formats.md, "Numbers and limits").
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import ClassVar, cast

import numpy as np
from numpy.typing import ArrayLike

from safeplan.errors import InvalidInputError, MissingExtraError
from safeplan.geometry.circumscribe import (
    GROW_POINTS,
    circumscribed_ball,
    circumscribed_vertices,
)
from safeplan.geometry.primitives import Shape, _as_directions, _out
from safeplan.io.files import is_file
from safeplan.io.values import SCALE, at_field, check_count, read_vector
from safeplan.tolerances import TOL

__all__ = ["Mesh", "minkowski_ball", "validate_mesh_vertices"]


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
    triangle not inside a piece joins the piece it sticks out of least. A triangle's
    excess over a piece is the largest excess of its corners over the piece's facet
    planes, computed in blocks of corners (memory: pieces x triangles, never corners
    x facets of a whole mesh).
    """
    from scipy.spatial import ConvexHull

    corners = tris.reshape(-1, 3)
    worst = np.empty((len(pieces), len(tris)))
    for i, p in enumerate(pieces):
        eq = ConvexHull(p).equations
        step = 3 * max(1, _PAIR_CHUNK // (3 * len(eq)))
        for j in range(0, corners.shape[0], step):
            v = np.max(corners[j : j + step] @ eq[:, :3].T + eq[:, 3], axis=1)
            worst[i, j // 3 : (j + v.size) // 3] = np.max(v.reshape(-1, 3), axis=1)
    owner = np.argmin(worst, axis=0)
    out = []
    for i, p in enumerate(pieces):
        extra = tris[(owner == i) & (worst[i] > 0.0)].reshape(-1, 3)
        out.append(_hull_points_of(np.vstack([p, extra])) if len(extra) else p)
    return out


# decompositions by content (vertices, faces, settings) within this process
_DECOMPOSITIONS: dict[str, tuple[np.ndarray, ...] | None] = {}


def _decompose(vertices: np.ndarray, faces: np.ndarray, what: str) -> tuple[np.ndarray, ...] | None:
    """The convex pieces (each (k, 3) vertices) coacd finds for a mesh, or None.

    coacd runs in a bounded child process (:func:`safeplan.adapters.coacd_.decompose`)
    while a progress line on stderr names the mesh and, when done, the time taken.
    None when coacd is not installed, or with a :class:`~safeplan.errors.SafeplanWarning`
    when it did not finish; the caller then uses the hull. Results are cached by
    content (vertices, faces, coacd's settings and version) within the process and on
    disk (:mod:`safeplan.geometry.decomp_cache`: a second run costs no decomposition);
    failures are not cached.
    """
    import time

    from safeplan.adapters import coacd_
    from safeplan.geometry import decomp_cache

    if not coacd_.is_installed():
        return None
    settings = f"coacd {coacd_.version()} {coacd_.SETTINGS!r}"
    key = decomp_cache.decomposition_key(vertices, faces, settings)
    if key in _DECOMPOSITIONS:
        return _DECOMPOSITIONS[key]
    pieces = decomp_cache.load_pieces(key)
    if pieces is None:
        V = np.ascontiguousarray(vertices, dtype=float)
        F = np.ascontiguousarray(faces, dtype=np.int64)
        _progress(f"decomposing {what} ({len(F):,} triangles) with coacd ...")
        t0 = time.perf_counter()
        pieces = coacd_.decompose(V, F, what)
        dt = time.perf_counter() - t0
        _progress(f" done in {dt:.1f} s\n" if pieces else f" no pieces after {dt:.1f} s\n")
        if pieces:
            decomp_cache.store_pieces(key, pieces)
    _DECOMPOSITIONS[key] = pieces
    return pieces


def _progress(text: str) -> None:
    """Write ``text`` to stderr at once (a long decomposition is not silent)."""
    import sys

    stream = sys.stderr
    if stream is None:
        return
    try:
        stream.write(text)
        stream.flush()
    except (OSError, ValueError):
        pass  # a closed stderr: the progress line is not worth an error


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
            from safeplan.adapters import trimesh_
        except ImportError as exc:  # pragma: no cover - trimesh is a core dependency
            raise MissingExtraError("loading meshes", "mesh") from exc
        try:
            V, F = trimesh_.load_mesh(str(file))
        except Exception as exc:
            raise InvalidInputError(f'cannot read mesh file "{path}": {exc}', where=where) from exc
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
        """Convex mesh containing the hull grown by ``pad_m``.

        A hull of more than ``TOL.max_grown_vertices`` vertices is first replaced by a
        containing polytope with fewer vertices
        (:func:`~safeplan.geometry.circumscribe.circumscribed_vertices`): every hull
        vertex would otherwise carry ``GROW_POINTS`` points (42 million for a
        million-vertex scan).
        """
        H = self.hull_vertices()
        if H.shape[0] > TOL.max_grown_vertices:
            H = circumscribed_vertices(H, TOL.max_swept_object_vertices // 2)
        return Mesh.from_points(minkowski_ball(H, pad_m), source=self.source)

    @cached_property
    def is_convex(self) -> bool:
        """Whether the mesh is its own hull (a watertight convex triangle mesh)."""
        if self._convex is not None:
            return self._convex
        if self.faces.shape[0] == 0:
            return True
        hull_volume = float(self._hull.volume)
        try:
            from safeplan.adapters import trimesh_

            vol = trimesh_.watertight_volume(self.vertices, self.faces) or 0.0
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
