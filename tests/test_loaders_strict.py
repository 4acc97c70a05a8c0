"""Every file format reads numbers the same strict way and within the same limits.

Issue 9, sections 3 ("Numbers are numbers") and 4 (loader resources). Each case
writes a real file in tmp_path: a shipped document with one raw literal spliced in
(``true``, ``'0.1'``, ``.nan``, ``1e300``, ``1e-3``, ...), then loads it through the
format's own loader (scenario JSON/YAML, safeplan scene, MoveIt PlanningScene, task,
MotionPlanRequest) and through ``safeplan bounds``.
"""

from __future__ import annotations

import copy
import json
import re
import shutil
import tracemalloc
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from safeplan.cli import main
from safeplan.cli.demo_cmd import demo_task_path
from safeplan.collision.scene import load_scene
from safeplan.errors import InvalidInputError
from safeplan.io import load_task, read_motion_request
from safeplan.io.files import read_document
from safeplan.io.scenario import load_scenario
from safeplan.tolerances import TOL

ROOT = Path(__file__).resolve().parents[1]
BOX = ROOT / "tests" / "data" / "pose" / "box_faces_edges.json"
MARGINS = ROOT / "tests" / "data" / "margins"
REQUEST = ROOT / "tests" / "data" / "mbm" / "tabletop_panda" / "request0001.yaml"
PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
TOKEN = "@@VALUE@@"
# limits as messages print them (their values live in safeplan/tolerances.py)
BOUND_M = f"{TOL.max_bound_m:g}"
JOINT = f"{TOL.max_joint_value:g}"
TIME = f"{TOL.max_time_limit_s:g}".replace("+", "\\+")
NODES = TOL.max_document_nodes
MB = TOL.max_file_bytes / 1e6

SCENE = {
    "frame": "world",
    "obstacles": [
        {"name": "table", "box": {"size": [0.6, 1.0, 0.4]}, "position": [0.65, 0.0, 0.2]},
        {"name": "ball", "sphere": {"radius": 0.05}, "position": [0.3, 0.3, 0.5]},
    ],
}
MOVEIT = {
    "world": {
        "collision_objects": [
            {
                "id": "shelf",
                "primitives": [{"type": 1, "dimensions": [0.8, 0.8, 0.02]}],
                "primitive_poses": [
                    {
                        "position": {"x": 0.0, "y": 0.0, "z": 0.25},
                        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                    }
                ],
            }
        ]
    }
}


# ---------------------------------------------------------------------- helpers
def _spliced(doc, path, literal: str, fmt: str) -> str:
    """``doc`` as JSON or YAML text with the raw ``literal`` at ``path``."""
    doc = copy.deepcopy(doc)
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = TOKEN
    if fmt == "json":
        return json.dumps(doc, indent=1).replace(f'"{TOKEN}"', literal)
    text = yaml.safe_dump(doc, sort_keys=False)
    assert f"'{TOKEN}'" in text
    return text.replace(f"'{TOKEN}'", literal)


def _box_doc() -> dict:
    return json.loads(BOX.read_text())


@pytest.fixture
def task_dir(tmp_path):
    src = demo_task_path().parent
    for f in src.iterdir():
        shutil.copy(f, tmp_path / f.name)
    return tmp_path


def _task_doc(d: Path) -> dict:
    return yaml.safe_load((d / "task.yaml").read_text())


def _load(fmt: str, path_in_doc, literal: str, folder: Path):
    """Write the format's document with ``literal`` spliced in and load it."""
    if fmt in ("scenario-json", "scenario-yaml"):
        kind = fmt.split("-")[1]
        f = folder / f"scenario.{kind}"
        f.write_text(_spliced(_box_doc(), path_in_doc, literal, kind))
        return load_scenario(f)
    if fmt == "scene":
        f = folder / "scene_test.yaml"
        f.write_text(_spliced(SCENE, path_in_doc, literal, "yaml"))
        return load_scene(f)
    if fmt == "scene-json":
        f = folder / "scene_test.json"
        f.write_text(_spliced(SCENE, path_in_doc, literal, "json"))
        return load_scene(f)
    if fmt == "moveit":
        f = folder / "moveit_test.yaml"
        f.write_text(_spliced(MOVEIT, path_in_doc, literal, "yaml"))
        return load_scene(f)
    if fmt == "task":
        src = demo_task_path().parent
        for s in src.iterdir():
            shutil.copy(s, folder / s.name)
        f = folder / "task_test.yaml"
        f.write_text(_spliced(_task_doc(folder), path_in_doc, literal, "yaml"))
        return load_task(f)
    if fmt == "request":
        f = folder / "request_test.yaml"
        f.write_text(_spliced(yaml.safe_load(REQUEST.read_text()), path_in_doc, literal, "yaml"))
        return read_motion_request(f, PANDA_JOINTS)
    raise AssertionError(fmt)


