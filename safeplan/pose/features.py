"""Sensed features: a model element (object frame) paired with a sensed datum.

Theory section "Sensed features" (report sections 2-4). A feature is validated
once, here, where it enters, with the strict number reader of
:mod:`safeplan.io.values`: numbers only (no booleans or strings), finite and within
the limits of docs/formats.md ("Numbers and limits"), unit vectors (non-unit ones
are normalised without overflow), positive bounds, the right dimensions. Later
stages trust it.

Kinds (``space="se3"``): ``face`` with ``normal`` (point and normal) or without
(point only), ``edge`` with ``direction`` or without, ``vertex``, and the curved
surfaces ``cylinder`` (a point on a cylinder's side) and ``sphere``, each with
``normal`` or without. Kinds for
``space="se2"`` (planar objects): ``vertex`` and ``edge`` (direction optional).

Bounds (docs/formats.md, theory "Cone, disk and ball bounds"): one number for a
group of sense variables bounds its norm (a cone of tilts, a disk of edge offsets,
a ball of vertex coordinates: the same in every frame); one value per variable is a
box about named axes: ``tilt_axis`` for two tilts, ``offset_axis`` for two edge
offsets, the data frame's axes for a vertex's ``[x, y, z]``. Norm-bounded groups are
expressed in a basis anchored to the object once the nominal pose is known
(:func:`anchor_batches`), so that the polytope moves rigidly with the data.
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
    SIZE,
    at_field,
    check_keys,
    describe,
    read_direction,
    read_number,
    read_vector,
    short_repr,
)
from safeplan.pose.bound_shapes import Design
from safeplan.pose.kinds import FACE_POLAR, KINDS, KindModel
from safeplan.pose.rotations import cross3, tilt_axes
from safeplan.tolerances import TOL

__all__ = ["Feature", "FeatureBatch", "anchor_batches", "group_features"]

#: bound field -> the feature field naming the first axis of its two-value (box) form
_AXIS_FIELDS = {"tilt": "tilt_axis", "position": "offset_axis"}

_MODEL_FIELDS = {
    "face": ("normal", "offset"),
    "edge": ("point", "direction"),
    "vertex": ("point",),
    "cylinder": ("point", "axis", "radius"),
    "sphere": ("centre", "radius"),
}

#: kinds whose sensed vector is a surface normal (the others sense a direction)
_NORMAL_KINDS = ("face", "cylinder", "sphere")


def _vector(value, dim: int, where: str, name: str) -> np.ndarray:
    return read_vector(value, dim, at_field(where, name), COORDINATE)


def _unit_vector(value, dim: int, where: str, name: str) -> np.ndarray:
    return read_direction(value, dim, at_field(where, name))


def _bound(value, count: int, where: str, name: str) -> np.ndarray:
    """The (count,) bounds of field ``name``; one number stands for ``count`` equal values."""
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
    if not all(map(quantity.accepts, arr.tolist())):
        # out of range: read again with the range, whose message names the item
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
        kind: ``"face"``, ``"edge"``, ``"vertex"``, ``"cylinder"`` or ``"sphere"``.
        space: ``"se3"`` or ``"se2"``.
        point: (d,) sensed point, reference frame (d = 3 in se3, 2 in se2).
        direction: (d,) sensed unit normal (face) or direction (edge), or None (point only).
        model: dict of model arrays in the object frame: ``m`` unit normal/direction
            (faces, edges) or axis (cylinders), ``d`` plane offset (faces,
            ``m . q = d``), ``u`` point on the edge / the vertex / a point on the axis
            (cylinders) / the centre (spheres), ``r`` radius (cylinders, spheres).
        eps: (m,) error bounds of the sense variables, in :attr:`sense` order
            (metres for offsets and positions, radians for tilts).
        polar: tilts given as the report's polar angles (alpha, beta) of the normal.
        index: position of the feature in its scenario (for messages).
        bounds_given: the bounds per bound field, as read.
        ball: per bound field (the kind's ``bounds`` order), True when one number
            bounds the norm of the field's group of sense variables (cone, disk, ball).
        axes: bound field -> unit first axis of its two-value (box) form
            (``tilt_axis``, ``offset_axis``), reference frame.
        name: the feature's ``name`` in its file (for messages), or None.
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
    ball: tuple[bool, ...] = ()
    axes: Mapping[str, np.ndarray] = field(default_factory=dict)
    name: str | None = None

    @property
    def label(self) -> str:
        """How messages name the feature: ``feature 3`` or ``feature 3 ("thumb tip")``."""
        return f"feature {self.index}" + (f' ("{self.name}")' if self.name else "")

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
        ball = self.ball or (False,) * len(self.model_kind.bounds)
        return (self.space, self.kind, self.has_direction, self.polar, ball, tuple(self.axes))

    @property
    def design(self) -> Design:
        """The polytope rows of the feature's bounds (see :class:`Design`)."""
        mk = self.model_kind
        return Design.build(mk.bounds, mk.sense, self.ball or (False,) * len(mk.bounds))

    def bound_ratios(self, residual: np.ndarray) -> np.ndarray:
        """Residuals (m,) against the bounds: one ratio per norm group or box variable.

        The datum is met exactly when every ratio is <= 1 (see :meth:`Design.ratios`).
        """
        return self.design.ratios(np.asarray(residual, float) / self.eps)

    @classmethod
    def from_dict(cls, spec: Mapping, index: int = 0, space: str = "se3") -> Feature:
        """Build a feature from its scenario-file form (see docs/formats.md).

        Raises:
            InvalidInputError: naming the feature index and the field.
        """
        where = f"feature {index}"
        if not isinstance(spec, Mapping):
            raise InvalidInputError(f"expected an object, got {type(spec).__name__}", where=where)
        tag = spec.get("name")
        if isinstance(tag, str) and tag.strip() and len(tag) <= TOL.max_name_chars:
            where = f'feature {index} ("{tag.strip()}")'
        if space not in ("se3", "se2"):
            raise InvalidInputError(f"unknown space {space!r}; accepted: 'se3', 'se2'", where=where)
        dim = 3 if space == "se3" else 2
        allowed = (
            "kind", "model", "point", "normal", "direction", "bounds", "tilt_param", "name",
            "tilt_axis", "offset_axis",
        )  # fmt: skip
        check_keys(spec, allowed, where)
        kind: str | None = spec.get("kind")
        valid_kinds = (
            ("face", "edge", "vertex", "cylinder", "sphere")
            if space == "se3"
            else ("edge", "vertex")
        )
        if kind not in valid_kinds:
            raise InvalidInputError(
                f"unknown kind {short_repr(kind)} for space {space}; accepted: {list(valid_kinds)}",
                where=f'{where}, field "kind"',
            )
        assert kind is not None  # one of valid_kinds
        if "point" not in spec:
            raise InvalidInputError("missing sensed point", where=f'{where}, field "point"')
        point = _vector(spec["point"], dim, where, "point")
        dir_field = "normal" if kind in _NORMAL_KINDS else "direction"
        other = "direction" if kind in _NORMAL_KINDS else "normal"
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
        elif kind == "cylinder":
            model["u"] = _vector(model_spec["point"], dim, where, "model.point")
            model["m"] = _unit_vector(model_spec["axis"], dim, where, "model.axis")
            model["r"] = np.asarray(
                read_number(model_spec["radius"], at_field(where, "model.radius"), SIZE)
            )
        elif kind == "sphere":
            model["u"] = _vector(model_spec["centre"], dim, where, "model.centre")
            model["r"] = np.asarray(
                read_number(model_spec["radius"], at_field(where, "model.radius"), SIZE)
            )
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
        name: str | None  # a bound's, then the feature's
        parts, given, ball = [], {}, []
        for name, count in feat_model.bounds:
            arr = _bound(bounds_spec.get(name), count, where, name)
            parts.append(arr)
            given[name] = arr
            # one number for several variables bounds their norm (polar angles stay a box)
            ball.append(count > 1 and not polar and np.ndim(bounds_spec[name]) == 0)
        axes = _bound_axes(spec, kind, space, direction, feat_model, ball, polar, where)
        eps = np.concatenate(parts)
        for arr in (point, eps, *model.values(), *axes.values()):
            arr.setflags(write=False)
        if direction is not None:
            direction.setflags(write=False)
        name = spec.get("name")
        if name is not None and not (isinstance(name, str) and name.strip()):
            raise InvalidInputError(
                f"expected a non-empty name, got {describe(name)}", where=f'{where}, field "name"'
            )
        if name is not None and len(name) > TOL.max_name_chars:
            raise InvalidInputError(
                f"a name of {len(name)} characters; at most {TOL.max_name_chars}",
                where=f'{where}, field "name"',
            )
        return cls(
            kind, space, point, direction, model, eps, polar, index, given, tuple(ball), axes,
            name.strip() if name else None,
        )  # fmt: skip


