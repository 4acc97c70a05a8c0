"""MoveIt PlanningScene files: collision objects, and what the scene says about the robot.

A PlanningScene message as YAML, ``world.collision_objects`` (a bare
``collision_objects`` list is accepted too), each with ``id``, optional ``header.frame_id``
and ``pose``, and ``primitives`` / ``primitive_poses`` and ``meshes`` / ``mesh_poses``.
Primitive ``type`` is the SolidPrimitive number (1 box, 2 sphere, 3 cylinder, 4 cone) or
its name; ``dimensions`` follow SolidPrimitive (box ``[x, y, z]``, sphere ``[r]``,
cylinder and cone ``[height, radius]``). A mesh is a ``resource`` (a path,
``file://`` or ``package://NAME/...``; optional ``dimensions`` as scale) or inline
``vertices`` / ``triangles``. Poses take ``position`` as ``[x, y, z]`` or ``{x, y, z}`` and
``orientation`` as ``[x, y, z, w]`` or ``{x, y, z, w}``. ``fixed_frame_transforms`` place
named frames; every object must be in the scene frame or one of those. The result is a
:class:`safeplan.collision.Scene`; :func:`safeplan.collision.load_scene` dispatches here.

Nothing else in a PlanningScene is dropped silently (docs/formats.md, "MoveIt
PlanningScene: what is honoured, refused and ignored"): an octomap with data, a diff
scene (``is_diff: true``) and a robot base moved by ``multi_dof_joint_state`` are
refused; ``link_padding``, ``link_scale``, ``allowed_collision_matrix`` and
``robot_state.attached_collision_objects`` are validated into a
:class:`~safeplan.collision.scene.RobotContent`, which planning applies to the robot
(:mod:`safeplan.planning.scene_robot`) and which a check without a robot names in a
:class:`~safeplan.errors.SafeplanWarning`.

Numbers are read by :mod:`safeplan.io.values` (docs/formats.md, "Numbers and limits").
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np

from safeplan.collision.scene import (
    AttachedBody,
    CollisionMatrix,
    Obstacle,
    RobotContent,
    Scene,
    pose_matrix,
)
from safeplan.errors import InvalidInputError
from safeplan.geometry.shapes import (
    Box,
    Cone,
    Cylinder,
    Mesh,
    Shape,
    Sphere,
    shape_from_spec,
    validate_mesh_vertices,
)
from safeplan.io.files import is_file
from safeplan.io.values import (
    JOINT_VALUE,
    SIZE,
    Quantity,
    at_field,
    check_count,
    check_keys,
    describe,
    read_integer,
    read_keyed_vector,
    read_mapping,
    read_number,
    read_vector,
    short_repr,
)
from safeplan.tolerances import TOL

__all__ = ["LINK_PADDING", "LINK_SCALE", "check_multi_dof_state", "scene_from_moveit"]


_PLANNING_SCENE_FIELDS = (
    "name",
    "robot_state",
    "robot_model_name",
    "fixed_frame_transforms",
    "allowed_collision_matrix",
    "link_padding",
    "link_scale",
    "object_colors",
    "world",
    "is_diff",
)
_WORLD_FIELDS = ("collision_objects", "octomap")
_OBJECT_FIELDS = (
    "header",
    "id",
    "pose",
    "type",
    "primitives",
    "primitive_poses",
    "meshes",
    "mesh_poses",
    "planes",
    "plane_poses",
    "subframe_names",
    "subframe_poses",
    "operation",
)
#: SolidPrimitive type numbers and names
_PRIMITIVE_TYPES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone", 5: "prism"}
_DIMENSIONS = {"box": 3, "sphere": 1, "cylinder": 2, "cone": 2}
_OPERATIONS = {0: "add", 2: "append"}


def _moveit_pose(value: Any, where: str, field: str) -> np.ndarray:
    if value is None:
        return np.eye(4)
    if not isinstance(value, Mapping):
        raise InvalidInputError(
            f'field "{field}" must be a pose with position and orientation, got {describe(value)}',
            where=where,
        )
    check_keys(value, ("position", "orientation"), at_field(where, field), "key")
    return pose_matrix(
        value.get("position"),
        value.get("orientation"),
        where,
        (f"{field}.position", f"{field}.orientation"),
    )


def _poses(obj: Mapping, key: str, count: int, where: str) -> list[np.ndarray]:
    poses = obj.get(key) or []
    if not isinstance(poses, list):
        raise InvalidInputError(f'field "{key}" must be a list of poses', where=where)
    if len(poses) != count:
        raise InvalidInputError(
            f'field "{key}" has {len(poses)} pose(s) for {count} shape(s)', where=where
        )
    return [_moveit_pose(p, where, f"{key}[{i}]") for i, p in enumerate(poses)]


def _primitive(prim: Any, where: str) -> Shape:
    read_mapping(prim, where, "a primitive")
    check_keys(prim, ("type", "dimensions"), where)
    kind = prim.get("type")
    if isinstance(kind, int) and not isinstance(kind, bool):
        kind = _PRIMITIVE_TYPES.get(kind, kind)
    elif isinstance(kind, str):
        kind = kind.lower()
    names = ", ".join(f"{n} ({k})" for k, n in _PRIMITIVE_TYPES.items() if n in _DIMENSIONS)
    if not isinstance(kind, str) or kind not in _DIMENSIONS:
        raise InvalidInputError(
            f"unsupported primitive type {short_repr(prim.get('type'))} (accepted: {names})",
            where=where,
        )
    order = {"box": "[x, y, z]", "sphere": "[radius]"}.get(kind, "[height, radius]")
    n = _DIMENSIONS[kind]
    arr = read_vector(
        prim.get("dimensions"),
        n,
        at_field(where, "dimensions"),
        SIZE,
        what=f"{n} number{'s' if n > 1 else ''} {order} for a {kind}",
    )
    if kind == "box":
        return Box(cast("tuple[float, float, float]", tuple(float(v) for v in arr)))
    if kind == "sphere":
        return Sphere(float(arr[0]))
    height, radius = (float(v) for v in arr)
    return Cylinder(radius, height) if kind == "cylinder" else Cone(radius, height)


def _resolve_resource(uri: str, base_dir: Path, package_dirs: Sequence[Path], where: str) -> Path:
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        pkg, _, rel = rest.partition("/")
        candidates = [Path(d) / pkg / rel for d in package_dirs]
        base = base_dir.resolve()
        candidates += [a / rel for a in (base, *base.parents) if a.name == pkg]
        for c in candidates:
            if is_file(c):
                return c
        raise InvalidInputError(
            f'cannot resolve mesh "{uri}": no package folder "{pkg}" found (pass its parent '
            "folder as a package dir)",
            where=where,
        )
    p = Path(uri)
    return p if p.is_absolute() else base_dir / p


def _inline_mesh(mesh: Mapping, where: str) -> Mesh:
    verts = mesh.get("vertices")
    tris = mesh.get("triangles")
    if not isinstance(verts, list) or not isinstance(tris, list):
        raise InvalidInputError(
            'an inline mesh needs "vertices" and "triangles" lists', where=where
        )
    check_count(len(verts), TOL.max_mesh_vertices, at_field(where, "vertices"), "vertices")
    # a closed triangle mesh has about two triangles per vertex
    check_count(len(tris), 2 * TOL.max_mesh_vertices, at_field(where, "triangles"), "triangles")
    V = np.array(
        [
            read_keyed_vector(v, ("x", "y", "z"), at_field(where, f"vertices[{i}]"))
            for i, v in enumerate(verts)
        ]
    ).reshape(-1, 3)
    faces = []
    for i, t in enumerate(tris):
        where_t = at_field(where, f"triangles[{i}]")
        idx = t.get("vertex_indices") if isinstance(t, Mapping) else t
        if not isinstance(idx, (list, tuple)) or len(idx) != 3:
            raise InvalidInputError(f"expected 3 vertex indices, got {describe(idx)}", where_t)
        hi = len(V) - 1
        faces.append([read_integer(j, where_t, 0, hi) for j in idx])
    from safeplan.geometry.meshes import _hull_volume_ok

    validate_mesh_vertices(V, where, "the inline mesh")
    if len(V) < 4 or not _hull_volume_ok(V):
        raise InvalidInputError("the inline mesh is flat (its hull has no volume)", where=where)
    return Mesh(V, np.array(faces, dtype=np.int64).reshape(-1, 3), source=where)


def _mesh(mesh: Any, where: str, base_dir: Path, package_dirs: Sequence[Path]) -> Shape:
    read_mapping(mesh, where, "a mesh")
    check_keys(mesh, ("resource", "dimensions", "vertices", "triangles"), where)
    if "resource" in mesh:
        uri = mesh["resource"]
        if not isinstance(uri, str) or not uri:
            raise InvalidInputError(
                f'field "resource" must be a path, got {describe(uri)}', where=where
            )
        scale = mesh.get("dimensions", 1.0)
        if scale is None or (isinstance(scale, list) and not scale):
            scale = 1.0
        spec_scale = scale
        file = _resolve_resource(uri, base_dir, package_dirs, where)
        spec = {"mesh": {"path": str(file), "scale": spec_scale}}
        return shape_from_spec(spec, where, base_dir)
    return _inline_mesh(mesh, where)


def scene_from_moveit(
    doc: Any,
    base_dir: str | Path = ".",
    package_dirs: Sequence[str | Path] = (),
    source: str = "",
    *,
    with_robot: bool = False,
) -> Scene:
    """Read a MoveIt PlanningScene document (already parsed); see the module docstring.

    Args:
        doc: the parsed document.
        base_dir: folder relative mesh paths start from.
        package_dirs: folders for ``package://`` mesh URIs.
        source: the file, for messages.
        with_robot: the caller applies the scene's robot content (link padding and
            scale, allowed collisions, attached objects) to a robot, as planning does.
            When False (a check of the held object alone) and that content would change
            a robot check, a :class:`~safeplan.errors.SafeplanWarning` says it is not
            used.

    Raises:
        InvalidInputError: unknown shapes or fields (naming the object), bad poses,
            objects in unknown frames, empty scene, a non-empty octomap, a diff scene,
            a robot base placed away from the scene origin, malformed robot content.
    """
    base_dir = Path(base_dir)
    pkg_dirs = [Path(d) for d in package_dirs]
    read_mapping(doc, None, "a MoveIt scene", "with 'world'")
    robot_state: Any = None
    if "world" in doc:
        check_keys(doc, _PLANNING_SCENE_FIELDS, "scene", "PlanningScene field")
        if doc.get("is_diff") not in (None, False):
            raise InvalidInputError(
                f"is_diff {describe(doc['is_diff'])}: a diff lists changes to a scene "
                "safeplan does not have (its other obstacles would be missing); save the "
                "full scene (is_diff: false)",
                where='scene, field "is_diff"',
            )
        world = doc["world"]
        read_mapping(world, "scene", 'field "world"')
        check_keys(world, _WORLD_FIELDS, "scene", prefix="world.")
        _check_octomap(world.get("octomap"))
        objects = world.get("collision_objects") or []
        robot_state = doc.get("robot_state")
    else:
        objects = doc.get("collision_objects") or []
    if not isinstance(objects, list):
        raise InvalidInputError("'collision_objects' must be a list", where="scene")
    check_count(len(objects), TOL.max_scene_parts, 'field "collision_objects"', "objects")
    frames = _fixed_frames(doc.get("fixed_frame_transforms"))
    scene_frame: str | None = None
    obstacles = []
    seen: set[str] = set()
    counter = [0]
    for i, obj in enumerate(objects):
        oid, frame, parts, where = _collision_object(
            obj, f"collision object {i}", base_dir, pkg_dirs, counter
        )
        if oid in seen:
            raise InvalidInputError("duplicate object id", where=where)
        seen.add(oid)
        if frame in frames:
            T_frame = frames[frame]
        else:
            if scene_frame is None:
                scene_frame = frame or "world"
            if frame not in (None, scene_frame):
                raise InvalidInputError(
                    f'frame "{frame}" is neither the scene frame "{scene_frame}" nor one of '
                    f"the fixed frames {sorted(frames)}",
                    where=where,
                )
            T_frame = np.eye(4)
        obstacles.append(Obstacle(oid, tuple((shape, T_frame @ T) for shape, T in parts)))
    if not obstacles:
        raise InvalidInputError("the scene has no collision objects", where="scene")
    scene_frame = scene_frame or "world"
    _check_frame_parents(doc.get("fixed_frame_transforms"), scene_frame)
    if "world" in doc:
        content = _robot_content(
            doc,
            source,
            robot_state,
            frames,
            scene_frame,
            tuple(o.name for o in obstacles),
            base_dir,
            pkg_dirs,
            counter,
        )
    else:
        content = None
    scene = Scene(tuple(obstacles), scene_frame, source, content)
    if content is not None and not with_robot:
        note = content.unused_note()
        if note:
            import warnings

            from safeplan.errors import SafeplanWarning

            warnings.warn(f"{source or 'scene'}: {note}", SafeplanWarning, stacklevel=2)
    return scene


def _collision_object(
    obj: Any, where: str, base_dir: Path, pkg_dirs: Sequence[Path], counter: list[int]
) -> tuple[str, str | None, list[tuple[Shape, np.ndarray]], str]:
    """A CollisionObject: its id, header frame (None: unnamed), parts in that frame, label.

    ``counter[0]`` counts the shapes read so far (limited by ``TOL.max_scene_parts``).
    """
    read_mapping(obj, where, "a collision object")
    oid = obj.get("id")
    if not isinstance(oid, str) or not oid.strip():
        raise InvalidInputError('missing or empty field "id"', where=where)
    oid = oid.strip()
    where = f'{where.rsplit(" ", 1)[0]} "{oid}"'
    check_keys(obj, _OBJECT_FIELDS, where)
    op = obj.get("operation", 0)
    op_name: str | None
    if isinstance(op, str):
        op_name = op.lower()
    elif isinstance(op, int) and not isinstance(op, bool):
        op_name = _OPERATIONS.get(op)
    else:
        op_name = None
    if op_name not in ("add", "append"):
        raise InvalidInputError(
            f"operation {describe(op)} is not supported in a scene file "
            "(accepted: add (0), append (2))",
            where=where,
        )
    if obj.get("planes"):
        raise InvalidInputError("planes are not supported (use a thin box)", where=where)
    header = obj.get("header") or {}
    read_mapping(header, where, 'field "header"')
    frame = header.get("frame_id")
    if frame is not None and not isinstance(frame, str):
        raise InvalidInputError(
            f'field "header.frame_id" must be a name, got {describe(frame)}', where
        )
    frame = (frame or "").lstrip("/") or None
    T_obj = _moveit_pose(obj.get("pose"), where, "pose")
    prims = obj.get("primitives") or []
    meshes = obj.get("meshes") or []
    if not isinstance(prims, list) or not isinstance(meshes, list):
        raise InvalidInputError('"primitives" and "meshes" must be lists', where=where)
    counter[0] += len(prims) + len(meshes)
    check_count(counter[0], TOL.max_scene_parts, "scene", "primitives and meshes")
    parts = []
    for k, (prim, T) in enumerate(
        zip(prims, _poses(obj, "primitive_poses", len(prims), where), strict=True)
    ):
        parts.append((_primitive(prim, f"{where}, primitive {k}"), T_obj @ T))
    for k, (mesh, T) in enumerate(
        zip(meshes, _poses(obj, "mesh_poses", len(meshes), where), strict=True)
    ):
        parts.append((_mesh(mesh, f"{where}, mesh {k}", base_dir, pkg_dirs), T_obj @ T))
    if not parts:
        raise InvalidInputError("the object has no primitives or meshes", where=where)
    return oid, frame, parts, where


def _fixed_frames(items: Any) -> dict[str, np.ndarray]:
    if items is None:
        return {}
    if not isinstance(items, list):
        raise InvalidInputError("'fixed_frame_transforms' must be a list", where="scene")
    check_count(len(items), TOL.max_scene_parts, 'field "fixed_frame_transforms"', "frames")
    frames = {}
    for i, tf in enumerate(items):
        where = f"fixed_frame_transforms[{i}]"
        if not isinstance(tf, Mapping) or not isinstance(tf.get("child_frame_id"), str):
            raise InvalidInputError("needs a child_frame_id and a transform", where=where)
        check_keys(tf, ("header", "child_frame_id", "transform"), where)
        t = tf.get("transform") or {}
        read_mapping(t, where, 'field "transform"')
        frames[tf["child_frame_id"].lstrip("/")] = pose_matrix(
            t.get("translation"), t.get("rotation"), where, ("translation", "rotation")
        )
    return frames


def _check_frame_parents(items: Any, scene_frame: str) -> None:
    """Every fixed frame must be given relative to the scene frame (its header, if any)."""
    for i, tf in enumerate(items or []):
        header = tf.get("header") or {}
        where = f"fixed_frame_transforms[{i}]"
        read_mapping(header, where, 'field "header"')
        parent = header.get("frame_id")
        if parent is not None and not isinstance(parent, str):
            raise InvalidInputError(
                f'field "header.frame_id" must be a name, got {describe(parent)}', where
            )
        parent = (parent or "").lstrip("/")
        child = tf["child_frame_id"].lstrip("/")
        if parent and parent != scene_frame:
            raise InvalidInputError(
                f'frame "{child}" is given relative to "{parent}", not to the scene frame '
                f'"{scene_frame}" (chains of fixed frames are not supported: give each '
                "frame's transform from the scene frame)",
                where=where,
            )


def _check_octomap(value: Any) -> None:
    """Refuse an octomap with data (an empty one, as MoveIt dumps carry, passes)."""
    if value is None:
        return
    where = 'scene, field "world.octomap"'
    if not isinstance(value, Mapping):
        raise InvalidInputError(
            f"expected an OctomapWithPose mapping, got {describe(value)}", where
        )
    octomap = value.get("octomap", {})
    if octomap is None:
        return
    read_mapping(octomap, where, 'field "octomap"')
    data = octomap.get("data")
    if data is None or (isinstance(data, (list, str, bytes)) and len(data) == 0):
        return
    raise InvalidInputError(
        "octomaps are not supported: safeplan checks convex shapes; convert the occupied "
        "voxels to collision objects (one box per voxel, or boxes merged over runs of "
        "voxels), or the occupied surface to a mesh, and remove the octomap data",
        where=where,
    )


# ---------------------------------------------------------------------- MoveIt: robot content
#: what a link padding (m) may be
LINK_PADDING = Quantity("a link padding", "link paddings", "m", 0.0, TOL.max_size_m)
#: what a link scale factor may be
LINK_SCALE = Quantity("a link scale", "link scales", "", 0.0, TOL.max_link_scale, low_open=True)

_ROBOT_STATE_FIELDS = (
    "joint_state",
    "multi_dof_joint_state",
    "attached_collision_objects",
    "is_diff",
)
_JOINT_STATE_FIELDS = ("header", "name", "position", "velocity", "effort")
_MULTI_DOF_FIELDS = ("header", "joint_names", "transforms", "twist", "wrench")
_ATTACHED_FIELDS = ("link_name", "object", "touch_links", "weight", "detach_posture")
_ACM_FIELDS = ("entry_names", "entry_values", "default_entry_names", "default_entry_values")


def _robot_content(
    doc: Mapping,
    source: str,
    robot_state: Any,
    frames: Mapping[str, np.ndarray],
    scene_frame: str,
    world_ids: tuple[str, ...],
    base_dir: Path,
    pkg_dirs: Sequence[Path],
    counter: list[int],
) -> RobotContent | None:
    padding = _link_values(doc.get("link_padding"), "link_padding", "padding", LINK_PADDING, 0.0)
    scale = _link_values(doc.get("link_scale"), "link_scale", "scale", LINK_SCALE, 1.0)
    matrix = _collision_matrix(doc.get("allowed_collision_matrix"))
    joints, attached = _robot_state(robot_state, frames, scene_frame, base_dir, pkg_dirs, counter)
    clash = sorted(set(world_ids) & {a.name for a in attached})
    if clash:
        raise InvalidInputError(
            f'object "{clash[0]}" is both a world object and attached to the robot',
            where="scene",
        )
    content = RobotContent(padding, scale, matrix, attached, joints, world_ids, source)
    return None if content.is_empty else content


def _link_values(
    items: Any, field: str, key: str, quantity: Quantity, neutral: float
) -> tuple[tuple[str, float], ...]:
    """``link_padding`` / ``link_scale``: the entries that are not ``neutral``."""
    if items is None:
        return ()
    where = f'scene, field "{field}"'
    if not isinstance(items, list):
        raise InvalidInputError(
            f"expected a list of {{link_name, {key}}}, got {describe(items)}", where
        )
    check_count(len(items), TOL.max_scene_parts, where, "entries")
    out: dict[str, float] = {}
    seen: set[str] = set()
    for i, item in enumerate(items):
        where_i = f'scene, field "{field}[{i}]"'
        if not isinstance(item, Mapping):
            raise InvalidInputError(f"expected {{link_name, {key}}}, got {describe(item)}", where_i)
        check_keys(item, ("link_name", key), where_i, "key")
        link = item.get("link_name")
        if not isinstance(link, str) or not link:
            raise InvalidInputError(
                f'"link_name" must be a link name, got {describe(link)}', where_i
            )
        if link in seen:
            raise InvalidInputError(f"link {link!r} is listed twice", where_i)
        seen.add(link)
        value = read_number(item.get(key), at_field(where_i, key), quantity)
        if value != neutral:
            out[link] = value
    return tuple(out.items())


def _bool(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise InvalidInputError(f"expected true or false, got {describe(value)}", where)
    return value


def _names(value: Any, where: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(n, str) and n for n in value):
        raise InvalidInputError(f"expected a list of names, got {describe(value)}", where)
    check_count(len(value), TOL.max_scene_parts, where, "names")
    dup = [n for k, n in enumerate(value) if n in value[:k]]
    if dup:
        raise InvalidInputError(f"name {dup[0]!r} is listed twice", where)
    return value


def _collision_matrix(acm: Any) -> CollisionMatrix | None:
    """An AllowedCollisionMatrix (rows as ``{enabled: [...]}`` or plain lists of booleans)."""
    if acm is None:
        return None
    where = 'scene, field "allowed_collision_matrix'
    read_mapping(acm, where + '"', "the matrix")
    check_keys(acm, _ACM_FIELDS, where + '"', "key")
    names = _names(acm.get("entry_names") or [], where + '.entry_names"')
    rows = acm.get("entry_values") or []
    if not isinstance(rows, list) or len(rows) != len(names):
        got = len(rows) if isinstance(rows, list) else describe(rows)
        raise InvalidInputError(
            f"expected {len(names)} rows (one per entry name), got {got}",
            where + '.entry_values"',
        )
    matrix = []
    for i, row in enumerate(rows):
        where_i = f'{where}.entry_values[{i}]"'
        if isinstance(row, Mapping):
            check_keys(row, ("enabled",), where_i, "key")
            row = row.get("enabled")
        if not isinstance(row, list) or len(row) != len(names):
            raise InvalidInputError(
                f"expected {len(names)} booleans (one per entry name), got {describe(row)}",
                where_i,
            )
        matrix.append([_bool(v, f'{where}.entry_values[{i}][{j}]"') for j, v in enumerate(row)])
    allowed: set[frozenset[str]]
    checked: set[frozenset[str]]
    allowed, checked = set(), set()
    for i, a in enumerate(names):
        for j in range(i + 1, len(names)):
            if matrix[i][j] != matrix[j][i]:
                raise InvalidInputError(
                    f"the matrix is not symmetric: {a!r} - {names[j]!r} is "
                    f"{matrix[i][j]} in row {i} but {matrix[j][i]} in row {j}",
                    where + '.entry_values"',
                )
            (allowed if matrix[i][j] else checked).add(frozenset((a, names[j])))
    dnames = _names(acm.get("default_entry_names") or [], where + '.default_entry_names"')
    dvalues = acm.get("default_entry_values") or []
    if not isinstance(dvalues, list) or len(dvalues) != len(dnames):
        raise InvalidInputError(
            f"expected {len(dnames)} booleans (one per default entry name), got "
            f"{describe(dvalues)}",
            where + '.default_entry_values"',
        )
    defaults = tuple(
        (n, _bool(v, f'{where}.default_entry_values[{k}]"'))
        for k, (n, v) in enumerate(zip(dnames, dvalues, strict=True))
    )
    every = tuple(dict.fromkeys([*names, *dnames]))
    return CollisionMatrix(every, frozenset(allowed), frozenset(checked), defaults)


def _robot_state(
    state: Any,
    frames: Mapping[str, np.ndarray],
    scene_frame: str,
    base_dir: Path,
    pkg_dirs: Sequence[Path],
    counter: list[int],
) -> tuple[tuple[tuple[str, float], ...], tuple[AttachedBody, ...]]:
    """``robot_state``: its joint values and attached objects (other fields validated)."""
    if state is None:
        return (), ()
    where = 'scene, field "robot_state'
    if not isinstance(state, Mapping):
        raise InvalidInputError(
            f"expected a RobotState mapping, got {describe(state)}", where + '"'
        )
    check_keys(state, _ROBOT_STATE_FIELDS, where + '"', "key")
    if state.get("is_diff") not in (None, False):
        raise InvalidInputError(
            "a robot state diff (is_diff: true) is relative to a state safeplan does not have",
            where + '.is_diff"',
        )
    joints = _joint_state(state.get("joint_state"), where + '.joint_state"')
    check_multi_dof_state(state.get("multi_dof_joint_state"), where + '.multi_dof_joint_state"')
    items = state.get("attached_collision_objects") or []
    if not isinstance(items, list):
        raise InvalidInputError(
            f"expected a list, got {describe(items)}", where + '.attached_collision_objects"'
        )
    check_count(len(items), TOL.max_scene_parts, where + '.attached_collision_objects"', "objects")
    attached = []
    seen: set[str] = set()
    for i, item in enumerate(items):
        body = _attached(item, i, frames, scene_frame, base_dir, pkg_dirs, counter)
        if body.name in seen:
            raise InvalidInputError("duplicate attached object id", where=body.where)
        seen.add(body.name)
        attached.append(body)
    return joints, tuple(attached)


def _joint_state(js: Any, where: str) -> tuple[tuple[str, float], ...]:
    if js is None:
        return ()
    if not isinstance(js, Mapping):
        raise InvalidInputError(f"expected a JointState mapping, got {describe(js)}", where)
    check_keys(js, _JOINT_STATE_FIELDS, where, "key")
    names = _names(js.get("name") or [], where[:-1] + '.name"')
    positions = js.get("position") or []
    if not isinstance(positions, list) or len(positions) != len(names):
        raise InvalidInputError(f"{len(names)} names but {describe(positions)} as positions", where)
    return tuple(
        (n, read_number(v, f'{where[:-1]}.position[{k}]"', JOINT_VALUE))
        for k, (n, v) in enumerate(zip(names, positions, strict=True))
    )


def check_multi_dof_state(state: Any, where: str) -> None:
    """Validate a MultiDOFJointState: a virtual joint may only keep the base at the origin.

    safeplan's robot base is the origin of the scene (world) frame; a non-identity
    transform would move the whole robot, so it is refused rather than ignored.

    Raises:
        InvalidInputError: malformed, or a transform other than the identity.
    """
    if state is None:
        return
    if not isinstance(state, Mapping):
        raise InvalidInputError(
            f"expected a MultiDOFJointState mapping, got {describe(state)}", where
        )
    check_keys(state, _MULTI_DOF_FIELDS, where, "key")
    names = state.get("joint_names") or []
    transforms = state.get("transforms") or []
    if not isinstance(names, list) or not isinstance(transforms, list):
        raise InvalidInputError("'joint_names' and 'transforms' must be lists", where)
    for k, t in enumerate(transforms):
        where_k = f'{where[:-1]}.transforms[{k}]"'
        if not isinstance(t, Mapping):
            raise InvalidInputError(f"expected a transform, got {describe(t)}", where_k)
        T = pose_matrix(
            t.get("translation"), t.get("rotation"), where_k, ("translation", "rotation")
        )
        if not np.allclose(T, np.eye(4), rtol=0.0, atol=TOL.rotation):
            joint = names[k] if k < len(names) else f"joint {k}"
            raise InvalidInputError(
                f"{joint!s} places the robot's base away from the world origin; safeplan puts "
                "the base at the scene frame's origin: express the scene in the robot's base "
                "frame (identity transform)",
                where_k,
            )


def _attached(
    item: Any,
    i: int,
    frames: Mapping[str, np.ndarray],
    scene_frame: str,
    base_dir: Path,
    pkg_dirs: Sequence[Path],
    counter: list[int],
) -> AttachedBody:
    where = f"attached collision object {i}"
    if not isinstance(item, Mapping):
        raise InvalidInputError(
            f"expected an AttachedCollisionObject mapping, got {describe(item)}", where
        )
    check_keys(item, _ATTACHED_FIELDS, where, "key")
    link = item.get("link_name")
    if not isinstance(link, str) or not link.strip("/"):
        raise InvalidInputError(f'"link_name" must be a link name, got {describe(link)}', where)
    link = link.lstrip("/")
    oid, frame, parts, where = _collision_object(
        item.get("object"), where, base_dir, pkg_dirs, counter
    )
    if frame is None:
        raise InvalidInputError(
            'field "object.header.frame_id" is needed: the frame its pose is in (usually '
            f'the link "{link}")',
            where,
        )
    touch = item.get("touch_links") or []
    if not isinstance(touch, list) or not all(isinstance(t, str) and t for t in touch):
        raise InvalidInputError(
            f'"touch_links" must be a list of link names, got {describe(touch)}', where
        )
    weight = item.get("weight")
    if weight is not None:
        read_number(weight, at_field(where, "weight"), Quantity("a weight", "weights", "kg", 0.0))
    posture = item.get("detach_posture")
    if posture is not None and not isinstance(posture, Mapping):
        raise InvalidInputError(
            f'"detach_posture" must be a JointTrajectory mapping, got {describe(posture)}', where
        )
    if frame == link:
        T_scene_frame = None
    elif frame in frames:
        T_scene_frame = frames[frame]
    elif frame == scene_frame:
        T_scene_frame = np.eye(4)
    else:
        T_scene_frame = None  # a robot frame: resolved with the robot
    return AttachedBody(
        oid, link, frame, tuple(parts), T_scene_frame, tuple(dict.fromkeys(touch)), where
    )
