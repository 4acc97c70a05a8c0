"""A resource test per input limit (issue 9): just over the limit is refused, cheaply.

Every field of :data:`safeplan.tolerances.TOL` that bounds what an input may hold
(sizes, counts, ranges) has a case here, or in the test file named in
:data:`TESTED_ELSEWHERE`, and :func:`test_every_input_limit_has_a_test` keeps that
so. Each case builds an input just over the limit at its real value where that is
cheap (10,001 obstacles are a small file), loads it with the format's own loader
and checks that

- it is refused with :class:`~safeplan.errors.InvalidInputError` naming the limit,
- before the expensive work: the peak of Python allocations (``tracemalloc``,
  which numpy reports to) stays small against the input's own size,

and, for ranges, that the limit itself is still accepted.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import re
import tracemalloc
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safeplan.cli import EXIT_INVALID, main
from safeplan.collision.scene import load_scene
from safeplan.errors import InvalidInputError
from safeplan.io import read_motion_request
from safeplan.io.files import read_document
from safeplan.io.scenario import load_scenario
from safeplan.tolerances import TOL, Tolerances

ROOT = Path(__file__).resolve().parents[1]
MARGINS = ROOT / "tests" / "data" / "margins"
REQUEST = ROOT / "tests" / "data" / "mbm" / "tabletop_panda" / "request0001.yaml"
PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
MB = 2**20

#: limits whose over-the-limit test lives in another file (name -> file)
TESTED_ELSEWHERE = {
    "max_nesting": "test_loaders_strict.py (deep JSON, flow and block YAML, alias chains)",
    "max_time_limit_s": "test_loaders_strict.py (task time_limit), test_cli_robust.py",
    "max_seed": "test_loaders_strict.py (task seed), test_cli_robust.py (--seed)",
    "max_joint_value": "test_loaders_strict.py (task start/goal, MotionPlanRequest)",
    "max_link_scale": "test_moveit_fields.py (link_scale 1e6 refused)",
    "max_name_chars": "test_diagnosis.py (a 201-character feature name refused)",
}
#: TOL fields named max_/min_ that do not bound an input (internal switches)
NOT_INPUT_LIMITS = {"max_vertex_rows", "max_swept_object_vertices", "max_grown_vertices"}


def _limit_fields() -> list[str]:
    return [
        f.name
        for f in dataclasses.fields(Tolerances)
        if f.name.startswith(("max_", "min_")) and f.name not in NOT_INPUT_LIMITS
    ]


def _peak(fn) -> int:
    """Peak traced allocation (bytes) while ``fn()`` runs."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _refused(load, path: Path, match: str, max_peak: int = 50 * MB) -> None:
    """``load(path)`` raises InvalidInputError matching ``match``, within ``max_peak`` bytes."""
    caught = []

    def run():
        with pytest.raises(InvalidInputError, match=match) as info:
            load(path)
        caught.append(info.value)

    peak = _peak(run)
    assert caught, "not refused"
    assert peak < max_peak, f"peak {peak / MB:.1f} MiB while refusing {path.name}"


def _write(path: Path, doc) -> Path:
    path.write_text(json.dumps(doc))
    return path


# ---------------------------------------------------------------- counts
def test_scene_obstacle_count(tmp_path):
    n = TOL.max_scene_parts + 1
    # every obstacle is junk: the count must be refused before any obstacle is read
    f = _write(tmp_path / "many.json", {"obstacles": [0] * n})
    _refused(load_scene, f, rf'field "obstacles": {n} obstacles; at most {TOL.max_scene_parts}')


def test_moveit_object_count(tmp_path):
    n = TOL.max_scene_parts + 1
    f = _write(tmp_path / "many.json", {"world": {"collision_objects": [0] * n}})
    _refused(load_scene, f, rf"{n} objects; at most {TOL.max_scene_parts}")


def test_moveit_primitive_count(tmp_path):
    n = TOL.max_scene_parts + 1
    obj = {"id": "a", "primitives": [0] * n, "primitive_poses": [0] * n}
    f = _write(tmp_path / "many.json", {"world": {"collision_objects": [obj]}})
    _refused(load_scene, f, rf"{n} primitives and meshes; at most {TOL.max_scene_parts}")


def test_moveit_fixed_frame_count(tmp_path):
    n = TOL.max_scene_parts + 1
    f = _write(tmp_path / "many.json", {"world": {}, "fixed_frame_transforms": [0] * n})
    _refused(load_scene, f, rf"{n} frames; at most {TOL.max_scene_parts}")


