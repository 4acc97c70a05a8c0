"""Plan a joint-space path with OMPL whose every edge is certified collision-free.

Section 4 of the planning issue. :func:`plan` checks the request, hands OMPL
the :class:`~safeplan.planning.hook.SafetyChecker` (state validity plus the
certified motion validator), simplifies the path, certifies the simplified path
again and measures its clearance. Failures to find a path are statuses, not
exceptions; malformed requests raise :class:`~safeplan.errors.InvalidInputError`.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from safeplan.errors import InvalidInputError
from safeplan.planning.hook import SafetyChecker

__all__ = ["EDGE_CHECKING", "PlanResult", "PlanStatus", "plan", "planner_names"]

#: Edge checking modes: ``certified`` (ours) or ``discrete`` (OMPL's default validator,
#: for comparison only: it can pass edges through thin obstacles).
EDGE_CHECKING = ("certified", "discrete")


class PlanStatus(str, enum.Enum):
    """Outcome of :func:`plan`."""

    EXACT = "exact"
    APPROXIMATE = "approximate"
    NONE = "none"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A planning result; ``path`` is empty unless a path was found.

    Attributes:
        status: see :class:`PlanStatus`. ``approximate`` paths end short of the goal.
        path: (m, dof) joint path (straight edges between waypoints); (0, dof) if none.
        joint_names: names of the path's columns.
        planner: OMPL planner used.
        edge_checking: ``certified`` or ``discrete``.
        certified: True when the returned path passed :meth:`SafetyChecker.certify_path`.
        message: human-readable detail (why the start is invalid, ...).
        planning_time_s: OMPL's solve time.
        simplification_time_s: path simplification time.
        certification_time_s: time spent certifying the final path.
        total_time_s: wall time of the whole call.
        state_checks: state validity checks during planning and simplification.
        motion_checks: edge checks during planning and simplification.
        min_clearance_m: certified lower bound on the smallest signed distance between
            any checked pair (links, held object grown by its margins, obstacles) over
            the whole path, edges included (:meth:`SafetyChecker.path_clearance`); None
            without a path.
        seed: the OMPL seed used, or None.
        min_clearance_upper_m: a distance found on the path: the true minimum lies in
            ``[min_clearance_m, min_clearance_upper_m]`` (None without a path).
    """

    status: PlanStatus
    path: np.ndarray
    joint_names: tuple[str, ...]
    planner: str
    edge_checking: str
    certified: bool
    message: str
    planning_time_s: float
    simplification_time_s: float
    certification_time_s: float
    total_time_s: float
    state_checks: int
    motion_checks: int
    min_clearance_m: float | None
    seed: int | None
    min_clearance_upper_m: float | None = None

    @property
    def solved(self) -> bool:
        """True for an exact or approximate path."""
        return self.status in (PlanStatus.EXACT, PlanStatus.APPROXIMATE)


def planner_names() -> tuple[str, ...]:
    """OMPL planners usable by name in :func:`plan`."""
    from safeplan.adapters.ompl_ import planner_names as names

    return names()


