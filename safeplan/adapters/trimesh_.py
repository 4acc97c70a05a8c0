"""Thin adapter around trimesh: read and write mesh files, build meshes, mesh topology.

Everything that leaves this module is numpy: vertices (n, 3) float, triangles (m, 3)
int, and the plain arrays of :class:`MeshTopology`. trimesh objects stay inside.
trimesh is a core dependency; a missing install is reported by the caller (a
``MissingExtraError`` saying what to install).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

__all__ = [
    "MESH_EXPORT_TYPES",
    "MeshTopology",
    "cylinder_mesh",
    "export_mesh",
    "load_mesh",
    "topology",
    "watertight_volume",
]


def load_mesh(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangles (m, 3) of a mesh file (STL, OBJ, PLY, OFF, ...).

    trimesh merges duplicate vertices (``process=True``); a scene file is flattened
    into one mesh. trimesh's own exceptions (unreadable, unknown format) propagate.
    """
    mesh = trimesh.load(path, force="mesh", process=True)
    V = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=float)
    F = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
    return V, F


def watertight_volume(vertices: np.ndarray, faces: np.ndarray) -> float | None:
    """The enclosed volume (m^3) of a watertight triangle mesh, None if it is not watertight."""
    tm = trimesh.Trimesh(vertices, faces, process=False)
    return abs(float(tm.volume)) if tm.is_watertight else None


def cylinder_mesh(radius: float, height: float, sections: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of a ``sections``-sided prism along z, centred (trimesh's)."""
    m = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


@dataclass(frozen=True)
class MeshTopology:
    """A processed triangle mesh and the face groupings trimesh finds.

    Attributes:
        vertices: (n, 3) vertices after merging duplicates.
        faces: (m, 3) triangles indexing ``vertices``.
        facets: groups of coplanar adjacent triangles (lists of face indices); single
            triangles with no coplanar neighbour are *not* listed (trimesh omits them).
        face_normals: (m, 3) unit normals.
        triangles: (m, 3, 3) triangle corners.
        adjacency_angles: (a,) angle (rad) between the normals of adjacent faces.
        adjacency_edges: (a, 2) vertex indices of the shared edge of each adjacent pair.
    """

    vertices: np.ndarray
    faces: np.ndarray
    facets: tuple[tuple[int, ...], ...]
    face_normals: np.ndarray
    triangles: np.ndarray
    adjacency_angles: np.ndarray
    adjacency_edges: np.ndarray


def topology(vertices: np.ndarray, faces: np.ndarray) -> MeshTopology:
    """The :class:`MeshTopology` of a triangle mesh (duplicate vertices merged)."""
    mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, int), process=True)
    return MeshTopology(
        vertices=np.asarray(mesh.vertices, float),
        faces=np.asarray(mesh.faces, np.int64),
        facets=tuple(tuple(int(i) for i in f) for f in mesh.facets),
        face_normals=np.asarray(mesh.face_normals, float),
        triangles=np.asarray(mesh.triangles, float),
        adjacency_angles=np.asarray(mesh.face_adjacency_angles, float),
        adjacency_edges=np.asarray(mesh.face_adjacency_edges, np.int64),
    )


#: file suffixes :func:`export_mesh` writes, and trimesh's name of each format
MESH_EXPORT_TYPES = {".stl": "stl", ".obj": "obj", ".ply": "ply", ".glb": "glb"}


def export_mesh(vertices: np.ndarray, faces: np.ndarray, suffix: str) -> bytes:
    """The bytes of a mesh file (binary STL, OBJ, binary PLY or glTF binary) of a mesh.

    The mesh is written as given (``process=False``: no vertex merging or reordering),
    coordinates as they are (metres for safeplan); the caller writes the bytes.

    Args:
        vertices: (n, 3) vertex positions.
        faces: (m, 3) vertex indices of the triangles.
        suffix: one of :data:`MESH_EXPORT_TYPES` (``".stl"``, ...).

    Raises:
        KeyError: unknown suffix (the caller validates it first).
    """
    file_type = MESH_EXPORT_TYPES[suffix.lower()]
    mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=False)
    data = mesh.export(file_type=file_type)
    return data.encode("utf-8") if isinstance(data, str) else bytes(data)
