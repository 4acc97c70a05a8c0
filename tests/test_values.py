"""The strict number reader (safeplan.io.values) and the shape constructors that use it."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safeplan.errors import InvalidInputError
from safeplan.geometry.shapes import Box, Capsule, Cone, Cylinder, Sphere
from safeplan.io.values import (
    ANGLE_BOUND,
    COORDINATE,
    NUMBER,
    SCALE,
    SIZE,
    Quantity,
    at_field,
    check_count,
    check_keys,
    describe,
    read_direction,
    read_integer,
    read_mapping,
    read_number,
    read_rotation,
    read_transform,
    read_vector,
    unit_vector,
)
from safeplan.tolerances import TOL

WHERE = 'feature 3, field "bounds.tilt"'


# ---------------------------------------------------------------------- scalars
@pytest.mark.parametrize(
    ("value", "expected"),
    [(0, 0.0), (-3, -3.0), (0.25, 0.25), (np.float32(0.5), 0.5), (np.int64(7), 7.0), (1e-3, 1e-3)],
)
def test_numbers_are_read(value, expected):
    x = read_number(value, WHERE)
    assert type(x) is float and x == expected


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (True, r"expected a number, got true \(a boolean\)"),
        (False, r"expected a number, got false \(a boolean\)"),
        (np.bool_(True), r"expected a number, got true \(a boolean\)"),
        ("0.1", r"expected a number, got '0.1' \(a string\)"),
        ("1e-3", r"expected a number, got '1e-3' \(a string\)"),
        (None, r"expected a number, got null"),
        ([0.1], r"expected a number, got \[0.1\] \(a list of 1\)"),
        ({"x": 1}, r"expected a number, got \{'x': 1\} \(a mapping\)"),
        (1j, r"expected a number, got 1j \(a complex\)"),
        (math.nan, r"expected a finite number, got nan"),
        (math.inf, r"expected a finite number, got inf"),
        (-math.inf, r"expected a finite number, got -inf"),
        (10**400, r"expected a number, got an integer of about 400 digits, too large"),
    ],
)
def test_non_numbers_are_refused_with_the_field_named(value, match):
    with pytest.raises(InvalidInputError, match=r"^" + re.escape(WHERE) + r": " + match):
        read_number(value, WHERE)


def test_the_brief_example_message():
    with pytest.raises(InvalidInputError) as info:
        read_number(True, WHERE)
    assert str(info.value) == (
        'feature 3, field "bounds.tilt": expected a number, got true (a boolean)'
    )
    assert info.value.where == WHERE


@pytest.mark.parametrize(
    ("quantity", "value", "match"),
    [
        (SIZE, 1e300, r"expected a size in \[1e-06, 1000\] m, got 1e\+300"),
        (SIZE, 0.0, r"expected a size in \[1e-06, 1000\] m, got 0"),
        (SIZE, -1, r"expected a size in \[1e-06, 1000\] m, got -1"),
        (COORDINATE, -1e300, r"expected a coordinate in \[-10000, 10000\] m, got -1e\+300"),
        (ANGLE_BOUND, 4.0, r"expected an error bound in \[1e-12, 3.14159\] rad, got 4"),
        (SCALE, 0, r"expected a scale factor > 0, got 0"),
    ],
)
def test_absurd_values_are_refused(quantity, value, match):
    with pytest.raises(InvalidInputError, match=match):
        read_number(value, WHERE, quantity)


def test_limits_are_inclusive():
    assert read_number(TOL.max_size_m, WHERE, SIZE) == TOL.max_size_m
    assert read_number(TOL.min_size_m, WHERE, SIZE) == TOL.min_size_m
    assert read_number(-TOL.max_coordinate_m, WHERE, COORDINATE) == -TOL.max_coordinate_m
    with pytest.raises(InvalidInputError):
        read_number(np.nextafter(TOL.max_size_m, np.inf), WHERE, SIZE)


def test_range_text():
    assert Quantity().range_text == ""
    assert Quantity(low=0.0, low_open=True).range_text == "> 0"
    assert Quantity(high=2.0, unit="s").range_text == "<= 2 s"
    assert SIZE.range_text == "in [1e-06, 1000] m"


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (True, r"expected an integer, got true \(a boolean\)"),
        (1.0, r"expected an integer, got 1.0"),
        ("3", r"expected an integer, got '3' \(a string\)"),
        (0, r"expected an integer in 1 \.\. 10, got 0"),
        (2**64, r"expected an integer in 1 \.\. 10, got 18446744073709551616"),
    ],
)
def test_integers(value, match):
    assert read_integer(np.int32(4), WHERE, 1, 10) == 4
    with pytest.raises(InvalidInputError, match=match):
        read_integer(value, WHERE, 1, 10)


# ---------------------------------------------------------------------- vectors
def test_vectors_accept_lists_tuples_and_arrays():
    for value in (
        [1, 2.5, -3],
        (1, 2.5, -3),
        np.array([1, 2.5, -3]),
        np.array([1, 2.5, -3], object),
    ):
        arr = read_vector(value, 3, WHERE)
        assert arr.dtype == float
        np.testing.assert_array_equal(arr, [1.0, 2.5, -3.0])
    np.testing.assert_array_equal(read_vector(np.array([1, 2, 3], np.int8), 3, WHERE), [1, 2, 3])


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (
            [0.1, True, 0.3],
            r"expected 3 numbers, got \[0.1, true, 0.3\] \(a list of 3\): item 1 is "
            r"true \(a boolean\), not a number",
        ),
        (["0.1", "0.2", "0.3"], r"item 0 is '0.1' \(a string\), not a number"),
        ([0.1, None, 0.3], r"item 1 is null, not a number"),
        ([0, 10**400, 0], r"item 1 is an integer of about 400 digits, too large for a float"),
        (np.array([True, False, True]), r"item 0 is true \(a boolean\)"),
        (np.array(["a", "b", "c"]), r"item 0 is 'a' \(a string\)"),
        ([0.1, 0.2], r"expected 3 numbers, got \[0.1, 0.2\] \(a list of 2\)"),
        ("abc", r"expected 3 numbers, got 'abc' \(a string\)"),
        (0.3, r"expected 3 numbers, got 0.3$"),
        ([[0, 0, 0]], r"expected 3 numbers, got \[\[0, 0, 0\]\] \(a list of 1\)"),
        ([0, math.nan, 0], r"values must be finite \(no NaN or inf\), got \[0, nan, 0\]"),
        ([0, 0, 1e300], r"expected coordinates in \[-10000, 10000\] m, .*: item 2 is 1e\+300"),
    ],
)
def test_bad_vectors_name_the_item(value, match):
    with pytest.raises(InvalidInputError, match=match):
        read_vector(value, 3, 'feature 3, field "point"', COORDINATE)


def test_scalar_stands_for_equal_entries():
    np.testing.assert_array_equal(read_vector(0.01, 2, WHERE, ANGLE_BOUND, scalar=True), [0.01] * 2)
    with pytest.raises(InvalidInputError, match=r"expected a number or 2 numbers, got true"):
        read_vector(True, 2, WHERE, ANGLE_BOUND, scalar=True)
    with pytest.raises(InvalidInputError, match=r"expected an error bound .* got 5$"):
        read_vector(5.0, 2, WHERE, ANGLE_BOUND, scalar=True)


def test_any_length_vectors():
    assert read_vector([], None, WHERE).shape == (0,)
    assert read_vector([1, 2, 3, 4, 5, 6, 7], None, WHERE).shape == (7,)


# ---------------------------------------------------------------------- directions
@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ([1e200, 0, 0], [1, 0, 0]),
        ([1e308, 1e308, 0], [2**-0.5, 2**-0.5, 0]),
        ([-1.7976931348623157e308, 0, 1.7976931348623157e308], [-(2**-0.5), 0, 2**-0.5]),
        ([1e-5, 0, 1e-5], [2**-0.5, 0, 2**-0.5]),
        ([0, 3, 4], [0, 0.6, 0.8]),
    ],
)
def test_directions_are_normalised_without_overflow(value, expected):
    d = read_direction(value, 3, WHERE)
    np.testing.assert_allclose(d, expected, atol=1e-15)
    assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("value", [[0, 0, 0], [1e-13, 0, 0], [0.0, -0.0, 0.0]])
def test_zero_directions_are_refused(value):
    with pytest.raises(InvalidInputError, match="must be a non-zero vector"):
        read_direction(value, 3, WHERE)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    st.lists(
        st.floats(min_value=-1.7e308, max_value=1.7e308, allow_nan=False), min_size=3, max_size=3
    )
)
def test_unit_vector_is_unit_or_refused(v):
    try:
        u = unit_vector(np.array(v), WHERE)
    except InvalidInputError:
        assert max(abs(x) for x in v) <= TOL.zero
        return
    assert np.all(np.isfinite(u))
    assert np.linalg.norm(u) == pytest.approx(1.0, abs=1e-12)
    # same direction: u is a positive multiple of v
    big = max(abs(x) for x in v)
    np.testing.assert_allclose(u * np.linalg.norm(np.array(v) / big), np.array(v) / big, atol=1e-12)


# ---------------------------------------------------------------------- fuzz
_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=4),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner, max_size=3)
    ),
    max_leaves=8,
)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(_json)
def test_fuzz_read_number_returns_a_number_in_range_or_refuses(value):
    try:
        x = read_number(value, WHERE, SIZE)
    except InvalidInputError as exc:
        assert str(exc).startswith(WHERE + ": expected ")
        return
    assert type(x) is float and SIZE.accepts(x)
    assert not isinstance(value, bool) and isinstance(value, (int, float))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(_json)
def test_fuzz_read_vector_returns_finite_floats_or_refuses(value):
    try:
        arr = read_vector(value, 3, WHERE, COORDINATE)
    except InvalidInputError:
        return
    assert arr.shape == (3,) and np.all(np.abs(arr) <= TOL.max_coordinate_m)
    assert not any(isinstance(v, bool) for v in value)


# ---------------------------------------------------------------------- messages
def test_describe_keeps_messages_short():
    assert describe(list(range(10**6))).startswith("[0, 1, 2, 3, 4, 5, ...]")
    assert len(describe("x" * 10**6)) < 80
    assert describe(10**5000) == "an integer of about 5000 digits"
    assert describe({"a": {"b": {"c": 1}}}) == "{'a': {'b': {...}}} (a mapping)"


def test_at_field_and_counts():
    assert at_field("feature 3", "bounds.tilt") == 'feature 3, field "bounds.tilt"'
    assert at_field("", "seed") == 'field "seed"'
    check_count(3, 3, WHERE, "features")
    with pytest.raises(InvalidInputError, match=r"4 features; at most 3 are accepted"):
        check_count(4, 3, WHERE, "features")


# ---------------------------------------------------------------------- shapes
@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Box((1e300, 0.1, 0.1)), r'box, field "size": expected sizes in \[1e-06, 1000\] m'),
        (lambda: Box((0.1, True, 0.1)), r'box, field "size": .*item 1 is true \(a boolean\)'),
        (lambda: Box((0.1, 0.1)), r'box, field "size": expected 3 numbers'),
        (lambda: Sphere(1e155), r'sphere, field "radius": expected a size in \[1e-06, 1000\] m'),
        (lambda: Sphere(2e3), r'sphere, field "radius": expected a size'),
        (lambda: Sphere(True), r'sphere, field "radius": expected a number, got true'),
        (lambda: Sphere("0.1"), r"sphere, field \"radius\": expected a number, got '0.1'"),
        (lambda: Sphere(math.nan), r'sphere, field "radius": expected a finite number'),
        (lambda: Cylinder(0.1, 1e300), r'cylinder, field "length": expected a size'),
        (lambda: Cone(-1, 0.1), r'cone, field "radius": expected a size'),
        (lambda: Capsule(0.1, 0.0), r'capsule, field "length": expected a size'),
    ],
)
def test_shape_constructors_refuse_absurd_sizes(make, match):
    with pytest.raises(InvalidInputError, match=match):
        make()


def test_shape_constructors_store_floats():
    box = Box(np.array([1, 2, 3]))
    assert box.size == (1.0, 2.0, 3.0) and all(type(v) is float for v in box.size)
    assert hash(box) == hash(Box((1.0, 2.0, 3.0)))
    sphere = Sphere(np.float32(0.5))
    assert type(sphere.radius) is float and sphere.radius == 0.5
    assert Sphere(TOL.max_size_m).radius_m == TOL.max_size_m


def test_number_constant_is_unlimited():
    assert NUMBER.accepts(1e308) and NUMBER.accepts(-1e308)


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_read_rotation_and_transform_accept_rigid_motions():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        w, x, y, z = q / np.linalg.norm(q)
        R = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
        np.testing.assert_array_equal(read_rotation(R.tolist(), "R"), R)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, rng.normal(size=3)
        out = read_transform(T, "T")
        np.testing.assert_array_equal(out, T)
        assert out is not T  # a fresh copy
    # within the tolerance: a rotation written with 7 significant digits
    assert read_rotation(np.round(_rot_z(0.3), 7), "R").shape == (3, 3)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (np.eye(3), r"T_world_object: expected a finite 4x4 transform, got shape \(3, 3\)"),
        ([[1, 2], [3]], r"T_world_object: expected a finite 4x4 transform, got \[\[1, 2\]"),
        ("eye", r"expected a finite 4x4 transform, got 'eye' \(a string\)"),
        (np.diag([1.0, 1.0, 1.0, np.nan]), r"got NaN or infinite entries"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), r"the rotation part is not a rotation matrix: R\^T R"),
        (np.diag([1.0, 1.0, 1.0 + 2e-6, 1.0]), r"differs from the identity by 4e-06"),
        (np.diag([-1.0, 1.0, 1.0, 1.0]), r"determinant is -1, not \+1 \(a reflection\)"),
        (np.vstack([np.eye(4)[:3], [1.0, 0, 0, 1]]), r"the last row must be 0 0 0 1"),
        (np.diag([1.0, 1.0, 1.0, 1.0 + 1e-12]), r"the last row must be 0 0 0 1"),
    ],
)
def test_read_transform_refuses(value, match):
    with pytest.raises(InvalidInputError, match=match):
        read_transform(value, "T_world_object")


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (np.eye(4), r"R_nominal: expected a finite 3x3 matrix, got shape \(4, 4\)"),
        (None, r"R_nominal: expected a finite 3x3 matrix, got shape \(\)"),
        (2 * np.eye(3), r"R_nominal: the matrix is not a rotation matrix"),
        (-np.eye(3), r"a reflection"),
    ],
)
def test_read_rotation_refuses(value, match):
    with pytest.raises(InvalidInputError, match=match):
        read_rotation(value, "R_nominal")


def test_check_keys_names_the_first_unknown_key():
    check_keys({"a": 1}, ("a", "b"), "scene")
    with pytest.raises(InvalidInputError, match=r'^scene: unknown field "c" \(accepted: a, b\)$'):
        check_keys({"a": 1, "c": 2, "d": 3}, ("a", "b"), "scene")
    with pytest.raises(InvalidInputError, match=r'^unknown key "q" \(accepted: x, y\)$'):
        check_keys({"q": 1}, ["x", "y"], None, noun="key")


def test_read_mapping_is_the_one_message_for_a_missing_mapping():
    assert read_mapping({"a": 1}, "task", "a task file") == {"a": 1}
    msg = r"^task: a task file must be a mapping, got \[1, 2\] \(a list of 2\)$"
    with pytest.raises(InvalidInputError, match=msg):
        read_mapping([1, 2], "task", "a task file")
    with pytest.raises(InvalidInputError, match=r"must be a mapping with 'world', got"):
        read_mapping(3, None, "a MoveIt scene", "with 'world'")


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True),
            st.integers(-(10**400), 10**400),
            st.booleans(),
            st.text(max_size=2),
        ),
        min_size=1,
        max_size=5,
    ),
    st.sampled_from([NUMBER, COORDINATE, SIZE, ANGLE_BOUND, SCALE]),
)
def test_short_vectors_pass_and_fail_as_long_ones(items, quantity):
    """Vectors up to 16 numbers are checked number by number: the same answers and messages.

    Each short list is also read padded with copies of a valid number to 40 entries
    (numpy's path); the message names the same item and the result has the same start.
    """
    pad = [quantity.low if math.isfinite(quantity.low) and not quantity.low_open else 1.0]
    if not quantity.accepts(pad[0]):
        pad = [min(max(1.0, quantity.low * 2), quantity.high)]
    long = items + pad * (40 - len(items))

    def outcome(value):
        try:
            return read_vector(value, None, 'field "v"', quantity)
        except InvalidInputError as exc:
            # the lists' reprs differ: compare the reason and the item named
            text = str(exc)
            item = text.split(": item ", 1)[1] if ": item " in text else ""
            return text.split(", got ", 1)[0], item

    short, padded = outcome(items), outcome(long)
    if isinstance(short, np.ndarray):
        assert isinstance(padded, np.ndarray) and np.array_equal(padded[: len(items)], short)
    else:
        assert short == padded
