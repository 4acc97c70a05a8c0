"""One exception hierarchy for every stage of safeplan.

Messages say what was wrong, where (for example ``feature 3, field "normal"``)
and what is accepted. Backend errors are re-raised ``from`` the original.
"""

from __future__ import annotations

__all__ = [
    "EnclosureError",
    "InconsistentDataError",
    "InvalidInputError",
    "MissingExtraError",
    "OutputError",
    "PlanningError",
    "SafeplanError",
    "SafeplanWarning",
    "SingularChartError",
    "SolverError",
    "UnboundedError",
]


class SafeplanError(Exception):
    """Base class of every error safeplan raises on purpose."""


class InvalidInputError(SafeplanError, ValueError):
    """Input data are malformed: wrong shape, non-finite, unknown field, bad bound.

    Attributes:
        where: where the bad value sits, e.g. ``feature 3, field "normal"``.
    """

    def __init__(self, message: str, where: str | None = None) -> None:
        self.where = where
        super().__init__(f"{where}: {message}" if where else message)


class InconsistentDataError(SafeplanError):
    """The sensed data contradict each other: the pose polytope is empty.

    Attributes:
        conflicting: indices of the features to blame: a set whose removal makes the
            rest consistent (safeplan/pose/diagnosis.py), else the features involved
            (may be empty).
    """

    def __init__(self, message: str, conflicting: tuple[int, ...] = ()) -> None:
        self.conflicting = tuple(conflicting)
        super().__init__(message)


class EnclosureError(SafeplanError):
    """The guaranteed pose bounds cannot be closed: the errors are too large for the geometry.

    Attributes:
        feature: index of the feature whose linearisation remainder grows fastest.
    """

    def __init__(self, message: str, feature: int | None = None) -> None:
        self.feature = feature
        super().__init__(message)


class UnboundedError(SafeplanError):
    """A quantity asked for is unbounded because the data leave a pose direction free.

    Attributes:
        free_directions: (k, n) array of unit pose-space directions left free.
    """

    def __init__(self, message: str, free_directions=None) -> None:
        self.free_directions = free_directions
        super().__init__(message)


class SolverError(SafeplanError):
    """A numerical solver ended without an answer that proves anything.

    Not a statement about the data: an LP status other than optimal, infeasible or
    unbounded (after the retries of :class:`safeplan.adapters.highs_.ReusableLP`)
    is reported as this, never as unboundedness or inconsistency.
    """


class SingularChartError(SafeplanError):
    """A pose chart is singular at the requested pose (e.g. Euler ZYZ at theta = 0)."""


class PlanningError(SafeplanError):
    """A planning request cannot be set up (bad start/goal, robot, task file)."""


class MissingExtraError(SafeplanError, ImportError):
    """An optional extra needed for this feature is not installed."""

    def __init__(self, what: str, extra: str) -> None:
        super().__init__(f"{what} needs the optional extra: pip install 'safeplan[{extra}]'")


class SafeplanWarning(UserWarning):
    """An input that is valid but probably not what was meant (e.g. degrees given as radians)."""


class OutputError(SafeplanError):
    """An output file or stream cannot be written (the CLI exits 2).

    Attributes:
        target: the file path, or ``"stdout"``.
        reason: why, e.g. ``"Permission denied"``.
    """

    def __init__(self, target: str, reason: str) -> None:
        self.target = target
        self.reason = reason
        super().__init__(f"cannot write {target}: {reason}")
