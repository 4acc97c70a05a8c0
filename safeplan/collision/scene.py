"""Scene files: obstacles with shapes and poses (safeplan JSON/YAML, MoveIt PlanningScene YAML).

Format reference: docs/margins.md, section "Scene files". Validation happens here,
where the data enter; everything downstream trusts a :class:`Scene`.

safeplan format::

    {"frame": "world",
     "obstacles": [{"name": "shelf", "box": {"size": [0.6, 0.3, 0.02]},
                    "position": [0.5, 0, 0.4], "quaternion": [0, 0, 0, 1]}]}

Each obstacle has a unique ``name``, exactly one shape key (``box``, ``sphere``,
``cylinder``, ``cone``, ``capsule``, ``mesh``; fields as in
:func:`safeplan.geometry.shape_from_spec`), an optional ``position`` (metres, default 0)
and an optional unit ``quaternion`` in the order ``(x, y, z, w)`` (default identity).

MoveIt format: a PlanningScene message as YAML, ``world.collision_objects`` (a bare
``collision_objects`` list is accepted too), each with ``id``, optional ``header.frame_id``
and ``pose``, and ``primitives`` / ``primitive_poses`` and ``meshes`` / ``mesh_poses``.
Primitive ``type`` is the SolidPrimitive number (1 box, 2 sphere, 3 cylinder, 4 cone) or
its name; ``dimensions`` follow SolidPrimitive (box ``[x, y, z]``, sphere ``[r]``,
cylinder and cone ``[height, radius]``). A mesh is a ``resource`` (a path,
``file://`` or ``package://NAME/...``; optional ``dimensions`` as scale) or inline
``vertices`` / ``triangles``. Poses take ``position`` as ``[x, y, z]`` or ``{x, y, z}`` and
``orientation`` as ``[x, y, z, w]`` or ``{x, y, z, w}``. ``fixed_frame_transforms`` place
named frames; every object must be in the scene frame or one of those.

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

from safeplan.errors import InvalidInputError
from safeplan.geometry.shapes import (
    SHAPE_KINDS,
    Box,
    Cone,
    Cylinder,
    Mesh,
    Shape,
    Sphere,
    shape_from_spec,
    validate_mesh_vertices,
)
from safeplan.io.values import (
    COORDINATE,
    NUMBER,
    SIZE,
    Quantity,
    at_field,
    check_count,
    describe,
    read_integer,
    read_vector,
    short_repr,
    unit_vector,
)
from safeplan.tolerances import TOL

__all__ = [
    "Obstacle",
    "Scene",
    "load_scene",
    "pose_matrix",
    "scene_from_dict",
    "scene_from_moveit",
]


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A named obstacle made of one or more shapes.

    Attributes:
        name: unique name (MoveIt: the object ``id``).
        parts: ``(shape, T_scene_part)`` pairs, each (4, 4) pose in the scene frame.
    """

    name: str
    parts: tuple[tuple[Shape, np.ndarray], ...]

    def convex_parts(self) -> tuple[tuple[Shape, np.ndarray], ...]:
        """Convex ``(shape, T_scene_part)`` pieces covering the obstacle.

        Non-convex meshes are split by coacd when installed, else replaced by their
        hull (which covers them: the safe side).
        """
        out = []
        for shape, T in self.parts:
            if shape.is_convex:
                out.append((shape, T))
            else:
                for piece in shape.convex_pieces():
                    out.append((Mesh.from_points(piece, source=f"piece of {self.name}"), T))
        return tuple(out)


@dataclass(frozen=True, eq=False)
class Scene:
    """Obstacles in one scene frame.

    Attributes:
        obstacles: the obstacles (at least one, unique names).
        frame: name of the scene frame.
        source: file the scene came from (or a description).
    """

    obstacles: tuple[Obstacle, ...]
    frame: str = "world"
    source: str = ""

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
def _vector(
    value: Any, n: int, where: str, field: str, keys: str, quantity: Quantity = COORDINATE
) -> np.ndarray:
    where_f = at_field(where, field)
    if isinstance(value, Mapping):
        extra = [k for k in value if k not in keys]
        if extra:
            raise InvalidInputError(
                f"unknown key {short_repr(extra[0])} (accepted: {', '.join(keys)})", where=where_f
            )
        value = [value.get(k, 0.0) for k in keys]
    what = f"{n} numbers or a mapping of {', '.join(keys)}"
    return read_vector(value, n, where_f, quantity, what=what)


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
        T[:3, 3] = _vector(position, 3, where, fields[0], ("x", "y", "z"))
    if quaternion is not None:
        q = _vector(quaternion, 4, where, fields[1], ("x", "y", "z", "w"), NUMBER)
        T[:3, :3] = _quaternion_matrix(q, where, fields[1])
    return T


