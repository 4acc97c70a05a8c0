"""The robot as the planner sees it: joints and limits, link geometry as FCL pieces, FK.

Built from the Pinocchio adapter. Each collision geometry of a link (a geometry
shape: a primitive or the convex hull of a mesh) becomes one convex FCL piece (see
:mod:`safeplan.planning.bodies` for why curved primitives are replaced by
circumscribed polytopes). Nothing Pinocchio-specific leaks out.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from safeplan.adapters.pinocchio_ import (
    FrameInfo,
    JointInfo,
    Kinematics,
    VisualInfo,
    load_urdf,
)
from safeplan.errors import InvalidInputError
from safeplan.io.values import read_vector
from safeplan.planning.bodies import Piece, shape_pieces
from safeplan.planning.robots import builtin_robot_files
from safeplan.tolerances import TOL

__all__ = ["LinkPiece", "RobotModel"]

#: Batches at least this large go through the vectorised FK (below it, numpy's per-call
#: overhead costs more than Pinocchio called once per configuration).
_NUMPY_FK_FROM = 12


@dataclass(frozen=True, eq=False)
class LinkPiece:
    """One convex collision piece of a robot link.

    Attributes:
        name: geometry name (``<link>_<k>``).
        link: the URDF link it belongs to.
        joint: the joint that moves it (0 = fixed base).
        T_joint_piece: (4, 4) placement of the piece frame in the joint frame.
        piece: the FCL geometry and its polytope vertices (piece frame).
        body: the body the piece belongs to, as an allowed collision matrix names it:
            ``link`` for the robot's own geometry, the object id for an attached
            collision object of a MoveIt scene (carried by ``link``).
    """

    name: str
    link: str
    joint: int
    T_joint_piece: np.ndarray
    piece: Piece
    body: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "body", self.body or self.link)

    @property
    def is_attached(self) -> bool:
        """True for a piece of an attached collision object (not of the link itself)."""
        return self.body != self.link


class RobotModel:
    """A fixed-base arm loaded from URDF + SRDF.

    Attributes:
        name: robot name.
        joints: joint descriptions (axis, limits, parent, placement), in configuration order.
        joint_names: names of the actuated joints, in configuration order.
        lower: (dof,) lower joint limits.
        upper: (dof,) upper joint limits.
        link_names: URDF links (including gripper links merged onto a joint).
        pieces: collision pieces of all links (and of attached collision objects).
        self_pairs: (i, j) index pairs into ``pieces`` checked for self-collision.
        allowed_contacts: ``(body, obstacle group)`` pairs never checked: a link or
            attached object (:attr:`LinkPiece.body`) allowed to touch a scene object
            (by id) by a MoveIt allowed collision matrix. Empty unless configured by
            :meth:`with_scene`.
        checked_contacts: ``(body, obstacle group)`` pairs such a matrix marks as not
            allowed: for links fixed to the base, which are otherwise not checked against
            the scene, these pairs are checked (once: they never move).
        base: the model as loaded from the URDF (itself unless made by :meth:`with_scene`).
        source: where the model was loaded from, for messages.
    """

    def __init__(self, kinematics: Kinematics, source: str = "") -> None:
        self._kin = kinematics
        self.name = kinematics.name
        self.source = source
        self.joints: tuple[JointInfo, ...] = kinematics.joints
        self.joint_names = tuple(j.name for j in self.joints)
        self.lower = _readonly([j.lower for j in self.joints])
        self.upper = _readonly([j.upper for j in self.joints])
        self.link_names = tuple(f.name for f in kinematics.frames if f.is_link)
        self._frames = {f.name: f for f in kinematics.frames}
        pieces = []
        for g in kinematics.geometries:
            (piece,) = shape_pieces(g.shape)  # link shapes are convex: one piece each
            pieces.append(
                LinkPiece(
                    name=g.name,
                    link=g.link,
                    joint=g.joint,
                    T_joint_piece=_readonly(g.T_joint_geometry @ piece.T_frame_piece),
                    piece=piece,
                )
            )
        self.pieces = tuple(pieces)
        self.self_pairs = kinematics.self_collision_pairs
        self.allowed_contacts: frozenset[tuple[str, str]] = frozenset()
        self.checked_contacts: frozenset[tuple[str, str]] = frozenset()
        self.base = self
        self._buffer = np.tile(np.eye(4), (self.dof + 1, 1, 1))
        self._batch_ok: bool | None = None
        self._axis_mats: tuple = ()

    @classmethod
    def from_urdf(
        cls,
        urdf: str | Path,
        srdf: str | Path | None = None,
        *,
        package_dirs: Sequence[str | Path] = (),
        locked_joints: Mapping[str, float] | None = None,
    ) -> RobotModel:
        """Load any URDF (+ SRDF); see :func:`safeplan.adapters.pinocchio_.load_urdf`."""
        kin = load_urdf(urdf, srdf, package_dirs=package_dirs, locked_joints=locked_joints)
        return cls(kin, source=str(urdf))

    @classmethod
    def builtin(cls, name: str) -> RobotModel:
        """A robot shipped with safeplan (``arm6``) or from an extra (``panda``)."""
        files = builtin_robot_files(name)
        kin = load_urdf(
            files.urdf,
            files.srdf,
            package_dirs=files.package_dirs,
            locked_joints=files.locked_joints,
        )
        return cls(kin, source=f"builtin:{name}")

    def visuals(self) -> tuple[tuple[VisualInfo, ...], str]:
        """The URDF's visual geometries (loaded on first use) and a note on what is missing.

        For drawing only (:mod:`safeplan.view`); collisions are checked on :attr:`pieces`.
        See :meth:`safeplan.adapters.pinocchio_.Kinematics.visuals`.
        """
        return self._kin.visuals()

    @property
    def dof(self) -> int:
        """Number of joints (configuration size)."""
        return len(self.joints)

    def frame(self, name: str) -> FrameInfo:
        """The named frame (link or fixed frame); InvalidInputError lists the links if unknown."""
        try:
            return self._frames[name]
        except KeyError:
            raise InvalidInputError(
                f"robot {self.name!r} has no link or frame {name!r}; links: "
                + ", ".join(self.link_names),
                where="link",
            ) from None

    def world_frame_conflict(self, name: str) -> str | None:
        """Why data given in frame ``name`` cannot be read as the robot's world frame, or None.

        The robot's world frame is where its root link sits. A name that is not one of
        the robot's frames is taken as that world frame (a scene's ``world``, ``map``);
        a robot frame qualifies only when it is fixed to the world and placed at its
        origin (the root link). A frame on a moving link, or fixed at an offset, would
        put every obstacle in the wrong place.
        """
        info = self._frames.get(name)
        if info is None:
            return None
        T, tol = info.T_joint_frame, TOL.world_frame
        if info.joint != 0:
            what = (
                f"is a link of robot {self.name!r} that moves with its joints, "
                "not a fixed world frame"
            )
        elif not np.allclose(T, np.eye(4), rtol=0.0, atol=tol):
            turned = "" if np.allclose(T[:3, :3], np.eye(3), rtol=0.0, atol=tol) else ", rotated"
            what = (
                f"of robot {self.name!r} is fixed at an offset from its world frame (translation "
                f"{np.round(T[:3, 3], 6).tolist()} m{turned})"
            )
        else:
            return None
        return (
            f'frame "{name}" {what}: give the scene in the robot\'s world frame (the frame of '
            f'its root link "{self.link_names[0]}", or e.g. "world")'
        )

    def configuration(self, q: ArrayLike, where: str = "q") -> np.ndarray:
        """``q`` as a (dof,) float array, after checking its length and finiteness.

        Raises:
            InvalidInputError: e.g. ``start: expected 6 joint values, got 5``.
        """
        try:
            arr = np.array(q, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError("expected a list of joint values", where=where) from exc
        if arr.ndim != 1 or arr.shape[0] != self.dof:
            got = arr.shape[0] if arr.ndim == 1 else f"shape {arr.shape}"
            raise InvalidInputError(f"expected {self.dof} joint values, got {got}", where=where)
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError("joint values must be finite", where=where)
        return arr

    def limit_violation(self, q: np.ndarray) -> str | None:
        """A message naming the first joint of ``q`` outside its limits, or None."""
        for j, v in zip(self.joints, q, strict=True):
            if v < j.lower or v > j.upper:
                return (
                    f"joint {j.name!r} = {v:.6g} outside its limits [{j.lower:.6g}, {j.upper:.6g}]"
                )
        return None

    def joint_placements(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(dof + 1, 4, 4) world transforms of the base (index 0) and every joint frame.

        Args:
            q: (dof,) configuration, trusted.
            out: optional buffer whose index 0 holds the identity; by default an internal
                buffer is reused, so copy the result to keep it.
        """
        return self._kin.joint_placements(q, self._buffer if out is None else out)

    def joint_placements_batch(self, Q: np.ndarray) -> np.ndarray:
        """(n, dof + 1, 4, 4) joint placements at ``n`` configurations at once.

        Vectorised over the configurations in numpy, joint by joint down the chain:
        ``T_j = T_parent(j) @ T_parent_joint(j) @ X_j(q_j)`` with ``X_j`` a rotation
        about (revolute) or a translation along (prismatic) the joint's axis. Checked
        once against Pinocchio on random configurations (within ``TOL.fk_batch_m``); a
        model it does not reproduce is served by Pinocchio one configuration at a time.

        Args:
            Q: (n, dof) configurations, trusted.
        """
        if self._batch_ok is None:
            self._batch_ok = self._check_batch()
        if not self._batch_ok or len(Q) < _NUMPY_FK_FROM:
            return np.array([self.joint_placements(q).copy() for q in Q])
        return self._fk_batch(Q)

    def _fk_batch(self, Q: np.ndarray) -> np.ndarray:
        n = Q.shape[0]
        out = np.empty((n, self.dof + 1, 4, 4))
        out[:, 0] = np.eye(4)
        S, C = np.sin(Q), 1.0 - np.cos(Q)
        for j, (info, (R0, B1, B2, t0)) in enumerate(
            zip(self.joints, self._axis_mats, strict=True), start=1
        ):
            P = out[:, info.parent]
            o = out[:, j]
            o[:, 3] = P[:, 3]
            x = Q[:, j - 1]
            if info.kind == "prismatic":
                # T_parent_joint then a translation x * axis (in the joint frame)
                np.matmul(P[:, :3, :3], R0, out=o[:, :3, :3])
                o[:, :3, 3] = P[:, :3, :3] @ t0 + P[:, :3, 3]
                o[:, :3, 3] += x[:, None] * (o[:, :3, :3] @ info.axis)
                continue
            # R_parent_joint @ (I + sin(x) K + (1 - cos(x)) K^2), Rodrigues
            R = S[:, j - 1, None, None] * B1 + C[:, j - 1, None, None] * B2
            R += R0
            np.matmul(P[:, :3, :3], R, out=o[:, :3, :3])
            o[:, :3, 3] = P[:, :3, :3] @ t0 + P[:, :3, 3]
        return out

    def _check_batch(self) -> bool:
        if any(j.kind not in ("revolute", "prismatic") for j in self.joints):
            return False
        mats = []
        for j in self.joints:
            a = np.asarray(j.axis, dtype=float)
            K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
            R0 = np.asarray(j.T_parent_joint, dtype=float)[:3, :3]
            t0 = np.asarray(j.T_parent_joint, dtype=float)[:3, 3]
            mats.append((R0, R0 @ K, R0 @ K @ K, t0))
        self._axis_mats = tuple(mats)
        rng = np.random.default_rng(0)
        lo = np.maximum(self.lower, -np.pi)
        hi = np.minimum(self.upper, np.pi)
        Q = rng.uniform(lo, hi, (8, self.dof))
        ref = np.array([self.joint_placements(q).copy() for q in Q])
        return bool(np.max(np.abs(self._fk_batch(Q) - ref)) <= TOL.fk_batch_m)

    def frame_pose(self, q: ArrayLike, frame: str) -> np.ndarray:
        """(4, 4) world pose of ``frame`` at configuration ``q``."""
        info = self.frame(frame)
        J = self.joint_placements(self.configuration(q))
        return J[info.joint] @ info.T_joint_frame

    def with_joint_limits(self, limits: Mapping[str, Sequence[float]]) -> RobotModel:
        """This robot with some joints' limits narrowed (a task's ``joint_limits``).

        Args:
            limits: joint name -> ``(lower, upper)``, inside the URDF's limits.

        Returns:
            A new model (this one when ``limits`` is empty); its ``base`` is unchanged.

        Raises:
            InvalidInputError: an unknown joint, ``lower >= upper``, or limits that
                widen the URDF's (naming the joint).
        """
        if not limits:
            return self
        joints = list(self.joints)
        for name, value in limits.items():
            where = f'field "joint_limits.{name}"'
            if name not in self.joint_names:
                raise InvalidInputError(
                    f"unknown joint (the robot's: {', '.join(self.joint_names)})", where
                )
            lo, hi = (float(v) for v in read_vector(value, 2, where, what="[lower, upper]"))
            if not lo < hi:
                raise InvalidInputError(f"lower {lo:.6g} must be below upper {hi:.6g}", where)
            k = self.joint_names.index(name)
            j = joints[k]
            if lo < j.lower or hi > j.upper:
                raise InvalidInputError(
                    f"[{lo:.6g}, {hi:.6g}] widens the URDF's limits [{j.lower:.6g}, "
                    f"{j.upper:.6g}]: joint limits may only be narrowed",
                    where,
                )
            joints[k] = dataclasses.replace(j, lower=lo, upper=hi)
        new = copy.copy(self)
        new.joints = tuple(joints)
        new.lower = _readonly([j.lower for j in new.joints])
        new.upper = _readonly([j.upper for j in new.joints])
        new._buffer = np.tile(np.eye(4), (self.dof + 1, 1, 1))
        return new

    def with_scene(self, content) -> RobotModel:
        """This robot as a MoveIt scene configures it; see :mod:`.scene_robot`.

        Args:
            content: the scene's ``RobotContent`` (link padding and
                scale, allowed collision matrix, attached objects) or None.

        Returns:
            A new model (or this one when ``content`` changes nothing) whose ``base`` is
            the model as loaded.

        Raises:
            InvalidInputError: a link, frame or matrix name the robot and the scene do
                not have, an attached object in a frame that needs joint values the
                scene does not give.
            PlanningError: an attached object or link overlapping a body that moves
                rigidly with it, where the matrix does not allow that contact.
        """
        from safeplan.planning.scene_robot import configure_robot

        return configure_robot(self, content)

    def _configured(
        self,
        pieces: Sequence[LinkPiece],
        self_pairs: Sequence[tuple[int, int]],
        allowed_contacts: frozenset[tuple[str, str]],
        checked_contacts: frozenset[tuple[str, str]] = frozenset(),
    ) -> RobotModel:
        """A copy with other collision pieces, self pairs and allowed / checked contacts."""
        new = copy.copy(self)
        new.pieces = tuple(pieces)
        new.self_pairs = tuple((int(a), int(b)) for a, b in self_pairs)
        new.allowed_contacts = frozenset(allowed_contacts)
        new.checked_contacts = frozenset(checked_contacts)
        new.base = self.base
        new._buffer = np.tile(np.eye(4), (self.dof + 1, 1, 1))
        return new


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a
