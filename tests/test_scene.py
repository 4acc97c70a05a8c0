from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from margins_support import DATA

import safeplan.collision as collision
from safeplan.collision import load_scene, pose_matrix, scene_from_dict
from safeplan.errors import InvalidInputError
from safeplan.geometry import Box, Cone, Cylinder, Mesh, Sphere
from safeplan.io import scene_from_moveit


def test_all_names_resolve():
    for name in collision.__all__:
        assert getattr(collision, name) is not None


def test_safeplan_scene():
    scene = load_scene(DATA / "scene_safe.json")
    assert [o.name for o in scene.obstacles] == ["table", "wall", "lamp", "post", "rock"]
    table = scene.obstacle("table")
    ((shape, T),) = table.parts
    assert shape == Box((0.8, 0.8, 0.02))
    assert np.allclose(T[:3, 3], [0.5, 0.1, 0.26173])
    assert isinstance(scene.obstacle("rock").parts[0][0], Mesh)
    tight = load_scene(DATA / "scene_tight.yaml")
    ((_, T),) = tight.obstacle("rock").parts
    assert np.allclose(T[:3, :3] @ [1, 0, 0], [np.sqrt(0.5), np.sqrt(0.5), 0], atol=1e-7)
    with pytest.raises(InvalidInputError, match='no obstacle "nope"'):
        scene.obstacle("nope")


def test_moveit_scenes_match_the_safeplan_one():
    ref = load_scene(DATA / "scene_safe.json")
    mbm = load_scene(DATA / "moveit_scene.yaml")
    for name in ("table", "post", "rock"):
        (sa, Ta), (sb, Tb) = ref.obstacle(name).parts[0], mbm.obstacle(name).parts[0]
        assert np.allclose(Ta, Tb)
        u = np.random.default_rng(0).normal(size=(50, 3))
        assert np.allclose(sa.support(u), sb.support(u))
    assert mbm.obstacle("post").parts[0][0] == Cylinder(0.02, 0.3)  # [height, radius]
    msg = load_scene(DATA / "moveit_msg_scene.yaml")
    shelf = msg.obstacle("shelf")
    (board, T_board), (rod, T_rod) = shelf.parts
    assert board == Box((0.8, 0.8, 0.02)) and rod == Cylinder(0.01, 0.3)
    # fixed frame + object pose + primitive pose
    assert np.allclose(T_board[:3, 3], [0.5, 0.1, 0.26173])
    assert np.allclose(T_rod[:3, 3], [0.8, 0.4, 0.4])
    ((wedge, _T_w),) = msg.obstacle("wedge").parts
    assert isinstance(wedge, Mesh) and wedge.vertices.shape == (4, 3)


def test_moveit_cone_sphere_and_mesh_scale(tmp_path):
    doc = {
        "world": {
            "collision_objects": [
                {
                    "id": "c",
                    "primitives": [
                        {"type": 4, "dimensions": [0.2, 0.05]},
                        {"type": "SPHERE", "dimensions": [0.1]},
                    ],
                    "primitive_poses": [{"position": [0, 0, 0]}, {"position": {"x": 1.0}}],
                },
                {
                    "id": "m",
                    "meshes": [{"resource": str(DATA / "rock.obj"), "dimensions": [2, 2, 2]}],
                    "mesh_poses": [{}],
                },
            ]
        }
    }
    scene = scene_from_moveit(doc, tmp_path)
    (cone, _), (sph, T) = scene.obstacle("c").parts
    assert cone == Cone(0.05, 0.2) and sph == Sphere(0.1) and T[0, 3] == 1.0
    rock = load_scene(DATA / "scene_safe.json").obstacle("rock").parts[0][0]
    big = scene.obstacle("m").parts[0][0]
    assert big.radius_m == pytest.approx(2 * rock.radius_m)
    doc_file = {
        "world": {
            "collision_objects": [
                {
                    "id": "m",
                    "meshes": [{"resource": "file://" + str(DATA / "rock.obj")}],
                    "mesh_poses": [{"position": [0, 0, 0], "orientation": [0, 0, 0, 1]}],
                }
            ]
        }
    }
    assert isinstance(scene_from_moveit(doc_file).obstacle("m").parts[0][0], Mesh)


