"""Validation of sensed features (issue section 8): every bad input is an InvalidInputError
that names the feature index and the field; valid inputs are normalised and broadcast."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from safeplan.errors import InvalidInputError
from safeplan.pose.features import Feature
from tests.fuzz_support import FUZZ, junk_strategies, mutate

NAN = float("nan")
INF = float("inf")
DELETE = object()  # marker: remove the field


def face() -> dict:
    return {
        "kind": "face",
        "model": {"normal": [0, 0, 1], "offset": 0.025},
        "point": [0.1, 0.2, 0.3],
        "normal": [0, 0, 1],
        "bounds": {"offset": 0.001, "tilt": 0.009},
    }


def face_point() -> dict:
    spec = face()
    del spec["normal"]
    spec["bounds"] = {"offset": 0.001}
    return spec


def edge() -> dict:
    return {
        "kind": "edge",
        "model": {"point": [0.06, 0.04, 0.0], "direction": [0, 0, 1]},
        "point": [0.1, 0.2, 0.3],
        "direction": [0, 0, 1],
        "bounds": {"position": 0.001, "tilt": 0.009},
    }


def edge_point() -> dict:
    spec = edge()
    del spec["direction"]
    spec["bounds"] = {"position": 0.001}
    return spec


def vertex() -> dict:
    return {
        "kind": "vertex",
        "model": {"point": [0.06, 0.04, 0.025]},
        "point": [0.1, 0.2, 0.3],
        "bounds": {"position": [0.001, 0.001, 0.001]},
    }


def vertex2() -> dict:
    return {
        "kind": "vertex",
        "model": {"point": [0.06, 0.04]},
        "point": [0.5, 0.2],
        "bounds": {"position": [0.001, 0.001]},
    }


def edge2() -> dict:
    return {
        "kind": "edge",
        "model": {"point": [0.0, -0.04], "direction": [1, 0]},
        "point": [0.5, 0.16],
        "direction": [1, 0],
        "bounds": {"position": 0.001, "tilt": 0.01},
    }


BASES = {
    "face": face,
    "face_point": face_point,
    "edge": edge,
    "edge_point": edge_point,
    "vertex": vertex,
    "vertex2": vertex2,
    "edge2": edge2,
}


def modified(base: str, path: str, value) -> dict:
    """A copy of ``BASES[base]()`` with the dotted ``path`` set to ``value`` (or deleted)."""
    spec = BASES[base]()
    *head, last = path.split(".")
    node = spec
    for key in head:
        node = node[key]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value
    return spec


def space_of(base: str) -> str:
    return "se2" if base.endswith("2") else "se3"


# (case id, base feature, dotted path, new value, regex the message must match)
BAD_CASES = [
    # NaN / inf anywhere
    ("nan-point", "face", "point", [NAN, 0, 0], r'feature 2, field "point": .*finite'),
    ("inf-point", "vertex", "point", [0, -INF, 0], r'feature 2, field "point": .*finite'),
    ("nan-normal", "face", "normal", [0, NAN, 1], r'feature 2, field "normal": .*finite'),
    ("inf-normal", "face", "normal", [INF, 0, 0], r'feature 2, field "normal": .*finite'),
    ("inf-direction", "edge", "direction", [0, 0, INF], r'feature 2, field "direction": .*finite'),
    (
        "nan-model-normal",
        "face",
        "model.normal",
        [NAN, 0, 1],
        r'feature 2, field "model.normal": .*finite',
    ),
    (
        "inf-model-offset",
        "face",
        "model.offset",
        INF,
        r'feature 2, field "model.offset": .*finite',
    ),
    (
        "nan-model-offset",
        "face",
        "model.offset",
        NAN,
        r'feature 2, field "model.offset": .*finite',
    ),
    (
        "nan-model-point",
        "edge",
        "model.point",
        [0, NAN, 0],
        r'feature 2, field "model.point": .*finite',
    ),
    (
        "inf-model-direction",
        "edge",
        "model.direction",
        [0, 0, -INF],
        r'feature 2, field "model.direction": .*finite',
    ),
    (
        "nan-model-vertex",
        "vertex",
        "model.point",
        [NAN, 0, 0],
        r'feature 2, field "model.point": .*finite',
    ),
    ("nan-bound", "face", "bounds.offset", NAN, r'feature 2, field "bounds.offset": .*finite'),
    (
        "inf-bound-list",
        "face",
        "bounds.tilt",
        [0.01, INF],
        r'feature 2, field "bounds.tilt": .*finite',
    ),
    (
        "nan-bound-vertex",
        "vertex",
        "bounds.position",
        [0.001, NAN, 0.001],
        r'feature 2, field "bounds.position": .*finite',
    ),
    # zero or non-finite normals / directions
    ("zero-normal", "face", "normal", [0, 0, 0], r'feature 2, field "normal": .*non-zero'),
    ("zero-direction", "edge", "direction", [0, 0, 0], r'feature 2, field "direction": .*non-zero'),
    (
        "zero-model-normal",
        "face",
        "model.normal",
        [0.0, 0.0, 0.0],
        r'feature 2, field "model.normal": .*non-zero',
    ),
    (
        "zero-model-direction",
        "edge",
        "model.direction",
        [0, 0, 0],
        r'feature 2, field "model.direction": .*non-zero',
    ),
    (
        "zero-direction-se2",
        "edge2",
        "direction",
        [0, 0],
        r'feature 2, field "direction": .*non-zero',
    ),
    # zero, negative or missing bounds
    ("zero-bound", "face", "bounds.offset", 0.0, r'feature 2, field "bounds.offset": .*positive'),
    (
        "negative-bound",
        "face",
        "bounds.tilt",
        [0.01, -0.01],
        r'feature 2, field "bounds.tilt": .*positive',
    ),
    (
        "negative-scalar-bound",
        "vertex",
        "bounds.position",
        -0.001,
        r'feature 2, field "bounds.position": .*positive',
    ),
    (
        "zero-bound-se2",
        "vertex2",
        "bounds.position",
        [0.001, 0.0],
        r'feature 2, field "bounds.position": .*positive',
    ),
    ("missing-bound", "face", "bounds.tilt", DELETE, r'feature 2, field "bounds.tilt": missing'),
    (
        "missing-bound-edge",
        "edge",
        "bounds.position",
        DELETE,
        r'feature 2, field "bounds.position": missing',
    ),
    ("missing-bounds", "vertex", "bounds", DELETE, r'feature 2, field "bounds": missing'),
    ("bounds-not-mapping", "vertex", "bounds", [0.001] * 3, r'feature 2, field "bounds"'),
    ("bound-not-number", "face", "bounds.offset", "small", r'feature 2, field "bounds.offset"'),
    # unknown kinds and fields, at every level
    (
        "unknown-kind",
        "face",
        "kind",
        "cone",
        r'feature 2, field "kind": unknown kind .cone',
    ),
    ("missing-kind", "face", "kind", DELETE, r'feature 2, field "kind": unknown kind null'),
    ("face-in-se2", "vertex2", "kind", "face", r'feature 2, field "kind": unknown kind .face.'),
    ("unknown-field", "face", "colour", "red", r"feature 2: unknown field.*colour"),
    ("typo-field", "vertex", "pointt", [0, 0, 0], r"feature 2: unknown field.*pointt"),
    (
        "unknown-model-field",
        "face",
        "model.radius",
        0.1,
        r'feature 2, field "model": unknown model field.*radius',
    ),
    (
        "unknown-bound",
        "face",
        "bounds.spin",
        0.01,
        r'feature 2, field "bounds": unknown bound.*spin',
    ),
    (
        "tilt-bound-point-only",
        "edge_point",
        "bounds.tilt",
        0.01,
        r'feature 2, field "bounds": unknown bound.*tilt',
    ),
    (
        "direction-on-face",
        "face",
        "direction",
        [0, 0, 1],
        r'feature 2, field "direction": a face takes .normal.',
    ),
    ("normal-on-edge", "edge", "normal", [0, 0, 1], r'feature 2, field "normal"'),
    ("direction-on-vertex", "vertex", "direction", [0, 0, 1], r'feature 2, field "direction"'),
    ("normal-on-vertex", "vertex", "normal", [0, 0, 1], r'feature 2, field "normal"'),
    # missing model / model fields / point
    ("missing-point", "vertex", "point", DELETE, r'feature 2, field "point": missing'),
    ("missing-model", "face", "model", DELETE, r'feature 2, field "model"'),
    ("model-not-mapping", "edge", "model", [0, 0, 1], r'feature 2, field "model"'),
    (
        "missing-model-offset",
        "face",
        "model.offset",
        DELETE,
        r'feature 2, field "model.offset": missing',
    ),
    (
        "missing-model-direction",
        "edge",
        "model.direction",
        DELETE,
        r'feature 2, field "model.direction": missing',
    ),
    (
        "offset-not-number",
        "face",
        "model.offset",
        [0.025],
        r'feature 2, field "model.offset": expected a number, got \[0.025\] \(a list of 1\)',
    ),
    (
        "offset-bool",
        "face",
        "model.offset",
        True,
        r'feature 2, field "model.offset": expected a number, got true \(a boolean\)',
    ),
    # wrong dimensions
    ("point-2d-in-se3", "face", "point", [0.1, 0.2], r'feature 2, field "point": expected 3'),
    ("point-4d", "vertex", "point", [0, 0, 0, 1], r'feature 2, field "point": expected 3'),
    ("normal-2d", "face", "normal", [0, 1], r'feature 2, field "normal": expected 3'),
    (
        "direction-4d",
        "edge",
        "direction",
        [0, 0, 1, 0],
        r'feature 2, field "direction": expected 3',
    ),
    ("model-normal-2d", "face", "model.normal", [0, 1], r'feature 2, field "model.normal"'),
    ("model-point-nested", "vertex", "model.point", [[0, 0, 0]], r'feature 2, field "model.point"'),
    (
        "point-3d-in-se2",
        "vertex2",
        "point",
        [0.5, 0.2, 0.0],
        r'feature 2, field "point": expected 2',
    ),
    ("point-string", "vertex", "point", "origin", r'feature 2, field "point": expected 3'),
    ("point-scalar", "vertex", "point", 0.3, r'feature 2, field "point": expected 3'),
    ("point-none", "vertex", "point", None, r'feature 2, field "point": expected 3'),
    ("point-ragged", "vertex", "point", [0, [1], 2], r'feature 2, field "point": expected 3'),
    ("point-dict", "vertex", "point", {"x": 0}, r'feature 2, field "point": expected 3'),
    ("point-complex", "vertex", "point", [1j, 0, 0], r'feature 2, field "point": expected 3'),
    (
        "bounds-wrong-count",
        "edge",
        "bounds.position",
        [0.001] * 3,
        r'feature 2, field "bounds.position": expected a number or 2 numbers',
    ),
    (
        "bounds-vertex-count",
        "vertex",
        "bounds.position",
        [0.001, 0.001],
        r'feature 2, field "bounds.position": expected a number or 3 numbers',
    ),
    # tilt_param misuse
    (
        "tilt-param-unknown",
        "face",
        "tilt_param",
        "spherical",
        r'feature 2, field "tilt_param": unknown tilt_param',
    ),
    (
        "polar-on-edge",
        "edge",
        "tilt_param",
        "polar",
        r'feature 2, field "tilt_param": polar angles apply to sensed face normals',
    ),
    (
        "polar-point-only-face",
        "face_point",
        "tilt_param",
        "polar",
        r'feature 2, field "tilt_param": polar angles apply',
    ),
    (
        "polar-on-vertex",
        "vertex",
        "tilt_param",
        "polar",
        r'feature 2, field "tilt_param": polar angles apply',
    ),
    (
        "polar-in-se2",
        "edge2",
        "tilt_param",
        "polar",
        r'feature 2, field "tilt_param": polar angles apply',
    ),
]


@pytest.mark.parametrize(
    ("base", "path", "value", "match"),
    [case[1:] for case in BAD_CASES],
    ids=[case[0] for case in BAD_CASES],
)
def test_bad_feature_names_index_and_field(base, path, value, match):
    spec = modified(base, path, value)
    with pytest.raises(InvalidInputError, match=match):
        Feature.from_dict(spec, 2, space_of(base))


def test_error_carries_where_attribute():
    with pytest.raises(InvalidInputError, match='field "normal"') as info:
        Feature.from_dict(modified("face", "normal", [0, 0, 0]), 7)
    assert info.value.where == 'feature 7, field "normal"'


def test_not_a_mapping():
    with pytest.raises(InvalidInputError, match="feature 4: expected an object, got list"):
        Feature.from_dict([1, 2, 3], 4)


@pytest.mark.parametrize(
    ("base", "field_name", "value", "expected"),
    [
        ("face", "normal", [0, 0, 5], [0, 0, 1]),
        ("face", "normal", [3, 4, 0], [0.6, 0.8, 0]),
        ("face", "model.normal", [0, -2, 0], [0, -1, 0]),
        ("edge", "direction", [1e-3, 0, 1e-3], [2**-0.5, 0, 2**-0.5]),
        ("edge", "model.direction", [0, 0, 10], [0, 0, 1]),
        ("edge2", "direction", [0, -3], [0, -1]),
    ],
)
def test_non_unit_vectors_are_normalised(base, field_name, value, expected):
    f = Feature.from_dict(modified(base, field_name, value), 0, space_of(base))
    got = f.direction if "." not in field_name else f.model["m"]
    np.testing.assert_allclose(got, expected, atol=1e-15)
    assert np.linalg.norm(got) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("scale", [1e200, 1e300])
def test_huge_normal_is_normalised_not_zeroed(scale):
    # normalisation is scale-free: a finite huge vector must not become (0, 0, 0)
    f = Feature.from_dict(modified("face", "normal", [0, 0, scale]), 2)
    np.testing.assert_allclose(f.direction, [0, 0, 1], atol=1e-15)
    f = Feature.from_dict(modified("face", "model.normal", [scale, scale, 0]), 2)
    np.testing.assert_allclose(f.model["m"], [2**-0.5, 2**-0.5, 0], atol=1e-15)


@pytest.mark.parametrize(
    ("base", "bounds", "extra", "eps", "ball"),
    [
        ("face", {"offset": 0.002, "tilt": 0.01}, {}, [0.002, 0.01, 0.01], (False, True)),
        ("face", {"offset": 0.002, "tilt": [0.01, 0.02]}, {"tilt_axis": [1, 0, 0]},
         [0.002, 0.01, 0.02], (False, False)),
        ("face_point", {"offset": 0.002}, {}, [0.002], (False,)),
        ("edge", {"position": 0.002, "tilt": 0.01}, {}, [0.002, 0.002, 0.01, 0.01], (True, True)),
        ("edge", {"position": [0.001, 0.002], "tilt": 0.01}, {"offset_axis": [1, 0, 0]},
         [0.001, 0.002, 0.01, 0.01], (False, True)),
        ("edge_point", {"position": 0.003}, {}, [0.003, 0.003], (True,)),
        ("vertex", {"position": 0.004}, {}, [0.004, 0.004, 0.004], (True,)),
        ("vertex", {"position": [0.004, 0.004, 0.004]}, {}, [0.004, 0.004, 0.004], (False,)),
        ("vertex2", {"position": 0.004}, {}, [0.004, 0.004], (True,)),
        ("edge2", {"position": 0.001, "tilt": 0.02}, {}, [0.001, 0.02], (False, False)),
    ],
)  # fmt: skip
def test_one_number_bounds_a_norm_and_a_list_a_box(base, bounds, extra, eps, ball):
    spec = {**modified(base, "bounds", bounds), **extra}
    f = Feature.from_dict(spec, 0, space_of(base))
    np.testing.assert_array_equal(f.eps, eps)
    assert len(f.eps) == len(f.sense)
    assert f.ball == ball


@pytest.mark.parametrize(
    ("base", "sense", "symmetry"),
    [
        ("face", ("offset", "tilt1", "tilt2"), ("slide1", "slide2", "spin")),
        ("face_point", ("offset",), ("slide1", "slide2", "rot_x", "rot_y", "rot_z")),
        ("edge", ("offset1", "offset2", "tilt1", "tilt2"), ("slide", "spin")),
        ("edge_point", ("offset1", "offset2"), ("slide", "rot_x", "rot_y", "rot_z")),
        ("vertex", ("x", "y", "z"), ("rot_x", "rot_y", "rot_z")),
        ("vertex2", ("x", "y"), ("rot",)),
        ("edge2", ("offset", "tilt"), ("slide",)),
    ],
)
def test_valid_kinds_and_their_variables(base, sense, symmetry):
    f = Feature.from_dict(BASES[base](), 5, space_of(base))
    assert f.index == 5
    assert f.space == space_of(base)
    assert f.sense == sense
    assert f.symmetry == symmetry
    # sense + symmetry = dimension of pose space
    assert len(sense) + len(symmetry) == (3 if f.space == "se2" else 6)


def test_se2_edge_with_and_without_direction():
    with_dir = Feature.from_dict(edge2(), 0, "se2")
    assert with_dir.has_direction
    np.testing.assert_array_equal(with_dir.direction, [1.0, 0.0])
    spec = edge2()
    del spec["direction"]
    spec["bounds"] = {"position": 0.001}
    without = Feature.from_dict(spec, 1, "se2")
    assert not without.has_direction
    assert without.sense == ("offset",)
    assert without.symmetry == ("slide", "rot")


def test_explicit_null_normal_means_point_only():
    spec = face_point()
    spec["normal"] = None
    f = Feature.from_dict(spec, 0)
    assert not f.has_direction


def test_polar_face_is_accepted():
    f = Feature.from_dict(modified("face", "tilt_param", "polar"), 0)
    assert f.polar
    assert f.sense == ("offset", "alpha", "beta")
    axes = Feature.from_dict(modified("face", "tilt_param", "axes"), 0)
    assert not axes.polar


def test_optional_name_is_accepted():
    f = Feature.from_dict(modified("vertex", "name", "corner A"), 0)
    assert f.kind == "vertex"


def test_validated_arrays_are_read_only():
    f = Feature.from_dict(face(), 0)
    for arr in (f.point, f.direction, f.eps, f.model["m"]):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1.0


def test_input_dict_is_not_mutated():
    spec = face()
    spec["normal"] = [0, 0, 2]
    before = copy.deepcopy(spec)
    Feature.from_dict(spec, 0)
    assert spec == before


# --- inputs that are currently accepted or crash (see the report to the lead) ----------


@pytest.mark.parametrize(
    ("path", "value", "match"),
    [
        ("bounds.offset", True, r'feature 2, field "bounds.offset"'),
        ("bounds.tilt", ["0.01", "0.01"], r'feature 2, field "bounds.tilt"'),
        ("point", ["0.1", "0.2", "0.3"], r'feature 2, field "point"'),
        ("point", [True, False, True], r'feature 2, field "point"'),
    ],
    ids=["bool-bound", "string-bounds", "string-point", "bool-point"],
)
def test_non_numeric_values_are_rejected(path, value, match):
    # model.offset already rejects booleans and strings; the other numbers must too,
    # or a JSON `true` silently becomes a 1 m error bound
    with pytest.raises(InvalidInputError, match=match):
        Feature.from_dict(modified("face", path, value), 2)


@pytest.mark.parametrize(
    ("path", "value", "match"),
    [
        ("point", [10**400, 0, 0], r'feature 2, field "point"'),
        ("model.offset", 10**400, r'feature 2, field "model.offset"'),
        ("bounds.offset", 10**400, r'feature 2, field "bounds.offset"'),
    ],
    ids=["point", "model-offset", "bound"],
)
def test_integers_too_large_for_a_float(path, value, match):
    # json.loads and yaml.safe_load turn long digit strings into Python ints
    with pytest.raises(InvalidInputError, match=match):
        Feature.from_dict(modified("face", path, value), 2)


def test_unknown_keys_of_mixed_types():
    spec = face()
    spec[1] = "one"
    spec["colour"] = "red"
    with pytest.raises(InvalidInputError, match="feature 2: unknown field"):
        Feature.from_dict(spec, 2)


def test_unknown_space_argument():
    with pytest.raises(InvalidInputError, match="space"):
        Feature.from_dict(vertex2(), 2, space="se4")


# --- fuzzing ---------------------------------------------------------------------------

FIELD_NAMES = [
    "kind",
    "model",
    "point",
    "normal",
    "direction",
    "bounds",
    "tilt_param",
    "name",
    "offset",
    "tilt",
    "position",
    "face",
    "edge",
    "vertex",
    "polar",
    "axes",
]

junk, junk_keys = junk_strategies(FIELD_NAMES, max_leaves=16)


@st.composite
def mutated_feature(draw):
    """(base name, a valid feature of that kind with some values broken)."""
    name = draw(st.sampled_from(sorted(BASES)))
    return name, mutate(draw, BASES[name](), junk, junk_keys)


def _check_feature_or_invalid(spec, space):
    try:
        f = Feature.from_dict(spec, 3, space)
    except InvalidInputError as exc:
        assert "feature 3" in str(exc)
        return
    # accepted: then every validated number is sane (never a silent garbage value)
    assert np.all(np.isfinite(f.point))
    assert np.all(np.isfinite(f.eps))
    assert np.all(f.eps > 0)
    assert f.eps.shape == (len(f.sense),)
    if f.direction is not None:
        assert np.linalg.norm(f.direction) == pytest.approx(1.0, abs=1e-12)
    if "m" in f.model:
        assert np.linalg.norm(f.model["m"]) == pytest.approx(1.0, abs=1e-12)
    for value in f.model.values():
        assert np.all(np.isfinite(value))


@FUZZ
@given(spec=junk, space=st.sampled_from(["se3", "se2"]))
def test_fuzz_junk_feature_raises_only_invalid_input(spec, space):
    _check_feature_or_invalid(spec, space)


@FUZZ
@given(case=mutated_feature())
def test_fuzz_mutated_feature_raises_only_invalid_input(case):
    name, spec = case
    _check_feature_or_invalid(spec, space_of(name))


def test_a_tilt_bound_that_looks_like_degrees_is_warned_about():
    import warnings

    from safeplan.errors import SafeplanWarning
    from safeplan.pose import Feature

    spec = {
        "kind": "face",
        "model": {"normal": [0, 0, 1], "offset": 0.025},
        "point": [0, 0, 0.025],
        "normal": [0, 0, 1],
        "bounds": {"offset": 1e-3, "tilt": 1.0},
    }
    with pytest.warns(SafeplanWarning, match=r"bounds\.tilt.*radians, not degrees"):
        Feature.from_dict(spec, 0)
    spec["bounds"]["tilt"] = 0.01
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Feature.from_dict(spec, 0)