START_POS = ["start_state", "joint_state", "position"]
GOAL = ["goal_constraints", 0, "joint_constraints"]
PRIM = ["world", "collision_objects", 0, "primitives", 0, "dimensions"]
PRIM_POSE = ["world", "collision_objects", 0, "primitive_poses", 0]

# (id, format, path, raw literal, expected message regex)
REFUSED = [
    # --- booleans are not numbers
    (
        "bool-bound-json",
        "scenario-json",
        ["features", 3, "bounds", "tilt"],
        "true",
        r'feature 3, field "bounds.tilt": expected a number or 2 numbers, got true \(a boolean\)',
    ),
    (
        "bool-offset-yaml",
        "scenario-yaml",
        ["features", 0, "model", "offset"],
        "true",
        r'feature 0, field "model.offset": expected a number, got true \(a boolean\)',
    ),
    (
        "bool-point-yaml",
        "scenario-yaml",
        ["features", 2, "point", 1],
        "false",
        r'feature 2, field "point": .*item 1 is false \(a boolean\), not a number',
    ),
    (
        "bool-object-size",
        "scenario-json",
        ["object", "box", "size", 0],
        "true",
        r'field "object", box, field "size": .*item 0 is true \(a boolean\)',
    ),
    (
        "bool-scene-size",
        "scene",
        ["obstacles", 0, "box", "size", 2],
        "true",
        r'obstacle "table", box, field "size": .*item 2 is true \(a boolean\)',
    ),
    (
        "yes-scene-position",  # YAML 1.1 reads yes as a boolean
        "scene",
        ["obstacles", 0, "position", 0],
        "yes",
        r'obstacle "table", field "position": .*item 0 is true \(a boolean\)',
    ),
    (
        "bool-scene-radius-json",
        "scene-json",
        ["obstacles", 1, "sphere", "radius"],
        "true",
        r'obstacle "ball", sphere, field "radius": expected a number, got true \(a boolean\)',
    ),
    (
        "bool-moveit-dimensions",
        "moveit",
        [*PRIM, 0],
        "true",
        r'collision object "shelf", primitive 0, field "dimensions": .*item 0 is true',
    ),
    (
        "bool-moveit-position",
        "moveit",
        [*PRIM_POSE, "position", "x"],
        "true",
        r'field "primitive_poses\[0\].position": .*item 0 is true \(a boolean\)',
    ),
    (
        "bool-task-start",
        "task",
        ["start", 2],
        "true",
        r'field "start": expected joint values, .*item 2 is true \(a boolean\)',
    ),
    (
        "bool-task-time-limit",
        "task",
        ["time_limit"],
        "true",
        r'field "time_limit": expected a number, got true \(a boolean\)',
    ),
    (
        "bool-task-seed",
        "task",
        ["seed"],
        "true",
        r'field "seed": expected an integer, got true \(a boolean\)',
    ),
    (
        "bool-request-start",
        "request",
        [*START_POS, 1],
        "true",
        r'field "start_state.joint_state.position\[1\]": expected a number, got true',
    ),
    (
        "bool-request-goal",
        "request",
        [*GOAL, 2, "position"],
        "false",
        r'field "goal_constraints\[0\].joint_constraints\[2\].position": expected a number, '
        r"got false \(a boolean\)",
    ),
    # --- strings are not numbers, whatever they look like
    (
        "string-bound-json",
        "scenario-json",
        ["features", 0, "bounds", "offset"],
        '"0.001"',
        r"feature 0, field \"bounds.offset\": expected a number or 1 number, got '0.001' "
        r"\(a string\)",
    ),
    (
        "string-point-yaml",
        "scenario-yaml",
        ["features", 1, "point", 0],
        "'0.3'",
        r"feature 1, field \"point\": .*item 0 is '0.3' \(a string\), not a number",
    ),
    (
        "octal-is-a-string",
        "scene",
        ["obstacles", 0, "position", 1],
        "010",
        r"obstacle \"table\", field \"position\": .*item 1 is '010' \(a string\)",
    ),
    (
        "hex-is-a-string",
        "moveit",
        [*PRIM, 2],
        "0x1F",
        r"field \"dimensions\": .*item 2 is '0x1F' \(a string\)",
    ),
    (
        "sexagesimal-is-a-string",
        "task",
        ["goal", 0],
        "1:30",
        r"field \"goal\": .*item 0 is '1:30' \(a string\)",
    ),
    (
        "string-seed",
        "task",
        ["seed"],
        "'7'",
        r"field \"seed\": expected an integer, got '7' \(a string\)",
    ),
    (
        "float-seed",
        "task",
        ["seed"],
        "7.0",
        r'field "seed": expected an integer, got 7.0',
    ),
    (
        "string-request",
        "request",
        [*START_POS, 0],
        "'0.0'",
        r"field \"start_state.joint_state.position\[0\]\": expected a number, got '0.0'",
    ),
    # --- NaN and infinities
    (
        "nan-json",
        "scenario-json",
        ["features", 0, "model", "offset"],
        "NaN",
        r'feature 0, field "model.offset": expected a finite number, got nan',
    ),
    (
        "inf-yaml-normal",
        "scenario-yaml",
        ["features", 0, "normal", 2],
        ".inf",
        r'feature 0, field "normal": values must be finite',
    ),
    (
        "nan-scene",
        "scene",
        ["obstacles", 1, "sphere", "radius"],
        ".nan",
        r'obstacle "ball", sphere, field "radius": expected a finite number, got nan',
    ),
    ("inf-moveit", "moveit", [*PRIM, 1], "-.inf", r'field "dimensions": values must be finite'),
    ("inf-task", "task", ["goal", 5], ".inf", r'field "goal": values must be finite'),
    (
        "overflow-literal",  # 1e400 overflows to inf when parsed
        "task",
        ["time_limit"],
        "1e400",
        r'field "time_limit": expected a finite number, got inf',
    ),
    (
        "nan-request",
        "request",
        [*GOAL, 0, "position"],
        ".NaN",
        r'joint_constraints\[0\].position": expected a finite number, got nan',
    ),
    # --- finite but absurd
    (
        "huge-point",
        "scenario-json",
        ["features", 2, "point", 0],
        "1e300",
        r'feature 2, field "point": expected coordinates in \[-10000, 10000\] m, .*item 0 is '
        r"1e\+300",
    ),
    (
        "huge-model-point",
        "scenario-yaml",
        ["features", 6, "model", "point", 1],
        "-2e4",
        r'feature 6, field "model.point": expected coordinates in \[-10000, 10000\] m',
    ),
    (
        "huge-offset",
        "scenario-yaml",
        ["features", 0, "model", "offset"],
        "1.0e300",
        r'feature 0, field "model.offset": expected a coordinate in \[-10000, 10000\] m, '
        r"got 1e\+300",
    ),
    (
        "huge-bound",
        "scenario-json",
        ["features", 0, "bounds", "offset"],
        "1e300",
        rf'feature 0, field "bounds.offset": expected an error bound in \[1e-12, {BOUND_M}\] m, '
        r"got 1e\+300",
    ),
    (
        "tilt-bound-beyond-pi",
        "scenario-json",
        ["features", 0, "bounds", "tilt"],
        "4",
        r'feature 0, field "bounds.tilt": expected an error bound in \[1e-12, 3.14159\] rad',
    ),
    (
        "tiny-bound",
        "scenario-json",
        ["features", 0, "bounds", "offset"],
        "1e-300",
        rf'field "bounds.offset": expected an error bound in \[1e-12, {BOUND_M}\] m, got 1e-300',
    ),
    (
        "huge-object",
        "scenario-json",
        ["object", "box", "size", 1],
        "1e300",
        r'field "object", box, field "size": expected sizes in \[1e-06, 1000\] m',
    ),
    (
        "huge-box",
        "scene",
        ["obstacles", 0, "box", "size", 0],
        "1e300",
        r'obstacle "table", box, field "size": expected sizes in \[1e-06, 1000\] m',
    ),
    (
        "sphere-that-segfaults-fcl",
        "scene",
        ["obstacles", 1, "sphere", "radius"],
        "1e155",
        r'obstacle "ball", sphere, field "radius": expected a size in \[1e-06, 1000\] m, '
        r"got 1e\+155",
    ),
    (
        "sphere-that-hangs-fcl",
        "moveit",
        PRIM[:-1],
        "{type: 2, dimensions: [5000.0]}",
        r'primitive 0, field "dimensions": expected sizes in \[1e-06, 1000\] m, .*5000',
    ),
    (
        "far-position",
        "moveit",
        [*PRIM_POSE, "position", "z"],
        "1e300",
        r'field "primitive_poses\[0\].position": expected coordinates in \[-10000, 10000\] m',
    ),
    (
        "huge-joint",
        "task",
        ["start", 0],
        "1e300",
        rf'field "start": expected joint values in \[-{JOINT}, {JOINT}\]',
    ),
    (
        "huge-time-limit",
        "task",
        ["time_limit"],
        "1e300",
        rf'field "time_limit": expected a time limit in \(0, {TIME}\] s, got 1e\+300',
    ),
    (
        "huge-seed",
        "task",
        ["seed"],
        str(2**64),
        rf'field "seed": expected an integer in 1 \.\. {TOL.max_seed}, got 18446744073709551616',
    ),
    (
        "huge-request",
        "request",
        [*START_POS, 3],
        "-1e300",
        rf'position\[3\]": expected a joint value in \[-{JOINT}, {JOINT}\], got -1e\+300',
    ),
    # --- other silent coercions
    (
        "operation-false",  # False == 0 used to pass as "add"
        "moveit",
        ["world", "collision_objects", 0, "operation"],
        "false",
        r'collision object "shelf": operation false \(a boolean\) is not supported',
    ),
    (
        "frame-number",
        "scenario-json",
        ["frame"],
        "3",
        r'field "frame": expected the name of a frame, got 3',
    ),
]


