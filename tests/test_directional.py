from __future__ import annotations

import numpy as np
import pytest
from margins_support import (
    ALL_SHAPES,
    DATA,
    box_polytope,
    exact_pose,
    pose_samples,
    posed_support,
    random_polytope,
    surface_points,
)

import safeplan.margins as margins
from safeplan.errors import InconsistentDataError, InvalidInputError, UnboundedError
from safeplan.geometry import Box, Mesh, Sphere, shape_from_spec
from safeplan.margins import (
    MarginModel,
    describe_pose_direction,
    fibonacci_directions,
    margin,
    padding,
)
from safeplan.pose.polytope import PosePolytope
from safeplan.pose.rotations import exp_so3

DIRS = np.vstack([np.eye(3), -np.eye(3), fibonacci_directions(200)])
R_NOM = exp_so3(np.radians([10.0, -20.0, 35.0]))
T_NOM = np.array([0.4, -0.1, 0.3])
OFFSET_MESH = Mesh.from_points(
    Box((0.05, 0.04, 0.03)).hull_vertices() + np.array([0.15, 0.05, 0.0])
)


def test_all_names_resolve():
    for name in margins.__all__:
        assert getattr(margins, name) is not None


def _growth(shape, X, D, R_nom=R_NOM, t_nom=T_NOM):
    """(k,) largest exact support growth over poses X along D."""
    base = posed_support(shape, R_nom, t_nom, D)
    worst = np.full(len(D), -np.inf)
    for x in X:
        R, t = exact_pose(x, R_nom, t_nom)
        worst = np.maximum(worst, posed_support(shape, R, t, D) - base)
    return worst


