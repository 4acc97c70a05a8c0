"""Sensed features: a model element (object frame) paired with a sensed datum.

Theory section "Sensed features" (report sections 2-4). A feature is validated
once, here, where it enters, with the strict number reader of
:mod:`safeplan.io.values`: numbers only (no booleans or strings), finite and within
the limits of docs/formats.md ("Numbers and limits"), unit vectors (non-unit ones
are normalised without overflow), positive bounds, the right dimensions. Later
stages trust it.

Kinds (``space="se3"``): ``face`` with ``normal`` (point and normal) or without
(point only), ``edge`` with ``direction`` or without, ``vertex``. Kinds for
``space="se2"`` (planar objects): ``vertex`` and ``edge`` (direction optional).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from safeplan.errors import InvalidInputError, SafeplanWarning
from safeplan.io.values import (
    ANGLE_BOUND,
    COORDINATE,
    LENGTH_BOUND,
    at_field,
    describe,
    read_direction,
    read_number,
    read_vector,
    short_repr,
)
from safeplan.pose.kinds import FACE_POLAR, KINDS, KindModel
from safeplan.pose.rotations import tilt_axes
from safeplan.tolerances import TOL

__all__ = ["Feature", "FeatureBatch", "group_features"]

_MODEL_FIELDS = {
    "face": ("normal", "offset"),
    "edge": ("point", "direction"),
    "vertex": ("point",),
}


def _vector(value, dim: int, where: str, name: str) -> np.ndarray:
    return read_vector(value, dim, at_field(where, name), COORDINATE)


def _unit_vector(value, dim: int, where: str, name: str) -> np.ndarray:
    return read_direction(value, dim, at_field(where, name))


def _bound(value, count: int, where: str, name: str) -> np.ndarray:
    where_f = at_field(where, f"bounds.{name}")
    if value is None:
        raise InvalidInputError(f"missing error bound {name!r}", where=where_f)
    arr = read_vector(value, count, where_f, scalar=True)
    if np.any(arr <= 0):
        raise InvalidInputError(
            f"bounds must be positive (a zero bound is a perfect sensor), got {describe(value)}",
            where=where_f,
        )
    quantity = ANGLE_BOUND if name == "tilt" else LENGTH_BOUND
    arr = read_vector(value, count, where_f, quantity, scalar=True)
    if name == "tilt" and np.any(arr > TOL.tilt_bound_warn_rad):
        warnings.warn(
            f"{where_f}: a tilt bound of {float(np.max(arr)):.3g} rad "
            f"({np.degrees(float(np.max(arr))):.3g} deg) is unusually large: bounds are "
            "radians, not degrees",
            SafeplanWarning,
            stacklevel=2,
        )
    return arr


@dataclass(frozen=True, eq=False)
class Feature:
    """One sensed feature, validated.

    Attributes:
        kind: ``"face"``, ``"edge"`` or ``"vertex"``.
        space: ``"se3"`` or ``"se2"``.
        point: (d,) sensed point, reference frame (d = 3 in se3, 2 in se2).
        direction: (d,) sensed unit normal (face) or direction (edge), or None (point only).
        model: dict of model arrays in the object frame: ``m`` unit normal/direction,
            ``d`` plane offset (faces, ``m . q = d``), ``u`` point on the edge / the vertex.
        eps: (m,) error bounds of the sense variables, in :attr:`sense` order
            (metres for offsets and positions, radians for tilts).
        polar: tilts given as the report's polar angles (alpha, beta) of the normal.
        index: position of the feature in its scenario (for messages).
    """

    kind: str
    space: str
    point: np.ndarray
    direction: np.ndarray | None
    model: Mapping[str, np.ndarray]
    eps: np.ndarray
    polar: bool = False
    index: int = 0
    bounds_given: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def has_direction(self) -> bool:
        """True when a normal / direction was sensed."""
        return self.direction is not None

    @property
    def model_kind(self) -> KindModel:
        """The kind's pose-function model."""
        if self.polar:
            return FACE_POLAR
        return KINDS[(self.space, self.kind, self.has_direction)]

    @property
    def sense(self) -> tuple[str, ...]:
        """Names of the sense variables."""
        return self.model_kind.sense

    @property
    def symmetry(self) -> tuple[str, ...]:
        """Names of the symmetry variables."""
        return self.model_kind.symmetry

    @property
    def key(self) -> tuple:
        """Grouping key: features with equal keys are evaluated as one batch."""
        return (self.space, self.kind, self.has_direction, self.polar)

    @classmethod
    def from_dict(cls, spec: Mapping, index: int = 0, space: str = "se3") -> Feature:
        """Build a feature from its scenario-file form (see docs/formats.md).

        Raises:
            InvalidInputError: naming the feature index and the field.
        """
        where = f"feature {index}"
        if not isinstance(spec, Mapping):
            raise InvalidInputError(f"expected an object, got {type(spec).__name__}", where=where)
        if space not in ("se3", "se2"):
            raise InvalidInputError(f"unknown space {space!r}; accepted: 'se3', 'se2'", where=where)
        dim = 3 if space == "se3" else 2
        allowed = {"kind", "model", "point", "normal", "direction", "bounds", "tilt_param", "name"}
        unknown = sorted(set(spec) - allowed, key=repr)
        if unknown:
            raise InvalidInputError(
                f"unknown field(s) {unknown}; accepted: {sorted(allowed)}", where=where
            )
        kind = spec.get("kind")
        valid_kinds = ("face", "edge", "vertex") if space == "se3" else ("edge", "vertex")
        if kind not in valid_kinds:
            raise InvalidInputError(
                f"unknown kind {short_repr(kind)} for space {space}; accepted: {list(valid_kinds)}",
                where=f'{where}, field "kind"',
            )
        if "point" not in spec:
            raise InvalidInputError("missing sensed point", where=f'{where}, field "point"')
        point = _vector(spec["point"], dim, where, "point")
        dir_field = "normal" if kind == "face" else "direction"
        other = "direction" if kind == "face" else "normal"
        if other in spec:
            raise InvalidInputError(
                f"a {kind} takes {dir_field!r}, not {other!r}", where=f'{where}, field "{other}"'
            )
        if kind == "vertex" and "direction" in spec:
            raise InvalidInputError(
                "a vertex has no direction", where=f'{where}, field "direction"'
            )
        direction = None
        if spec.get(dir_field) is not None:
            direction = _unit_vector(spec[dir_field], dim, where, dir_field)

        model_spec = spec.get("model")
        if not isinstance(model_spec, Mapping):
            raise InvalidInputError(
                "missing or malformed model element", where=f'{where}, field "model"'
            )
        need = _MODEL_FIELDS[kind]
        unknown = sorted(set(model_spec) - set(need), key=repr)
        if unknown:
            raise InvalidInputError(
                f"unknown model field(s) {unknown}; a {kind} model takes {list(need)}",
                where=f'{where}, field "model"',
            )
        for f in need:
            if f not in model_spec:
                raise InvalidInputError(
                    f"missing model field {f!r}", where=f'{where}, field "model.{f}"'
                )
        model: dict[str, np.ndarray] = {}
        if kind == "face":
            model["m"] = _unit_vector(model_spec["normal"], dim, where, "model.normal")
            off = read_number(model_spec["offset"], at_field(where, "model.offset"), COORDINATE)
            model["d"] = np.asarray(off)
        elif kind == "edge":
            model["u"] = _vector(model_spec["point"], dim, where, "model.point")
            model["m"] = _unit_vector(model_spec["direction"], dim, where, "model.direction")
        else:
            model["u"] = _vector(model_spec["point"], dim, where, "model.point")

        polar = False
        tp = spec.get("tilt_param", "axes")
        if tp not in ("axes", "polar"):
            raise InvalidInputError(
                f"unknown tilt_param {short_repr(tp)}; accepted: 'axes', 'polar'",
                where=f'{where}, field "tilt_param"',
            )
        if tp == "polar":
            if kind != "face" or direction is None or space != "se3":
                raise InvalidInputError(
                    "polar angles apply to sensed face normals in se3 only",
                    where=f'{where}, field "tilt_param"',
                )
            polar = True

        feat_model = FACE_POLAR if polar else KINDS[(space, kind, direction is not None)]
        bounds_spec = spec.get("bounds")
        if not isinstance(bounds_spec, Mapping):
            raise InvalidInputError("missing error bounds", where=f'{where}, field "bounds"')
        needed = dict(feat_model.bounds)
        unknown = sorted(set(bounds_spec) - set(needed), key=repr)
        if unknown:
            raise InvalidInputError(
                f"unknown bound(s) {unknown}; this feature takes {sorted(needed)}",
                where=f'{where}, field "bounds"',
            )
        parts, given = [], {}
        for name, count in feat_model.bounds:
            arr = _bound(bounds_spec.get(name), count, where, name)
            parts.append(arr)
            given[name] = arr
        eps = np.concatenate(parts)
        for arr in (point, eps, *model.values()):
            arr.setflags(write=False)
        if direction is not None:
            direction.setflags(write=False)
        return cls(kind, space, point, direction, model, eps, polar, index, given)