def test_scenario_feature_count(tmp_path):
    n = TOL.max_features + 1
    f = _write(tmp_path / "many.json", {"features": [0] * n})
    _refused(load_scenario, f, rf'field "features": {n} features; at most {TOL.max_features}')


def _inline_mesh_scene(vertices, triangles) -> dict:
    mesh = {"vertices": vertices, "triangles": triangles}
    return {"world": {"collision_objects": [{"id": "m", "meshes": [mesh], "mesh_poses": [{}]}]}}


def test_inline_mesh_vertex_count(tmp_path, monkeypatch):
    import safeplan.io.moveit as scene_module

    # the mesh's own limit is checked here at a small value (the real one: below)
    monkeypatch.setattr(scene_module, "TOL", replace(TOL, max_mesh_vertices=1000))
    f = _write(tmp_path / "mesh.json", _inline_mesh_scene([0] * 1001, []))
    _refused(load_scene, f, r'field "vertices": 1001 vertices; at most 1000', 5 * MB)
    f = _write(tmp_path / "mesh.json", _inline_mesh_scene([0] * 4, [0] * 2001))
    _refused(load_scene, f, r'field "triangles": 2001 triangles; at most 2000', 5 * MB)


def test_inline_mesh_at_the_real_limit_is_refused(tmp_path):
    n = TOL.max_mesh_vertices + 1
    f = _write(tmp_path / "mesh.json", _inline_mesh_scene([[0, 0, 0]] * n, []))
    limit = rf"(more than {TOL.max_document_nodes} values|{n} vertices; at most)"
    _refused(load_scene, f, limit, 600 * MB)


def test_max_features_fit_the_document_limit(tmp_path):
    # a scenario of TOL.max_features contact features (the most it may hold) is a
    # document within TOL.max_document_nodes: the two limits agree
    feature = {
        "kind": "face",
        "model": {"normal": [0.0, 1.0, 0.0], "offset": 0.04},
        "point": [0.01, 0.038, 0.009],
        "normal": [-0.03, 0.999, 0.018],
        "bounds": {"offset": 0.001, "tilt": 0.0087},
    }
    doc = {"space": "se3", "object": {"box": {"size": [0.1, 0.1, 0.1]}}}
    doc["features"] = [feature] * TOL.max_features
    f = _write(tmp_path / "many.json", doc)
    assert len(read_document(f)["features"]) == TOL.max_features


