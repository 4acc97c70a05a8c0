"""Scenes: obstacles with shapes and poses in one frame, and safeplan's scene file format.

Format reference: docs/margins.md, section "Scene files". Validation happens where the
data enter (here for safeplan scenes, :mod:`safeplan.io.moveit` for MoveIt
PlanningScenes); everything downstream trusts a :class:`Scene`.

safeplan format::

    {"frame": "world",
     "obstacles": [{"name": "shelf", "box": {"size": [0.6, 0.3, 0.02]},
                    "position": [0.5, 0, 0.4], "quaternion": [0, 0, 0, 1]}]}

Each obstacle has a unique ``name``, exactly one shape key (``box``, ``sphere``,
``cylinder``, ``cone``, ``capsule``, ``mesh``; fields as in
:func:`safeplan.geometry.shape_from_spec`), an optional ``position`` (metres, default 0)
and an optional unit ``quaternion`` in the order ``(x, y, z, w)`` (default identity).

:func:`load_scene` reads either format: a document with ``world`` (or a bare
``collision_objects`` list) is a MoveIt PlanningScene. What a MoveIt scene says about the
robot (link padding and scale, allowed collisions, attached objects) is kept as plain
values in :class:`RobotContent`, which planning applies to the robot
(:meth:`safeplan.planning.RobotModel.with_scene`).

Numbers are read by :mod:`safeplan.io.values` in both formats: numbers only (no
booleans, no strings), finite, positions and vertices within ``TOL.max_coordinate_m``,
sizes within ``[TOL.min_size_m, TOL.max_size_m]``, quaternions normalised without
overflow, vertex indices integers; a scene holds at most ``TOL.max_scene_parts``
objects and shapes (docs/formats.md, "Numbers and limits").
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from safeplan.collision.sensed import SensedObstacle, sense_obstacle
from safeplan.errors import InvalidInputError
from safeplan.geometry.obstacle import Obstacle
from safeplan.geometry.shapes import SHAPE_KINDS, Shape, shape_from_spec
from safeplan.io.values import (
    NUMBER,
    at_field,
    check_count,
    check_keys,
    describe,
    read_keyed_vector,
    unit_vector,
)
from safeplan.tolerances import TOL

__all__ = [
    "AttachedBody",
    "CollisionMatrix",
    "Obstacle",
    "RobotContent",
    "Scene",
    "load_scene",
    "pose_matrix",
    "scene_from_dict",
]


@dataclass(frozen=True, eq=False)
class Scene:
    """Obstacles in one scene frame.

    Attributes:
        obstacles: the obstacles (at least one, unique names).
        frame: name of the scene frame.
        source: file the scene came from (or a description).
        sensed: the obstacles located by sensing (:mod:`safeplan.collision.sensed`):
            their nominal geometry, pose bounds and margins. Their entries in
            ``obstacles`` are their swept hulls, which contain them at every pose
            their data allow.
        robot_content: what a MoveIt scene says about the robot (link padding and
            scale, allowed collisions, attached objects), applied when planning
            (:meth:`safeplan.planning.RobotModel.with_scene`); None for safeplan scenes
            and MoveIt scenes without any.
    """

    obstacles: tuple[Obstacle, ...]
    frame: str = "world"
    source: str = ""
    robot_content: RobotContent | None = None
    sensed: tuple[SensedObstacle, ...] = ()

    def __post_init__(self) -> None:
        names = {o.name for o in self.obstacles}
        for s in self.sensed:
            if s.name not in names:
                raise InvalidInputError(
                    f'sensed obstacle "{s.name}" is not one of the scene\'s obstacles', "Scene"
                )

    def sensed_obstacle(self, name: str) -> SensedObstacle | None:
        """The :class:`~safeplan.collision.SensedObstacle` called ``name``, or None."""
        for s in self.sensed:
            if s.name == name:
                return s
        return None

    def with_inflation(self, mode: str) -> Scene:
        """The scene with each sensed obstacle as its geometry in inflation ``mode``.

        ``"swept"`` is the scene itself (its sensed obstacles already are their swept
        hulls); ``"padding"`` grows their nominal shapes by their scalar pads; ``"none"``
        puts them at their nominal poses (their uncertainty ignored: for comparisons).
        """
        if not self.sensed or mode == "swept":
            return self
        return self._replaced({s.name: s.inflated(mode) for s in self.sensed})

    def at_poses(self, poses: dict[str, np.ndarray]) -> Scene:
        """The scene with sensed obstacles at given poses (their own shapes; a re-check).

        Args:
            poses: obstacle name -> (4, 4) pose in the scene frame; sensed obstacles not
                named stay as they are.

        Raises:
            InvalidInputError: a name that is not a sensed obstacle of the scene.
        """
        out = {}
        for name, T in poses.items():
            s = self.sensed_obstacle(name)
            if s is None:
                raise InvalidInputError(f'no sensed obstacle "{name}"', "Scene.at_poses")
            out[name] = s.at_pose(T)
        return self._replaced(out)

    def _replaced(self, by_name: dict[str, Obstacle]) -> Scene:
        from dataclasses import replace

        obstacles = tuple(by_name.get(o.name, o) for o in self.obstacles)
        sensed = tuple(s for s in self.sensed if s.name not in by_name)
        return replace(self, obstacles=obstacles, sensed=sensed)

    def obstacle(self, name: str) -> Obstacle:
        """The obstacle called ``name``.

        Raises:
            InvalidInputError: no such obstacle.
        """
        for o in self.obstacles:
            if o.name == name:
                return o
        names = ", ".join(o.name for o in self.obstacles)
        raise InvalidInputError(f'no obstacle "{name}" (the scene has: {names})')


# ---------------------------------------------------------------------- poses
def _quaternion_matrix(q: np.ndarray, where: str, field: str) -> np.ndarray:
    if not float(np.max(np.abs(q))) > TOL.zero:
        raise InvalidInputError(
            "a zero quaternion is no rotation (the identity is [0, 0, 0, 1])",
            where=at_field(where, field),
        )
    x, y, z, w = unit_vector(q, at_field(where, field))
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def pose_matrix(
    position: Any = None,
    quaternion: Any = None,
    where: str = "pose",
    fields: tuple[str, str] = ("position", "quaternion"),
) -> np.ndarray:
    """(4, 4) transform from a position (3,) and a quaternion ``(x, y, z, w)``.

    Either may be None (zero, identity). Lists or ``{x, y, z[, w]}`` mappings. The
    quaternion need not be unit (it is normalised without overflow).

    Raises:
        InvalidInputError: not numbers, wrong length, non-finite, a position beyond
            ``TOL.max_coordinate_m``, a zero quaternion.
    """
    T = np.eye(4)
    if position is not None:
        T[:3, 3] = read_keyed_vector(position, ("x", "y", "z"), at_field(where, fields[0]))
    if quaternion is not None:
        q = read_keyed_vector(quaternion, ("x", "y", "z", "w"), at_field(where, fields[1]), NUMBER)
        T[:3, :3] = _quaternion_matrix(q, where, fields[1])
    return T


# ---------------------------------------------------------------------- loading
def load_scene(
    path: str | Path, package_dirs: Sequence[str | Path] = (), *, with_robot: bool = False
) -> Scene:
    """Load a scene file (safeplan JSON/YAML or MoveIt PlanningScene YAML).

    Args:
        path: the file; ``.json`` is read as JSON, anything else as YAML.
        package_dirs: folders that ``package://NAME/...`` mesh URIs resolve in
            (``<dir>/NAME/...``); an ancestor folder of the scene file named ``NAME``
            is also tried.
        with_robot: the caller applies the scene's robot content to a robot (see
            :func:`safeplan.io.moveit.scene_from_moveit`); when False, content that would
            change a robot check is named in a :class:`~safeplan.errors.SafeplanWarning`.

    Raises:
        InvalidInputError: malformed file, unknown format, shape or field (the
            message names the object), empty scene.
    """
    from safeplan.io.files import read_document

    path = Path(path)
    doc = read_document(path)
    where = str(path)
    try:
        if isinstance(doc, Mapping) and ("world" in doc or "collision_objects" in doc):
            from safeplan.io.moveit import scene_from_moveit

            return scene_from_moveit(
                doc, path.parent, package_dirs, source=where, with_robot=with_robot
            )
        return scene_from_dict(doc, path.parent, source=where)
    except InvalidInputError as exc:
        if exc.where and exc.where.startswith(where):
            raise
        raise InvalidInputError(str(exc), where=where) from exc


_SCENE_FIELDS = ("frame", "obstacles", "name", "description")
_OBSTACLE_FIELDS = ("name", "position", "quaternion", "sensing")


def scene_from_dict(doc: Any, base_dir: str | Path = ".", source: str = "") -> Scene:
    """Validate a safeplan scene document (already parsed); see the module docstring.

    Raises:
        InvalidInputError: naming the obstacle and field.
    """
    if not isinstance(doc, Mapping):
        raise InvalidInputError(
            "a scene must be a mapping with an 'obstacles' list (or a MoveIt PlanningScene "
            "with 'world.collision_objects')"
        )
    check_keys(doc, _SCENE_FIELDS, "scene", note="a MoveIt scene has 'world'")
    items = doc.get("obstacles")
    if not isinstance(items, list):
        raise InvalidInputError("'obstacles' must be a list", where="scene")
    if not items:
        raise InvalidInputError("the scene has no obstacles", where="scene")
    check_count(len(items), TOL.max_scene_parts, 'field "obstacles"', "obstacles")
    obstacles: list[Obstacle | None] = []
    pending: list[tuple[int, str, Shape | None, Any, str]] = []
    seen: set[str] = set()
    for i, item in enumerate(items):
        where = f"obstacle {i}"
        if not isinstance(item, Mapping):
            raise InvalidInputError(
                f"an obstacle must be a mapping, got {describe(item)}", where=where
            )
        name = item.get("name")
        if not isinstance(name, str) or not name:
            raise InvalidInputError('missing or empty field "name"', where=where)
        where = f'obstacle "{name}"'
        if name in seen:
            raise InvalidInputError("duplicate obstacle name", where=where)
        seen.add(name)
        kinds = [k for k in item if k in SHAPE_KINDS]
        check_keys(item, (*_OBSTACLE_FIELDS, *SHAPE_KINDS), where)
        sensing = item.get("sensing")
        if len(kinds) > 1 or (not kinds and sensing is None):
            raise InvalidInputError(
                f"an obstacle needs exactly one shape ({', '.join(SHAPE_KINDS)}), got "
                f"{kinds or 'none'}",
                where=where,
            )
        shape = (
            shape_from_spec({kinds[0]: item[kinds[0]]}, where, Path(base_dir)) if kinds else None
        )
        if sensing is not None:
            fixed = [k for k in ("position", "quaternion") if k in item]
            if fixed:
                raise InvalidInputError(
                    f"a sensed obstacle's pose comes from its sensing data: drop "
                    f"{' and '.join(fixed)}",
                    where=at_field(where, fixed[0]),
                )
            pending.append((i, name, shape, sensing, where))
            obstacles.append(None)
            continue
        assert shape is not None
        T = pose_matrix(item.get("position"), item.get("quaternion"), where)
        obstacles.append(Obstacle(name, ((shape, T),)))
    frame = doc.get("frame", "world")
    if not isinstance(frame, str) or not frame:
        raise InvalidInputError(
            f'field "frame" must be a name, got {describe(frame)}', where="scene"
        )
    sensed = []
    for i, name, shape, sensing, where in pending:
        s = sense_obstacle(name, shape, _sensing_path(sensing, base_dir, where), frame, where)
        sensed.append(s)
        obstacles[i] = s.inflated("swept")
    return Scene(tuple(o for o in obstacles if o is not None), frame, source, sensed=tuple(sensed))


def _sensing_path(value: Any, base_dir: str | Path, where: str) -> Path:
    """The sensing file of an obstacle (relative to the scene file's folder)."""
    if not isinstance(value, str) or not value:
        raise InvalidInputError(
            f"expected the path of a scenario file, got {describe(value)}",
            where=at_field(where, "sensing"),
        )
    path = Path(value)
    if not path.is_absolute():
        path = Path(base_dir) / path
    if not path.is_file():
        raise InvalidInputError(f"no such file: {path}", where=at_field(where, "sensing"))
    return path


# ---------------------------------------------------------------------- robot content (MoveIt)
@dataclass(frozen=True, eq=False)
class CollisionMatrix:
    """A MoveIt AllowedCollisionMatrix: which pairs of named bodies may touch.

    Names are robot links, world object ids and attached object ids. MoveIt's lookup:
    an explicit entry for the pair decides; else the two names' default entries (a
    pair is allowed only if every default found allows it); else nothing is said.

    Attributes:
        names: every name the matrix mentions (entries, then defaults).
        allowed: pairs (frozensets of two names) explicitly allowed to collide.
        checked: pairs explicitly not allowed to collide.
        defaults: ``(name, allowed)`` default entries.
    """

    names: tuple[str, ...]
    allowed: frozenset
    checked: frozenset
    defaults: tuple[tuple[str, bool], ...] = ()

    def lookup(self, a: str, b: str) -> bool | None:
        """True (allowed), False (must be checked) or None (the matrix says nothing)."""
        pair = frozenset((a, b))
        if pair in self.allowed:
            return True
        if pair in self.checked:
            return False
        found = [v for n, v in self.defaults if n in (a, b)]
        return all(found) if found else None

    @property
    def allows_anything(self) -> bool:
        """Whether any pair may collide (explicitly or by a default entry)."""
        return bool(self.allowed) or any(v for _, v in self.defaults)


@dataclass(frozen=True, eq=False)
class AttachedBody:
    """An AttachedCollisionObject of the scene's robot state.

    Attributes:
        name: the object id.
        link: the robot link that carries it.
        frame: the frame its pose is given in (``object.header.frame_id``).
        parts: ``(shape, T_frame_part)`` pairs in that frame.
        T_scene_frame: (4, 4) pose of ``frame`` in the scene frame when ``frame`` is the
            scene frame or a fixed frame; None when it should be a robot frame.
        touch_links: links allowed to touch it (its own link always may).
        where: its place in the file, for messages.
    """

    name: str
    link: str
    frame: str
    parts: tuple[tuple[Shape, np.ndarray], ...]
    T_scene_frame: np.ndarray | None
    touch_links: tuple[str, ...]
    where: str


@dataclass(frozen=True, eq=False)
class RobotContent:
    """What a MoveIt PlanningScene says about the robot rather than the world.

    Attributes:
        link_padding: ``(link, padding_m)`` entries with a non-zero padding.
        link_scale: ``(link, scale)`` entries with a scale other than 1.
        collision_matrix: the allowed collision matrix, or None.
        attached: the attached collision objects.
        joint_state: ``(joint, value)`` of ``robot_state.joint_state`` (used only to
            place attached objects given in a frame other than their link).
        world_ids: ids of the scene's world objects (names the matrix may use).
        source: the scene file, for messages.
    """

    link_padding: tuple[tuple[str, float], ...] = ()
    link_scale: tuple[tuple[str, float], ...] = ()
    collision_matrix: CollisionMatrix | None = None
    attached: tuple[AttachedBody, ...] = ()
    joint_state: tuple[tuple[str, float], ...] = ()
    world_ids: tuple[str, ...] = ()
    source: str = ""

    @property
    def is_empty(self) -> bool:
        """True when applying it to a robot changes nothing."""
        m = self.collision_matrix
        return not (
            self.link_padding
            or self.link_scale
            or self.attached
            or (m is not None and (m.allowed or m.checked or m.defaults))
        )

    def unused_note(self) -> str:
        """One line saying what a check without the robot leaves unused ("" if nothing)."""
        items = []
        if self.link_padding:
            items.append(f"link_padding ({len(self.link_padding)} links)")
        if self.link_scale:
            items.append(f"link_scale ({len(self.link_scale)} links)")
        if self.collision_matrix is not None and self.collision_matrix.allows_anything:
            items.append("allowed_collision_matrix")
        if self.attached:
            names = ", ".join(a.name for a in self.attached)
            items.append(f"attached_collision_objects ({names})")
        if not items:
            return ""
        verb = "apply" if len(items) > 1 else "applies"
        return (
            f"{', '.join(items)} {verb} to the robot and not to a check without one "
            "(plan a task with this scene to use it)"
        )
