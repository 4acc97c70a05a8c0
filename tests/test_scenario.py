"""Scenario documents and files (issue sections 7-8): validation, JSON/YAML loading,
the errors for malformed files and fields, and fuzzing of the loader."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from safeplan.errors import EnclosureError, InvalidInputError
from safeplan.io.scenario import load_scenario, scenario_from_dict
from safeplan.pose import compute_pose_bounds
from tests.fuzz_support import FUZZ, junk_strategies, mutate

DATA = Path(__file__).parent / "data" / "pose"
NAN = float("nan")
INF = float("inf")


def face(z: float = 0.3) -> dict:
    return {
        "kind": "face",
        "model": {"normal": [0, 0, 1], "offset": 0.025},
        "point": [0.0, 0.0, z],
        "normal": [0, 0, 1],
        "bounds": {"offset": 0.001, "tilt": 0.009},
    }


def vertex(u, p) -> dict:
    return {
        "kind": "vertex",
        "model": {"point": list(u)},
        "point": list(p),
        "bounds": {"position": 0.001},
    }


def doc(**top) -> dict:
    out = {"space": "se3", "chart": "local", "features": [face(), face(0.31), face(0.32)]}
    out.update(top)
    return out


def planar_doc() -> dict:
    return json.loads((DATA / "planar.json").read_text())


# --- documents ---------------------------------------------------------------------------


def test_defaults():
    scen = scenario_from_dict({"features": [face()]})
    assert scen.space == "se3"
    assert scen.chart == "local"
    assert scen.nominal == "wahba"
    assert scen.object_spec is None
    assert scen.object_radius_m is None
    assert len(scen.features) == 1


def test_se2_defaults_to_planar_chart():
    scen = scenario_from_dict(planar_doc())
    assert scen.space == "se2"
    assert scen.chart == "se2"
    assert [f.space for f in scen.features] == ["se2"] * 4


def test_object_and_frame_are_kept():
    scen = scenario_from_dict(doc(object={"box": {"size": [0.12, 0.08, 0.05]}}, frame="tool0"))
    assert scen.frame == "tool0"
    assert scen.object_radius_m == pytest.approx(0.5 * np.linalg.norm([0.12, 0.08, 0.05]))


def test_feature_indices_follow_the_list():
    scen = scenario_from_dict(doc())
    assert [f.index for f in scen.features] == [0, 1, 2]


@pytest.mark.parametrize(
    ("top", "match"),
    [
        ({"colour": "red"}, r"scenario: unknown field.*colour"),
        ({"featrues": []}, r"scenario: unknown field.*featrues"),
        ({"space": "se4"}, r'field "space": unknown space .se4.'),
        ({"space": ["se3"]}, r'field "space": unknown space'),
        ({"space": None}, r'field "space": unknown space null'),
        ({"chart": "quaternion"}, r'field "chart": unknown chart .quaternion.'),
        ({"chart": {"name": "local"}}, r'field "chart": unknown chart'),
        ({"chart": "se2"}, r'field "chart": chart .se2. does not fit space .se3.'),
        ({"nominal": "magic"}, r'field "nominal": unknown nominal method .magic.'),
        ({"nominal": ["wahba"]}, r'field "nominal": unknown nominal method'),
        ({"object": [0.1, 0.1, 0.1]}, r'field "object": expected an object'),
        ({"object": {"box": {"size": [-0.1, 0.1, 0.1]}}}, r'field "object".*size'),
        ({"object": {"box": {"size": [NAN, 0.1, 0.1]}}}, r'field "object".*size.*finite'),
        ({"object": {"torus": {"radius": 1}}}, r'field "object": unknown shape kind'),
    ],
    ids=lambda v: None if isinstance(v, str) else json.dumps(v)[:40],
)
def test_bad_top_level_fields(top, match):
    with pytest.raises(InvalidInputError, match=match):
        scenario_from_dict(doc(**top))


def test_euler_chart_does_not_fit_se2():
    d = planar_doc()
    d["chart"] = "euler_zyz"
    with pytest.raises(InvalidInputError, match=r'field "chart": chart .euler_zyz. does not fit'):
        scenario_from_dict(d)


@pytest.mark.parametrize(
    "features",
    [[], None, {"0": face()}, face(), "face"],
    ids=["empty", "null", "mapping", "single-feature-not-in-list", "string"],
)
def test_too_few_features(features):
    with pytest.raises(InvalidInputError, match=r'field "features": .*at least one sensed feature'):
        scenario_from_dict({"features": features})


def test_missing_features():
    with pytest.raises(InvalidInputError, match=r'field "features": .*at least one sensed feature'):
        scenario_from_dict({"space": "se3"})


def test_compute_with_no_features():
    with pytest.raises(InvalidInputError, match=r'field "features": no features'):
        compute_pose_bounds([])


@pytest.mark.parametrize("value", [[face()], None, 3, "features: []"])
def test_document_must_be_a_mapping(value):
    with pytest.raises(InvalidInputError, match="a scenario must be a JSON/YAML object"):
        scenario_from_dict(value)


@pytest.mark.parametrize(
    ("index", "path", "value", "match"),
    [
        (2, ("normal",), [0, 0, 0], r'feature 2, field "normal": must be a non-zero vector'),
        (1, ("point",), [0, NAN, 0], r'feature 1, field "point": .*finite'),
        (0, ("bounds", "offset"), -1.0, r'feature 0, field "bounds.offset": .*positive'),
        (2, ("bounds", "tilt"), INF, r'feature 2, field "bounds.tilt": .*finite'),
        (1, ("kind",), "cone", r'feature 1, field "kind": unknown kind'),
        (0, ("model", "normal"), [0, 0, 1, 0], r'feature 0, field "model.normal": expected 3'),
    ],
)
def test_feature_errors_name_their_index(index, path, value, match):
    d = doc()
    node = d["features"][index]
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(InvalidInputError, match=match):
        scenario_from_dict(d)


def test_se2_feature_in_se3_scenario():
    d = planar_doc()
    del d["space"]
    with pytest.raises(InvalidInputError, match=r'feature 0, field "point": expected 3 numbers'):
        scenario_from_dict(d)


def test_unknown_top_level_keys_of_mixed_types():
    # YAML keys may be numbers; the error message must not crash on sorting them
    d = doc()
    d[1] = "one"
    d["colour"] = "red"
    with pytest.raises(InvalidInputError, match="scenario: unknown field"):
        scenario_from_dict(d)


@pytest.mark.parametrize(
    ("chart", "nominal", "match"),
    [
        ("bogus", None, r'field "chart": unknown chart .bogus.'),
        ("se2", None, r'field "chart": chart .se2. does not fit space .se3.'),
        (None, "bogus", r'field "nominal": unknown nominal method .bogus.'),
    ],
)
def test_compute_rejects_unknown_chart_and_nominal(chart, nominal, match):
    scen = scenario_from_dict(doc())
    with pytest.raises(InvalidInputError, match=match):
        compute_pose_bounds(scen, chart=chart, nominal=nominal)


def test_appendix3_needs_two_rotated_directions():
    scen = scenario_from_dict({"nominal": "appendix3", "features": [face()]})
    with pytest.raises(InvalidInputError, match=r'field "nominal": the appendix3 method needs'):
        compute_pose_bounds(scen)


def test_polar_tilts_at_the_pole_are_refused():
    # polar angles (alpha, beta) are singular for a normal along +z: the report's weakness
    d = {"features": [dict(face(), tilt_param="polar")]}
    pb = compute_pose_bounds(scenario_from_dict(d))
    with pytest.raises(InvalidInputError, match=r"feature 0: .*singular.*polar.*tilt_param"):
        _ = pb.polytope


def test_polar_tilts_away_from_the_pole():
    spec = face()
    spec["normal"] = [0.0, 0.6, 0.8]
    spec["model"]["normal"] = [0.0, 0.6, 0.8]
    spec["tilt_param"] = "polar"
    pb = compute_pose_bounds(scenario_from_dict({"features": [spec]}))
    assert pb.free_directions.shape[0] == 3  # two slides and the spin


# --- planar scenarios ----------------------------------------------------------------------


def test_planar_scenario_is_bounded():
    scen = scenario_from_dict(planar_doc())
    kinds = [(f.kind, f.has_direction) for f in scen.features]
    assert kinds == [("vertex", False), ("vertex", False), ("edge", True), ("edge", False)]
    pb = compute_pose_bounds(scen)
    P = pb.polytope_in_chart
    assert P.chart == "se2"
    assert P.axis_names == ("x", "y", "theta")
    assert P.bounded
    ext = pb.deviation_extents()
    assert np.all(ext[:, 0] < 0) and np.all(ext[:, 1] > 0)
    assert np.all(np.abs(ext[:2]) < 0.01)  # a few mm
    assert pb.is_consistent(pb.nominal)


def test_planar_single_vertex_leaves_rotation_free():
    scen = scenario_from_dict({"space": "se2", "features": [vertex([0.06, 0.04], [0.5, 0.2])]})
    pb = compute_pose_bounds(scen)
    assert not pb.bounded
    assert pb.free_directions.shape[0] == 1


# --- files -------------------------------------------------------------------------------


def test_json_and_yaml_fixtures_agree():
    a = load_scenario(DATA / "box_faces_edges.json")
    b = load_scenario(DATA / "box_faces_edges.yaml")
    assert len(a.features) == len(b.features) == 8
    for fa, fb in zip(a.features, b.features, strict=True):
        np.testing.assert_array_equal(fa.point, fb.point)
        np.testing.assert_array_equal(fa.eps, fb.eps)
    pa, pb = compute_pose_bounds(a), compute_pose_bounds(b)
    np.testing.assert_allclose(pa.deviation_extents(), pb.deviation_extents(), atol=1e-12)
    assert a.object_radius_m == b.object_radius_m


def test_mixed_kinds_fixture_is_bounded_and_consistent():
    scen = load_scenario(DATA / "box_mixed.json")
    kinds = [(f.kind, f.has_direction) for f in scen.features]
    assert kinds == [("face", True), ("edge", True), ("vertex", False), ("face", False)]
    pb = compute_pose_bounds(scen, method="first_order")
    assert pb.bounded
    assert pb.warnings == ()
    assert pb.is_consistent(pb.nominal)
    # four features leave one rotation only loosely bounded (+-4 deg from 1 mm data): the
    # second-order terms are as large as the bounds and the guaranteed bounds refuse, by name
    with pytest.raises(EnclosureError, match=r"do not close.*feature \d+'s remainder"):
        _ = compute_pose_bounds(scen).polytope


def test_yaml_with_scalar_bounds_and_comments(tmp_path):
    text = """