def _binary_stl(triangles: np.ndarray) -> bytes:
    rec = np.zeros(len(triangles), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = triangles
    return b"limits".ljust(80) + np.uint32(len(triangles)).tobytes() + rec.tobytes()


def test_mesh_file_vertex_count_at_a_small_limit(tmp_path, monkeypatch):
    import safeplan.geometry.meshes as meshes
    import safeplan.geometry.shapes as shapes

    monkeypatch.setattr(meshes, "TOL", replace(TOL, max_mesh_vertices=10))
    spec = {"mesh": {"path": str(MARGINS / "l_bracket.stl")}}
    with pytest.raises(InvalidInputError, match=r'vertices in mesh file ".*"; at most 10 are'):
        shapes.shape_from_spec(spec, where="object")


def test_mesh_file_vertex_count_is_refused_before_loading(tmp_path, monkeypatch):
    """A file's own header or lines say how big it is: refused before trimesh parses it."""
    import safeplan.geometry.meshes as meshes
    from safeplan.geometry import shape_from_spec

    # at the real limit a binary STL with more than 2 * max_mesh_vertices triangles is
    # over max_file_bytes already: the header check is tried at a lowered limit
    small = replace(TOL, max_mesh_vertices=1000)
    monkeypatch.setattr(meshes, "TOL", small)
    n = 2 * small.max_mesh_vertices + 1
    f = tmp_path / "big.stl"
    with f.open("wb") as fh:
        fh.write(b"limits".ljust(80) + np.uint32(n).tobytes())
        fh.truncate(84 + 50 * n)  # a valid binary STL size, all zeros
    _refused(
        lambda _: shape_from_spec({"mesh": {"path": str(f)}}, where="object"),
        f,
        rf"declares {n} triangles; at most {2 * small.max_mesh_vertices} are accepted",
        1 * MB,
    )
    ascii_stl = tmp_path / "big_ascii.stl"
    ascii_stl.write_bytes(b"solid x\n" + b"vertex 0 0 0\n" * (3 * n) + b"endsolid x\n")
    _refused(
        lambda _: shape_from_spec({"mesh": {"path": str(ascii_stl)}}, where="object"),
        ascii_stl,
        rf"declares {n} triangles",
        1 * MB,
    )
    monkeypatch.setattr(meshes, "TOL", TOL)
    obj = tmp_path / "big.obj"
    obj.write_bytes(b"v 0 0 0\n" * (TOL.max_mesh_vertices + 1))
    _refused(
        lambda _: shape_from_spec({"mesh": {"path": str(obj)}}, where="object"),
        obj,
        rf"declares {TOL.max_mesh_vertices + 1} vertices; at most {TOL.max_mesh_vertices}",
        2 * MB,
    )
    ply = tmp_path / "big.ply"
    ply.write_bytes(
        b"ply\nformat ascii 1.0\nelement vertex 99000000\nproperty float x\nend_header\n"
    )
    _refused(
        lambda _: shape_from_spec({"mesh": {"path": str(ply)}}, where="object"),
        ply,
        r"declares 99000000 vertices",
        1 * MB,
    )


def test_mesh_file_size(tmp_path):
    from safeplan.geometry import shape_from_spec

    f = tmp_path / "huge.stl"
    with f.open("wb") as fh:
        fh.truncate(TOL.max_file_bytes + 1)  # sparse: no disk used; it must not be read
    spec = {"mesh": {"path": str(f)}}
    _refused(
        lambda _: shape_from_spec(spec, where="object"),
        f,
        rf"files over {TOL.max_file_bytes / 1e6:.0f} MB are refused",
        1 * MB,
    )


def test_document_size(tmp_path):
    f = tmp_path / "huge.yaml"
    with f.open("wb") as fh:
        fh.truncate(TOL.max_file_bytes + 1)
    _refused(read_document, f, rf"files over {TOL.max_file_bytes / 1e6:.0f} MB are refused", MB)


def test_json_values_are_counted_before_parsing(tmp_path):
    # YAML counts while composing; JSON is parsed whole, so a file within the size limit
    # could hold 33 million "[]" (gigabytes as Python lists): the text is counted first
    n = TOL.max_document_nodes + 1
    f = tmp_path / "empties.json"
    f.write_text("[" + ",".join(["[]"] * (n - 1)) + "]")
    size = f.stat().st_size
    _refused(read_document, f, rf"more than {TOL.max_document_nodes} values", 3 * size)


def _values(doc) -> int:
    """Values as safeplan counts them: every value, and a mapping's keys."""
    stack, count = [doc], 0
    while stack:
        value = stack.pop()
        count += 1
        if isinstance(value, dict):
            count += len(value)
            stack.extend(value.values())
        elif isinstance(value, list):
            stack.extend(value)
    return count


_JSON_DOCS = st.recursive(
    st.none() | st.booleans() | st.integers() | st.text(alphabet='[]{}:,"\\ ab', max_size=5),
    lambda children: (
        st.lists(children, max_size=4)
        | st.dictionaries(st.text(alphabet='[]{}:," ab', max_size=3), children, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(doc=_JSON_DOCS, indent=st.sampled_from([None, 0, 1, "\t"]))
def test_json_value_count_is_exact(doc, indent):
    from safeplan.io.files import _json_value_count

    text = json.dumps(doc, indent=indent)
    assert _json_value_count(text) == _values(json.loads(text))


def test_demo_sample_count(capsys):
    n = TOL.max_demo_samples + 1
    peak = _peak(lambda: main(["demo", "--no-png", "--samples", str(n)]))
    err = capsys.readouterr().err
    assert f"--samples: must be an integer in 1 .. {TOL.max_demo_samples}, got {n}" in err
    assert peak < 20 * MB


# ---------------------------------------------------------------- ranges
def _scene(**obstacle) -> dict:
    return {"obstacles": [{"name": "a", **obstacle}]}


def _box_scenario() -> dict:
    return read_document(MARGINS / "box_scenario.json")


def _with_bound(name: str, value) -> dict:
    """The box scenario with every feature's ``bounds.name`` (where given) set to ``value``."""
    doc = copy.deepcopy(_box_scenario())
    hits = 0
    for feature in doc["features"]:
        if name in feature.get("bounds", {}):
            feature["bounds"][name] = value
            hits += 1
    assert hits, f"no feature of box_scenario.json has bounds.{name}"
    return doc


def _g(x: float) -> str:
    return re.escape(f"{x:g}")


RANGES = {
    # name: (over, at, loader, document(value), message)
    "max_coordinate_m": (
        TOL.max_coordinate_m * (1 + 1e-9),
        TOL.max_coordinate_m,
        load_scene,
        lambda v: _scene(box={"size": [1, 1, 1]}, position=[0, 0, v]),
        rf"expected coordinates in \[-{_g(TOL.max_coordinate_m)}, {_g(TOL.max_coordinate_m)}\] m",
    ),
    "max_size_m": (
        TOL.max_size_m * (1 + 1e-9),
        TOL.max_size_m,
        load_scene,
        lambda v: _scene(sphere={"radius": v}),
        rf"expected a size in \[{_g(TOL.min_size_m)}, {_g(TOL.max_size_m)}\] m",
    ),
    "min_size_m": (
        TOL.min_size_m * (1 - 1e-9),
        TOL.min_size_m,
        load_scene,
        lambda v: _scene(box={"size": [1, v, 1]}),
        rf"expected sizes in \[{_g(TOL.min_size_m)}, {_g(TOL.max_size_m)}\] m",
    ),
    "max_bound_m": (
        TOL.max_bound_m * (1 + 1e-9),
        TOL.max_bound_m,
        load_scenario,
        lambda v: _with_bound("offset", v),
        rf"bounds.offset.*\[{_g(TOL.min_bound)}, {_g(TOL.max_bound_m)}\] m",
    ),
    "min_bound": (
        TOL.min_bound * (1 - 1e-9),
        TOL.min_bound,
        load_scenario,
        lambda v: _with_bound("offset", v),
        rf"bounds.offset.*\[{_g(TOL.min_bound)}, {_g(TOL.max_bound_m)}\] m",
    ),
    "max_bound_rad": (
        TOL.max_bound_rad * (1 + 1e-9),
        TOL.max_bound_rad,
        load_scenario,
        lambda v: _with_bound("tilt", v),
        rf"bounds.tilt.*\[{_g(TOL.min_bound)}, {_g(TOL.max_bound_rad)}\] rad",
    ),
}


@pytest.mark.parametrize("name", sorted(RANGES))
def test_range_limit(tmp_path, name):
    over, at, load, document, match = RANGES[name]
    import warnings

    f = _write(tmp_path / "over.json", document(over))
    _refused(load, f, match, 5 * MB)
    f = _write(tmp_path / "at.json", document(at))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a pi tilt bound is warned about (degrees?)
        try:
            load(f)
        except InvalidInputError as exc:  # the limit itself is accepted
            assert not re.search(match, str(exc)), str(exc)


def test_motion_request_joint_value_just_over(tmp_path):
    text = REQUEST.read_text().replace(
        "position: 0.9}", f"position: {TOL.max_joint_value * 1.001}}}"
    )
    f = tmp_path / "request.yaml"
    f.write_text(text)
    _refused(
        lambda p: read_motion_request(p, PANDA_JOINTS),
        f,
        rf"expected a joint value in \[-{_g(TOL.max_joint_value)}, {_g(TOL.max_joint_value)}\]",
        5 * MB,
    )


def test_cli_time_limit_and_seed_just_over(capsys):
    task = ROOT / "safeplan" / "data" / "demo" / "task.yaml"
    for flag, value in (
        ("--time-limit", repr(TOL.max_time_limit_s * (1 + 1e-12))),
        ("--seed", str(TOL.max_seed + 1)),
    ):
        assert main(["plan", str(task), flag, value]) == EXIT_INVALID
        assert f"error: invalid input: {flag}: must be" in capsys.readouterr().err


# ---------------------------------------------------------------- the list is complete
#: limit -> the tests above that push an input just over it
COVERAGE = {
    "max_scene_parts": (
        test_scene_obstacle_count,
        test_moveit_object_count,
        test_moveit_primitive_count,
        test_moveit_fixed_frame_count,
    ),
    "max_features": (test_scenario_feature_count,),
    "max_mesh_vertices": (
        test_inline_mesh_vertex_count,
        test_inline_mesh_at_the_real_limit_is_refused,
        test_mesh_file_vertex_count_at_a_small_limit,
        test_mesh_file_vertex_count_is_refused_before_loading,
    ),
    "max_file_bytes": (test_mesh_file_size, test_document_size),
    # also test_loaders_strict.py: the YAML alias bomb in bounded memory, the JSON count
    "max_document_nodes": (
        test_json_values_are_counted_before_parsing,
        test_inline_mesh_at_the_real_limit_is_refused,
        test_max_features_fit_the_document_limit,
    ),
    "max_demo_samples": (test_demo_sample_count,),
    **{name: (test_range_limit,) for name in RANGES},
    "max_joint_value": (test_motion_request_joint_value_just_over,),
    "max_time_limit_s": (test_cli_time_limit_and_seed_just_over,),
    "max_seed": (test_cli_time_limit_and_seed_just_over,),
}


def test_every_input_limit_has_a_test():
    missing = [n for n in _limit_fields() if n not in COVERAGE and n not in TESTED_ELSEWHERE]
    assert not missing, f"TOL limits without a resource test: {missing}"
