"""Thin adapter around OMPL 2's Python bindings: joint-space problems, planners, paths.

OMPL's states, spaces and planners stay in here; callers pass plain callables
(``is_valid(q) -> bool`` and optionally ``check_motion(qa, qb) -> bool`` on
(dof,) numpy arrays) and get numpy paths back. A custom edge check is
installed as a Python subclass of ``ob.MotionValidator``, which every bound
planner and the path simplifier use.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from safeplan.errors import InvalidInputError

__all__ = ["JointSpaceProblem", "SolveOutcome", "install_checks", "planner_names"]

DEFAULT_PLANNER = "RRTConnect"


def planner_names() -> tuple[str, ...]:
    """Names of the geometric planners OMPL's Python bindings expose."""
    names = []
    for name in dir(og):
        cls = getattr(og, name)
        if isinstance(cls, type) and issubclass(cls, ob.Planner) and cls is not ob.Planner:
            names.append(name)
    return tuple(sorted(names))


@dataclass(frozen=True)
class SolveOutcome:
    """What one OMPL solve produced.

    Attributes:
        status: ``"exact"``, ``"approximate"`` or ``"none"``.
        path: (m, dof) joint path; (0, dof) when ``status == "none"``.
        time_s: OMPL's own planning time.
    """

    status: str
    path: np.ndarray
    time_s: float


class _MotionValidator(ob.MotionValidator):
    """Routes OMPL's edge checks to a Python callable on numpy arrays."""

    def __init__(self, si, fn: Callable[[np.ndarray, np.ndarray], bool], dof: int) -> None:
        super().__init__(si)
        self._fn = fn
        self._dof = dof

    def checkMotion(self, s1, s2) -> bool:
        n = self._dof
        return bool(self._fn(np.array(s1[0:n]), np.array(s2[0:n])))


class JointSpaceProblem:
    """A box-bounded joint-space planning problem for one planner.

    Args:
        lower: (dof,) lower joint limits.
        upper: (dof,) upper joint limits.
        is_valid: state validity on (dof,) arrays.
        check_motion: edge check on two (dof,) arrays; None keeps OMPL's discrete
            validator (at ``resolution``, a fraction of the space's extent).
        planner: an OMPL planner name (see :func:`planner_names`).
        resolution: discrete validator resolution (OMPL's default 0.01).
        planner_range: the planner's step length (rad), for planners that have one.

    Raises:
        InvalidInputError: unknown planner name (the message lists the known ones).
    """

    def __init__(
        self,
        lower: Sequence[float] | np.ndarray,
        upper: Sequence[float] | np.ndarray,
        is_valid: Callable[[np.ndarray], bool],
        check_motion: Callable[[np.ndarray, np.ndarray], bool] | None = None,
        planner: str = DEFAULT_PLANNER,
        resolution: float = 0.01,
        planner_range: float | None = None,
    ) -> None:
        known = planner_names()
        if planner not in known:
            raise InvalidInputError(
                f"unknown planner {planner!r}; available: {', '.join(known)}", where="planner"
            )
        n = len(lower)
        self._dof = n
        # One space per problem: the checking resolution lives on the space.
        space = ob.RealVectorStateSpace(n)
        bounds = ob.RealVectorBounds(n)
        for i, (lo, hi) in enumerate(zip(lower, upper, strict=True)):
            bounds.setLow(i, float(lo))
            bounds.setHigh(i, float(hi))
        space.setBounds(bounds)
        self._space = space
        ss = og.SimpleSetup(space)
        ss.setStateValidityChecker(lambda s: bool(is_valid(np.array(s[0:n]))))
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(float(resolution))
        self._validator = None
        if check_motion is not None:
            self._validator = _MotionValidator(si, check_motion, n)
            si.setMotionValidator(self._validator)
        p = getattr(og, planner)(si)
        if planner_range is not None and hasattr(p, "setRange"):
            p.setRange(float(planner_range))
        ss.setPlanner(p)
        si.setup()  # computes the discrete validator's segment length
        self._ss = ss
        self._si = si
        self.planner = planner

    @property
    def motion_checks(self) -> int:
        """Edges checked so far by the installed motion validator."""
        return int(self._si.getMotionValidator().getCheckedMotionCount())

    def check_motion(self, qa: Sequence[float], qb: Sequence[float]) -> bool:
        """The installed motion validator's verdict on the edge ``qa -> qb``."""
        n = self._dof
        a, b = self._space.allocState(), self._space.allocState()
        a[0:n] = [float(v) for v in qa]
        b[0:n] = [float(v) for v in qb]
        return bool(self._si.checkMotion(a, b))

    def segment_count(self, qa: Sequence[float], qb: Sequence[float]) -> int:
        """Pieces OMPL's discrete validator cuts the edge ``qa -> qb`` into."""
        n = self._dof
        a, b = self._space.allocState(), self._space.allocState()
        a[0:n] = [float(v) for v in qa]
        b[0:n] = [float(v) for v in qb]
        return int(self._space.validSegmentCount(a, b))

    def solve(
        self, start: np.ndarray, goal: np.ndarray, time_limit_s: float, seed: int | None
    ) -> SolveOutcome:
        """Plan from ``start`` to ``goal`` within ``time_limit_s`` seconds."""
        n = self._dof
        s, g = self._space.allocState(), self._space.allocState()
        s[0:n] = [float(v) for v in start]
        g[0:n] = [float(v) for v in goal]
        self._ss.setStartAndGoalStates(s, g)
        if seed is not None:
            # OMPL re-seeds fine after first use but logs an error saying it may not.
            with quiet(ou.LOG_NONE):
                ou.RNG.setSeed(int(seed))
        with quiet():
            status = self._ss.solve(float(time_limit_s))
        t = float(self._ss.getLastPlanComputationTime())
        kind = status.getStatus()
        T = ob.PlannerStatus.PlannerStatusType
        if kind == T.EXACT_SOLUTION and self._ss.haveExactSolutionPath():
            return SolveOutcome("exact", self._path(), t)
        if kind == T.APPROXIMATE_SOLUTION and self._ss.haveSolutionPath():
            return SolveOutcome("approximate", self._path(), t)
        return SolveOutcome("none", np.zeros((0, n)), t)

    def simplify(self, time_s: float) -> tuple[np.ndarray, float]:
        """Simplify the last solution in place (OMPL's shortcutting); returns (path, seconds)."""
        with quiet():
            self._ss.simplifySolution(float(time_s))
        return self._path(), float(self._ss.getLastSimplificationTime())

    def _path(self) -> np.ndarray:
        n = self._dof
        states = self._ss.getSolutionPath().getStates()
        return np.array([st[0:n] for st in states], dtype=float).reshape(-1, n)


