"""Documents other stacks read: MoveIt collision objects and a URDF link, from meshes.

Writers for ``safeplan inflate`` (docs/formats.md, "Exported inflated geometry"). They
take plain triangle meshes (vertices (n, 3) in metres, triangles (m, 3)) and return
documents; nothing here computes geometry or writes files.

- :func:`moveit_collision_object`: a ``moveit_msgs/CollisionObject`` (one inline mesh
  per convex piece, identity ``mesh_poses``, ``operation: 0`` ADD) in a frame.
- :func:`moveit_attached_object`: a ``moveit_msgs/AttachedCollisionObject`` holding it,
  on a link, with ``touch_links``.
- :func:`urdf_link`: a URDF with a link whose ``<collision>`` and ``<visual>`` is a mesh
  file, fixed to a parent link at the identity; loadable on its own (the parent is
  declared as an empty link), or its ``<link>`` and ``<joint>`` copied into a robot.

safeplan's own MoveIt reader (:mod:`safeplan.io.moveit`) reads both MoveIt documents
back.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence

import numpy as np
import yaml

__all__ = ["moveit_attached_object", "moveit_collision_object", "urdf_link", "yaml_text"]

#: a mesh: vertices (n, 3) and triangles (m, 3)
MeshArrays = tuple[np.ndarray, np.ndarray]

_IDENTITY_POSE = {
    "position": {"x": 0.0, "y": 0.0, "z": 0.0},
    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
}


def _shape_msg(vertices: np.ndarray, triangles: np.ndarray) -> dict:
    """A ``shape_msgs/Mesh``: ``vertices`` as ``{x, y, z}``, ``triangles`` as index triples."""
    return {
        "vertices": [
            {"x": float(x), "y": float(y), "z": float(z)} for x, y, z in np.asarray(vertices, float)
        ],
        "triangles": [
            {"vertex_indices": [int(i), int(j), int(k)]}
            for i, j, k in np.asarray(triangles, np.int64)
        ],
    }


def moveit_collision_object(meshes: Sequence[MeshArrays], object_id: str, frame: str) -> dict:
    """A MoveIt ``CollisionObject`` (ADD) of ``meshes``, their coordinates in ``frame``.

    Args:
        meshes: ``(vertices, triangles)`` of each piece, metres, in ``frame``.
        object_id: the object's ``id``.
        frame: ``header.frame_id``.
    """
    return {
        "header": {"frame_id": frame},
        "id": object_id,
        "pose": {k: dict(v) for k, v in _IDENTITY_POSE.items()},
        "meshes": [_shape_msg(V, F) for V, F in meshes],
        "mesh_poses": [{k: dict(v) for k, v in _IDENTITY_POSE.items()} for _ in meshes],
        "operation": 0,
    }


def moveit_attached_object(
    meshes: Sequence[MeshArrays],
    object_id: str,
    frame: str,
    link: str,
    touch_links: Sequence[str] = (),
) -> dict:
    """A MoveIt ``AttachedCollisionObject`` on ``link`` holding ``meshes`` (in ``frame``).

    Args:
        meshes: ``(vertices, triangles)`` of each piece, metres, in ``frame``.
        object_id: the object's ``id``.
        frame: ``object.header.frame_id`` (the link itself, or a frame MoveIt knows).
        link: ``link_name``, the link that carries the object.
        touch_links: links allowed to touch it (besides ``link``).
    """
    return {
        "link_name": link,
        "object": moveit_collision_object(meshes, object_id, frame),
        "touch_links": list(dict.fromkeys(touch_links)),
    }


def yaml_text(doc: object) -> str:
    """``doc`` as block YAML, leaf mappings and lists in flow style (one vertex a line)."""
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=1000)


def urdf_link(link: str, parent_link: str, mesh_filename: str) -> str:
    """A URDF: ``link`` with the mesh as collision and visual, fixed to ``parent_link``.

    The joint's origin is the identity: the mesh's coordinates are those of
    ``parent_link``'s frame. The parent link is declared empty so that the file loads
    on its own; to add the link to a robot, copy its ``<link>`` and ``<joint>``.

    Args:
        link: name of the new link (the joint is ``<link>_joint``).
        parent_link: the link it is fixed to.
        mesh_filename: the mesh file's name as the URDF refers to it (relative to the
            URDF's folder, or a ``package://`` / ``file://`` URI).
    """
    robot = ET.Element("robot", name=link)
    robot.append(
        ET.Comment(
            f" safeplan inflate: copy the link {link!r} and the joint {link + '_joint'!r} "
            f"into a robot that has the link {parent_link!r}; the empty link below only "
            "makes this file load on its own "
        )
    )
    ET.SubElement(robot, "link", name=parent_link)
    body = ET.SubElement(robot, "link", name=link)
    for tag in ("visual", "collision"):
        element = ET.SubElement(body, tag)
        ET.SubElement(element, "origin", xyz="0 0 0", rpy="0 0 0")
        geometry = ET.SubElement(element, "geometry")
        ET.SubElement(geometry, "mesh", filename=mesh_filename)
    joint = ET.SubElement(robot, "joint", name=f"{link}_joint", type="fixed")
    ET.SubElement(joint, "parent", link=parent_link)
    ET.SubElement(joint, "child", link=link)
    ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
