"""The pipeline hook: one object that answers every safety question a planner asks.

Section 4 of the planning issue. :class:`SafetyChecker` wraps the state checker
(:mod:`.validity`) and the certified motion validator (:mod:`.motion`) behind
calls that any planner can use, OMPL or not: ``is_valid(q)``,
``check_motion(q1, q2)``, ``certify_path(path)``, ``clearance(q)`` and
``path_clearance(path)`` (the minimum over the whole path, edges included). Inputs are
validated here; the ``*_trusted`` variants skip that for planner callbacks.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from safeplan.errors import InvalidInputError
from safeplan.planning.bodies import AttachedObject, Obstacle, SceneLike
from safeplan.planning.motion import CertificationSettings, MotionCertifier
from safeplan.planning.robot_model import RobotModel
from safeplan.planning.validity import ValidityChecker

__all__ = ["PathCertificate", "PathClearance", "SafetyChecker"]


@dataclass(frozen=True)
class PathCertificate:
    """Verdict of :meth:`SafetyChecker.certify_path`.

    Attributes:
        valid: True when every waypoint is in limits and every straight edge between
            consecutive waypoints is certified collision-free.
        edges: number of edges of the path.
        first_invalid_edge: index ``i`` of the first rejected edge (``path[i] -> path[i+1]``),
            or of the rejected waypoint for a one-point path; None when valid.
        message: why the path was rejected ("" when valid).
    """

    valid: bool
    edges: int
    first_invalid_edge: int | None
    message: str


@dataclass(frozen=True)
class PathClearance:
    """The smallest clearance over a path, edges included.

    Attributes:
        lower_m: certified lower bound on the smallest signed distance (m) between any
            checked pair anywhere on the path (the path's ``min_clearance_m``).
        upper_m: a distance FCL found on the path (the minimum is at most this).
        pair: the two bodies at ``upper_m``, or None when nothing is checked.
    """

    lower_m: float
    upper_m: float
    pair: tuple[str, str] | None


class SafetyChecker:
    """Collision safety of a robot holding an object among obstacles.

    Args:
        robot: the robot model.
        obstacles: the scene: a ``safeplan.collision.Scene`` (its obstacles are used; its
            robot content is applied by :meth:`RobotModel.with_scene`, not here), None,
            or a sequence of :class:`Obstacle` values (or ``(name, geometry, T_world)``).
        attached: the held object (its inflated geometry), or None.
        settings: certified validator settings.

    Attributes:
        robot: the robot model.
        validity: the state checker.
        motion: the certified motion validator.
    """

    def __init__(
        self,
        robot: RobotModel,
        obstacles: SceneLike | Sequence[Obstacle] | None = (),
        attached: AttachedObject | None = None,
        settings: CertificationSettings | None = None,
    ) -> None:
        if not isinstance(robot, RobotModel):
            raise InvalidInputError(
                f"expected a RobotModel (safeplan.planning.robots), got {type(robot).__name__}",
                "SafetyChecker(robot)",
            )
        if attached is not None and not isinstance(attached, AttachedObject):
            raise InvalidInputError(
                f"expected an AttachedObject or None, got {type(attached).__name__}",
                "SafetyChecker(attached)",
            )
        frame = getattr(obstacles, "frame", None)
        why = robot.world_frame_conflict(frame) if isinstance(frame, str) else None
        if why is not None:
            raise InvalidInputError(why, "SafetyChecker(obstacles)")
        self.robot = robot
        self.validity = ValidityChecker(robot, obstacles, attached)
        self.motion = MotionCertifier(self.validity, settings)
        self._installed: list[tuple] = []  # what install() gave OMPL: kept alive here

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in configuration order."""
        return self.robot.joint_names

    @property
    def state_checks(self) -> int:
        """State validity checks so far."""
        return self.validity.state_checks

    @property
    def motion_checks(self) -> int:
        """Certified edge checks so far."""
        return self.motion.motion_checks

    def reset_counters(self) -> None:
        """Zero the check counters."""
        self.validity.state_checks = 0
        self.motion.motion_checks = 0
        self.motion.evaluations = 0

    def is_valid(self, q: ArrayLike) -> bool:
        """True when ``q`` is within the joint limits and collision-free.

        Raises:
            InvalidInputError: wrong length or non-finite values.
        """
        q = self.robot.configuration(q, "q")
        return self.robot.limit_violation(q) is None and self.validity.is_valid(q)

    def check_motion(self, q1: ArrayLike, q2: ArrayLike) -> bool:
        """True when the straight joint-space segment ``q1 -> q2`` is certified free.

        Raises:
            InvalidInputError: wrong length or non-finite values.
        """
        q1 = self.robot.configuration(q1, "q1")
        q2 = self.robot.configuration(q2, "q2")
        if self.robot.limit_violation(q1) or self.robot.limit_violation(q2):
            return False
        return self.motion.check_motion(q1, q2)

    def install(self, setup) -> None:
        """Make a user's own OMPL set-up plan with this checker (states and certified edges).

        ``setup`` is an ``ompl.geometric.SimpleSetup`` (or its ``SpaceInformation``)
        over an ``ompl.base.RealVectorStateSpace`` of the robot's joints, in
        :attr:`joint_names` order. Its state validity checker becomes
        :meth:`is_valid` and its motion validator the certified edge check
        (:meth:`check_motion`), which every OMPL planner and the path simplifier then
        use. The checker keeps the installed objects alive; keep the checker as long
        as the set-up. A path OMPL returns can be re-checked with :meth:`certify_path`.

        Raises:
            InvalidInputError: not a SimpleSetup / SpaceInformation, or another state
                space (a compound space, another dimension).
        """
        from safeplan.adapters.ompl_ import install_checks

        refs = install_checks(setup, self.is_valid, self.check_motion, self.robot.dof)
        self._installed.append(refs)

    def is_valid_trusted(self, q: np.ndarray) -> bool:
        """:meth:`is_valid` without input checks: (dof,) float array inside the limits."""
        return self.validity.is_valid(q)

    def check_motion_trusted(self, q1: np.ndarray, q2: np.ndarray) -> bool:
        """:meth:`check_motion` without input checks."""
        return self.motion.check_motion(q1, q2)

    def certify_path(self, path: ArrayLike) -> PathCertificate:
        """Certify a joint path from any planner, edge by edge (straight segments).

        Raises:
            InvalidInputError: not an (m, dof) array of finite values with m >= 1.
        """
        P = self._path(path)
        edges = len(P) - 1
        for i, q in enumerate(P):
            why = self.robot.limit_violation(q)
            if why:
                edge = min(i, max(edges - 1, 0))
                return PathCertificate(False, edges, edge, f"waypoint {i}: {why}")
        if edges == 0:
            if self.validity.is_valid(P[0]):
                return PathCertificate(True, 0, None, "")
            return PathCertificate(False, 0, 0, "waypoint 0 is in collision")
        for i in range(edges):
            if not self.motion.check_motion(P[i], P[i + 1]):
                return PathCertificate(False, edges, i, f"edge {i} could not be certified free")
        return PathCertificate(True, edges, None, "")

    def clearance(self, q: ArrayLike) -> float:
        """Smallest signed distance (m) between any checked pair at ``q`` (< 0: overlap).

        ``inf`` when nothing is checked (no obstacles, no self-collision pairs).
        """
        q = self.robot.configuration(q, "q")
        return self.validity.clearance(q)[0]

    def closest_pair(self, q: ArrayLike) -> tuple[float, tuple[str, str] | None]:
        """:meth:`clearance` and the names of the two bodies that realise it."""
        q = self.robot.configuration(q, "q")
        d, p = self.validity.clearance(q)
        return d, (self.validity.pair_label(p) if p >= 0 else None)

    def path_clearance(self, path: ArrayLike) -> PathClearance:
        """The smallest clearance over a whole path, edges included, bracketed.

        The edges are searched together by :meth:`MotionCertifier.path_min_clearance`
        (branch and bound on certified motion bounds, one evaluation budget for the whole
        path), so the minimum between samples is not missed: the true minimum over the
        path lies in ``[lower_m, upper_m]``.

        Raises:
            InvalidInputError: not an (m, dof) array of finite values with m >= 1.
        """
        P = self._path(path)
        if len(P) == 1:
            upper, pair = self.validity.clearance(P[0])
            lower = upper
        else:
            lower, upper, pair = self.motion.path_min_clearance(P)
        names = self.validity.pair_label(pair) if pair >= 0 else None
        return PathClearance(float(lower), float(upper), names)

    def clearance_profile(
        self, path: ArrayLike, step_rad: float = 0.02
    ) -> tuple[np.ndarray, np.ndarray]:
        """Clearance along a path, sampled at least every ``step_rad`` (max joint change).

        Returns:
            ``(s, d)``: (k,) cumulative joint-space arc length (rad) and (k,) clearance (m).
        """
        P = self._path(path)
        if not step_rad > 0:
            raise InvalidInputError("must be positive", where="step_rad")
        pts = [P[0]]
        for a, b in itertools.pairwise(P):
            n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step_rad)))
            for k in range(1, n + 1):
                pts.append(a + (b - a) * (k / n))
        Q = np.array(pts)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
        d = np.array([self.validity.clearance(q)[0] for q in Q])
        return s, d

    def _path(self, path: ArrayLike) -> np.ndarray:
        try:
            P = np.array(path, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError("expected an (m, dof) array", where="path") from exc
        if P.ndim != 2 or P.shape[1] != self.robot.dof or P.shape[0] < 1:
            raise InvalidInputError(
                f"expected an (m, {self.robot.dof}) array with m >= 1, got shape {P.shape}",
                where="path",
            )
        if not np.all(np.isfinite(P)):
            raise InvalidInputError("joint values must be finite", where="path")
        return P
