from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from margins_support import ALL_SHAPES, DATA, surface_points

import safeplan.geometry as geometry
from safeplan.adapters import fcl_
from safeplan.errors import InvalidInputError
from safeplan.geometry import Box, Capsule, Cone, Cylinder, Mesh, Sphere, shape_from_spec


def test_all_names_resolve():
    for name in geometry.__all__:
        assert getattr(geometry, name) is not None


def _dirs(rng, k=300):
    u = rng.normal(size=(k, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


@pytest.mark.parametrize("shape", ALL_SHAPES, ids=lambda s: s.kind)
def test_support_is_max_over_surface_points(shape):
    rng = np.random.default_rng(1)
    U = _dirs(rng)
    pts = surface_points(shape, 20000, rng)
    sampled = np.max(U @ pts.T, axis=1)
    exact = shape.support(U)
    assert np.all(sampled <= exact + 1e-12)
    # dense samples come close to the exact support
    assert np.max(exact - sampled) < 0.02 * shape.radius_m


@pytest.mark.parametrize("shape", ALL_SHAPES, ids=lambda s: s.kind)
def test_hull_vertices_contain_the_shape(shape):
    rng = np.random.default_rng(2)
    U = _dirs(rng, 2000)
    hull = np.max(U @ shape.hull_vertices().T, axis=1)
    exact = shape.support(U)
    assert np.all(hull >= exact - 1e-12)
    # circumscribed, not grossly so
    assert np.max(hull / exact) < 1.03


@pytest.mark.parametrize("shape", ALL_SHAPES, ids=lambda s: s.kind)
def test_radius_is_largest_point_distance(shape):
    rng = np.random.default_rng(3)
    pts = surface_points(shape, 20000, rng)
    r = np.linalg.norm(pts, axis=1)
    assert np.max(r) <= shape.radius_m + 1e-12
    assert np.max(r) >= 0.99 * shape.radius_m


@pytest.mark.parametrize("shape", ALL_SHAPES, ids=lambda s: s.kind)
def test_distance_to_points_matches_fcl(shape):
    rng = np.random.default_rng(4)
    P = rng.normal(size=(60, 3)) * shape.radius_m * 1.5
    mine = shape.distance_to_points(P)
    ref = fcl_.point_distances(shape.fcl_geometry(), P)
    # FCL's GJK answers only to a few micrometres
    assert np.allclose(mine, ref, rtol=1e-4, atol=1e-5)
    assert np.all(shape.distance_to_points(surface_points(shape, 200, rng) * 0.5) < 1e-12)


@pytest.mark.parametrize("shape", ALL_SHAPES, ids=lambda s: s.kind)
def test_grown_contains_minkowski_sum(shape):
    pad = 0.004
    g = shape.grown(pad)
    U = _dirs(np.random.default_rng(5), 500)
    assert np.all(np.atleast_1d(g.support(U)) >= shape.support(U) + pad - 1e-12)


def test_mesh_distance_is_exact():
    # a cube mesh: distance to points is the box's closed form
    rng = np.random.default_rng(6)
    box = Box((0.1, 0.2, 0.3))
    cube = Mesh.from_points(box.hull_vertices())
    P = rng.normal(size=(500, 3)) * 0.3
    assert np.allclose(cube.distance_to_points(P), box.distance_to_points(P), atol=1e-14)
    rock = shape_from_spec({"mesh": {"path": "rock.obj"}}, "o", DATA)
    ref = fcl_.point_distances(rock.fcl_geometry(), P[:50])
    assert np.allclose(rock.distance_to_points(P[:50]), ref, rtol=1e-4, atol=1e-5)


def test_distance_to_points_against_dense_samples():
    # FCL is no reference here: it misplaces a point above a box face by millimetres
    rng = np.random.default_rng(7)
    for shape in ALL_SHAPES:
        P = rng.normal(size=(40, 3)) * shape.radius_m * 2
        pts = surface_points(shape, 20000, rng)
        dense = np.min(np.linalg.norm(P[:, None, :] - pts[None], axis=2), axis=1)
        exact = shape.distance_to_points(P)
        outside = exact > 0
        assert np.all(exact[outside] <= dense[outside] + 1e-12)
        assert np.all(dense[outside] - exact[outside] < 0.05 * shape.radius_m)


def test_closed_forms():
    assert Box((2.0, 4.0, 6.0)).support(np.array([1.0, -1.0, 1.0])) == pytest.approx(6.0)
    assert Sphere(0.5).support(np.array([3.0, 4.0, 0.0])) == pytest.approx(2.5)
    c = Cylinder(1.0, 2.0)
    assert c.support(np.array([0.0, 0.0, -1.0])) == pytest.approx(1.0)
    assert c.radius_m == pytest.approx(math.sqrt(2.0))
    k = Cone(1.0, 2.0)
    assert k.support(np.array([0.0, 0.0, 1.0])) == pytest.approx(1.0)
    assert k.support(np.array([1.0, 0.0, 0.0])) == pytest.approx(1.0)
    assert Capsule(0.5, 2.0).radius_m == pytest.approx(1.5)


def test_spec_round_trip_and_cone():
    for shape in ALL_SHAPES:
        again = shape_from_spec(shape.to_spec(), "here")
        assert again == shape


def test_mesh_loading_scale_and_pieces():
    m = shape_from_spec({"mesh": {"path": "l_bracket.stl"}}, "object", DATA)
    assert isinstance(m, Mesh) and not m.is_convex
    m2 = shape_from_spec({"mesh": {"path": "l_bracket.stl", "scale": 2}}, "object", DATA)
    assert m2.radius_m == pytest.approx(2 * m.radius_m)
    m3 = shape_from_spec({"mesh": {"path": "l_bracket.stl", "scale": [1, 2, 1]}}, "o", DATA)
    assert m3.support(np.array([0.0, 1.0, 0.0])) == pytest.approx(0.08)
    pieces = m.convex_pieces()
    assert len(pieces) >= 1
    # pieces cover the mesh: sampled surface points lie in some piece's hull
    from scipy.spatial import ConvexHull

    pts = surface_points(m, 3000, np.random.default_rng(0))
    inside = np.zeros(len(pts), bool)
    for p in pieces:
        eq = ConvexHull(p).equations
        inside |= np.all(pts @ eq[:, :3].T + eq[:, 3] <= 1e-12, axis=1)
    assert inside.all()
    rock = shape_from_spec({"mesh": {"path": "rock.obj"}}, "object", DATA)
    assert rock.is_convex and len(rock.convex_pieces()) == 1
    assert m.to_spec() == {"mesh": {"path": "l_bracket.stl", "scale": [1.0, 1.0, 1.0]}}


def test_mesh_without_coacd_uses_hull(monkeypatch):
    import sys

    # a None entry makes both ``import coacd`` and ``importlib.util.find_spec`` fail
    monkeypatch.setitem(sys.modules, "coacd", None)
    m = shape_from_spec({"mesh": {"path": "l_bracket.stl"}}, "object", DATA)
    (piece,) = m.convex_pieces()
    assert len(piece) == len(m.hull_vertices())


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        (
            {"box": {"size": [0.1, 0.0, 0.1]}},
            r'object, box, field "size": expected sizes in \[1e-06, 1000\] m, .*item 1 is 0',
        ),
        ({"box": {"size": [0.1, float("nan"), 0.1]}}, r'field "size": values must be finite'),
        ({"box": {"size": [0.1, 0.1]}}, r'field "size": expected 3 numbers, got \[0.1, 0.1\]'),
        ({"box": {"size": "big"}}, r'field "size": expected 3 numbers, got \'big\' \(a string\)'),
        ({"box": {"sise": [1, 1, 1]}}, r'unknown field "sise" \(accepted: size\)'),
        ({"box": {}}, r'missing field "size"'),
        ({"sphere": {"radius": -1}}, r'field "radius": expected a size in \[1e-06, 1000\] m'),
        ({"sphere": {"radius": True}}, r'field "radius": expected a number, got true'),
        ({"cylinder": {"radius": 0.1}}, r'missing field "length"'),
        ({"torus": {"radius": 1}}, r'unknown shape kind "torus"'),
        ({"box": {"size": [1, 1, 1]}, "sphere": {"radius": 1}}, r"exactly one key"),
        ([1, 2, 3], r"exactly one key"),
        ({"box": [1, 2, 3]}, r"fields of a box must be a mapping"),
        ({"mesh": {"path": "missing.stl"}}, r'mesh file "missing.stl" not found'),
        ({"mesh": {"path": 3}}, r'field "path": expected a file path'),
        (
            {"mesh": {"path": "l_bracket.stl", "scale": 0}},
            r'field "scale": expected a scale factor > 0',
        ),
        (
            {"mesh": {"path": "l_bracket.stl", "scale": [1, 1]}},
            r'field "scale": expected a number or 3 numbers',
        ),
    ],
)
def test_bad_specs(spec, match):
    with pytest.raises(InvalidInputError, match=match):
        shape_from_spec(spec, "object", DATA)