@pytest.mark.parametrize("shape", (*ALL_SHAPES, OFFSET_MESH), ids=lambda s: s.kind)
def test_margin_bounds_exactly_posed_object(shape):
    rng = np.random.default_rng(10)
    for P in (box_polytope(), random_polytope(rng), random_polytope(rng, 24, scale=5.0)):
        model = MarginModel.build(P, shape, R_NOM)
        assert model.method == "vertices"
        rep = model.margin(DIRS)
        X = pose_samples(P, 150, rng)
        assert np.all(P.contains(X))
        grow = _growth(shape, X, DIRS)
        assert np.all(grow <= rep.margin_m + 1e-12), np.max(grow - rep.margin_m)
        # dense points of the true surface never pass the margin plane either
        pts = surface_points(shape, 2000, rng)
        base = posed_support(shape, R_NOM, T_NOM, DIRS)
        for x in X[:: max(1, len(X) // 20)]:
            R, t = exact_pose(x, R_NOM, T_NOM)
            reach = np.max(DIRS @ (pts @ R.T + t).T, axis=1) - base
            assert np.all(reach <= rep.margin_m + 1e-12)


def test_margin_tightness_figure():
    # at the polytope's vertices the linear part is attained; the exact reach there is
    # lower by up to one remainder, to which the margin adds one: excess <= 2 remainders
    rng = np.random.default_rng(11)
    ratios = []
    for shape in (Box((0.12, 0.08, 0.05)), OFFSET_MESH):
        for P in (box_polytope(), random_polytope(rng)):
            model = MarginModel.build(P, shape, R_NOM)
            rep = model.margin(DIRS)
            grow = _growth(shape, pose_samples(P, 50, rng), DIRS)
            assert np.max(rep.margin_m - grow) <= 2.0 * rep.remainder_m + 1e-12
            ratios.append(np.max(rep.margin_m / grow))
    # the figure quoted in docs/margins.md (1-2 mm, 0.3-1 degree box polytope)
    assert ratios[0] < 1.035 and ratios[2] < 1.035, ratios


def test_margin_covers_exact_consistent_poses():
    from safeplan.io.scenario import load_scenario
    from safeplan.pose import Pose, compute_pose_bounds

    scen = load_scenario(DATA / "box_scenario.json")
    bounds = compute_pose_bounds(scen, chart="local")
    P = bounds.polytope
    shape = scen.object_shape
    R0, t0 = bounds.nominal.rotation, bounds.nominal.position
    model = MarginModel.build(P, shape, R0)
    rep = model.margin(DIRS)
    rng = np.random.default_rng(12)
    ext = P.extents()
    centre, half = ext.mean(axis=1), (ext[:, 1] - ext[:, 0]) / 2
    cand = centre + rng.uniform(-1.2, 1.2, (6000, 6)) * half
    keep = []
    for x in cand:
        R, t = exact_pose(x, R0, t0)
        if bounds.is_consistent(Pose(R, t)):
            keep.append(x)
    keep = np.array(keep)
    assert len(keep) > 30, len(keep)
    grow = _growth(shape, keep, DIRS, R0, t0)
    assert np.all(grow <= rep.margin_m), np.max(grow - rep.margin_m)
    # polytope samples too, and the tightness on the real polytope
    grow_p = _growth(shape, pose_samples(P, 100, rng), DIRS, R0, t0)
    assert np.all(grow_p <= rep.margin_m)
    assert np.max(rep.margin_m - grow_p) <= 2.0 * rep.remainder_m + 1e-12
    assert np.max(rep.margin_m / grow_p) < 1.03  # quoted in docs/margins.md


def test_closed_form_translation_box():
    lo = np.array([-1e-3, -2e-3, -3e-3, 0, 0, 0])
    hi = np.array([2e-3, 1e-3, 0.5e-3, 0, 0, 0])
    P = PosePolytope.from_box(lo, hi)
    expected = np.sum(np.maximum(DIRS * lo[:3], DIRS * hi[:3]), axis=1)
    for shape in ALL_SHAPES:
        # the LP method works on hull vertices: exact for boxes, circumscribed for curves
        for method in ("vertices", "lp") if isinstance(shape, Box) else ("vertices",):
            rep = margin(P, shape, DIRS, R_NOM, method=method)
            assert np.allclose(rep.margin_m, expected, atol=1e-12)
            assert rep.remainder_m == 0.0


def test_closed_form_sphere_under_rotation():
    P = PosePolytope.from_box([0, 0, 0, -0.05, -0.02, -0.1], [0, 0, 0, 0.03, 0.04, 0.1])
    for method in ("vertices", "lp"):
        model = MarginModel.build(P, Sphere(0.05), R_NOM, method)
        rep = model.margin(DIRS)
        assert np.allclose(rep.margin_m, 0.0, atol=1e-15)
        assert model.padding.padding_m == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("shape", (*ALL_SHAPES, OFFSET_MESH), ids=lambda s: s.kind)
def test_vertices_and_lp_agree(shape):
    rng = np.random.default_rng(13)
    P = random_polytope(rng)
    D = DIRS[:12]
    a = margin(P, shape, D, R_NOM, method="vertices")
    b = margin(P, shape, D, R_NOM, method="lp")
    if isinstance(shape, (Box, Mesh)):
        assert np.allclose(a.linear_m, b.linear_m, atol=1e-9, rtol=0)
    else:  # curved: the LP works on the circumscribed hull, on the safe side
        assert np.all(b.linear_m >= a.linear_m - 1e-9)
        assert np.all(b.linear_m - a.linear_m <= 0.01 * shape.radius_m)
    # the LP method bounds |w| by the box of its extents: never below the exact value
    assert b.remainder_m >= a.remainder_m - 1e-15


def test_padding_is_the_largest_margin():
    rng = np.random.default_rng(14)
    P = random_polytope(rng)
    D = fibonacci_directions(4000)
    for shape in (*ALL_SHAPES, OFFSET_MESH):
        model = MarginModel.build(P, shape, R_NOM)
        pad = model.padding
        m = model.margin(D).margin_m
        assert pad.exact
        assert pad.padding_m >= np.max(m) - 1e-12
        # curved shapes' padding is measured on the circumscribed hull: its excess adds
        excess = np.max(np.max(D @ shape.hull_vertices().T, axis=1) - shape.support(D))
        assert pad.padding_m <= 1.02 * np.max(m) + excess
        loose = padding(P, shape, R_NOM, method="lp")
        assert not loose.exact and loose.padding_m >= pad.padding_m


def test_remainder_bound_holds():
    rng = np.random.default_rng(15)
    w = rng.normal(size=(2000, 3)) * rng.uniform(0, 2.0, (2000, 1))
    r = rng.normal(size=(2000, 3))
    R = exp_so3(w)
    err = np.linalg.norm(np.einsum("kij,kj->ki", R, r) - r - np.cross(w, r), axis=1)
    bound = 0.5 * np.sum(w * w, axis=1) * np.linalg.norm(r, axis=1)
    assert np.all(err <= bound + 1e-15)


def test_margin_report_fields():
    model = MarginModel.build(box_polytope(), Box((0.1, 0.1, 0.1)), R_NOM)
    rep = model.margin([0.0, 0.0, 2.0])
    assert rep.directions.tolist() == [[0.0, 0.0, 1.0]]
    assert rep.margin_m[0] == pytest.approx(rep.linear_m[0] + rep.remainder_m)
    assert rep.remainder_m == pytest.approx(0.5 * model.w_max_rad**2 * np.sqrt(3) * 0.05)
    (d,) = rep.as_dict()["directions"]
    assert set(d) == {"direction", "margin_m", "linear_m", "remainder_m"}


def test_incomplete_vertex_set_falls_back_to_lp(monkeypatch):
    P0 = random_polytope(np.random.default_rng(16))
    V = P0.vertices()
    import importlib

    poly = importlib.import_module("safeplan.pose.polytope")
    # a qhull answer missing vertices must be caught by the completeness check
    monkeypatch.setattr(poly, "_qhull_vertices", lambda A, b, c: V[:5].copy())
    P = random_polytope(np.random.default_rng(16))
    assert P.vertex_set is None
    model = MarginModel.build(P, Box((0.1, 0.1, 0.1)), method="vertices")
    assert model.method == "lp"


def test_many_rows_use_lp(monkeypatch):
    import dataclasses
    import importlib

    from safeplan.tolerances import TOL

    poly = importlib.import_module("safeplan.pose.polytope")
    mm = importlib.import_module("safeplan.margins.directional")
    small = dataclasses.replace(TOL, max_vertex_rows=40)
    monkeypatch.setattr(poly, "TOL", small)
    monkeypatch.setattr(mm, "TOL", small)
    rng = np.random.default_rng(17)
    P = random_polytope(rng, m=44)
    model = MarginModel.build(P, Box((0.1, 0.1, 0.1)))
    assert model.method == "lp"
    monkeypatch.setattr(poly, "TOL", TOL)
    v = MarginModel.build(
        random_polytope(np.random.default_rng(17), m=44), Box((0.1, 0.1, 0.1)), method="vertices"
    )
    assert v.method == "vertices"
    assert np.allclose(model.margin(DIRS[:6]).linear_m, v.margin(DIRS[:6]).linear_m, atol=1e-9)


def test_unbounded_translation_margins_along_bounded_directions():
    # free to slide along x: margins along y and z stay finite, along x they are unbounded
    A = np.vstack([np.eye(6)[1:], -np.eye(6)[1:]])
    b = np.concatenate([[1e-3, 1e-3, 0.01, 0.01, 0.01]] * 2)
    P = PosePolytope(A, b, np.zeros(6))
    assert not P.bounded
    model = MarginModel.build(P, Box((0.1, 0.1, 0.1)))
    assert model.method == "lp"
    rep = model.margin([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
    assert np.all(np.isfinite(rep.margin_m))
    with pytest.raises(UnboundedError, match=r"direction \[1.0, 0.0, 0.0\].*translation along"):
        model.margin([1.0, 0.0, 0.0])
    with pytest.raises(UnboundedError, match="padding is unbounded"):
        _ = model.padding
    with pytest.raises(UnboundedError, match="pose polytope is unbounded"):
        MarginModel.build(P, Box((0.1, 0.1, 0.1)), method="vertices")


def test_unbounded_rotation_is_reported():
    A = np.vstack([np.eye(6)[:5], -np.eye(6)[:5]])
    P = PosePolytope(A, np.full(10, 1e-3), np.zeros(6))
    with pytest.raises(
        UnboundedError, match=r"rotation is unbounded.*rotation about \[0.0, 0.0, 1.0\]"
    ):
        MarginModel.build(P, Box((0.1, 0.1, 0.1)))
    # a sphere does not care about rotations about its centre
    rep = margin(P, Sphere(0.1), [0.0, 0.0, 1.0])
    assert rep.margin_m[0] == pytest.approx(1e-3)


@pytest.mark.parametrize(
    ("directions", "match"),
    [
        ([0.0, 0.0, 0.0], "direction 0 is zero"),
        ([[1.0, 0.0, 0.0], [0.0, float("nan"), 0.0]], "direction 1 is not finite"),
        ([[1.0, 0.0]], r"must be \(3,\) or \(k, 3\)"),
        (np.zeros((0, 3)), "k >= 1"),
        ("up", "must be numbers"),
    ],
)
def test_bad_directions(directions, match):
    model = MarginModel.build(box_polytope(), Box((0.1, 0.1, 0.1)))
    with pytest.raises(InvalidInputError, match=match):
        model.margin(directions)


def test_bad_models():
    P = box_polytope()
    with pytest.raises(InvalidInputError, match="unknown margin method"):
        MarginModel.build(P, Box((1, 1, 1)), method="magic")
    with pytest.raises(InvalidInputError, match="local chart"):
        MarginModel.build(PosePolytope.from_box([-1, -1, -1], [1, 1, 1]), Box((1, 1, 1)))
    with pytest.raises(InvalidInputError, match="local chart"):
        MarginModel.build(
            PosePolytope.from_box(-np.ones(6), np.ones(6), chart="euler_zyz"), Box((1, 1, 1))
        )
    with pytest.raises(InvalidInputError, match="rotation matrix"):
        MarginModel.build(P, Box((1, 1, 1)), 2 * np.eye(3))
    with pytest.raises(InvalidInputError, match="3x3"):
        MarginModel.build(P, Box((1, 1, 1)), np.eye(4))
    empty = PosePolytope(
        np.vstack([np.eye(6), -np.eye(6)]), np.r_[-np.ones(6), -np.ones(6)], np.zeros(6)
    )
    with pytest.raises(InconsistentDataError):
        MarginModel.build(empty, Box((1, 1, 1)))


def test_describe_pose_direction():
    assert describe_pose_direction([0, 0, 2, 0, 0, 0]) == "translation along [0.0, 0.0, 1.0]"
    assert describe_pose_direction([0, 0, 0, 0, 1, 0]) == "rotation about [0.0, 1.0, 0.0]"
    assert "with rotation" in describe_pose_direction([1, 0, 0, 0, 1, 0])


def test_scenario_mesh_object():
    shape = shape_from_spec({"mesh": {"path": "l_bracket.stl"}}, "o", DATA)
    model = MarginModel.build(box_polytope(), shape, R_NOM)
    rep = model.margin(DIRS)
    assert np.all(rep.margin_m > 0)


def test_huge_directions_are_normalised_without_overflow():
    from safeplan.margins.directional import unit_directions

    D = unit_directions([[1e200, 0, 0], [1e308, 1e308, 0], [0, 0, -3.0]])
    assert np.allclose(D, [[1, 0, 0], [2**-0.5, 2**-0.5, 0], [0, 0, -1]])


def test_circumscribed_vertices_contain_the_hull_and_stay_close():
    import trimesh
    from scipy.spatial import ConvexHull

    from safeplan.margins.directional import circumscribed_vertices

    rng = np.random.default_rng(3)
    box = trimesh.creation.box((0.3, 0.1, 0.02)).subdivide().subdivide().subdivide()
    for pts in (
        trimesh.creation.icosphere(subdivisions=5, radius=0.1).vertices,
        np.asarray(box.vertices) + rng.normal(size=box.vertices.shape) * 1e-4,
        rng.normal(size=(20_000, 3)) * [0.2, 0.05, 0.01] + [0.3, 0.0, -0.1],
    ):
        C = circumscribed_vertices(pts, 2000)
        assert len(C) < 5000
        eq = ConvexHull(C).equations
        assert np.all(pts @ eq[:, :3].T + eq[:, 3] <= 1e-12)  # every point inside
        # and it reaches past the points' support by a small fraction of their extent
        D = fibonacci_directions(500)
        extent = np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1))
        over = np.max(C @ D.T, axis=0) - np.max(pts @ D.T, axis=0)
        assert np.all(over >= -1e-12) and np.max(over) < 0.005 * extent


def test_large_mesh_margins_are_conservative_and_close(monkeypatch):
    """Above TOL.max_swept_object_vertices the swept hull uses a containing polytope."""
    import sys

    import trimesh

    from safeplan.tolerances import TOL

    mm = sys.modules["safeplan.margins.directional"]

    ball = Mesh.from_points(trimesh.creation.icosphere(subdivisions=4, radius=0.08).vertices)
    P = random_polytope(np.random.default_rng(5))
    exact = MarginModel.build(P, ball, R_NOM).margin(DIRS).margin_m
    from dataclasses import replace

    monkeypatch.setattr(mm, "TOL", replace(TOL, max_swept_object_vertices=2000))
    coarse_model = MarginModel.build(P, ball, R_NOM)
    assert len(coarse_model.swept_points) < 2 * len(ball.hull_vertices()) * len(P.vertex_set)
    coarse = coarse_model.margin(DIRS).margin_m
    assert np.all(coarse >= exact - 1e-12)
    assert np.max(coarse - exact) < 0.01 * 0.08  # 1000 half-spaces: within 1 % of the radius