@pytest.mark.parametrize(
    ("fmt", "path", "literal", "match"),
    [c[1:] for c in REFUSED],
    ids=[c[0] for c in REFUSED],
)
def test_bad_numbers_are_refused_with_the_field_named(tmp_path, fmt, path, literal, match):
    with pytest.raises(InvalidInputError, match=match) as info:
        _load(fmt, path, literal, tmp_path)
    assert str(tmp_path) in str(info.value)  # the file is named too


# ---------------------------------------------------------------------- 1e-3 is a number
def test_scientific_notation_without_a_dot_is_a_number_in_every_format(tmp_path):
    scen = _load("scenario-yaml", ["features", 0, "bounds", "offset"], "1e-3", tmp_path)
    assert scen.features[0].eps[0] == 1e-3
    scen = _load("scenario-json", ["features", 0, "bounds", "offset"], "2E-3", tmp_path)
    assert scen.features[0].eps[0] == 2e-3
    scene = _load("scene", ["obstacles", 0, "box", "size", 0], "6e-1", tmp_path)
    assert scene.obstacle("table").parts[0][0].size == (0.6, 1.0, 0.4)
    scene = _load("scene", ["obstacles", 1, "position", 2], "5E-1", tmp_path)
    assert scene.obstacle("ball").parts[0][1][2, 3] == 0.5
    scene = _load("moveit", [*PRIM, 2], "2e-2", tmp_path)
    assert scene.obstacle("shelf").parts[0][0].size == (0.8, 0.8, 0.02)
    task = _load("task", ["time_limit"], "5e0", tmp_path)
    assert task.time_limit_s == 5.0
    task = _load("task", ["start", 1], "-64e-3", tmp_path)
    assert task.start[1] == -0.064
    start, goal = _load("request", [*GOAL, 0, "position"], "9e-1", tmp_path)
    assert goal[0] == 0.9
    start, _ = _load("request", [*START_POS, 1], "-7.85e-1", tmp_path)
    assert start[1] == -0.785