def _bound_axes(
    spec: Mapping,
    kind: str,
    space: str,
    direction: np.ndarray | None,
    feat_model: KindModel,
    ball: list[bool],
    polar: bool,
    where: str,
) -> dict[str, np.ndarray]:
    """The first axes of the feature's two-value (box) tilt / offset bounds, by bound field.

    A two-value tilt bound, or a two-value offset bound of an edge, is a box whose
    axes the file must name; a one-number bound is a cone / disk and takes none.

    Raises:
        InvalidInputError: a missing axis, an axis where none applies, a zero axis or
            one parallel to the sensed normal / direction.
    """
    axes: dict[str, np.ndarray] = {}
    box_fields = {
        name
        for (name, count), nb in zip(feat_model.bounds, ball, strict=True)
        if count == 2 and not nb and not polar and space == "se3" and kind != "vertex"
    }
    for name, axis_field in _AXIS_FIELDS.items():
        given = spec.get(axis_field) is not None
        if name in box_fields:
            if not given:
                what = "tilt" if name == "tilt" else "offset"
                raise InvalidInputError(
                    f"a two-value {what} bound is a box about explicit axes and needs field "
                    f'"{axis_field}" (a 3-vector, the first {what}\'s axis): give one number '
                    f"for a {'cone' if name == 'tilt' else 'disk'}, or {axis_field} for the "
                    f"first {what}'s axis",
                    where=at_field(where, f"bounds.{name}"),
                )
            a = read_direction(spec[axis_field], 3, at_field(where, axis_field))
            if direction is not None:
                s = float(np.linalg.norm(np.cross(a, direction)))
                if s < TOL.bound_axis_parallel:
                    dir_field = "normal" if kind in _NORMAL_KINDS else "direction"
                    raise InvalidInputError(
                        f"{axis_field} is parallel to the sensed {dir_field} (|axis x "
                        f"{dir_field}| = {s:.2g}): it must have a part perpendicular to it",
                        where=at_field(where, axis_field),
                    )
            axes[name] = a
        elif given:
            if any(n == name for n, _ in feat_model.bounds) and name not in box_fields:
                why = (
                    f"bounds.{name} is one number (a {'cone' if name == 'tilt' else 'disk'}, "
                    "which needs no axis)"
                    if space == "se3" and kind != "vertex" and not polar
                    else "this feature's bounds name no axes"
                )
            else:
                why = f"this feature has no {name!r} bound of two values"
            raise InvalidInputError(
                f"{axis_field} applies to a two-value {name} bound only; {why}",
                where=at_field(where, axis_field),
            )
    return axes