# ---------------------------------------------------------------------- loading
def load_scene(path: str | Path, package_dirs: Sequence[str | Path] = ()) -> Scene:
    """Load a scene file (safeplan JSON/YAML or MoveIt PlanningScene YAML).

    Args:
        path: the file; ``.json`` is read as JSON, anything else as YAML.
        package_dirs: folders that ``package://NAME/...`` mesh URIs resolve in
            (``<dir>/NAME/...``); an ancestor folder of the scene file named ``NAME``
            is also tried.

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
            return scene_from_moveit(doc, path.parent, package_dirs, source=where)
        return scene_from_dict(doc, path.parent, source=where)
    except InvalidInputError as exc:
        if exc.where and exc.where.startswith(where):
            raise
        raise InvalidInputError(str(exc), where=where) from exc


_SCENE_FIELDS = ("frame", "obstacles", "name", "description")
_OBSTACLE_FIELDS = ("name", "position", "quaternion")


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
    unknown = [k for k in doc if k not in _SCENE_FIELDS]
    if unknown:
        raise InvalidInputError(
            f'unknown field "{unknown[0]}" (accepted: {", ".join(_SCENE_FIELDS)}; a MoveIt '
            "scene has 'world')",
            where="scene",
        )
    items = doc.get("obstacles")
    if not isinstance(items, list):
        raise InvalidInputError("'obstacles' must be a list", where="scene")
    if not items:
        raise InvalidInputError("the scene has no obstacles", where="scene")
    check_count(len(items), TOL.max_scene_parts, 'field "obstacles"', "obstacles")
    obstacles = []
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
        unknown = [k for k in item if k not in SHAPE_KINDS and k not in _OBSTACLE_FIELDS]
        if unknown:
            accepted = ", ".join((*_OBSTACLE_FIELDS, *SHAPE_KINDS))
            raise InvalidInputError(
                f'unknown field "{unknown[0]}" (accepted: {accepted})', where=where
            )
        if len(kinds) != 1:
            raise InvalidInputError(
                f"an obstacle needs exactly one shape ({', '.join(SHAPE_KINDS)}), got "
                f"{kinds or 'none'}",
                where=where,
            )
        shape = shape_from_spec({kinds[0]: item[kinds[0]]}, where, Path(base_dir))
        T = pose_matrix(item.get("position"), item.get("quaternion"), where)
        obstacles.append(Obstacle(name, ((shape, T),)))
    frame = doc.get("frame", "world")
    if not isinstance(frame, str) or not frame:
        raise InvalidInputError(
            f'field "frame" must be a name, got {describe(frame)}', where="scene"
        )
    return Scene(tuple(obstacles), frame, source)


# ---------------------------------------------------------------------- MoveIt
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
    extra = [k for k in value if k not in ("position", "orientation")]
    if extra:
        raise InvalidInputError(
            f'field "{field}" has unknown key "{extra[0]}" (accepted: position, orientation)',
            where=where,
        )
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
    if not isinstance(prim, Mapping):
        raise InvalidInputError(f"a primitive must be a mapping, got {describe(prim)}", where=where)
    extra = [k for k in prim if k not in ("type", "dimensions")]
    if extra:
        raise InvalidInputError(
            f'unknown field "{extra[0]}" (accepted: type, dimensions)', where=where
        )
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
        return Box(tuple(float(v) for v in arr))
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
            if c.is_file():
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
        [_vector(v, 3, where, f"vertices[{i}]", ("x", "y", "z")) for i, v in enumerate(verts)]
    ).reshape(-1, 3)
    faces = []
    for i, t in enumerate(tris):
        where_t = at_field(where, f"triangles[{i}]")
        idx = t.get("vertex_indices") if isinstance(t, Mapping) else t
        if not isinstance(idx, (list, tuple)) or len(idx) != 3:
            raise InvalidInputError(f"expected 3 vertex indices, got {describe(idx)}", where_t)
        hi = len(V) - 1
        faces.append([read_integer(j, where_t, 0, hi) for j in idx])
    from safeplan.geometry.shapes import _hull_volume_ok

    validate_mesh_vertices(V, where, "the inline mesh")
    if len(V) < 4 or not _hull_volume_ok(V):
        raise InvalidInputError("the inline mesh is flat (its hull has no volume)", where=where)
    return Mesh(V, np.array(faces, dtype=np.int64).reshape(-1, 3), source=where)


def _mesh(mesh: Any, where: str, base_dir: Path, package_dirs: Sequence[Path]) -> Shape:
    if not isinstance(mesh, Mapping):
        raise InvalidInputError(f"a mesh must be a mapping, got {describe(mesh)}", where=where)
    extra = [k for k in mesh if k not in ("resource", "dimensions", "vertices", "triangles")]
    if extra:
        raise InvalidInputError(
            f'unknown field "{extra[0]}" (accepted: resource, dimensions, vertices, triangles)',
            where=where,
        )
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
) -> Scene:
    """Read a MoveIt PlanningScene document (already parsed); see the module docstring.

    Raises:
        InvalidInputError: unknown shapes or fields (naming the object), bad poses,
            objects in unknown frames, empty scene.
    """
    base_dir = Path(base_dir)
    pkg_dirs = [Path(d) for d in package_dirs]
    if not isinstance(doc, Mapping):
        raise InvalidInputError("a MoveIt scene must be a mapping with 'world'")
    if "world" in doc:
        unknown = [k for k in doc if k not in _PLANNING_SCENE_FIELDS]
        if unknown:
            raise InvalidInputError(f'unknown PlanningScene field "{unknown[0]}"', where="scene")
        world = doc["world"]
        if not isinstance(world, Mapping):
            raise InvalidInputError("'world' must be a mapping", where="scene")
        unknown = [k for k in world if k not in _WORLD_FIELDS]
        if unknown:
            raise InvalidInputError(f'unknown field "world.{unknown[0]}"', where="scene")
        objects = world.get("collision_objects") or []
    else:
        objects = doc.get("collision_objects") or []
    if not isinstance(objects, list):
        raise InvalidInputError("'collision_objects' must be a list", where="scene")
    check_count(len(objects), TOL.max_scene_parts, 'field "collision_objects"', "objects")
    frames = _fixed_frames(doc.get("fixed_frame_transforms"))
    scene_frame: str | None = None
    obstacles = []
    seen: set[str] = set()
    n_parts = 0
    for i, obj in enumerate(objects):
        where = f"collision object {i}"
        if not isinstance(obj, Mapping):
            raise InvalidInputError(f"must be a mapping, got {describe(obj)}", where=where)
        oid = obj.get("id")
        if not isinstance(oid, str) or not oid.strip():
            raise InvalidInputError('missing or empty field "id"', where=where)
        oid = oid.strip()
        where = f'collision object "{oid}"'
        if oid in seen:
            raise InvalidInputError("duplicate object id", where=where)
        seen.add(oid)
        unknown = [k for k in obj if k not in _OBJECT_FIELDS]
        if unknown:
            raise InvalidInputError(
                f'unknown field "{unknown[0]}" (accepted: {", ".join(_OBJECT_FIELDS)})',
                where=where,
            )
        op = obj.get("operation", 0)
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
        if not isinstance(header, Mapping):
            raise InvalidInputError(
                f'field "header" must be a mapping, got {describe(header)}', where
            )
        frame = header.get("frame_id")
        if frame is not None and not isinstance(frame, str):
            raise InvalidInputError(
                f'field "header.frame_id" must be a name, got {describe(frame)}', where
            )
        frame = (frame or "").lstrip("/") or None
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
        T_obj = T_frame @ _moveit_pose(obj.get("pose"), where, "pose")
        prims = obj.get("primitives") or []
        meshes = obj.get("meshes") or []
        if not isinstance(prims, list) or not isinstance(meshes, list):
            raise InvalidInputError('"primitives" and "meshes" must be lists', where=where)
        n_parts += len(prims) + len(meshes)
        check_count(n_parts, TOL.max_scene_parts, "scene", "primitives and meshes")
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
        obstacles.append(Obstacle(oid, tuple(parts)))
    if not obstacles:
        raise InvalidInputError("the scene has no collision objects", where="scene")
    return Scene(tuple(obstacles), scene_frame or "world", source)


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
        t = tf.get("transform") or {}
        if not isinstance(t, Mapping):
            raise InvalidInputError('"transform" must be a mapping', where=where)
        frames[tf["child_frame_id"].lstrip("/")] = pose_matrix(
            t.get("translation"), t.get("rotation"), where, ("translation", "rotation")
        )
    return frames