def test_yaml_number_forms(tmp_path):
    f = tmp_path / "numbers.yaml"
    f.write_text(
        "v: [1e-3, 1.0e3, 2E+4, .5, 1., -0, +3, 12, 010, 0x1F, 0o7, 1:30, 1_000, 5e, .inf]\n"
    )
    v = read_document(f)["v"]
    assert v[:8] == [0.001, 1000.0, 20000.0, 0.5, 1.0, 0, 3, 12]
    assert all(type(x) is float for x in v[:5]) and all(type(x) is int for x in v[5:8])
    assert v[8:14] == ["010", "0x1F", "0o7", "1:30", "1_000", "5e"]
    assert v[14] == float("inf")


def test_yaml_rule_does_not_leak_into_pyyaml():
    assert yaml.safe_load("a: 1e-3\nb: 010") == {"a": "1e-3", "b": 8}


# ---------------------------------------------------------------------- directions
def test_huge_directions_keep_their_direction(tmp_path):
    scen = _load("scenario-json", ["features", 0, "normal"], "[1e200, 0, 0]", tmp_path)
    np.testing.assert_array_equal(scen.features[0].direction, [1.0, 0.0, 0.0])
    scen = _load(
        "scenario-yaml", ["features", 0, "model", "normal"], "[-1e308, 0, -1e308]", tmp_path
    )
    np.testing.assert_allclose(scen.features[0].model["m"], [-(2**-0.5), 0, -(2**-0.5)])
    scene = _load("scene", ["obstacles", 0, "quaternion"], "[0, 0, 1.7e308, 1.7e308]", tmp_path)
    R = scene.obstacle("table").parts[0][1][:3, :3]
    np.testing.assert_allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


