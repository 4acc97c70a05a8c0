"""Every loader refuses structured garbage with safeplan's own error (issue 9, section 7).

Each test takes the shipped documents of one format (``safeplan/data``, ``tests/data``)
as they are at run time, breaks them (a field replaced by junk, deleted, added,
retyped, scaled to zero, negative or huge, nested too deep, a NaN; or the raw text
truncated, its bytes flipped, a BOM, tabs, a line twice, YAML aliases), writes the
result to a real file and loads it with the format's own loader. The loader must
either return an object whose numbers are all finite, or raise a
:class:`~safeplan.errors.SafeplanError` with a message: never a ``KeyError``,
``TypeError``, ``RecursionError``, ``LinAlgError``, ``MemoryError``, ...

Hypothesis runs derandomised without a database, so CI sees the same examples every
run. Loaders that the fuzzer broke keep their minimal example as an ``@example``.
"""

from __future__ import annotations

import copy
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from safeplan.collision.scene import load_scene
from safeplan.errors import SafeplanError
from safeplan.geometry import shape_from_spec
from safeplan.io import load_task, read_motion_request
from safeplan.io.files import read_document
from safeplan.io.scenario import load_scenario
from tests.fuzz_files import (
    MESHES,
    PANDA_JOINTS,
    REQUESTS,
    SCENARIOS,
    SCENES,
    TASKS,
    assert_finite,
    broken_file,
    copy_tree,
    junk,
    junk_keys,
)
from tests.fuzz_support import mutate_bytes, mutate_hard

#: loaders are fast: many examples, each bounded by the deadline
LOADER = settings(
    max_examples=120,
    deadline=5000,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)


def test_the_shipped_documents_are_found():
    assert len(SCENARIOS) >= 8 and len(SCENES) >= 5 and len(TASKS) >= 3
    assert REQUESTS and len(MESHES) >= 2


# ---------------------------------------------------------------- harness
@pytest.fixture(scope="module")
def tree(tmp_path_factory) -> Path:
    """A copy of the shipped data, so relative references (meshes, scenes) resolve."""
    return copy_tree(tmp_path_factory.mktemp("fuzz_tree"))