def plan(
    checker: SafetyChecker,
    start: ArrayLike,
    goal: ArrayLike,
    *,
    planner: str = "RRTConnect",
    time_limit_s: float = 5.0,
    seed: int | None = None,
    simplify: bool = True,
    simplify_time_s: float = 1.0,
    edge_checking: str = "certified",
    planner_range: float | None = None,
) -> PlanResult:
    """Plan a certified joint path from ``start`` to ``goal``.

    Args:
        checker: the safety checker (robot, scene, held object).
        start: (dof,) start configuration.
        goal: (dof,) goal configuration.
        planner: any OMPL geometric planner bound in Python (see :func:`planner_names`).
        time_limit_s: planning time budget (the simplification has its own).
        seed: positive OMPL random seed for reproducible runs; None leaves it alone.
        simplify: shortcut the path afterwards (every shortcut is certified).
        simplify_time_s: simplification budget (0: OMPL's "simplify max").
        edge_checking: ``"certified"`` or ``"discrete"`` (OMPL's validator at its default
            resolution; the final path is still certified and ``certified`` says so).
        planner_range: the planner's maximum step (rad), for planners that have one.

    Raises:
        InvalidInputError: malformed start/goal (length, finiteness), unknown planner or
            edge checking mode, non-positive time limit or seed.
    """
    t0 = time.perf_counter()
    robot = checker.robot
    q_start = robot.configuration(start, "start")
    q_goal = robot.configuration(goal, "goal")
    if edge_checking not in EDGE_CHECKING:
        raise InvalidInputError(
            f"unknown mode {edge_checking!r}; expected one of {', '.join(EDGE_CHECKING)}",
            where="edge_checking",
        )
    if not (np.isfinite(time_limit_s) and time_limit_s > 0):
        raise InvalidInputError(
            f"must be a positive number, got {time_limit_s}", where="time_limit"
        )
    if seed is not None and (int(seed) != seed or seed <= 0):
        raise InvalidInputError(f"must be a positive integer, got {seed}", where="seed")
    from safeplan.adapters.ompl_ import JointSpaceProblem

    problem = JointSpaceProblem(
        robot.lower,
        robot.upper,
        checker.is_valid_trusted,
        checker.check_motion_trusted if edge_checking == "certified" else None,
        planner=planner,
        planner_range=planner_range,
    )

    def result(status, path=None, message="", times=(0.0, 0.0, 0.0), certified=False, clr=None):
        clr = clr or (None, None)
        counts = checks1 or (checker.state_checks, motion_count())
        return PlanResult(
            status=status,
            path=np.zeros((0, robot.dof)) if path is None else path,
            joint_names=robot.joint_names,
            planner=planner,
            edge_checking=edge_checking,
            certified=certified,
            message=message,
            planning_time_s=times[0],
            simplification_time_s=times[1],
            certification_time_s=times[2],
            total_time_s=time.perf_counter() - t0,
            state_checks=counts[0] - checks0[0],
            motion_checks=counts[1] - checks0[1],
            min_clearance_m=clr[0],
            seed=seed,
            min_clearance_upper_m=clr[1],
        )

    def motion_count() -> int:
        return checker.motion_checks if edge_checking == "certified" else problem.motion_checks

    checks0 = (checker.state_checks, motion_count())
    checks1: tuple[int, int] | None = None
    for q, status, name in (
        (q_start, PlanStatus.INVALID_START, "start"),
        (q_goal, PlanStatus.INVALID_GOAL, "goal"),
    ):
        why = robot.limit_violation(q)
        if why is None and not checker.is_valid_trusted(q):
            d, pair = checker.closest_pair(q)
            if pair is None:  # no body pair to name (none is checked)
                why = "in collision"
            else:
                why = (
                    f"in collision: {_body_words(pair[0])} overlaps {_body_words(pair[1])} "
                    f"by {1e3 * -d:.3g} mm"
                )
        if why is not None:
            return result(status, message=f"{name}: {why}")

    outcome = problem.solve(q_start, q_goal, time_limit_s, seed)
    if outcome.status == "none":
        return result(
            PlanStatus.NONE,
            message=f"no path found within {time_limit_s:g} s",
            times=(outcome.time_s, 0.0, 0.0),
        )
    path, t_simplify = outcome.path, 0.0
    if simplify:
        simplified, t_simplify = problem.simplify(simplify_time_s)
    checks1 = (checker.state_checks, motion_count())
    t1 = time.perf_counter()
    certificate = checker.certify_path(simplified if simplify else path)
    if simplify and certificate.valid:
        path = simplified
    elif simplify and edge_checking == "certified":
        # the raw path's edges were certified while planning: fall back to it
        certificate = checker.certify_path(path)
    elif simplify:
        path = simplified  # discrete edges: report the shortcut path and its verdict
    t_cert = time.perf_counter() - t1
    clearance = checker.path_clearance(path)
    status = PlanStatus.EXACT if outcome.status == "exact" else PlanStatus.APPROXIMATE
    message = "" if certificate.valid else certificate.message
    if status is PlanStatus.APPROXIMATE:
        message = (message + "; " if message else "") + "the path ends short of the goal"
    return result(
        status,
        path=path,
        message=message,
        times=(outcome.time_s, t_simplify, t_cert),
        certified=certificate.valid,
        clr=(clearance.lower_m, clearance.upper_m),
    )


def _body_words(name: str) -> str:
    """A collision body as a user knows it: the held object is not ``<attached>_0``."""
    from safeplan.planning.validity import ATTACHED_NAME

    if name.startswith(ATTACHED_NAME):
        return "the held object (grown by its margin for the pose uncertainty)"
    return f'"{name}"'