def test_zero_quaternion_is_refused(tmp_path):
    with pytest.raises(InvalidInputError, match=r'field "quaternion": a zero quaternion'):
        _load("scene", ["obstacles", 0, "quaternion"], "[0, 0, 0, 0]", tmp_path)


# ---------------------------------------------------------------------- meshes
def test_mesh_scale_and_vertices_are_limited(tmp_path):
    shutil.copy(MARGINS / "rock.obj", tmp_path / "rock.obj")
    doc = {"obstacles": [{"name": "rock", "mesh": {"path": "rock.obj", "scale": TOKEN}}]}
    f = tmp_path / "rock_scene.yaml"
    f.write_text(_spliced(doc, ["obstacles", 0, "mesh", "scale"], "1e300", "yaml"))
    with pytest.raises(InvalidInputError, match=r'mesh file "rock.obj" has (non-finite|a vertex)'):
        load_scene(f)
    f.write_text(_spliced(doc, ["obstacles", 0, "mesh", "scale"], "1e6", "yaml"))
    with pytest.raises(InvalidInputError, match=r"vertex coordinate of .* at most 10000 m"):
        load_scene(f)
    f.write_text(_spliced(doc, ["obstacles", 0, "mesh", "scale"], "[1, true, 1]", "yaml"))
    with pytest.raises(InvalidInputError, match=r'mesh, field "scale": .*item 1 is true'):
        load_scene(f)


def _inline_mesh(vertex0: str, index: str) -> str:
    return (
        "world:\n  collision_objects:\n  - id: wedge\n    meshes:\n    - vertices:\n"
        f"      - {vertex0}\n      - [0.05, 0, 0]\n      - [0, 0.05, 0]\n      - [0, 0, 0.05]\n"
        f"      triangles:\n      - [0, 2, 1]\n      - [0, 1, 3]\n      - [{index}, 3, 2]\n"
        "      - [1, 2, 3]\n    mesh_poses: [{}]\n"
    )


@pytest.mark.parametrize(
    ("vertex0", "index", "match"),
    [
        ("[0, 0, 1e300]", "0", r'field "vertices\[0\]": expected coordinates in \[-10000'),
        ("[0, 0, true]", "0", r'field "vertices\[0\]": .*item 2 is true \(a boolean\)'),
        ("{x: 0, y: '0', z: 0}", "0", r"field \"vertices\[0\]\": .*item 1 is '0' \(a string\)"),
        ("[0, 0, 0]", "true", r'field "triangles\[2\]": expected an integer, got true'),
        ("[0, 0, 0]", "1.0", r'field "triangles\[2\]": expected an integer, got 1.0'),
        ("[0, 0, 0]", "-1", r'field "triangles\[2\]": expected an integer in 0 .. 3, got -1'),
        ("[-999, 0, 0]", "0", r"the inline mesh spans 999.05 m; at most 1000 m|spans"),
    ],
)
def test_inline_mesh_numbers(tmp_path, vertex0, index, match):
    f = tmp_path / "mesh_scene.yaml"
    f.write_text(_inline_mesh(vertex0, index))
    if "spans" in match:  # within the limit: accepted
        assert load_scene(f).obstacle("wedge").parts[0][0].vertices.shape == (4, 3)
        f.write_text(_inline_mesh("[-2000, 0, 0]", index))
        match = r"the inline mesh spans 2000.05 m; at most 1000 m is accepted"
    with pytest.raises(InvalidInputError, match=match):
        load_scene(f)


