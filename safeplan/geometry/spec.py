"""Shape specs: ``{kind: {fields}}`` mappings (scenario objects, scene obstacles) to shapes.

Format reference: docs/formats.md (shapes). Numbers are read by
:mod:`safeplan.io.values`; mesh files by :meth:`safeplan.geometry.meshes.Mesh.load`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from safeplan.errors import InvalidInputError
from safeplan.geometry.meshes import Mesh
from safeplan.geometry.primitives import Box, Shape, Sphere, axial_shape
from safeplan.io.values import (
    SCALE,
    SIZE,
    at_field,
    check_keys,
    describe,
    read_number,
    read_vector,
)

__all__ = ["SHAPE_KINDS", "shape_from_spec"]


SHAPE_KINDS: dict[str, tuple[str, ...]] = {
    "box": ("size",),
    "sphere": ("radius",),
    "cylinder": ("radius", "length"),
    "cone": ("radius", "length"),
    "capsule": ("radius", "length"),
    "mesh": ("path", "scale"),
}
_REQUIRED = {"mesh": ("path",)}


def shape_from_spec(spec: Any, where: str, base_dir: Path | None = None) -> Shape:
    """Parse a shape spec such as ``{"box": {"size": [0.12, 0.08, 0.05]}}``.

    The spec has exactly one key naming the kind: ``box`` (``size``: 3 full side
    lengths), ``sphere`` (``radius``), ``cylinder`` / ``cone`` / ``capsule``
    (``radius``, ``length``), ``mesh`` (``path`` relative to ``base_dir``, optional
    ``scale``: a number or 3 numbers). Lengths are metres.

    Args:
        spec: the parsed JSON/YAML value.
        where: where the spec sits (e.g. ``'obstacle "shelf"'``), for messages.
        base_dir: folder that mesh paths are relative to.

    Returns:
        the shape.

    Raises:
        InvalidInputError: not a one-key mapping, unknown kind or field, missing
            field, non-positive or non-finite size, unreadable mesh.
    """
    kinds = ", ".join(SHAPE_KINDS)
    if not isinstance(spec, Mapping) or len(spec) != 1:
        raise InvalidInputError(
            f"a shape is a mapping with exactly one key naming its kind ({kinds}), "
            f"got {describe(spec)}",
            where=where,
        )
    ((kind, fields),) = spec.items()
    if kind not in SHAPE_KINDS:
        raise InvalidInputError(f'unknown shape kind "{kind}" (accepted: {kinds})', where=where)
    where_k = f"{where}, {kind}"
    if not isinstance(fields, Mapping):
        raise InvalidInputError(
            f"the fields of a {kind} must be a mapping, got {describe(fields)}", where=where_k
        )
    allowed = SHAPE_KINDS[kind]
    check_keys(fields, allowed, where_k)
    required = _REQUIRED.get(kind, allowed)
    missing = [k for k in required if k not in fields]
    if missing:
        raise InvalidInputError(f'missing field "{missing[0]}"', where=where_k)
    if kind == "box":
        return Box(tuple(read_vector(fields["size"], 3, at_field(where_k, "size"), SIZE)))
    if kind == "sphere":
        return Sphere(read_number(fields["radius"], at_field(where_k, "radius"), SIZE))
    if kind in ("cylinder", "cone", "capsule"):
        return axial_shape(
            kind,
            read_number(fields["radius"], at_field(where_k, "radius"), SIZE),
            read_number(fields["length"], at_field(where_k, "length"), SIZE),
        )
    path = fields["path"]
    if not isinstance(path, str) or not path:
        raise InvalidInputError(
            f"expected a file path, got {describe(path)}", where=at_field(where_k, "path")
        )
    scale = read_vector(fields.get("scale", 1.0), 3, at_field(where_k, "scale"), SCALE, scalar=True)
    return Mesh.load(path, base_dir=base_dir, scale=scale, where=where_k)
