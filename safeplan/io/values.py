"""The one strict reader of numbers in parsed JSON/YAML documents (and public constructors).

Every file format (scenarios, scenes, MoveIt PlanningScenes, task files, MotionPlanRequests)
and every shape constructor reads its numbers through this module, so they all agree
(docs/formats.md, "Numbers and limits"):

- a number is a JSON/YAML integer or float (numpy scalars too); booleans (``true`` is
  not 1), strings (``"0.1"`` is not 0.1), ``null``, lists and mappings are refused
  with the field named and what was found: ``feature 3, field "bounds.tilt": expected
  a number, got true (a boolean)``;
- NaN and infinities are refused, and so are integers too large for a float;
- each kind of quantity has a range (:class:`Quantity`, limits from
  :data:`safeplan.tolerances.TOL`): values that are finite but absurd (a box of
  ``1e300`` m, a point at ``1e300``) are refused before they reach FCL or LAPACK;
- directions are normalised without overflow (``1e200 0 0`` is ``+x``);
- rotation matrices and 4x4 rigid transforms follow one rule
  (:func:`read_rotation`, :func:`read_transform`);
- a mapping's keys are checked against the accepted ones with one message
  (:func:`check_keys`).

Only :mod:`safeplan.errors` and :mod:`safeplan.tolerances` are imported, so every
stage may use this module.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from safeplan.errors import InvalidInputError
from safeplan.tolerances import TOL

__all__ = [
    "ANGLE_BOUND",
    "COORDINATE",
    "JOINT_VALUE",
    "LENGTH_BOUND",
    "NUMBER",
    "SCALE",
    "SIZE",
    "TIME_LIMIT",
    "Quantity",
    "at_field",
    "check_count",
    "check_keys",
    "describe",
    "read_direction",
    "read_integer",
    "read_keyed_vector",
    "read_mapping",
    "read_number",
    "read_rotation",
    "read_transform",
    "read_vector",
    "short_repr",
    "unit_vector",
]

_MAX_ITEMS_SHOWN = 6
#: vectors up to this length are checked number by number (faster than numpy there)
_SHORT_VECTOR = 16
_MAX_TEXT_SHOWN = 40


@dataclass(frozen=True)
class Quantity:
    """What a number field holds and the closed range ``[low, high]`` it must lie in.

    Attributes:
        noun: the quantity with its article, e.g. ``"a size"``.
        plural: the plural, e.g. ``"sizes"``.
        unit: unit shown in messages (``"m"``, ``"rad"``, ``"s"``; empty for none).
        low: smallest accepted value (``-inf`` for none).
        high: largest accepted value (``inf`` for none).
        low_open: ``low`` itself is refused (``(low, high]``).
    """

    noun: str = "a number"
    plural: str = "numbers"
    unit: str = ""
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False

    def accepts(self, x: float) -> bool:
        """Whether the finite number ``x`` lies in the range."""
        above = x > self.low if self.low_open else x >= self.low
        return above and x <= self.high

    def accepts_all(self, arr: np.ndarray) -> np.ndarray:
        """(n,) flags: which entries of the finite array ``arr`` lie in the range."""
        above = arr > self.low if self.low_open else arr >= self.low
        return above & (arr <= self.high)

    @property
    def range_text(self) -> str:
        """The range for messages, e.g. ``"in [1e-06, 1000] m"`` (empty when unlimited)."""
        unit = f" {self.unit}" if self.unit else ""
        if math.isinf(self.low) and math.isinf(self.high):
            return ""
        if math.isinf(self.high):
            return f"{'>' if self.low_open else '>='} {self.low:g}{unit}"
        if math.isinf(self.low):
            return f"<= {self.high:g}{unit}"
        if self.low == -self.high and not self.low_open:
            return f"in [-{self.high:g}, {self.high:g}]{unit}"
        return f"in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}]{unit}"


#: any finite number
NUMBER = Quantity()
#: positions, points, plane offsets, translations, mesh vertices (metres)
COORDINATE = Quantity(
    "a coordinate", "coordinates", "m", -TOL.max_coordinate_m, TOL.max_coordinate_m
)
#: side lengths, radii and lengths of shapes (metres)
SIZE = Quantity("a size", "sizes", "m", TOL.min_size_m, TOL.max_size_m)
#: mesh scale factors (the scaled vertices are limited as coordinates and sizes)
SCALE = Quantity("a scale factor", "scale factors", "", 0.0, math.inf, low_open=True)
#: sensing error bounds in metres
LENGTH_BOUND = Quantity("an error bound", "error bounds", "m", TOL.min_bound, TOL.max_bound_m)
#: sensing error bounds in radians
ANGLE_BOUND = Quantity("an error bound", "error bounds", "rad", TOL.min_bound, TOL.max_bound_rad)
#: joint values of start and goal configurations (rad or m)
JOINT_VALUE = Quantity(
    "a joint value", "joint values", "", -TOL.max_joint_value, TOL.max_joint_value
)
#: planning time limits (seconds)
TIME_LIMIT = Quantity("a time limit", "time limits", "s", 0.0, TOL.max_time_limit_s, True)


def at_field(where: str | None, field: str) -> str:
    """The place of ``field`` inside ``where``: ``feature 3, field "bounds.tilt"``."""
    return f'{where}, field "{field}"' if where else f'field "{field}"'


# ---------------------------------------------------------------------- messages
def short_repr(value: Any, level: int = 0) -> str:
    """A short JSON-like rendering of a parsed value for messages (lists and text cut)."""
    if value is None:
        return "null"
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, str):
        text = str(value)  # numpy strings too
        return repr(text if len(text) <= _MAX_TEXT_SHOWN else text[:_MAX_TEXT_SHOWN] + "...")
    if isinstance(value, (int, np.integer)):
        digits = int(value).bit_length() * 0.30103
        if digits > _MAX_TEXT_SHOWN:  # repr of a huge int is slow or refused
            return f"an integer of about {digits:.0f} digits"
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, Mapping):
        if level >= 2:
            return "{...}"
        items = [
            f"{short_repr(k, 2)}: {short_repr(v, level + 1)}" for k, v in _first(value.items())
        ]
        more = ", ..." if len(value) > _MAX_ITEMS_SHOWN else ""
        return "{" + ", ".join(items) + more + "}"
    if isinstance(value, (list, tuple, np.ndarray)):
        if level >= 2:
            return "[...]"
        seq = list(value) if not isinstance(value, np.ndarray) or value.ndim else [value.item()]
        items = [short_repr(v, level + 1) for v in seq[:_MAX_ITEMS_SHOWN]]
        more = ", ..." if len(seq) > _MAX_ITEMS_SHOWN else ""
        return "[" + ", ".join(items) + more + "]"
    text = repr(value)
    return text if len(text) <= _MAX_TEXT_SHOWN else text[:_MAX_TEXT_SHOWN] + "..."


def _first(items):
    out: list = []
    for item in items:
        if len(out) == _MAX_ITEMS_SHOWN:
            break
        out.append(item)
    return out


def describe(value: Any) -> str:
    """What a parsed value is, for messages: ``true (a boolean)``, ``'0.1' (a string)``.

    Numbers are shown as they are (``nan``, ``1e+300``); lists and mappings are cut short.
    """
    shown = short_repr(value)
    if isinstance(value, (bool, np.bool_)):
        return f"{shown} (a boolean)"
    if value is None or isinstance(value, (int, float, np.integer, np.floating)):
        return shown
    if isinstance(value, str):
        return f"{shown} (a string)"
    if isinstance(value, Mapping):
        return f"{shown} (a mapping)"
    if isinstance(value, (list, tuple)):
        return f"{shown} (a list of {len(value)})"
    if isinstance(value, np.ndarray):
        return f"{shown} (an array of shape {value.shape})"
    return f"{shown} (a {type(value).__name__})"


# ---------------------------------------------------------------------- scalars
def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def _as_float(value: Any) -> float | None:
    """``float(value)`` for a number, None for anything else (or an int beyond a float)."""
    if not _is_number(value):
        return None
    try:
        return float(value)
    except OverflowError:
        return None


def read_number(value: Any, where: str, quantity: Quantity = NUMBER) -> float:
    """A finite number within ``quantity``'s range.

    Args:
        value: the parsed value.
        where: its place, e.g. ``feature 3, field "bounds.offset"``.
        quantity: what it holds and the range it must lie in.

    Raises:
        InvalidInputError: a boolean, string, null, list, mapping, NaN, infinity, an
            integer too large for a float, or a value out of range.
    """
    x = _as_float(value)
    if x is None:
        if _is_number(value):
            raise InvalidInputError(
                f"expected {quantity.noun}, got {describe(value)}, too large for a float",
                where=where,
            )
        raise InvalidInputError(f"expected a number, got {describe(value)}", where=where)
    if not math.isfinite(x):
        raise InvalidInputError(f"expected a finite number, got {describe(value)}", where=where)
    if not quantity.accepts(x):
        raise InvalidInputError(
            f"expected {quantity.noun} {quantity.range_text}, got {x:g}", where=where
        )
    return x


def read_integer(value: Any, where: str, low: int | None = None, high: int | None = None) -> int:
    """An integer (not a boolean, not a float such as ``1.0``) in ``low .. high``.

    Raises:
        InvalidInputError: not an integer, or out of range.
    """
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
        raise InvalidInputError(f"expected an integer, got {describe(value)}", where=where)
    n = int(value)
    if (low is not None and n < low) or (high is not None and n > high):
        if low is not None and high is not None:
            accepted = f"in {low} .. {high}"
        else:
            accepted = f">= {low}" if low is not None else f"<= {high}"
        raise InvalidInputError(f"expected an integer {accepted}, got {short_repr(n)}", where=where)
    return n


# ---------------------------------------------------------------------- vectors
def _items(value: Any) -> list | None:
    """The items of a list, tuple or 1-D array; None for anything else."""
    if isinstance(value, (list, tuple)):
        return list(value)
    if isinstance(value, np.ndarray) and value.ndim == 1:
        return value.tolist() if value.dtype.kind in "biuf" else list(value)
    return None


def read_vector(
    value: Any,
    count: int | None,
    where: str,
    quantity: Quantity = NUMBER,
    *,
    scalar: bool = False,
    what: str | None = None,
) -> np.ndarray:
    """A (count,) float array of finite numbers within ``quantity``'s range.

    Args:
        value: the parsed value: a list (or tuple, 1-D array) of numbers.
        count: the required length (None: any length).
        where: its place, e.g. ``feature 3, field "point"``.
        quantity: what each entry holds and the range it must lie in.
        scalar: a single number stands for ``count`` equal entries.
        what: the expected form in messages (default ``"3 numbers"``).

    Raises:
        InvalidInputError: not a list of numbers (the bad item is named), wrong
            length, NaN or infinite entries, entries out of range.
    """
    if what is None:
        many = "numbers" if count is None else "1 number" if count == 1 else f"{count} numbers"
        what = f"a number or {many}" if scalar else many
    if scalar and count is not None and _is_number(value):
        x: float | None = read_number(value, where, quantity)
        return np.full(count, x)
    items = _items(value)
    if items is None or (count is not None and len(items) != count):
        raise InvalidInputError(f"expected {what}, got {describe(value)}", where=where)
    floats: list[float] = []
    for i, item in enumerate(items):
        x = _as_float(item)
        if x is None:
            why = "too large for a float" if _is_number(item) else "not a number"
            raise InvalidInputError(
                f"expected {what}, got {describe(value)}: item {i} is {describe(item)}, {why}",
                where=where,
            )
        floats.append(x)
    if len(floats) <= _SHORT_VECTOR:
        # a point or a bound: the same tests number by number, without numpy's overhead
        if not all(map(math.isfinite, floats)):
            raise InvalidInputError(
                f"values must be finite (no NaN or inf), got {short_repr(value)}", where=where
            )
        for i, x in enumerate(floats):
            if not quantity.accepts(x):
                raise InvalidInputError(
                    f"expected {quantity.plural} {quantity.range_text}, got {short_repr(value)}: "
                    f"item {i} is {x:g}",
                    where=where,
                )
        return np.array(floats, dtype=float)
    arr = np.array(floats, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(
            f"values must be finite (no NaN or inf), got {short_repr(value)}", where=where
        )
    ok = quantity.accepts_all(arr)
    if not np.all(ok):
        i = int(np.argmin(ok))
        raise InvalidInputError(
            f"expected {quantity.plural} {quantity.range_text}, got {short_repr(value)}: "
            f"item {i} is {arr[i]:g}",
            where=where,
        )
    return arr


def read_keyed_vector(
    value: Any, keys: tuple[str, ...], where: str, quantity: Quantity = COORDINATE
) -> np.ndarray:
    """A (len(keys),) vector given as a list or as a mapping of its named entries.

    ``{x: 1, z: 2}`` with keys ``("x", "y", "z")`` is ``[1, 0, 2]`` (a missing key is 0),
    as ROS messages (``geometry_msgs/Point``, ``Quaternion``) written as YAML have it.

    Raises:
        InvalidInputError: an unknown key, and everything :func:`read_vector` refuses.
    """
    if isinstance(value, Mapping):
        check_keys(value, keys, where, "key")
        value = [value.get(k, 0.0) for k in keys]
    what = f"{len(keys)} numbers or a mapping of {', '.join(keys)}"
    return read_vector(value, len(keys), where, quantity, what=what)


def unit_vector(arr: np.ndarray, where: str) -> np.ndarray:
    """``arr / |arr|`` for a finite vector, without overflow or underflow.

    The vector is first divided by its largest absolute entry, so ``1e200 0 0`` gives
    ``+x`` (its norm would overflow to inf and the quotient to 0).

    Raises:
        InvalidInputError: a (numerically) zero vector.
    """
    arr = np.asarray(arr, dtype=float)
    items = arr.tolist() if arr.ndim == 1 and arr.size <= _SHORT_VECTOR else None
    if items and all(map(math.isfinite, items)):
        big = max(map(abs, items))  # np.max(np.abs(arr)), exactly (no NaN here)
    else:
        big = float(np.max(np.abs(arr))) if arr.size else 0.0
    if not big > TOL.zero:
        raise InvalidInputError("must be a non-zero vector", where=where)
    arr = arr / big
    return arr / float(np.linalg.norm(arr))


def direction_rows(value: Any, n: int, where: str, allow_empty: bool = False) -> np.ndarray:
    """``value`` as (k, n) rows of finite numbers (a single (n,) vector gives one row).

    For the direction arguments of the Python API (support queries, margins): the
    rows are not normalised here.

    Raises:
        InvalidInputError: not numbers, not (n,) or (k, n) (``k >= 1`` unless
            ``allow_empty``), or a non-finite row (its index is named).
    """
    try:
        D = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInputError(
            f"directions must be numbers, got {short_repr(value)}", where
        ) from exc
    if D.ndim == 1:
        D = D.reshape(1, -1)
    if D.ndim != 2 or D.shape[1] != n or (D.shape[0] == 0 and not allow_empty):
        k = "k >= 0" if allow_empty else "k >= 1"
        raise InvalidInputError(
            f"directions must be ({n},) or (k, {n}) with {k}, got shape {D.shape}", where
        )
    finite = np.all(np.isfinite(D), axis=1)
    if not np.all(finite):
        i = int(np.argmin(finite))
        raise InvalidInputError(f"direction {i} is not finite: {D[i].tolist()}", where)
    return D


def read_direction(value: Any, count: int, where: str, what: str | None = None) -> np.ndarray:
    """A (count,) unit vector from any finite non-zero vector (normalised here).

    Raises:
        InvalidInputError: as :func:`read_vector`, or a zero vector.
    """
    return unit_vector(read_vector(value, count, where, what=what), where)


def check_count(count: int, limit: int, where: str, what: str) -> None:
    """Refuse more than ``limit`` items (e.g. features, vertices).

    Raises:
        InvalidInputError: ``count > limit``.
    """
    if count > limit:
        raise InvalidInputError(
            f'{count} {what}; at most {limit} are accepted (docs/formats.md, "Numbers and limits")',
            where=where,
        )


# ---------------------------------------------------------------------- keys
def read_mapping(value: Any, where: str | None, what: str = "the value", hint: str = "") -> Mapping:
    """``value`` if it is a mapping, else the one message of every reader.

    ``what must be a mapping, got a list of 3 numbers`` (``hint`` adds what the
    mapping holds: ``with an 'obstacles' list``).

    Raises:
        InvalidInputError: ``value`` is not a mapping.
    """
    if not isinstance(value, Mapping):
        more = f" {hint}" if hint else ""
        raise InvalidInputError(f"{what} must be a mapping{more}, got {describe(value)}", where)
    return value


def check_keys(
    mapping: Mapping,
    accepted: Sequence[str],
    where: str | None,
    noun: str = "field",
    *,
    prefix: str = "",
    note: str = "",
) -> None:
    """Refuse a key of ``mapping`` that is not in ``accepted``, naming the first one.

    The one message of every reader: ``unknown field "colour" (accepted: kind, point,
    normal)``. ``noun`` replaces ``field`` (``key`` for the entries of a ROS message,
    ``MotionPlanRequest field``); ``prefix`` is put before the key (``world.``);
    ``note`` is added after the accepted list.

    Raises:
        InvalidInputError: a key not in ``accepted``.
    """
    unknown = [k for k in mapping if k not in accepted]
    if unknown:
        key = str(unknown[0])
        if len(key) > _MAX_TEXT_SHOWN:
            key = key[:_MAX_TEXT_SHOWN] + "..."
        more = f"; {note}" if note else ""
        raise InvalidInputError(
            f'unknown {noun} "{prefix}{key}" (accepted: {", ".join(accepted)}{more})',
            where=where,
        )


# ---------------------------------------------------------------------- rotations
def _matrix(value: Any, n: int, where: str, what: str) -> np.ndarray:
    """A finite (n, n) float array (a fresh copy)."""
    try:
        M = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(
            f"expected a finite {what}, got {describe(value)}", where=where
        ) from None
    if M.shape != (n, n):
        raise InvalidInputError(f"expected a finite {what}, got shape {M.shape}", where=where)
    if not np.all(np.isfinite(M)):
        raise InvalidInputError(
            f"expected a finite {what}, got NaN or infinite entries", where=where
        )
    return M


def _check_rotation(R: np.ndarray, where: str, what: str) -> None:
    deviation = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if deviation > TOL.rotation:
        raise InvalidInputError(
            f"{what} is not a rotation matrix: R^T R differs from the identity by "
            f"{deviation:.3g} (at most {TOL.rotation:g} is accepted)",
            where=where,
        )
    if np.linalg.det(R) <= 0.0:
        raise InvalidInputError(
            f"{what} is not a rotation matrix: its determinant is "
            f"{np.linalg.det(R):.3g}, not +1 (a reflection)",
            where=where,
        )


def read_rotation(value: Any, where: str) -> np.ndarray:
    """A (3, 3) rotation matrix: finite, orthonormal, determinant +1.

    The one rule for every rotation matrix safeplan is given: every entry of
    ``R^T R - I`` is at most ``TOL.rotation`` (1e-6) in absolute value, and ``det R > 0``
    (so, with the first condition, ``det R = 1`` to within about ``3 TOL.rotation``).
    The matrix is returned as given (not re-orthonormalised).

    Args:
        value: the matrix (nested lists or an array).
        where: its place, e.g. ``R_nominal``.

    Raises:
        InvalidInputError: not a finite 3x3 matrix, not orthonormal, or a reflection.
    """
    R = _matrix(value, 3, where, "3x3 matrix")
    _check_rotation(R, where, "the matrix")
    return R


def read_transform(value: Any, where: str) -> np.ndarray:
    """A (4, 4) rigid transform ``[[R, t], [0, 0, 0, 1]]``.

    The rotation part follows :func:`read_rotation`'s rule; the translation must be
    finite; the last row must be exactly ``0 0 0 1`` (a homogeneous transform built by
    any means has it exactly, so anything else is a different kind of matrix).

    Args:
        value: the transform (nested lists or an array).
        where: its place, e.g. ``T_world_object``.

    Returns:
        A fresh (4, 4) float array (the caller may freeze it).

    Raises:
        InvalidInputError: not a finite 4x4 matrix, a rotation part that is not a
            rotation matrix, or a last row other than ``0 0 0 1``.
    """
    T = _matrix(value, 4, where, "4x4 transform")
    _check_rotation(T[:3, :3], where, "the rotation part")
    if np.any(T[3] != (0.0, 0.0, 0.0, 1.0)):
        raise InvalidInputError(f"the last row must be 0 0 0 1, got {T[3].tolist()}", where=where)
    return T