@dataclass(frozen=True, eq=False)
class FeatureBatch:
    """Features of one kind stacked for vectorised evaluation.

    Attributes:
        model: the kind's pose-function model.
        indices: (k,) scenario indices of the features.
        data: dict of stacked arrays (``p``, ``n``, ``m``, ``u``, ``d``).
        eps: (k, m) error bounds.
    """

    model: KindModel
    indices: np.ndarray
    data: dict
    eps: np.ndarray

    @property
    def k(self) -> int:
        """Number of features in the batch."""
        return int(self.indices.shape[0])


def group_features(features: Sequence[Feature]) -> list[FeatureBatch]:
    """Group features by kind into vectorised batches (order of first appearance)."""
    groups: dict[tuple, list[Feature]] = {}
    for f in features:
        groups.setdefault(f.key, []).append(f)
    batches = []
    for fs in groups.values():
        data = {"p": np.array([f.point for f in fs])}
        if fs[0].direction is not None:
            data["n"] = np.array([f.direction for f in fs])
            if fs[0].space == "se3":
                data["e1"], data["e2"] = tilt_axes(data["n"])
        for key in ("m", "u", "d"):
            if key in fs[0].model:
                data[key] = np.array([f.model[key] for f in fs])
        batches.append(
            FeatureBatch(
                fs[0].model_kind,
                np.array([f.index for f in fs]),
                data,
                np.array([f.eps for f in fs]),
            )
        )
    return batches
