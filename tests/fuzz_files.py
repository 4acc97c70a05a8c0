"""Shipped documents and how to break them, for the whole-file fuzz tests.

The documents are found at run time (``safeplan/data``, ``tests/data``), so the
fuzz tests follow the formats as they change; :func:`broken_file` writes a broken
copy next to the original inside a copied tree, so relative references (meshes,
scenes, sensing files) still resolve.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import shutil
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import yaml
from hypothesis import strategies as st

from safeplan.io.files import read_document
from tests.fuzz_support import junk_strategies, mutate_bytes, mutate_hard

ROOT = Path(__file__).resolve().parents[1]
PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def _shipped(*patterns: str) -> list[Path]:
    return sorted({p for pattern in patterns for p in ROOT.glob(pattern)})


def _doc(path: Path):
    return read_document(path)


SCENARIOS = [
    p
    for p in _shipped("safeplan/data/**/*.json", "tests/data/**/*.json", "tests/data/**/*.yaml")
    if isinstance(_doc(p), dict) and "features" in _doc(p)
]
#: scenarios with an object (what margin and check need)
OBJECT_SCENARIOS = [p for p in SCENARIOS if _doc(p).get("object") is not None]
SCENES = _shipped("safeplan/data/**/*scene*.yaml", "tests/data/**/*scene*.*")
TASKS = [
    p
    for p in _shipped("safeplan/data/**/*.yaml")
    if isinstance(_doc(p), dict) and "robot" in _doc(p)
]
REQUESTS = _shipped("tests/data/mbm/**/request*.yaml")
MESHES = _shipped("tests/data/**/*.stl", "tests/data/**/*.obj")

FIELD_NAMES = sorted(
    {
        *("space", "chart", "nominal", "method", "object", "features", "frame", "kind"),
        *("model", "point", "normal", "direction", "bounds", "offset", "tilt", "position"),
        *("box", "size", "sphere", "radius", "cylinder", "length", "mesh", "path", "scale"),
        *("obstacles", "name", "quaternion", "world", "collision_objects", "id", "type"),
        *("primitives", "dimensions", "primitive_poses", "orientation", "meshes", "header"),
        *("frame_id", "robot", "builtin", "urdf", "scene", "grasp", "link", "sensing"),
        *("start", "goal", "request", "time_limit", "seed", "inflation", "planner"),
        *("start_state", "joint_state", "goal_constraints", "joint_constraints"),
        *("joint_name", "touching", "vertices", "triangles", "operation", "x", "y", "z", "w"),
    }
)
junk, junk_keys = junk_strategies(FIELD_NAMES, max_leaves=12)


def copy_tree(root: Path) -> Path:
    """Copy the shipped data under ``root`` (same relative layout as the repository)."""
    for part in ("safeplan/data", "tests/data"):
        shutil.copytree(ROOT / part, root / part)
    return root


def dump(doc, suffix: str) -> bytes:
    """``doc`` as JSON (``.json``, NaN literals included) or YAML (anything else)."""
    if suffix == ".json":
        return json.dumps(doc).encode()
    return yaml.safe_dump(doc, allow_unicode=True).encode()


@st.composite
def broken_file(
    draw, originals: list[Path], tree: Path, formats=(".json", ".yaml"), intact: bool = False
) -> Path:
    """One of ``originals`` broken as a document or in its raw text, written into ``tree``.

    Args:
        originals: shipped files (paths in the repository).
        tree: a :func:`copy_tree` copy; the broken file is written beside the original's copy.
        formats: suffixes a broken document may be written with.
        intact: sometimes return the unbroken copy (exercises the good path too).
    """
    original = draw(st.sampled_from(originals))
    target = tree / original.relative_to(ROOT)
    how = draw(st.sampled_from(["doc", "doc", "text", "intact"] if intact else ["doc", "text"]))
    if how == "intact":
        return target
    if how == "doc":
        doc = mutate_hard(draw, copy.deepcopy(_doc(original)), junk, junk_keys)
        suffix = draw(st.sampled_from(formats))
        data = dump(doc, suffix)
    else:
        suffix = original.suffix
        data = mutate_bytes(draw, original.read_bytes())
    path = target.with_name(f"fuzzed_{target.stem}{suffix}")
    path.write_bytes(data)
    return path


def assert_finite(obj, where: str = "result", depth: int = 0, seen=None) -> None:
    """Every float and float array reachable from ``obj`` (dataclasses, mappings, tuples)."""
    seen = set() if seen is None else seen
    if depth > 6 or id(obj) in seen:
        return
    seen.add(id(obj))
    if isinstance(obj, (float, np.floating)):
        assert math.isfinite(obj), f"{where} is {obj}"
    elif isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fc":
            assert np.all(np.isfinite(obj)), f"{where} has non-finite entries"
    elif isinstance(obj, Mapping):
        for k, v in obj.items():
            assert_finite(v, f"{where}[{k!r}]", depth + 1, seen)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj[:1000]):
            assert_finite(v, f"{where}[{i}]", depth + 1, seen)
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            assert_finite(getattr(obj, f.name, None), f"{where}.{f.name}", depth + 1, seen)