@dataclass(frozen=True, eq=False)
class FeatureBatch:
    """Features of one kind stacked for vectorised evaluation.

    Attributes:
        model: the kind's pose-function model.
        indices: (k,) scenario indices of the features.
        data: dict of stacked arrays (``p``, ``n``, ``m``, ``u``, ``d``; the bases of the
            sense groups: ``e1``, ``e2`` tilts, ``f1``, ``f2`` edge offsets, ``g`` the
            offset axis of a point-only edge, ``B`` (k, d, d) rows the vertex axes).
        eps: (k, m) error bounds.
        design: the rows the bounds put into the polytope (one design for the batch).
    """

    model: KindModel
    indices: np.ndarray
    data: dict
    eps: np.ndarray
    design: Design | None = None

    @property
    def rows(self) -> Design:
        """The batch's :class:`Design` (one row per sense variable when none was given)."""
        if self.design is not None:
            return self.design
        mk = self.model
        return Design.build(mk.bounds, mk.sense, (False,) * len(mk.bounds))

    def bound_ratios(self, residual: np.ndarray) -> np.ndarray:
        """Residuals (..., k, m) against the bounds: (..., k, q) ratios, <= 1 when met."""
        return self.rows.ratios(residual / self.eps)

    @property
    def k(self) -> int:
        """Number of features in the batch."""
        return int(self.indices.shape[0])