# ---------------------------------------------------------------------- duplicate keys
@pytest.mark.parametrize(
    ("kind", "original", "doubled", "column"),
    [
        ("json", '"kind": "face"', '"kind": "face",\n   "kind": "edge"', 4),
        ("yaml", "kind: face", "kind: face\n  kind: edge", 3),
    ],
)
def test_duplicate_keys_in_scenarios(tmp_path, kind, original, doubled, column):
    doc = _box_doc()
    text = json.dumps(doc, indent=1) if kind == "json" else yaml.safe_dump(doc, sort_keys=False)
    first = text[: text.index(original)].count("\n") + 1
    f = tmp_path / f"dup.{kind}"
    f.write_text(text.replace(original, doubled, 1))
    with pytest.raises(InvalidInputError) as info:
        load_scenario(f)
    assert str(info.value) == (
        f"{f}: duplicate key 'kind' at line {first + 1}, column {column} (first given at line "
        f"{first})"
    )


def test_duplicate_keys_in_every_yaml_format(task_dir):
    cases = [
        (load_scene, "scene.yaml", "name: table", "name: table\n    name: desk"),
        (load_task, "task.yaml", "seed: 1", "seed: 1\nseed: 2"),
    ]
    for loader, name, original, doubled in cases:
        f = task_dir / name
        text = f.read_text()
        assert original in text, name
        f.write_text(text.replace(original, doubled, 1))
        with pytest.raises(InvalidInputError, match=r"duplicate key '(name|seed)' at line \d+"):
            loader(f)
    req = task_dir / "request.yaml"
    req.write_text(REQUEST.read_text().replace("position: 0.9}", "position: 0.9, position: 1}"))
    with pytest.raises(InvalidInputError, match=r"duplicate key 'position' at line 8, column 51"):
        read_motion_request(req, PANDA_JOINTS)
    moveit = task_dir / "moveit.yaml"
    moveit.write_text(yaml.safe_dump(MOVEIT).replace("id: shelf", "id: shelf\n    id: box"))
    with pytest.raises(InvalidInputError, match=r"duplicate key 'id'"):
        load_scene(moveit)


def test_duplicate_keys_in_json_scenes(tmp_path):
    f = tmp_path / "scene.json"
    f.write_text('{"obstacles": [{"name": "a", "box": {"size": [1, 1, 1], "size": [2, 2, 2]}}]}')
    with pytest.raises(InvalidInputError, match=r"duplicate key 'size' at line 1, column 57"):
        load_scene(f)


def test_yaml_merge_keys_still_override(tmp_path):
    f = tmp_path / "merge.yaml"
    f.write_text("base: &b {x: 1, y: 2}\nitem:\n  <<: *b\n  y: 3\n")
    assert read_document(f) == {"base": {"x": 1, "y": 2}, "item": {"x": 1, "y": 3}}


# ---------------------------------------------------------------------- resources
def _billion_laughs(levels: int) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        refs = ", ".join([f"*a{i - 1}"] * 10)
        lines.append(f"a{i}: &a{i} [{refs}]")
    return "\n".join(lines) + "\n"


def test_alias_bomb_is_refused_in_bounded_memory(tmp_path):
    f = tmp_path / "bomb.yaml"
    f.write_text(_billion_laughs(12))  # 10**12 values once expanded
    tracemalloc.start()
    try:
        with pytest.raises(
            InvalidInputError, match=rf"more than {NODES} values \(aliases expanded\)"
        ):
            load_scene(f)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20 * 2**20


def test_small_alias_use_is_fine(tmp_path):
    f = tmp_path / "aliases.yaml"
    f.write_text(_billion_laughs(3))
    assert len(read_document(f)["a2"]) == 10


def test_recursive_alias_is_refused(tmp_path):
    f = tmp_path / "loop.yaml"
    f.write_text("obstacles: &o [{name: a, box: {size: [1, 1, 1]}}, *o]\n")
    with pytest.raises(InvalidInputError, match=r"recursive alias \*o"):
        load_scene(f)