def install_checks(
    setup,
    is_valid: Callable[[np.ndarray], bool],
    check_motion: Callable[[np.ndarray, np.ndarray], bool],
    dof: int,
) -> tuple:
    """Install a state check and an edge check on a user's OMPL set-up.

    Args:
        setup: an ``og.SimpleSetup`` or an ``ob.SpaceInformation`` whose state space
            is a ``RealVectorStateSpace`` of ``dof`` joints.
        is_valid: state validity on (dof,) arrays.
        check_motion: edge check on two (dof,) arrays.
        dof: the robot's joint count.

    Returns:
        The installed callable and validator: OMPL keeps only weak references to
        Python objects, so the caller must keep these alive as long as ``setup``.

    Raises:
        InvalidInputError: not a SimpleSetup / SpaceInformation, or a state space
            that is not a ``dof``-dimensional real vector space.
    """
    if isinstance(setup, og.SimpleSetup):
        si = setup.getSpaceInformation()
    elif isinstance(setup, ob.SpaceInformation):
        si = setup
    else:
        raise InvalidInputError(
            f"expected an ompl.geometric.SimpleSetup or ompl.base.SpaceInformation, got "
            f"{type(setup).__name__}",
            "install(setup)",
        )
    space = si.getStateSpace()
    dim = int(space.getDimension())
    if not isinstance(space, ob.RealVectorStateSpace) or dim != dof:
        raise InvalidInputError(
            f"the state space must be a RealVectorStateSpace of the robot's {dof} joints "
            f"(in its joint order), got {type(space).__name__} of dimension {dim}",
            "install(setup)",
        )

    def state_valid(s) -> bool:
        return bool(is_valid(np.array(s[0:dof])))

    si.setStateValidityChecker(state_valid)
    validator = _MotionValidator(si, check_motion, dof)
    si.setMotionValidator(validator)
    return state_valid, validator


@contextlib.contextmanager
def quiet(level=ou.LOG_WARN) -> Iterator[None]:
    """Raise OMPL's log threshold for a while (its "Info:" lines and seed notices)."""
    previous = ou.getLogLevel()
    ou.setLogLevel(level)
    try:
        yield
    finally:
        ou.setLogLevel(previous)