def _plane_axes(n: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``e1``: unit part of ``a`` (k, 3) perpendicular to unit ``n`` (k, 3); ``e2 = n x e1``."""
    e1 = a - np.sum(a * n, -1)[:, None] * n
    e1 = e1 / np.linalg.norm(e1, axis=-1, keepdims=True)
    return e1, cross3(n, e1)


def group_features(features: Sequence[Feature]) -> list[FeatureBatch]:
    """Group features by kind and bound shape into vectorised batches (order of first appearance).

    Norm-bounded groups get a provisional basis here (``tilt_axes`` of the sensed
    vector, the data frame's axes): their residual norms, and so the nominal pose's
    least squares, do not depend on it. :func:`anchor_batches` replaces it.
    """
    groups: dict[tuple, list[Feature]] = {}
    for f in features:
        groups.setdefault(f.key, []).append(f)
    batches = []
    for fs in groups.values():
        f0 = fs[0]
        data = {"p": np.array([f.point for f in fs])}
        for key in ("m", "u", "d", "r"):
            if key in f0.model:
                data[key] = np.array([f.model[key] for f in fs])
        if f0.direction is not None:
            data["n"] = np.array([f.direction for f in fs])
            if f0.space == "se3":
                n = data["n"]
                e = tilt_axes(n)
                if "tilt" in f0.axes and not f0.polar:
                    e = _plane_axes(n, np.array([f.axes["tilt"] for f in fs]))
                data["e1"], data["e2"] = e
                if f0.kind == "edge":
                    o = e
                    if "position" in f0.axes:
                        o = _plane_axes(n, np.array([f.axes["position"] for f in fs]))
                    data["f1"], data["f2"] = o
        elif f0.space == "se3" and f0.kind == "edge":
            if "position" in f0.axes:
                data["g"] = np.array([f.axes["position"] for f in fs])
            else:  # disk: offsets in axes that turn with the object (tilt_axes of the model)
                data["a1"], data["a2"] = tilt_axes(data["m"])
        if f0.kind == "vertex":
            d = f0.point.shape[0]
            data["B"] = np.broadcast_to(np.eye(d), (len(fs), d, d)).copy()
        batches.append(
            FeatureBatch(
                f0.model_kind,
                np.array([f.index for f in fs]),
                data,
                np.array([f.eps for f in fs]),
                f0.design,
            )
        )
    return batches


def anchor_batches(batches: Sequence[FeatureBatch], R_nom: np.ndarray) -> tuple[FeatureBatch, ...]:
    """The batches with every norm-bounded group's basis anchored to the object.

    A cone or disk is drawn in the polytope as a polygon whose first axis is the
    object's: ``R_nom a`` projected perpendicular to the sensed vector, with ``a =
    tilt_axes(m)[0]`` fixed in the object frame; a ball's polyhedron takes the
    object's axes (rows of ``B = R_nom^T``). Data moved rigidly to another frame move
    ``R_nom`` with them, so the polytope moves rigidly too. (Point-only edges carry
    object axes through the pose itself; boxes keep the axes the file names.)

    Args:
        batches: from :func:`group_features`.
        R_nom: (d, d) nominal rotation (object frame -> reference frame).

    Raises:
        InvalidInputError: the ``offset_axis`` of a point-only edge is parallel to the
            edge's direction at the nominal pose.
    """
    out = []
    for b in batches:
        rows = b.rows
        ball = {b.model.bounds[i][0]: nb for i, (_, nb) in enumerate(rows.groups)}
        data = dict(b.data)
        if "e1" in data and not getattr(b.model, "polar", False):
            if b.model.name == "cylinder":  # the first tilt axis along the cylinder's axis
                a = data["m"] @ R_nom.T
                off = np.linalg.norm(cross3(a, data["n"]), axis=-1) < TOL.bound_axis_parallel
                a = np.where(off[:, None], tilt_axes(data["n"])[0], a)  # normal along the axis
            elif b.model.name == "sphere":  # an object axis fixed by the normal's direction
                a = tilt_axes(data["n"] @ R_nom)[0] @ R_nom.T
            else:
                a = tilt_axes(data["m"])[0] @ R_nom.T
            anchored = _plane_axes(data["n"], a)
            if ball.get("tilt"):
                data["e1"], data["e2"] = anchored
            if "f1" in data and ball.get("position"):
                data["f1"], data["f2"] = anchored
        if "B" in data and ball.get("position"):
            data["B"] = np.broadcast_to(R_nom.T, data["B"].shape).copy()
        if "g" in data:
            v = data["m"] @ R_nom.T
            s = np.linalg.norm(cross3(data["g"], v), axis=-1)
            bad = np.nonzero(s < TOL.bound_axis_parallel)[0]
            if bad.size:
                raise InvalidInputError(
                    "offset_axis is parallel to the edge's direction at the nominal pose "
                    f"(|axis x direction| = {s[bad[0]]:.2g}): it must have a part "
                    "perpendicular to it",
                    where=at_field(f"feature {int(b.indices[bad[0]])}", "offset_axis"),
                )
        out.append(FeatureBatch(b.model, b.indices, data, b.eps, b.design))
    return tuple(out)
