"""Inflated geometry as triangle meshes in a chosen frame, for other planning stacks.

Theory: docs/margins.md, section "Inflated geometry"; file formats: docs/formats.md,
"Exported inflated geometry".

:func:`inflate` gives convex pieces in the object frame; here each piece becomes the
triangle mesh of its convex hull (``Shape.hull_vertices``: curved shapes by their
circumscribed polytopes, so the mesh contains the piece), placed by a rigid transform
``T_frame_object`` (usually the nominal pose of the object in the scenario frame)
into the frame the other stack works in. Triangles are wound counter-clockwise seen
from outside (outward normals), so mesh volumes come out positive.

Files store rounded coordinates (OBJ 8 decimals, STL / PLY / glTF float32), and
readers merge vertices that round alike. So every exported piece is first scaled
about its centroid until each face has moved out by at least
``TOL.export_guard_m + TOL.export_guard_rel * max |v| + sqrt(3) / 2 * TOL.export_grid_m``,
then its vertices are snapped to the grid of spacing ``TOL.export_grid_m`` (``2**-20``
m, exact in float32 below 16 m) and the hull is taken again. Snapping moves no support
value by more than ``sqrt(3) / 2`` grid steps, so the exported piece contains the
inflated one grown by ``TOL.export_guard_m`` (about 1.1 um larger in all); the
vertices, triangles and volumes reported are those the files hold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from safeplan.margins.directional import MarginModel
from safeplan.margins.inflation import inflate
from safeplan.tolerances import TOL

__all__ = ["ExportedGeometry", "HullMesh", "export_geometry", "hull_mesh"]


@dataclass(frozen=True, eq=False)
class HullMesh:
    """A convex piece as a closed triangle mesh with outward-wound triangles.

    Attributes:
        vertices: (n, 3) hull vertices, metres, in the frame of the export.
        triangles: (m, 3) vertex indices, counter-clockwise seen from outside.
        volume_m3: the enclosed volume.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    volume_m3: float

    def halfspaces(self) -> np.ndarray:
        """(f, 4) rows ``[n, c]`` with ``n . p + c <= 0`` inside (unit outward ``n``)."""
        from scipy.spatial import ConvexHull

        return ConvexHull(self.vertices).equations

    def transformed(self, T: ArrayLike) -> HullMesh:
        """The piece moved by the rigid transform ``T`` (4, 4)."""
        T = np.asarray(T, dtype=float)
        V = self.vertices @ T[:3, :3].T + T[:3, 3]
        return HullMesh(_readonly(V), self.triangles, self.volume_m3)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def hull_mesh(points: ArrayLike) -> HullMesh:
    """The convex hull of ``points`` (k, 3) as a :class:`HullMesh`, grown and snapped.

    Grown about its vertex centroid and snapped to the export grid so that it contains
    the hull of ``points`` grown by ``TOL.export_guard_m`` (module docstring).
    """
    from scipy.spatial import ConvexHull

    P = np.asarray(points, dtype=float).reshape(-1, 3)
    hull = ConvexHull(P)
    V = P[hull.vertices]
    c = V.mean(axis=0)
    # distance of the centroid to the nearest face plane (> 0: it is interior)
    inradius = float(np.min(-(hull.equations[:, :3] @ c + hull.equations[:, 3])))
    h = TOL.export_grid_m
    shift = TOL.export_guard_m + TOL.export_guard_rel * float(np.max(np.abs(V)))
    shift += 0.5 * np.sqrt(3.0) * h
    V = np.round((c + (V - c) * (1.0 + shift / inradius)) / h) * h
    hull = ConvexHull(V)
    remap = np.full(V.shape[0], -1, dtype=np.int64)
    remap[hull.vertices] = np.arange(len(hull.vertices))
    F = remap[hull.simplices]
    V = V[hull.vertices]
    # qhull's simplices carry no winding: flip those against their facet's normal
    normals = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    flip = np.einsum("ij,ij->i", normals, hull.equations[:, :3]) < 0.0
    F[flip] = F[flip][:, [0, 2, 1]]
    return HullMesh(_readonly(V), _readonly(F), float(hull.volume))


@dataclass(frozen=True, eq=False)
class ExportedGeometry:
    """The inflated object as convex triangle meshes in one frame.

    Attributes:
        mode: the inflation mode (``none``, ``padding``, ``swept``).
        pieces: the convex pieces; their union contains the object at every pose
            the pose polytope allows (mode ``none``: at the nominal pose only).
        nominal_volume_m3: the nominal object's volume, summed over its convex pieces
            (curved shapes by their circumscribed polytopes; not guarded for rounding).
        pad_m: the scalar pad (``padding`` mode), else 0.
    """

    mode: str
    pieces: tuple[HullMesh, ...]
    nominal_volume_m3: float
    pad_m: float = 0.0

    @property
    def vertex_count(self) -> int:
        """Vertices over all pieces."""
        return sum(len(p.vertices) for p in self.pieces)

    @property
    def triangle_count(self) -> int:
        """Triangles over all pieces."""
        return sum(len(p.triangles) for p in self.pieces)

    @property
    def volume_m3(self) -> float:
        """Sum of the pieces' volumes (where pieces overlap, that space counts twice)."""
        return float(sum(p.volume_m3 for p in self.pieces))

    def merged(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (n, 3) and triangles (m, 3) of all pieces in one mesh (shells kept)."""
        Vs, Fs, offset = [], [], 0
        for p in self.pieces:
            Vs.append(p.vertices)
            Fs.append(p.triangles + offset)
            offset += len(p.vertices)
        return np.vstack(Vs), np.vstack(Fs)

    def transformed(self, T: ArrayLike) -> ExportedGeometry:
        """The same pieces moved by the rigid transform ``T`` (4, 4)."""
        pieces = tuple(p.transformed(T) for p in self.pieces)
        return ExportedGeometry(self.mode, pieces, self.nominal_volume_m3, self.pad_m)


def export_geometry(
    model: MarginModel, T_frame_object: ArrayLike, mode: str = "swept"
) -> ExportedGeometry:
    """The inflated object (:func:`~safeplan.margins.inflate`) as meshes in a frame.

    Args:
        model: the object, its pose polytope and nominal rotation.
        T_frame_object: (4, 4) pose of the object frame in the frame of the export,
            usually the nominal pose in the scenario frame
            (``PoseBounds.nominal.homogeneous()``).
        mode: ``"none"``, ``"padding"`` or ``"swept"`` (default).

    Raises:
        InvalidInputError: unknown mode.
        UnboundedError: the polytope is unbounded (``padding`` and ``swept``).
    """
    from scipy.spatial import ConvexHull

    T = np.asarray(T_frame_object, dtype=float)
    geometry = inflate(model, mode)

    pieces = tuple(hull_mesh(p.hull_vertices() @ T[:3, :3].T + T[:3, 3]) for p in geometry.pieces)
    nominal = inflate(model, "none").pieces
    nominal_volume = sum(ConvexHull(p.hull_vertices()).volume for p in nominal)
    return ExportedGeometry(geometry.mode, pieces, float(nominal_volume), float(geometry.pad_m))