# a cube corner sensed by three vertices (scalar bounds broadcast to 3)
space: se3
features:
  - {kind: vertex, model: {point: [0.05, 0.05, 0.05]}, point: [0.55, 0.05, 0.05],
     bounds: {position: 0.001}}
  - kind: vertex
    model: {point: [-0.05, 0.05, 0.05]}
    point: [0.45, 0.05, 0.05]
    bounds: {position: 0.001}
  - kind: vertex
    model: {point: [0.05, -0.05, 0.05]}
    point: [0.55, -0.05, 0.05]
    bounds: {position: [0.001, 0.001, 0.001]}
"""
    path = tmp_path / "corner.yml"
    path.write_text(text)
    scen = load_scenario(path)
    for f in scen.features:
        np.testing.assert_array_equal(f.eps, [0.001, 0.001, 0.001])
    pb = compute_pose_bounds(scen)
    assert pb.bounded
    np.testing.assert_allclose(pb.nominal.position, [0.5, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(pb.nominal.rotation, np.eye(3), atol=1e-9)


def test_base_dir_is_the_file_folder():
    scen = load_scenario(DATA / "planar.json")
    assert scen.base_dir == DATA


@pytest.mark.parametrize(
    ("name", "text", "match"),
    [
        ("trunc.json", '{"features": [', r"malformed JSON at line 1, column 15"),
        ("comma.json", '{"features": [],\n}', r"malformed JSON at line 2"),
        ("single.json", "{'features': []}", r"malformed JSON"),
        ("empty.json", "", r"malformed JSON at line 1, column 1"),
        ("flow.yaml", "features: [\n  - kind: face\n", r"malformed YAML at line 2"),
        ("brace.yaml", "features:\n  - {kind: face\n", r"malformed YAML"),
        ("tab.yaml", "features:\n\t- kind: face\n", r"malformed YAML"),
        ("indent.yml", "space: se3\n  features: []\n", r"malformed YAML at line 2"),
    ],
)
def test_malformed_files(tmp_path, name, text, match):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(InvalidInputError, match=match) as info:
        load_scenario(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("name", "text"),
    [
        ("empty.yaml", ""),
        ("scalar.yaml", "42\n"),
        ("list.yaml", "- kind: face\n"),
        ("n.json", "null"),
    ],
)
def test_file_that_is_not_a_mapping(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(InvalidInputError, match="a scenario must be a JSON/YAML object"):
        load_scenario(path)


def test_missing_file(tmp_path):
    with pytest.raises(InvalidInputError, match=r"nope\.json: file not found"):
        load_scenario(tmp_path / "nope.json")


def test_directory_and_binary_files(tmp_path):
    with pytest.raises(InvalidInputError, match="cannot read file"):
        load_scenario(tmp_path)
    path = tmp_path / "bin.json"
    path.write_bytes(b"\xff\xfe\x00\x01garbage")
    with pytest.raises(InvalidInputError, match="cannot read file"):
        load_scenario(path)


def test_nan_literals_in_files(tmp_path):
    # Python's json accepts NaN / Infinity literals, YAML has .nan / .inf: both are refused
    d = doc()
    d["features"][1]["point"] = [0.0, NAN, 0.3]
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(d))
    with pytest.raises(InvalidInputError, match=r'nan\.json: feature 1, field "point": .*finite'):
        load_scenario(path)
    path = tmp_path / "inf.yaml"
    d = doc()
    path.write_text(yaml.safe_dump(d).replace("offset: 0.001", "offset: .inf", 1))
    with pytest.raises(InvalidInputError, match=r'feature 0, field "bounds.offset": .*finite'):
        load_scenario(path)


def test_file_errors_name_file_feature_and_field(tmp_path):
    d = doc()
    d["features"][2]["normal"] = [0, 0, 0]
    path = tmp_path / "zero.yaml"
    path.write_text(yaml.safe_dump(d))
    with pytest.raises(InvalidInputError, match=r'zero\.yaml: feature 2, field "normal"'):
        load_scenario(path)


def test_huge_integer_in_json(tmp_path):
    # json.loads turns a long digit string into a Python int that no float can hold
    text = json.dumps(doc()).replace(
        '"point": [0.0, 0.0, 0.3]', '"point": [1' + "0" * 400 + ", 0, 0]"
    )
    path = tmp_path / "huge.json"
    path.write_text(text)
    with pytest.raises(InvalidInputError, match=r'feature 0, field "point"'):
        load_scenario(path)


def test_yaml_feature_with_number_keys(tmp_path):
    text = yaml.safe_dump(doc()).replace("- bounds:", "- 1: one\n  colour: red\n  bounds:", 1)
    path = tmp_path / "keys.yaml"
    path.write_text(text)
    with pytest.raises(InvalidInputError, match=r"feature 0: unknown field"):
        load_scenario(path)


# --- fuzzing -----------------------------------------------------------------------------

FIELD_NAMES = [
    "space",
    "chart",
    "nominal",
    "object",
    "features",
    "frame",
    "kind",
    "model",
    "point",
    "normal",
    "direction",
    "bounds",
    "offset",
    "tilt",
    "position",
    "box",
    "size",
    "se3",
    "se2",
    "local",
    "euler_zyz",
    "face",
    "edge",
    "vertex",
]
junk, junk_keys = junk_strategies(FIELD_NAMES, max_leaves=20)


@st.composite
def mutated_doc(draw):
    """A valid scenario (se3 or se2) with one to three values replaced, deleted or added."""
    d = copy.deepcopy(draw(st.sampled_from([BASE_SE3, BASE_SE2])))
    return mutate(draw, d, junk, junk_keys)


BASE_SE3 = doc(object={"box": {"size": [0.12, 0.08, 0.05]}}, nominal="wahba", frame="world")
BASE_SE3["features"] += [
    {
        "kind": "edge",
        "model": {"point": [0.06, 0.04, 0.0], "direction": [0, 0, 1]},
        "point": [0.06, 0.04, 0.3],
        "bounds": {"position": 0.001},
    },
    vertex([0.06, 0.04, 0.025], [0.06, 0.04, 0.325]),
]
BASE_SE2 = planar_doc()
NO_DIR = "/nonexistent/safeplan-fuzz"  # mesh paths in junk objects resolve to nothing


def _check_scenario_or_invalid(d):
    try:
        scen = scenario_from_dict(d, NO_DIR)
    except InvalidInputError:
        return
    assert scen.space in ("se3", "se2")
    assert len(scen.features) >= 1
    for f in scen.features:
        assert np.all(np.isfinite(f.point)) and np.all(f.eps > 0) and np.all(np.isfinite(f.eps))


@FUZZ
@given(d=junk)
def test_fuzz_junk_document_raises_only_invalid_input(d):
    _check_scenario_or_invalid(d)


@FUZZ
@given(d=mutated_doc())
def test_fuzz_mutated_document_raises_only_invalid_input(d):
    _check_scenario_or_invalid(d)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(
    text=st.text(
        alphabet=st.sampled_from(list("{}[]:,-\"' \n\t.0123456789eafnul#!&*")), max_size=60
    )
)
def test_fuzz_file_text_raises_only_invalid_input(text, tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz", numbered=True)
    for name in ("s.json", "s.yaml"):
        path = folder / name
        path.write_text(text)
        try:
            load_scenario(path)
        except InvalidInputError:
            pass
