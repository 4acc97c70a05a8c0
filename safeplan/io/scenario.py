"""Scenario files: sensed features of one object (JSON or YAML).

Format (docs/formats.md)::

    {"space": "se3", "chart": "local", "nominal": "wahba",
     "object": {"box": {"size": [0.12, 0.08, 0.05]}},
     "features": [{"kind": "face", "model": {"normal": [0, 0, 1], "offset": 0.025},
                   "point": [...], "normal": [...],
                   "bounds": {"offset": 0.001, "tilt": 0.009}}, ...]}

Files are read by :func:`safeplan.io.files.read_document` (size, nesting, duplicate
keys, one YAML number rule) and their numbers by :mod:`safeplan.io.values`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from safeplan.errors import InvalidInputError
from safeplan.io.files import read_document
from safeplan.io.values import check_count, check_keys, describe, short_repr
from safeplan.pose.charts import CHARTS
from safeplan.pose.features import Feature
from safeplan.pose.nominal import NOMINAL_METHODS
from safeplan.tolerances import TOL

__all__ = ["Scenario", "load_scenario", "scenario_from_dict"]

_TOP_FIELDS = (
    "space", "chart", "nominal", "method", "object", "features", "name", "description", "frame",
)  # fmt: skip
#: pose-bound methods a scenario may name (the CLI also accepts "first-order")
_METHODS = ("rigorous", "first_order")


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario.

    Attributes:
        space: ``"se3"`` or ``"se2"``.
        chart: chart for reporting the polytope.
        nominal: nominal-pose method.
        features: validated features.
        object_spec: the raw ``object`` entry (parsed by :mod:`safeplan.geometry`) or None.
        base_dir: folder that relative paths in the file resolve against.
        frame: name of the reference frame the data are expressed in (informative).
        method: pose-bound method, ``"rigorous"`` (guaranteed, default) or ``"first_order"``.
    """

    space: str
    chart: str
    nominal: str
    features: tuple[Feature, ...]
    object_spec: Mapping | None
    base_dir: Path
    frame: str | None = None
    method: str = "rigorous"

    @property
    def object_shape(self):
        """The object's shape (see :func:`safeplan.geometry.shape_from_spec`) or None."""
        if self.object_spec is None:
            return None
        from safeplan.geometry import shape_from_spec

        return shape_from_spec(self.object_spec, where='field "object"', base_dir=self.base_dir)

    @property
    def object_radius_m(self) -> float | None:
        """Radius of the object about its origin, or None when no object is given."""
        shape = self.object_shape
        return None if shape is None else float(shape.radius_m)


def scenario_from_dict(doc: object, base_dir: str | Path = ".") -> Scenario:
    """Validate a scenario document (already parsed).

    Raises:
        InvalidInputError: naming the feature index and field.
    """
    if not isinstance(doc, Mapping):
        raise InvalidInputError("a scenario must be a JSON/YAML object with a 'features' list")
    check_keys(doc, _TOP_FIELDS, "scenario")
    space = doc.get("space", "se3")
    if space not in ("se3", "se2"):
        raise InvalidInputError(
            f"unknown space {short_repr(space)}; accepted: 'se3', 'se2'", where='field "space"'
        )
    chart = doc.get("chart", "se2" if space == "se2" else "local")
    if chart not in CHARTS:
        raise InvalidInputError(
            f"unknown chart {short_repr(chart)}; accepted: {list(CHARTS)}", where='field "chart"'
        )
    if (space == "se2") != (chart == "se2"):
        raise InvalidInputError(
            f"chart {chart!r} does not fit space {space!r}", where='field "chart"'
        )
    nominal = doc.get("nominal", "wahba")
    if nominal not in NOMINAL_METHODS:
        raise InvalidInputError(
            f"unknown nominal method {short_repr(nominal)}; accepted: {list(NOMINAL_METHODS)}",
            where='field "nominal"',
        )
    method = doc.get("method", "rigorous")
    if method == "first-order":
        method = "first_order"
    if method not in _METHODS:
        raise InvalidInputError(
            f"unknown pose-bound method {short_repr(method)}; accepted: {list(_METHODS)}",
            where='field "method"',
        )
    feats = doc.get("features")
    if not isinstance(feats, list) or not feats:
        raise InvalidInputError(
            "'features' must be a non-empty list: at least one sensed feature is needed "
            "to fix a nominal pose",
            where='field "features"',
        )
    check_count(len(feats), TOL.max_features, 'field "features"', "features")
    features = tuple(Feature.from_dict(f, i, space) for i, f in enumerate(feats))
    obj = doc.get("object")
    if obj is not None and not isinstance(obj, Mapping):
        raise InvalidInputError(
            "expected an object such as {box: {size: [...]}}", where='field "object"'
        )
    frame = doc.get("frame")
    if frame is not None and (not isinstance(frame, str) or not frame):
        raise InvalidInputError(
            f"expected the name of a frame, got {describe(frame)}", where='field "frame"'
        )
    scen = Scenario(space, chart, nominal, features, obj, Path(base_dir), frame, method)
    if obj is not None:
        _ = scen.object_shape  # validate now, where the data enter
    return scen


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file (JSON, or YAML for other suffixes).

    Raises:
        InvalidInputError: malformed file or content (the message names the place).
    """
    path = Path(path)
    doc = read_document(path)
    try:
        return scenario_from_dict(doc, path.parent)
    except InvalidInputError as exc:
        raise InvalidInputError(str(exc), where=str(path)) from exc