def test_alias_chain_counts_as_nesting(tmp_path):
    f = tmp_path / "chain.yaml"
    f.write_text("a0: &a0 [1]\n" + "".join(f"a{i}: &a{i} [*a{i - 1}]\n" for i in range(1, 200)))
    with pytest.raises(InvalidInputError, match=r"nested deeper than 100 levels \(aliases"):
        read_document(f)


@pytest.mark.parametrize("suffix", ["json", "yaml"])
@pytest.mark.parametrize("levels", [101, 1_000, 100_000])
def test_deep_nesting_is_refused(tmp_path, suffix, levels):
    f = tmp_path / f"deep.{suffix}"
    f.write_text("[" * levels + "]" * levels)
    with pytest.raises(InvalidInputError, match=rf"^{re.escape(str(f))}: nested deeper than 100"):
        load_scenario(f)


@pytest.mark.parametrize("suffix", ["json", "yaml"])
def test_nesting_at_the_limit_is_read(tmp_path, suffix):
    f = tmp_path / f"ok.{suffix}"
    f.write_text("[" * (TOL.max_nesting - 1) + "1" + "]" * (TOL.max_nesting - 1))
    doc = read_document(f)
    for _ in range(TOL.max_nesting - 1):
        (doc,) = doc
    assert doc == 1


def test_deep_block_yaml_is_refused(tmp_path):
    f = tmp_path / "deep_block.yaml"
    f.write_text("".join("  " * i + f"k{i}:\n" for i in range(5000)) + "  " * 5000 + "v: 1\n")
    with pytest.raises(InvalidInputError, match=r"nested deeper than 100 levels at line"):
        load_task(f)


def test_files_over_the_size_limit_are_refused_before_reading(tmp_path):
    f = tmp_path / "huge.json"
    with f.open("wb") as fh:
        fh.truncate(TOL.max_file_bytes + 1)  # sparse: no disk used, nothing read
    with pytest.raises(InvalidInputError, match=rf"files over {MB:.0f} MB are refused"):
        load_scenario(f)


def test_too_many_features(tmp_path, monkeypatch):
    import safeplan.io.scenario as scenario_module

    monkeypatch.setattr(scenario_module, "TOL", replace(TOL, max_features=5))
    with pytest.raises(InvalidInputError, match=r'field "features": 8 features; at most 5'):
        load_scenario(BOX)


def test_integer_literals_too_long_to_convert(tmp_path):
    for suffix in ("json", "yaml"):
        f = tmp_path / f"digits.{suffix}"
        f.write_text("[" + "7" * 5000 + "]")
        with pytest.raises(InvalidInputError, match=r"malformed (JSON|YAML)\b.*Exceeds the limit"):
            read_document(f)


# ---------------------------------------------------------------------- the CLI
def _cli_cases(tmp_path: Path) -> dict[str, Path]:
    cases = {}

    def put(name, text):
        f = tmp_path / name
        f.write_text(text)
        cases[name] = f

    put("bool.json", _spliced(_box_doc(), ["features", 3, "bounds", "tilt"], "true", "json"))
    put("string.yaml", _spliced(_box_doc(), ["features", 0, "point", 0], "'0.3'", "yaml"))
    put("nan.json", _spliced(_box_doc(), ["features", 0, "point", 0], "NaN", "json"))
    put("huge.yaml", _spliced(_box_doc(), ["features", 0, "point", 0], "1e300", "yaml"))
    put("octal.yaml", _spliced(_box_doc(), ["features", 0, "point", 0], "010", "yaml"))
    put("dup.json", json.dumps(_box_doc(), indent=1).replace('"chart"', '"space": "se2", "chart"'))
    put("dup.yaml", yaml.safe_dump(_box_doc()) + "chart: local\n")
    put("bomb.yaml", _billion_laughs(12))
    put("deep.json", "[" * 100_000 + "]" * 100_000)
    put("deep.yaml", "{a: " * 100_000 + "1" + "}" * 100_000)
    put("loop.yaml", "features: &f [*f]\n")
    put("broken.yaml", "features: [\n  {kind: face,\n")
    put("digits.json", "[" + "1" * 5000 + "]")
    sparse = tmp_path / "sparse.json"
    with sparse.open("wb") as fh:
        fh.truncate(TOL.max_file_bytes + 1)
    cases["sparse.json"] = sparse
    return cases


