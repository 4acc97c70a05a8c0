from __future__ import annotations

import numpy as np
import pytest
from margins_support import (
    ALL_SHAPES,
    DATA,
    box_polytope,
    exact_pose,
    pose_samples,
    random_polytope,
    surface_points,
)

from safeplan.errors import InvalidInputError, UnboundedError
from safeplan.geometry import Box, Mesh, Sphere, shape_from_spec
from safeplan.margins import MarginModel, fibonacci_directions, inflate, swept_hull
from safeplan.pose.polytope import PosePolytope
from safeplan.pose.rotations import exp_so3

R_NOM = exp_so3(np.radians([-15.0, 25.0, 70.0]))
T_NOM = np.array([0.2, 0.3, -0.1])
BRACKET = shape_from_spec({"mesh": {"path": "l_bracket.stl"}}, "object", DATA)


def _in_object_frame(shape, X, pts):
    """Exactly posed points, expressed in the nominal object frame: (len(X) * k, 3)."""
    out = []
    for x in X:
        R, t = exact_pose(x, R_NOM, T_NOM)
        world = pts @ R.T + t
        out.append((world - T_NOM) @ R_NOM)
    return np.vstack(out)


def _assert_pieces_contain(sw, shape, X, R0=R_NOM, t0=T_NOM):
    """Exact containment: every posed convex piece lies in its swept piece.

    A convex set lies in a polytope iff its support along each facet normal is at
    most the facet's offset; the posed piece's support is exact (primitives) or over
    its vertices (mesh pieces).
    """
    from scipy.spatial import ConvexHull

    pieces = [None] if shape.is_convex else [np.asarray(p) for p in shape.convex_pieces()]
    assert len(pieces) == len(sw.pieces)
    for piece, swept in zip(pieces, sw.pieces, strict=True):
        eq = ConvexHull(swept).equations
        Nf, off = eq[:, :3], -eq[:, 3]
        for x in X:
            R, t = exact_pose(x, R0, t0)
            shift = Nf @ (R0.T @ (t - t0))
            U = Nf @ R0.T @ R  # facet normals in the posed object's frame
            h = shape.support(U) if piece is None else np.max(U @ piece.T, axis=1)
            assert np.all(shift + h <= off + 1e-12), np.max(shift + h - off)


@pytest.mark.parametrize("shape", (*ALL_SHAPES, BRACKET), ids=lambda s: s.kind)
@pytest.mark.parametrize("method", ["vertices", "lp"])
def test_swept_hull_contains_every_sampled_posed_object(shape, method):
    rng = np.random.default_rng(20)
    P = random_polytope(rng, scale=3.0)
    model = MarginModel.build(P, shape, R_NOM, method)
    sw = swept_hull(model)
    assert sw.method == method
    X = pose_samples(P, 40, rng)
    _assert_pieces_contain(sw, shape, X)
    # and densely sampled surface points of the true shape
    pts = surface_points(shape, 150, rng)
    assert np.all(sw.contains(_in_object_frame(shape, X[::4], pts), tol=1e-12))


def test_swept_hull_contains_exact_consistent_poses():
    from safeplan.io.scenario import load_scenario
    from safeplan.pose import Pose, compute_pose_bounds

    scen = load_scenario(DATA / "mesh_scenario.json")
    bounds = compute_pose_bounds(scen, chart="local")
    P = bounds.polytope
    shape = scen.object_shape
    R0, t0 = bounds.nominal.rotation, bounds.nominal.position
    sw = swept_hull(MarginModel.build(P, shape, R0))
    assert len(sw.pieces) == len(shape.convex_pieces())
    rng = np.random.default_rng(21)
    ext = P.extents()
    centre, half = ext.mean(axis=1), (ext[:, 1] - ext[:, 0]) / 2
    kept = []
    for x in centre + rng.uniform(-1.2, 1.2, (4000, 6)) * half:
        R, t = exact_pose(x, R0, t0)
        if bounds.is_consistent(Pose(R, t)):
            kept.append(x)
    assert len(kept) > 20
    _assert_pieces_contain(sw, shape, kept, R0, t0)


def test_swept_hull_is_tight():
    rng = np.random.default_rng(22)
    P = random_polytope(rng)
    shape = Box((0.12, 0.08, 0.05))
    model = MarginModel.build(P, shape, R_NOM)
    sw = swept_hull(model)
    D = fibonacci_directions(500)
    grow = sw.support(D @ R_NOM) - shape.support(D @ R_NOM)
    m = model.margin(D).margin_m
    # the remainder ball is grown by a 42-point polyhedron (circumradius 1.096)
    assert np.all(grow <= m + 0.1 * model.remainder_m + 1e-12)
    assert np.all(grow >= model.margin(D).linear_m - 1e-12)


def test_inflation_modes():
    rng = np.random.default_rng(23)
    P = box_polytope()
    D = fibonacci_directions(300)
    for shape in (*ALL_SHAPES, BRACKET):
        model = MarginModel.build(P, shape, R_NOM)
        none = inflate(model, "none")
        pad = inflate(model, "padding")
        sw = inflate(model, "swept")
        assert none.mode == "none" and pad.mode == "padding" and sw.mode == "swept"
        if shape.is_convex:
            assert none.pieces == (shape,)
        assert pad.pad_m == pytest.approx(model.padding.padding_m)
        base = (
            np.max(D @ shape.hull_vertices().T, axis=1) if not shape.is_convex else shape.support(D)
        )
        assert np.all(pad.support(D) >= base + pad.pad_m - 1e-12)
        for g in (none, pad, sw):
            geoms = g.fcl_geometries()
            assert len(geoms) == len(g.pieces)
        # the padded object covers the posed object as well
        X = pose_samples(P, 20, rng)
        local = _in_object_frame(shape, X, surface_points(shape, 200, rng))
        inside = np.zeros(len(local), bool)
        for piece in pad.pieces:
            inside |= piece.distance_to_points(local) <= 1e-12
        assert inside.all()


def test_inflate_errors():
    model = MarginModel.build(box_polytope(), Box((0.1, 0.1, 0.1)))
    with pytest.raises(InvalidInputError, match='unknown inflation mode "fat"'):
        inflate(model, "fat")
    A = np.vstack([np.eye(6)[1:], -np.eye(6)[1:]])
    P = PosePolytope(A, np.full(10, 1e-3), np.zeros(6))
    loose = MarginModel.build(P, Box((0.1, 0.1, 0.1)))
    with pytest.raises(UnboundedError, match="translation along"):
        inflate(loose, "swept")
    with pytest.raises(UnboundedError, match="padding"):
        inflate(loose, "padding")


def test_sphere_swept_hull_ignores_rotation():
    P = PosePolytope.from_box([-1e-3, 0, 0, -0.3, -0.3, -0.3], [1e-3, 0, 0, 0.3, 0.3, 0.3])
    sw = swept_hull(MarginModel.build(P, Sphere(0.05), R_NOM))
    assert sw.remainder_m == (0.0,)
    (piece,) = sw.shapes()
    assert isinstance(piece, Mesh)
    assert piece.radius_m < 0.05 * 1.01 + 1e-3
