"""The robot as a MoveIt PlanningScene configures it (padding, allowed collisions, attachments).

A MoveIt scene says things about the robot as well as the world (a ``RobotContent``
of the collision stage read from the scene file, taken here as plain values).
:func:`configure_robot` applies them to a
:class:`~safeplan.planning.robot_model.RobotModel`, giving a new model that the checkers
use like any other:

- ``link_padding`` / ``link_scale``: every collision geometry of the link (and of the
  objects attached to it, as MoveIt does) is scaled about its own origin (a mesh about
  the mean of its vertices), then grown by the padding. The grown piece contains the
  Minkowski sum of the scaled shape and a ball of that radius
  (:func:`safeplan.planning.bodies.scaled_padded_piece`): conservative.
- ``allowed_collision_matrix``: MoveIt's lookup (an explicit entry, else the default
  entries, else nothing said) decides each pair of robot bodies (links and attached
  objects) and each robot body vs world object id. Allowed pairs are not checked;
  pairs the matrix marks as not allowed are checked even where the SRDF would skip
  them; pairs it says nothing about keep the SRDF's verdict. The held object of a
  task (the part whose pose is uncertain) has no name in the matrix and is never
  exempted: an entry of its holding link applies to the link's own geometry only.
- ``robot_state.attached_collision_objects``: each object's shapes become pieces of
  its link's body. They are checked against the scene, against the robot's other
  links (not against ``link_name`` nor its ``touch_links``) and against the held
  object. A pose in another frame than the link is placed with the scene's
  ``robot_state.joint_state``, which must then set every joint.

Bodies that move rigidly together (same joint) cannot change their distance: a
checked pair of those is tested once here, and an overlap is an error naming the two.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from safeplan.adapters import fcl_
from safeplan.errors import InvalidInputError, PlanningError
from safeplan.geometry.shapes import Mesh, Shape
from safeplan.planning.bodies import Piece, scaled_padded_piece
from safeplan.planning.robot_model import LinkPiece, RobotModel

__all__ = ["configure_robot"]


def configure_robot(robot: RobotModel, content) -> RobotModel:
    """``robot`` (its :attr:`~RobotModel.base`) configured by a scene's robot content.

    Args:
        robot: the robot; any earlier configuration is replaced (``robot.base`` is used).
        content: the scene's robot content (a ``RobotContent`` of the collision stage,
            plain values read attribute by attribute) or None.

    Returns:
        ``robot`` itself when ``content`` is None or changes nothing, else a new model.

    Raises:
        InvalidInputError: names (links, touch links, matrix entries, frames) the robot
            and the scene do not have; joint values missing to place an attached object.
        PlanningError: a checked pair of bodies that move rigidly together overlaps.
    """
    if content is None or content.is_empty:
        return robot
    base = robot.base
    where = content.source or "scene"
    links = set(base.link_names)
    listing = ", ".join(base.link_names)
    padding = dict(content.link_padding)
    scale = dict(content.link_scale)
    for field, entries in (("link_padding", padding), ("link_scale", scale)):
        for link in entries:
            if link not in links:
                raise InvalidInputError(
                    f"link {link!r} is not a link of robot {base.name!r}; links: {listing}",
                    where=f'{where}: field "{field}"',
                )
    attached_ids = [a.name for a in content.attached]
    for a in content.attached:
        if a.link not in links:
            raise InvalidInputError(
                f'"link_name" {a.link!r} is not a link of robot {base.name!r}; links: {listing}',
                where=f"{where}: {a.where}",
            )
        bad = [t for t in a.touch_links if t not in links]
        if bad:
            raise InvalidInputError(
                f'"touch_links" names {bad[0]!r}, not a link of robot {base.name!r}; '
                f"links: {listing}",
                where=f"{where}: {a.where}",
            )
    matrix = content.collision_matrix
    if matrix is not None:
        known = links | set(attached_ids) | set(content.world_ids)
        unknown = [n for n in matrix.names if n not in known]
        if unknown:
            raise InvalidInputError(
                f"entry {unknown[0]!r} names no link of robot {base.name!r}, no world object "
                f"and no attached object (world objects: {', '.join(content.world_ids)}; "
                f"links: {listing})",
                where=f'{where}: field "allowed_collision_matrix"',
            )

    geometries = base._kin.geometries
    pieces: list[LinkPiece] = []
    for lp, g in zip(base.pieces, geometries, strict=True):
        s, pad = scale.get(lp.link, 1.0), padding.get(lp.link, 0.0)
        if s == 1.0 and pad == 0.0:
            pieces.append(lp)
            continue
        piece = scaled_padded_piece(g.shape, s, pad, g.mesh_centroid)
        pieces.append(
            LinkPiece(lp.name, lp.link, lp.joint, g.T_joint_geometry @ piece.T_frame_piece, piece)
        )
    n_links = len(pieces)
    touch: dict[str, set[str]] = {}
    for a in content.attached:
        touch[a.name] = {a.link, *a.touch_links}
        T_link_frame = _link_from_frame(base, a, content, where)
        info = base.frame(a.link)
        s, pad = scale.get(a.link, 1.0), padding.get(a.link, 0.0)
        k = 0
        for shape, T_frame_part in a.parts:
            for piece in _shape_pieces(shape, s, pad):
                T = info.T_joint_frame @ T_link_frame @ T_frame_part @ piece.T_frame_piece
                pieces.append(LinkPiece(f"{a.name}_{k}", a.link, info.joint, T, piece, a.name))
                k += 1

    def verdict(a: str, b: str) -> bool | None:
        return None if matrix is None else matrix.lookup(a, b)

    srdf = {frozenset(p) for p in base.self_pairs}
    pairs: list[tuple[int, int]] = []
    for i in range(len(pieces)):
        for j in range(i + 1, len(pieces)):
            a, b = pieces[i], pieces[j]
            if a.body == b.body:
                continue
            if a.is_attached and b.body in touch[a.body]:
                continue
            if b.is_attached and a.body in touch[b.body]:
                continue
            allowed = verdict(a.body, b.body)
            if allowed is True:
                continue
            if allowed is None and j < n_links:
                if frozenset((i, j)) in srdf:
                    pairs.append((i, j))
                continue
            if a.joint == b.joint:
                _check_rigid(a, b, where)
                continue
            pairs.append((i, j))

    contacts, checked = set(), set()
    if matrix is not None:
        for body in dict.fromkeys(p.body for p in pieces):
            for wid in content.world_ids:
                allowed = matrix.lookup(body, wid)
                if allowed is True:
                    contacts.add((body, wid))
                elif allowed is False:
                    checked.add((body, wid))
    return base._configured(pieces, pairs, frozenset(contacts), frozenset(checked))


def _link_from_frame(base: RobotModel, a, content, where: str) -> np.ndarray:
    """(4, 4) pose of the attached object's frame in its link's frame."""
    if a.frame == a.link:
        return np.eye(4)
    robot_frame = a.frame in base._frames
    if not robot_frame and a.T_scene_frame is None:
        raise InvalidInputError(
            f'"object.header.frame_id" {a.frame!r} is neither its link {a.link!r}, a frame '
            "of the robot, the scene frame nor a fixed frame of the scene",
            where=f"{where}: {a.where}",
        )
    values: Mapping[str, float] = dict(content.joint_state)
    missing = [j for j in base.joint_names if j not in values]
    if missing:
        raise InvalidInputError(
            f"the object's pose is given in frame {a.frame!r}, not in its link {a.link!r}: "
            "placing it needs the robot's configuration, and robot_state.joint_state does "
            f"not set joint(s) {missing} (give the pose in the link frame, or the joint "
            "values)",
            where=f"{where}: {a.where}",
        )
    q = np.array([values[j] for j in base.joint_names])
    why = base.limit_violation(q)
    if why:
        raise InvalidInputError(
            f"robot_state.joint_state, used to place the object: {why}",
            where=f"{where}: {a.where}",
        )
    T_world_link = base.frame_pose(q, a.link)
    T_world_frame = base.frame_pose(q, a.frame) if robot_frame else a.T_scene_frame
    return np.linalg.inv(T_world_link) @ T_world_frame


def _shape_pieces(shape: Shape, scale: float, pad: float) -> list[Piece]:
    """Convex FCL pieces of a geometry shape, scaled then padded as MoveIt does.

    A mesh scales about the mean of its vertices, each of its convex pieces alike.
    """
    if isinstance(shape, Mesh):
        centre = shape.vertices.mean(axis=0)
        if shape.is_convex:
            return [scaled_padded_piece(shape, scale, pad, centre)]
        return [
            scaled_padded_piece(Mesh.from_points(v), scale, pad, centre)
            for v in shape.convex_pieces()
        ]
    return [scaled_padded_piece(shape, scale, pad)]


def _check_rigid(a: LinkPiece, b: LinkPiece, where: str) -> None:
    """Two checked bodies on one joint: an overlap holds at every configuration."""
    if b.is_attached and not a.is_attached:
        a, b = b, a
    oa = fcl_.collision_object(a.piece.geometry, a.T_joint_piece)
    ob = fcl_.collision_object(b.piece.geometry, b.T_joint_piece)
    if fcl_.signed_distance(oa, ob) <= 0.0:
        raise PlanningError(
            f"{where}: {_body_words(a)} overlaps {_body_words(b)}, which moves rigidly with "
            "it, so every configuration collides: allow the pair in the "
            "allowed_collision_matrix (or list the link in touch_links) if the contact is "
            "intended"
        )


def _body_words(p: LinkPiece) -> str:
    if p.is_attached:
        return f"attached object {p.body!r} (on link {p.link!r})"
    return f"link {p.link!r}"