def test_package_dirs(tmp_path):
    pkg = tmp_path / "share" / "my_pkg" / "meshes"
    pkg.mkdir(parents=True)
    (pkg / "rock.obj").write_bytes((DATA / "rock.obj").read_bytes())
    doc = {
        "world": {
            "collision_objects": [
                {
                    "id": "r",
                    "meshes": [{"resource": "package://my_pkg/meshes/rock.obj"}],
                    "mesh_poses": [{}],
                }
            ]
        }
    }
    f = tmp_path / "scene.yaml"
    import yaml

    f.write_text(yaml.safe_dump(doc))
    scene = load_scene(f, package_dirs=[tmp_path / "share"])
    assert isinstance(scene.obstacle("r").parts[0][0], Mesh)
    with pytest.raises(InvalidInputError, match='no package folder "my_pkg"'):
        load_scene(f)


def test_non_convex_obstacle_pieces():
    pytest.importorskip("coacd")
    doc = {"obstacles": [{"name": "bracket", "mesh": {"path": "l_bracket.stl"}}]}
    scene = scene_from_dict(doc, DATA)
    pieces = scene.obstacle("bracket").convex_parts()
    assert len(pieces) >= 2 and all(p.is_convex for p, _ in pieces)


def test_pose_matrix():
    T = pose_matrix([1, 2, 3], [0, 0, 1, 1])  # normalised: 90 degrees about z
    assert np.allclose(T[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    assert np.allclose(T[:3, 3], [1, 2, 3])
    assert np.allclose(pose_matrix(), np.eye(4))


def _obs(**kw):
    base = {"name": "o", "box": {"size": [1, 1, 1]}}
    base.update(kw)
    return {"obstacles": [base]}


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        ({"obstacles": []}, "the scene has no obstacles"),
        ({}, "'obstacles' must be a list"),
        ([1, 2], "a scene must be a mapping"),
        ({"obstacles": [], "colour": 1}, 'unknown field "colour"'),
        (
            {"obstacles": [{"box": {"size": [1, 1, 1]}}]},
            'obstacle 0: missing or empty field "name"',
        ),
        ({"obstacles": [{"name": "a", "box": {"size": [1, 1, 1]}}] * 2}, 'obstacle "a": duplicate'),
        (_obs(colour="red"), r'obstacle "o": unknown field "colour"'),
        ({"obstacles": [{"name": "o"}]}, r'obstacle "o": an obstacle needs exactly one shape'),
        (_obs(sphere={"radius": 1}), "exactly one shape"),
        (
            _obs(box={"size": [1, -1, 1]}),
            r'obstacle "o", box, field "size": expected sizes in \[1e-06, 1000\] m',
        ),
        (_obs(position=[0, 0]), r'obstacle "o", field "position": expected 3 numbers'),
        (_obs(position=[0, float("nan"), 0]), 'field "position": values must be finite'),
        (_obs(quaternion=[0, 0, 0, 0]), 'field "quaternion": a zero quaternion'),
        (_obs(quaternion={"x": 0, "q": 1}), 'field "quaternion": unknown key "q"'),
        (
            _obs(position="here"),
            "field \"position\": expected 3 numbers .*, got 'here' \\(a string",
        ),
        ({"obstacles": ["box"]}, "an obstacle must be a mapping"),
        ({"obstacles": [], "frame": 3}, "no obstacles"),
    ],
)
def test_bad_safeplan_scenes(doc, match):
    with pytest.raises(InvalidInputError, match=match):
        scene_from_dict(doc, DATA)