def test_bad_mesh_files(tmp_path):
    (tmp_path / "junk.stl").write_text("solid nothing\nendsolid\n")
    with pytest.raises(InvalidInputError, match=r"junk\.stl"):
        shape_from_spec({"mesh": {"path": "junk.stl"}}, "obstacle", tmp_path)
    import trimesh

    flat = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2], [1, 3, 2]])
    flat.export(tmp_path / "flat.stl")
    with pytest.raises(InvalidInputError, match="flat"):
        shape_from_spec({"mesh": {"path": "flat.stl"}}, "obstacle", tmp_path)


@settings(max_examples=40, deadline=None)
@given(
    kind=st.sampled_from(["box", "sphere", "cylinder", "capsule", "cone"]),
    values=st.lists(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True),
            st.integers(-3, 3),
            st.text(max_size=2),
            st.none(),
        ),
        min_size=0,
        max_size=4,
    ),
)
def test_fuzz_specs_never_crash(kind, values):
    fields = {"box": ["size"], "sphere": ["radius"]}.get(kind, ["radius", "length"])
    spec = {kind: {f: (values if f == "size" else (values[0] if values else None)) for f in fields}}
    try:
        shape = shape_from_spec(spec, "fuzz")
    except InvalidInputError:
        return
    U = np.eye(3)
    vals = np.atleast_1d(shape.support(U))
    assert np.all(np.isfinite(vals)) and np.all(vals > 0)