def test_cli_bounds_exits_2_with_one_line_for_every_bad_file(tmp_path, capsys):
    for name, path in _cli_cases(tmp_path).items():
        code = main(["bounds", str(path)])
        captured = capsys.readouterr()
        assert code == 2, (name, captured.err)
        assert captured.out == "", name
        assert captured.err.count("\n") == 1 and captured.err.endswith("\n"), (name, captured.err)
        assert captured.err.startswith(f"error: invalid input: {path}: "), (name, captured.err)
        assert "Traceback" not in captured.err, name


# ---------------------------------------------------------------------- shipped data
SHIPPED = sorted(
    p
    for pattern in ("safeplan/data/**/*", "tests/data/**/*", "examples/**/*", "robots/**/*")
    for p in ROOT.glob(pattern)
    if p.suffix in (".json", ".yaml", ".yml") and "evaluation" not in p.parts
)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_shipped_files_load_strictly(path):
    doc = read_document(path)
    assert doc is not None
    name = path.name
    if name.startswith("request"):
        read_motion_request(path, PANDA_JOINTS)
    elif "scene" in name:
        assert load_scene(path).obstacles
    elif isinstance(doc, dict) and "features" in doc:
        assert load_scenario(path).features


@pytest.mark.parametrize("suffix", ["json", "yaml"])
def test_document_value_count_is_limited_the_same_way(tmp_path, monkeypatch, suffix):
    import safeplan.io.files as files_module
    import safeplan.io.yaml_ as yaml_module

    f = tmp_path / f"values.{suffix}"
    f.write_text(json.dumps({"a": [1, 2, 3], "b": {"c": 4}}))  # JSON is YAML too
    # the root, 2 keys, a list and its 3 items, a mapping with 1 key and 1 value: 10 values
    for module in (files_module, yaml_module):
        monkeypatch.setattr(module, "TOL", replace(TOL, max_document_nodes=10))
    assert read_document(f) == {"a": [1, 2, 3], "b": {"c": 4}}
    for module in (files_module, yaml_module):
        monkeypatch.setattr(module, "TOL", replace(TOL, max_document_nodes=9))
    with pytest.raises(InvalidInputError, match=r"more than 9 values"):
        read_document(f)


@pytest.mark.parametrize(
    "text", ["!!int", "!!float\n", "!!bool", "!!timestamp", "a: !!int 0xZZ", "!!int ''"]
)
def test_odd_explicit_tags_are_malformed_yaml(tmp_path, text):
    f = tmp_path / "tags.yaml"
    f.write_text(text)
    with pytest.raises(
        InvalidInputError, match=r"malformed YAML at line 1, column \d+: cannot read"
    ):
        read_document(f)


_YAML_BITS = [
    *"[]{}:,-&*!|>'\"#%@` \n\t\\",
    *("a", "1", "e", ".", "0x", "<<", "&a", "*a", ".inf", "1e-3", "yes", "? ", "---", "..."),
    *("!!int", "!!float", "!!bool", "!!binary", "!!timestamp", "!!set", "!!omap", "!!map"),
    *("2001-02-30", "%YAML 1.1\n---", "NaN", "Infinity", "9" * 30, "!!python/object:os.system"),
]


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    text=st.lists(st.sampled_from(_YAML_BITS), max_size=40).map("".join),
    suffix=st.sampled_from(["json", "yaml"]),
)
def test_fuzz_read_document_refuses_only_with_invalid_input(tmp_path_factory, text, suffix):
    f = tmp_path_factory.mktemp("fuzz", numbered=True) / f"doc.{suffix}"
    f.write_text(text)
    try:
        read_document(f)
    except InvalidInputError as exc:
        assert str(exc).startswith(str(f))


_JSON_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=False), st.text()),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(), inner, max_size=4),
    max_leaves=40,
)


@settings(max_examples=300, deadline=None)
@given(_JSON_VALUES)
def test_the_quick_shape_test_agrees_with_the_walk(doc):
    """The quick shape test (scalars counted in bulk) passes exactly what the walk passes."""
    import safeplan.io.files as files

    small = replace(files.TOL, max_nesting=4, max_document_nodes=25)
    saved_tol, saved_quick = files.TOL, files._shape_within_limits
    try:
        files.TOL = small
        quick = files._shape_within_limits(doc)
        files._shape_within_limits = lambda doc: False  # the walk, always
        walk = files._shape_problem(doc)
    finally:
        files.TOL, files._shape_within_limits = saved_tol, saved_quick
    assert quick == (walk is None)
