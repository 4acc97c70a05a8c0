"""Thin adapter around Pinocchio: load a URDF + SRDF, joint data, forward kinematics.

Everything that leaves this module is plain Python, numpy or safeplan values: joint
and frame descriptions, collision shapes as :mod:`safeplan.geometry` shapes (``Box``,
``Sphere``, ``Cylinder``, ``Capsule``, ``Cone``; a mesh as the convex ``Mesh`` of its
hull) and 4x4 homogeneous transforms. This is where a backend's data become safeplan
values, so, unlike the other adapters, it imports the geometry stage's shapes.
Pinocchio's models and data stay inside :class:`Kinematics`.

Conventions (Pinocchio's): joint 0 is the fixed base ("universe"); joint ``i``
has its frame at ``T_world_joint[i] = T_world_joint[parent] @ T_parent_joint @ X(q_i)``
where ``X`` rotates about (or slides along) ``axis`` by ``q_i``. Only joints with
one coordinate are supported (revolute with limits, prismatic); the
configuration entry of joint ``i`` is ``q[i - 1]``.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, QhullError

from safeplan.errors import InvalidInputError, PlanningError
from safeplan.geometry.meshes import Mesh
from safeplan.geometry.primitives import Box, Shape, Sphere, axial_shape
from safeplan.tolerances import TOL

__all__ = [
    "FrameInfo",
    "GeometryInfo",
    "JointInfo",
    "Kinematics",
    "VisualInfo",
    "load_urdf",
]

#: Limits beyond this magnitude mean "no limit" in Pinocchio's URDF parser.
_NO_LIMIT = 1e10


@dataclass(frozen=True, eq=False)
class JointInfo:
    """One actuated joint.

    Attributes:
        name: URDF joint name.
        kind: ``"revolute"`` or ``"prismatic"``.
        axis: (3,) unit axis in the joint frame.
        lower: lower position limit (rad or m).
        upper: upper position limit (rad or m).
        parent: index of the parent joint (0 = fixed base).
        T_parent_joint: (4, 4) placement of the joint frame in the parent joint frame at q = 0.
    """

    name: str
    kind: str
    axis: np.ndarray
    lower: float
    upper: float
    parent: int
    T_parent_joint: np.ndarray


@dataclass(frozen=True, eq=False)
class GeometryInfo:
    """One collision geometry of the robot.

    Attributes:
        name: Pinocchio's geometry name (``<link>_<k>``).
        link: name of the URDF link it belongs to.
        joint: index of the joint that moves it (0 = fixed base).
        T_joint_geometry: (4, 4) placement of the geometry frame in the joint frame.
        shape: the geometry in its frame: a ``Box``, ``Sphere``, ``Cylinder``, ``Capsule``
            or ``Cone`` (along the frame's z axis, centred), or for a mesh the convex
            ``Mesh`` of its hull.
        mesh_centroid: (3,) mean of all the mesh's vertices for a mesh (the centre MoveIt
            scales a mesh about), else None.
    """

    name: str
    link: str
    joint: int
    T_joint_geometry: np.ndarray
    shape: Shape
    mesh_centroid: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class VisualInfo:
    """One visual geometry of the robot (what the URDF's ``<visual>`` elements draw).

    Attributes:
        name: Pinocchio's geometry name.
        link: name of the URDF link it belongs to.
        joint: index of the joint that moves it (0 = fixed base).
        T_joint_geometry: (4, 4) placement of the geometry frame in the joint frame.
        shape: the geometry for a primitive (box, sphere, cylinder, ...), else None.
        vertices: (n, 3) mesh vertices in the geometry frame, the URDF's scale applied
            (None for a primitive).
        triangles: (m, 3) vertex indices (None for a primitive).
        rgba: (4,) the URDF material's colour.
    """

    name: str
    link: str
    joint: int
    T_joint_geometry: np.ndarray
    shape: Shape | None
    vertices: np.ndarray | None
    triangles: np.ndarray | None
    rgba: np.ndarray


@dataclass(frozen=True, eq=False)
class FrameInfo:
    """A named frame (link, joint or fixed frame) of the model.

    Attributes:
        name: frame name.
        joint: index of the joint that carries it (0 = fixed base).
        T_joint_frame: (4, 4) placement of the frame in that joint's frame.
        is_link: True when the frame is a URDF link (body) frame.
    """

    name: str
    joint: int
    T_joint_frame: np.ndarray
    is_link: bool


class Kinematics:
    """A loaded robot: joint, frame and geometry descriptions, and forward kinematics.

    Attributes:
        name: robot name from the URDF.
        joints: actuated joints; ``joints[i - 1]`` is joint ``i``.
        geometries: collision geometries.
        frames: every named frame.
        self_collision_pairs: (i, j) geometry index pairs left after the SRDF filter
            (pairs on one joint are never listed: they cannot move relative to each other).
    """

    def __init__(self, model, geom_model, source: tuple | None = None) -> None:
        self._model = model
        self._source = source  # (urdf, package dirs, locked joints): to load the visuals
        self._visuals: tuple[tuple[VisualInfo, ...], str] | None = None
        self._data = model.createData()
        self.name = str(model.name)
        self.joints = _joint_infos(model, self._data)
        self.frames = tuple(
            FrameInfo(
                name=str(f.name),
                joint=int(f.parentJoint),
                T_joint_frame=_readonly(f.placement.homogeneous),
                is_link=f.type == pin.FrameType.BODY,
            )
            for f in model.frames
        )
        self.geometries = tuple(_geometry_info(model, g) for g in geom_model.geometryObjects)
        self.self_collision_pairs = tuple(
            (int(p.first), int(p.second)) for p in geom_model.collisionPairs
        )
        self._oMi = self._data.oMi
        self._joint_range = range(1, model.njoints)

    @property
    def dof(self) -> int:
        """Number of actuated joints (= configuration size)."""
        return len(self.joints)

    def visuals(self) -> tuple[tuple[VisualInfo, ...], str]:
        """The URDF's visual geometries, loaded on first use, and a note on what failed.

        Returns:
            ``(visuals, note)``: the visual geometries (empty when the URDF has none or
            they cannot be loaded) and ``""`` or one line saying why some are missing.
            The view draws them; nothing checks collisions with them.
        """
        if self._visuals is None:
            self._visuals = _load_visuals(self._source)
        return self._visuals

    def joint_placements(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """World transforms of every joint frame at configuration ``q``.

        Args:
            q: (dof,) float array, trusted (validated by the caller).
            out: (dof + 1, 4, 4) array written in place; ``out[0]`` (the base) is left
                as the caller set it (identity).

        Returns:
            ``out``.
        """
        pin.forwardKinematics(self._model, self._data, q)
        oMi = self._oMi
        for i in self._joint_range:
            out[i] = oMi[i].homogeneous
        return out


def load_urdf(
    urdf_path: str | Path,
    srdf_path: str | Path | None = None,
    *,
    package_dirs: Sequence[str | Path] = (),
    locked_joints: Mapping[str, float] | None = None,
) -> Kinematics:
    """Load a URDF (and optionally an SRDF) into a :class:`Kinematics`.

    Mesh paths (``package://NAME/...`` or relative) resolve against ``package_dirs``
    and the URDF's own folder. Collision meshes become convex hulls.

    Args:
        urdf_path: the robot's URDF file.
        srdf_path: SRDF whose ``disable_collisions`` entries filter self-collision
            pairs; without it every pair of geometries on different joints is checked.
        package_dirs: extra folders for mesh lookup.
        locked_joints: joint name -> position; these joints are removed from the
            model, frozen at that position (e.g. the Panda's fingers).

    Raises:
        PlanningError: missing or malformed files, unknown locked joint names,
            unsupported joint types or geometries.
    """
    urdf_path = Path(urdf_path)
    if not _is_file(urdf_path):
        raise PlanningError(f"robot URDF not found: {urdf_path}")
    _check_xml(urdf_path, "robot", "URDF")
    dirs = [str(urdf_path.resolve().parent), *(str(Path(d)) for d in package_dirs)]
    with _stderr_captured() as said:
        try:
            model, geom_model = pin.buildModelsFromUrdf(
                str(urdf_path), package_dirs=dirs, geometry_types=pin.GeometryType.COLLISION
            )
            failure = None
        except (RuntimeError, ValueError, OSError) as exc:
            failure = exc
    if failure is not None:
        # urdfdom's own account (on descriptor 2) names the element; one line with ours
        detail = "; ".join(
            line.strip().removeprefix("Error:").strip()
            for line in said[0].splitlines()
            if line.strip().startswith("Error:")
        )
        raise PlanningError(
            f"cannot load robot URDF {urdf_path}: {failure}"
            + (f" (urdfdom: {detail})" if detail else "")
        ) from failure
    if locked_joints:
        model, geom_model = _lock(model, geom_model, locked_joints, urdf_path)
    geom_model.addAllCollisionPairs()
    if srdf_path is not None:
        srdf_path = Path(srdf_path)
        if not _is_file(srdf_path):
            raise PlanningError(f"robot SRDF not found: {srdf_path}")
        _check_xml(srdf_path, "robot", "SRDF")
        try:
            pin.removeCollisionPairs(model, geom_model, str(srdf_path))
        except (RuntimeError, ValueError, OSError) as exc:
            raise PlanningError(f"cannot read robot SRDF {srdf_path}: {exc}") from exc
    return Kinematics(model, geom_model, (urdf_path, dirs, dict(locked_joints or {})))


def _load_visuals(source: tuple | None) -> tuple[tuple[VisualInfo, ...], str]:
    """The visual geometries of the URDF a :class:`Kinematics` was loaded from."""
    if source is None:
        return (), "no URDF to read visual geometry from"
    urdf_path, dirs, locked = source
    with _stderr_captured():
        try:
            model, vis = pin.buildModelsFromUrdf(
                str(urdf_path), package_dirs=dirs, geometry_types=pin.GeometryType.VISUAL
            )
        except (RuntimeError, ValueError, OSError) as exc:
            return (), f"visual meshes not loaded ({exc})"
    if locked:
        model, vis = _lock(model, vis, locked, urdf_path)
    out = []
    skipped = 0
    for g in vis.geometryObjects:
        geom = g.geometry
        link = str(model.frames[g.parentFrame].name)
        shape = None
        V = F = None
        try:
            if hasattr(geom, "tri_indices") and hasattr(geom, "vertices"):
                V = np.asarray(geom.vertices(), dtype=float).reshape(-1, 3)
                # coal applied the URDF's scale when it loaded the mesh
                n = int(geom.num_tris)
                F = np.array(
                    [[t[0], t[1], t[2]] for t in (geom.tri_indices(i) for i in range(n))],
                    dtype=np.int64,
                ).reshape(-1, 3)
                if not len(V) or not len(F):
                    skipped += 1
                    continue
            else:
                shape = _primitive_shape(geom)
                if shape is None:
                    skipped += 1
                    continue
        except (InvalidInputError, RuntimeError, ValueError):
            skipped += 1
            continue
        out.append(
            VisualInfo(
                name=str(g.name),
                link=link,
                joint=int(g.parentJoint),
                T_joint_geometry=_readonly(g.placement.homogeneous),
                shape=shape,
                vertices=V,
                triangles=F,
                rgba=_readonly(g.meshColor),
            )
        )
    note = f"{skipped} visual geometries of unsupported types not drawn" if skipped else ""
    return tuple(out), note


def _primitive_shape(geom) -> Shape | None:
    """The geometry shape of a coal primitive, or None for another type."""
    kind = type(geom).__name__
    if hasattr(geom, "halfSide"):
        hx, hy, hz = (2.0 * float(v) for v in geom.halfSide)
        return Box((hx, hy, hz))
    if kind == "Sphere":
        return Sphere(float(geom.radius))
    if kind in ("Cylinder", "Capsule", "Cone"):
        return axial_shape(kind.lower(), float(geom.radius), 2.0 * float(geom.halfLength))
    return None


@contextlib.contextmanager
def _stderr_captured() -> Iterator[list[str]]:
    """Collect what native code writes on descriptor 2 (urdfdom's parse errors).

    Yields a one-item list that holds the text once the block ends; descriptor 2 is
    restored even when the block raises.
    """
    said = [""]
    try:
        saved = os.dup(2)
    except OSError:  # no descriptor 2 at all: nothing to capture
        yield said
        return
    with tempfile.TemporaryFile() as tmp:
        try:
            sys.stderr.flush()
        except (AttributeError, OSError, ValueError):
            pass
        os.dup2(tmp.fileno(), 2)
        try:
            yield said
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            said[0] = tmp.read(1 << 16).decode("utf-8", "replace")


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError):  # a name too long for the file system, a NUL
        return False


def _check_xml(path: Path, root: str, what: str) -> None:
    """Refuse a file that is not XML with a ``<root>`` element before urdfdom sees it.

    urdfdom prints its own parse errors on the process's standard error; a file that
    is not even XML is answered here, in one line.
    """
    import xml.etree.ElementTree as ET

    try:
        tag = ET.parse(path).getroot().tag
    except (ET.ParseError, OSError, UnicodeDecodeError) as exc:
        raise PlanningError(f"cannot load robot {what} {path}: not XML ({exc})") from None
    if tag != root:
        raise PlanningError(
            f"cannot load robot {what} {path}: its root element is <{tag}>, not <{root}>"
        )


def _lock(model, geom_model, locked: Mapping[str, float], where: Path):
    q_ref = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        if not model.existJointName(name):
            raise PlanningError(f"{where}: cannot lock joint {name!r}: no such joint")
        jid = model.getJointId(name)
        joint = model.joints[jid]
        if joint.nq != 1:
            raise PlanningError(
                f"{where}: cannot lock joint {name!r}: it has {joint.nq} coordinates"
            )
        q_ref[joint.idx_q] = float(value)
        ids.append(jid)
    return pin.buildReducedModel(model, geom_model, ids, q_ref)


def _joint_infos(model, data) -> tuple[JointInfo, ...]:
    pin.forwardKinematics(model, data, pin.neutral(model))
    infos = []
    for i in range(1, model.njoints):
        joint = model.joints[i]
        name = str(model.names[i])
        if joint.nq != 1 or joint.nv != 1 or joint.idx_q != i - 1:
            raise PlanningError(
                f"joint {name!r} ({joint.shortname()}) is not supported: only revolute joints "
                "with limits and prismatic joints are (a 'continuous' joint needs finite "
                "limits: declare it 'revolute')"
            )
        S = np.asarray(data.joints[i].S, dtype=float).reshape(6)
        linear, angular = S[:3], S[3:]
        if np.linalg.norm(angular) > 0.5 and np.linalg.norm(linear) < TOL.zero:
            kind, axis = "revolute", angular
        elif np.linalg.norm(linear) > 0.5 and np.linalg.norm(angular) < TOL.zero:
            kind, axis = "prismatic", linear
        else:
            raise PlanningError(f"joint {name!r} ({joint.shortname()}) is not supported")
        lower = float(model.lowerPositionLimit[i - 1])
        upper = float(model.upperPositionLimit[i - 1])
        if not (abs(lower) < _NO_LIMIT and abs(upper) < _NO_LIMIT and lower < upper):
            raise PlanningError(
                f"joint {name!r} has no finite position limits (got [{lower}, {upper}])"
            )
        infos.append(
            JointInfo(
                name=name,
                kind=kind,
                axis=_readonly(axis / np.linalg.norm(axis)),
                lower=lower,
                upper=upper,
                parent=int(model.parents[i]),
                T_parent_joint=_readonly(model.jointPlacements[i].homogeneous),
            )
        )
    return tuple(infos)


def _geometry_info(model, gobj) -> GeometryInfo:
    geom = gobj.geometry
    link = str(model.frames[gobj.parentFrame].name)
    kind = type(geom).__name__
    centroid = None
    shape: Shape
    try:
        primitive = _primitive_shape(geom)
        if primitive is not None:
            shape = primitive
        elif hasattr(geom, "vertices") or hasattr(geom, "points"):
            raw = geom.vertices() if hasattr(geom, "vertices") else geom.points()
            points = np.asarray(raw, dtype=float).reshape(-1, 3)
            shape = _hull_mesh(points, gobj.name)
            centroid = _readonly(points.mean(axis=0))
        else:
            raise PlanningError(
                f"link {link!r}: collision geometry {gobj.name!r} of type {kind} is not supported"
            )
    except InvalidInputError as exc:
        raise PlanningError(f"link {link!r}: collision geometry {gobj.name!r}: {exc}") from exc
    return GeometryInfo(
        name=str(gobj.name),
        link=link,
        joint=int(gobj.parentJoint),
        T_joint_geometry=_readonly(gobj.placement.homogeneous),
        shape=shape,
        mesh_centroid=centroid,
    )


def _hull_mesh(points: np.ndarray, name: str) -> Mesh:
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError) as exc:
        raise PlanningError(f"collision mesh {name!r} is degenerate (flat or empty)") from exc
    return Mesh.from_points(points[hull.vertices], source=f"collision mesh {name!r}")


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a