def _refused_or_finite(load, path: Path):
    """``load(path)``: an object with only finite numbers, or a SafeplanError with a message."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a warning is fine; a leak or a NaN is not
        try:
            obj = load(path)
        except SafeplanError as exc:
            assert str(exc).strip(), f"empty message from {type(exc).__name__}"
            event(f"refused: {type(exc).__name__}")
            return None
    event("accepted")
    assert_finite(obj)
    return obj


# ---------------------------------------------------------------- raw documents
_RAW = st.one_of(
    st.binary(max_size=200),
    st.text(max_size=200).map(str.encode),
    st.sampled_from(
        [
            b"\xef\xbb\xbf{}",
            b"\xef\xbb\xbf[1, 2]",
            b"\xff\xfe{\x00}\x00",
            b"a:\n\tb: 1\n",
            b"{" * 5000,
            b"[" * 150 + b"]" * 150,
            b"a: &a [*a]\n",
            b"- &x [1]\n- *x\n- *y\n",
            b"{'a': 1, 'a': 2}",
            b'{"a": 1, "a": 2}',
            b'{"a": NaN, "b": -Infinity}',
            b"1" * 5000,
            b"!!binary AAAA",
            b"!!set {a, b}",
            b"!!timestamp 2001-02-30",
            b"%YAML 9.9\n--- 1",
            b"--- 1\n--- 2\n",
            b"? [1, 2]\n: 3\n",
            b"<<: 1\n",
        ]
    ),
)


@LOADER
@given(data=_RAW, suffix=st.sampled_from([".json", ".yaml", ".yml", ""]))
def test_fuzz_read_document_raw_bytes(tree, data, suffix):
    path = tree / f"raw{suffix}"
    path.write_bytes(data)
    try:
        read_document(path)
    except SafeplanError as exc:
        assert str(exc).startswith(str(path))


# ---------------------------------------------------------------- each format
@LOADER
@given(data=st.data())
def test_fuzz_scenario_files(tree, data):
    path = data.draw(broken_file(SCENARIOS, tree))
    scen = _refused_or_finite(load_scenario, path)
    if scen is not None:
        assert scen.features and scen.space in ("se3", "se2")


@LOADER
@given(data=st.data())
def test_fuzz_scene_files(tree, data):
    path = data.draw(broken_file(SCENES, tree))
    scene = _refused_or_finite(load_scene, path)
    if scene is not None:
        assert scene.obstacles
        for obstacle in scene.obstacles:
            for shape, T in obstacle.parts:
                assert np.isfinite(shape.radius_m) and shape.radius_m > 0
                assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6)


@settings(LOADER, max_examples=40)
@given(data=st.data())
def test_fuzz_task_files(tree, data):
    path = data.draw(broken_file(TASKS, tree, formats=(".yaml", ".json")))
    task = _refused_or_finite(load_task, path)
    if task is not None:
        assert task.start.shape == task.goal.shape
        assert 0 < task.time_limit_s


@LOADER
@given(data=st.data())
def test_fuzz_motion_plan_requests(tree, data):
    path = data.draw(broken_file(REQUESTS, tree))
    out = _refused_or_finite(lambda p: read_motion_request(p, PANDA_JOINTS), path)
    if out is not None:
        start, goal = out
        assert start.shape == goal.shape == (7,)


# ---------------------------------------------------------------- shapes and meshes
_SHAPES = [
    {"box": {"size": [0.12, 0.08, 0.05]}},
    {"sphere": {"radius": 0.03}},
    {"cylinder": {"radius": 0.02, "length": 0.3}},
    {"cone": {"radius": 0.02, "length": 0.1}},
    {"capsule": {"radius": 0.02, "length": 0.1}},
    {"mesh": {"path": "rock.obj", "scale": [1.0, 2.0, 0.5]}},
    {"mesh": {"path": "l_bracket.stl"}},
]


def _check_shape(shape) -> None:
    assert np.isfinite(shape.radius_m) and shape.radius_m > 0
    V = shape.hull_vertices()
    assert V.ndim == 2 and V.shape[1] == 3 and len(V) >= 4 and np.all(np.isfinite(V))
    u = np.array([[1.0, 0, 0], [0, -1.0, 0], [0.6, 0, 0.8]])
    assert np.all(np.isfinite(shape.support(u)))


@LOADER
@given(data=st.data())
def test_fuzz_shape_specs(tree, data):
    spec = data.draw(
        junk
        | st.sampled_from(_SHAPES)
        .map(copy.deepcopy)
        .map(lambda s: mutate_hard(data.draw, s, junk, junk_keys))
    )
    base = tree / "tests" / "data" / "margins"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            shape = shape_from_spec(spec, where="object", base_dir=base)
    except SafeplanError as exc:
        assert str(exc).startswith("object")
        return
    _check_shape(shape)


def _binary_stl(triangles: np.ndarray, count: int | None = None) -> bytes:
    """A binary STL of (n, 3, 3) ``triangles`` whose header claims ``count`` of them."""
    n = len(triangles)
    rec = np.zeros(n, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = triangles
    head = b"safeplan fuzz".ljust(80, b" ")
    return head + np.uint32(n if count is None else count).tobytes() + rec.tobytes()


_TETRA = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float) * 0.05
_TETRA_FACES = _TETRA[[[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]]


@st.composite
def mesh_bytes(draw) -> tuple[str, bytes]:
    """(suffix, content): junk, a broken shipped mesh, or an STL with odd numbers or counts."""
    kind = draw(st.sampled_from(["junk", "shipped", "stl", "obj"]))
    if kind == "junk":
        return draw(st.sampled_from([".stl", ".obj", ".ply", ".off"])), draw(
            st.binary(max_size=300)
        )
    if kind == "shipped":
        original = draw(st.sampled_from(MESHES))
        return original.suffix, mutate_bytes(draw, original.read_bytes())
    if kind == "stl":
        scale = draw(st.sampled_from([1.0, 0.0, -1.0, 1e-9, 1e6, 1e38, np.inf, np.nan]))
        with np.errstate(all="ignore"):  # inf * 0 is meant: a NaN vertex
            tri = _TETRA_FACES * scale
        tri = np.concatenate([tri] * draw(st.sampled_from([1, 2])))
        count = draw(st.sampled_from([None, 0, 1, 5, 2**32 - 1]))
        with np.errstate(all="ignore"):
            return ".stl", _binary_stl(tri.astype(np.float32), count)
    x = draw(st.sampled_from(["0", "1", "-1", "1e40", "nan", "inf", "1e-30", "x", ""]))
    lines = [f"v {x} 0 0", "v 0 1 0", "v 0 0 1", "v 1 1 1"]
    lines += draw(st.sampled_from([["f 1 2 3", "f 1 2 4"], ["f 1 2 99"], ["f -1 -2 -3"], []]))
    return ".obj", "\n".join(lines).encode()


@LOADER
@given(case=mesh_bytes(), scale=st.sampled_from([1.0, [1.0, 2.0, 3.0], 1e-9, 1e9]))
def test_fuzz_mesh_files(tree, case, scale):
    suffix, content = case
    path = tree / f"fuzzed_mesh{suffix}"
    path.write_bytes(content)
    spec = {"mesh": {"path": path.name, "scale": scale}}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            shape = shape_from_spec(spec, where="object", base_dir=tree)
    except SafeplanError as exc:
        assert str(exc).startswith("object, mesh")
        return
    _check_shape(shape)