def _mo(**kw):
    obj = {
        "id": "thing",
        "primitives": [{"type": "box", "dimensions": [1, 1, 1]}],
        "primitive_poses": [{"position": [0, 0, 0]}],
    }
    obj.update(kw)
    return {"world": {"collision_objects": [obj]}}


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        ({"world": {"collision_objects": []}}, "the scene has no collision objects"),
        ({"world": {}, "gravity": 1}, 'unknown PlanningScene field "gravity"'),
        ({"world": {"robots": []}}, r'unknown field "world.robots"'),
        (_mo(colour=1), r'collision object "thing": unknown field "colour"'),
        (
            _mo(primitives=[{"type": "torus", "dimensions": [1]}]),
            r'"thing", primitive 0: unsupported primitive type \'torus\'',
        ),
        (_mo(primitives=[{"type": 5, "dimensions": [1]}]), "unsupported primitive type 5"),
        (
            _mo(primitives=[{"type": 1, "dimensions": [1, 1]}]),
            r'primitive 0, field "dimensions": expected 3 numbers \[x, y, z\] for a box',
        ),
        (
            _mo(primitives=[{"type": 2, "dimensions": [0.0]}]),
            r"expected sizes in \[1e-06, 1000\] m, got \[0.0\]",
        ),
        (
            _mo(primitives=[{"type": 1, "dimensions": [1, 1, 1], "color": 2}]),
            'unknown field "color"',
        ),
        (_mo(primitive_poses=[]), r'"primitive_poses" has 0 pose\(s\) for 1 shape\(s\)'),
        (_mo(primitive_poses=[{"position": [0, 0, 0], "scale": 2}]), 'unknown key "scale"'),
        (_mo(primitives=[], primitive_poses=[]), "has no primitives or meshes"),
        (_mo(operation=1), "operation 1 is not supported"),
        (_mo(planes=[{"coef": [0, 0, 1, 0]}]), "planes are not supported"),
        (_mo(id=""), 'collision object 0: missing or empty field "id"'),
        (_mo(header={"frame_id": "elsewhere"}, id="b") | {}, None),
        (
            _mo(meshes=[{"resource": "nothing.stl"}], mesh_poses=[{}]),
            'mesh file ".*nothing.stl" not found',
        ),
        (
            _mo(meshes=[{"vertices": [[0, 0, 0]], "triangles": [[0, 0, 0]]}], mesh_poses=[{}]),
            "inline mesh is flat",
        ),
        (
            _mo(meshes=[{"vertices": [[0, 0, 0]] * 4, "triangles": [[0, 1, 9]]}], mesh_poses=[{}]),
            r'field "triangles\[0\]": expected an integer in 0 .. 3, got 9',
        ),
        (_mo(meshes=[{"url": "x"}], mesh_poses=[{}]), 'unknown field "url"'),
    ],
)
def test_bad_moveit_scenes(doc, match):
    if match is None:  # a second object in another, unknown frame
        doc["world"]["collision_objects"].append(
            {
                "id": "a",
                "header": {"frame_id": "world"},
                "primitives": [{"type": 1, "dimensions": [1, 1, 1]}],
                "primitive_poses": [{}],
            }
        )
        match = 'frame "world" is neither the scene frame "elsewhere"'
    with pytest.raises(InvalidInputError, match=match):
        scene_from_moveit(doc, DATA)


def test_malformed_files(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    with pytest.raises(InvalidInputError, match="malformed JSON"):
        load_scene(bad)
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("world: [unclosed")
    with pytest.raises(InvalidInputError, match="malformed YAML"):
        load_scene(bad_yaml)
    with pytest.raises(InvalidInputError, match="file not found"):
        load_scene(tmp_path / "none.yaml")
    empty = tmp_path / "empty.json"
    empty.write_text(json.dumps({"obstacles": []}))
    with pytest.raises(InvalidInputError, match=r"empty.json.*no obstacles"):
        load_scene(empty)


_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=4),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=12,
)
_KEYS = [
    "id",
    "primitives",
    "primitive_poses",
    "type",
    "dimensions",
    "position",
    "orientation",
    "header",
    "frame_id",
    "meshes",
    "mesh_poses",
    "vertices",
    "triangles",
    "name",
    "box",
    "size",
    "quaternion",
    "obstacles",
    "world",
    "collision_objects",
]


def _mutate(doc, draw):
    if isinstance(doc, dict) and doc and draw(st.booleans()):
        key = draw(st.sampled_from(sorted(doc)))
        doc = dict(doc)
        doc[key] = _mutate(doc[key], draw) if draw(st.booleans()) else draw(_json)
        return doc
    if isinstance(doc, list) and doc:
        i = draw(st.integers(0, len(doc) - 1))
        doc = list(doc)
        doc[i] = _mutate(doc[i], draw)
        return doc
    return draw(_json | st.dictionaries(st.sampled_from(_KEYS), _json, max_size=3))


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_fuzz_scenes_raise_only_invalid_input(data):
    import yaml

    base = yaml.safe_load(
        (
            DATA
            / data.draw(
                st.sampled_from(["moveit_msg_scene.yaml", "moveit_scene.yaml", "scene_tight.yaml"])
            )
        ).read_text()
    )
    doc = _mutate(base, data.draw)
    try:
        if isinstance(doc, dict) and ("world" in doc or "collision_objects" in doc):
            scene = scene_from_moveit(doc, DATA)
        else:
            scene = scene_from_dict(doc, DATA)
    except InvalidInputError:
        return
    for o in scene.obstacles:
        for shape, T in o.parts:
            assert np.all(np.isfinite(T)) and np.isfinite(shape.radius_m)
