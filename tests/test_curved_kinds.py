"""Curved-surface features (``cylinder``, ``sphere``): pose functions, Jacobians, bounds.

Checked like the flat kinds: analytic Jacobians against finite differences, the
residual as the inverse of the pose function, exact symmetries, rigorous
remainders of the surrogates, the free directions the data leave, and Monte Carlo
coverage of exactly consistent poses by the guaranteed polytope.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safeplan.errors import EnclosureError, InvalidInputError
from safeplan.margins import MarginModel
from safeplan.pose import Feature, compute_pose_bounds
from safeplan.pose.constraints import pose_jacobians
from safeplan.pose.features import group_features
from safeplan.pose.rotations import exp_so3
from safeplan.pose.sampling import (
    extreme_consistent_poses,
    sample_consistent_poses,
    to_symmetry_slice,
)
from safeplan.pose.synthetic import cylinder_features, random_pose, sphere_features
from safeplan.pose.taylor import Box
from tests.test_enclosure import _box_points, _random_box
from tests.test_kinds import _fd_jacobian, _fd_residual_gradient

ROUND = 1e-12
RADIUS, LENGTH = 0.03, 0.16
CYLINDER_SETS = {
    "side+caps": ["cylinder"] * 6 + ["cap", "cap"],
    "side points+caps": ["cylinder_point"] * 8 + ["cap", "cap_point", "cap_point"],
    "mixed": ["cylinder"] * 3 + ["cylinder_point"] * 3 + ["cap", "cap"],
}
SPHERE_SETS = {"normals": ["sphere"] * 6, "points": ["sphere_point"] * 8}


def _features(specs):
    return [Feature.from_dict(s, i) for i, s in enumerate(specs)]


def _cylinder_case(seed, kinds, err_mm, fill=0.95):
    rng = np.random.default_rng(seed)
    pose = random_pose(rng)
    specs = cylinder_features(
        rng, RADIUS, LENGTH, pose, kinds, err_mm * 1e-3, np.radians(err_mm / 2), fill
    )
    return rng, pose, compute_pose_bounds(_features(specs), length_scale=LENGTH / 2)


def _sphere_case(seed, kinds, err_mm, fill=0.95):
    rng = np.random.default_rng(seed)
    pose = random_pose(rng)
    specs = sphere_features(rng, RADIUS, pose, kinds, err_mm * 1e-3, np.radians(err_mm / 2), fill)
    return rng, pose, compute_pose_bounds(_features(specs), length_scale=RADIUS)


def _all_cases():
    cases = [("cyl", k) for k in CYLINDER_SETS] + [("sph", k) for k in SPHERE_SETS]
    return pytest.mark.parametrize(("obj", "kinds"), cases)


def _case(obj, kinds, seed, err_mm=1.0, fill=0.95):
    if obj == "cyl":
        return _cylinder_case(seed, CYLINDER_SETS[kinds], err_mm, fill)
    return _sphere_case(seed, SPHERE_SETS[kinds], err_mm, fill)


# ---------------------------------------------------------------------- pose functions
@_all_cases()
@pytest.mark.parametrize("chart_name", ["local", "euler_zyz"])
def test_analytic_jacobians_match_finite_differences(obj, kinds, chart_name):
    if obj == "sph" and chart_name == "euler_zyz":
        pytest.skip(
            "a sphere leaves its rotation free: its nominal is the identity, where ZYZ is singular"
        )
    _, _, pb = _case(obj, kinds, 1)
    chart = pb.chart(chart_name)
    for batch, (R_y, t_y) in zip(pb.batches, pb.projected, strict=True):
        J = pose_jacobians(batch, chart, R_y, t_y)
        np.testing.assert_allclose(
            J, _fd_jacobian(batch, chart, R_y, t_y), atol=1e-6 * max(1.0, np.abs(J).max())
        )


@_all_cases()
def test_residual_gradients_are_the_sense_rows_of_the_inverse_jacobian(obj, kinds):
    _, _, pb = _case(obj, kinds, 2)
    chart = pb.chart("local")
    for batch, (R_y, t_y) in zip(pb.batches, pb.projected, strict=True):
        m = len(batch.model.sense)
        for i in range(batch.k):  # the projected poses meet their datum exactly
            one = {k: v[i : i + 1] for k, v in batch.data.items()}
            assert np.abs(batch.model.residual(one, R_y[i], t_y[i])).max() < 1e-9
        Jinv = np.linalg.inv(pose_jacobians(batch, chart, R_y, t_y))
        G = _fd_residual_gradient(batch, chart, R_y, t_y)
        np.testing.assert_allclose(G, Jinv[:, :m, :], atol=1e-5 * max(1.0, np.abs(Jinv).max()))


@_all_cases()
def test_symmetries_are_exact_and_seeds_meet_the_datum(obj, kinds):
    rng, pose, pb = _case(obj, kinds, 3)
    for batch in pb.batches:
        model = batch.model
        m = len(model.sense)
        R0 = exp_so3(rng.normal(size=3) * 0.2) @ pose.rotation
        R_y, t_y = model.seed(batch.data, R0, pose.position + rng.normal(size=3) * 0.01)
        z = np.zeros((batch.k, model.n_vars))
        z[:, m:] = rng.normal(size=(batch.k, model.n_vars - m)) * 0.3  # large moves
        for R, t in (
            model.seed(batch.data, R0, pose.position),
            model.apply(batch.data, R_y, t_y, z),
        ):
            for i in range(batch.k):
                one = {k: v[i : i + 1] for k, v in batch.data.items()}
                assert np.abs(model.residual(one, R[i], t[i])).max() < 1e-12


def test_free_directions_of_curved_surfaces_are_exact():
    # a cylinder sensed on its side only: the spin about and the slide along its axis
    rng = np.random.default_rng(4)
    pose = random_pose(rng)
    specs = cylinder_features(rng, RADIUS, LENGTH, pose, ["cylinder"] * 6)
    pb = compute_pose_bounds(_features(specs), length_scale=LENGTH / 2)
    F = pb.nominal_result.free_directions
    axis = pb.nominal.rotation[:, 2]
    assert F.shape[0] == 2
    spin = np.concatenate([np.zeros(3), axis])  # about the axis, which holds the origin
    slide = np.concatenate([axis, np.zeros(3)])
    for d in (spin, slide):  # both lie in the span of the free directions
        assert np.linalg.norm(d - F.T @ (F @ d)) < 1e-6
    # with the caps the slide is fixed and the spin stays free
    specs = cylinder_features(rng, RADIUS, LENGTH, pose, ["cylinder"] * 6 + ["cap", "cap"])
    pb = compute_pose_bounds(_features(specs), length_scale=LENGTH / 2)
    F = pb.nominal_result.free_directions
    assert F.shape[0] == 1
    assert abs(abs(F[0, 3:] @ pb.nominal.rotation[:, 2]) - 1.0) < 1e-6
    # a sphere: the three rotations about its centre (the centre itself is fixed)
    _, pose, pb = _sphere_case(5, SPHERE_SETS["normals"], 1.0)
    F = pb.nominal_result.free_directions
    assert F.shape[0] == 3
    centre_speed = F[:, :3]  # the origin is the centre: rotations move it not at all
    assert np.abs(centre_speed).max() < 1e-6


# ---------------------------------------------------------------------- enclosure
@_all_cases()
def test_surrogates_are_bounded_by_their_models_over_the_box(obj, kinds):
    rng = np.random.default_rng(6)
    _, _, pb = _case(obj, kinds, 6, err_mm=3.0)
    nom = pb.nominal
    zero = Box(np.zeros((6, 6)), "se3")
    for batch in pb.batches:
        if batch.model.name in ("face", "face_point"):
            continue  # the flat kinds are tested in test_enclosure
        for _ in range(4):
            box = _random_box(rng)
            models, _, _ = batch.model.enclosure(
                batch.data, batch.eps, nom.rotation, nom.position, box
            )
            w0 = batch.model._radial(batch.data, nom.rotation, nom.position)
            n0 = w0 / np.linalg.norm(w0, axis=-1, keepdims=True)
            for xi in _box_points(box, rng, n=10):  # the box's corners and inside
                R = exp_so3(xi[3:]) @ nom.rotation
                t = nom.position + xi[:3]
                exact, _, _ = batch.model.enclosure(batch.data, batch.eps, R, t, zero)
                # the offset surrogate is n0 . w with n0 fixed at the nominal pose
                vals = [np.sum(n0 * batch.model._radial(batch.data, R, t), -1)]
                vals += [e.c for e in exact[1:]]
                for mod, e in zip(models, vals, strict=True):
                    assert np.all(np.abs(e - mod.c - mod.g @ xi) <= mod.M * (1 + 1e-12) + 1e-15)


@_all_cases()
def test_surrogate_intervals_hold_for_exactly_consistent_poses(obj, kinds):
    rng, _, pb = _case(obj, kinds, 7, err_mm=3.0)
    zero = Box(np.zeros((6, 6)), "se3")
    S = sample_consistent_poses(pb, 30, rng, grow=1.3)
    assert S
    nom = pb.nominal
    # the intervals of the nominal's surrogates over the smallest axis box that holds
    # every sample: the lower offset bound depends on the box, so it is tested too
    X = pb.chart("local").coords(
        np.array([q.rotation for q in S]), np.array([q.position for q in S])
    )
    box = Box(np.diag(np.max(np.abs(X), axis=0) * (1.0 + 1e-9) + 1e-15), "se3")
    tested = 0
    for p in S:
        for batch in pb.batches:
            if batch.model.name in ("face", "face_point"):
                continue  # the flat kinds are tested in test_enclosure
            _, lo, hi = batch.model.enclosure(
                batch.data, batch.eps, nom.rotation, nom.position, box
            )
            models, _, _ = batch.model.enclosure(
                batch.data, batch.eps, p.rotation, p.position, zero
            )
            w0 = batch.model._radial(batch.data, nom.rotation, nom.position)
            n0 = w0 / np.linalg.norm(w0, axis=-1, keepdims=True)
            cs = [np.sum(n0 * batch.model._radial(batch.data, p.rotation, p.position), -1)]
            cs += [m.c for m in models[1:]]
            design = batch.rows
            vals = np.stack(cs, 1) @ design.W.T
            hi_r = hi[:, design.var]
            lo_r = np.where(design.ball, -hi_r, lo[:, design.var])
            assert np.all(vals >= lo_r - 1e-15) and np.all(vals <= hi_r + 1e-15)
            tested += int(np.all(lo_r[:, design.var == 0] > 0.0))  # a real lower bound
    assert tested  # not only the vacuous -(r + eps)


def _outside(P, X):
    return np.max(X @ P.A.T - P.b - ROUND * (1.0 + np.abs(P.b)), axis=1)


@pytest.mark.parametrize(("err_mm", "fill"), [(1.0, 0.95), (3.0, 1.0), (10.0, 0.95)])
def test_every_exactly_consistent_pose_lies_in_the_guaranteed_polytope(err_mm, fill):
    closed = 0
    for seed, (obj, kinds) in enumerate(
        [("cyl", "side+caps"), ("cyl", "mixed"), ("cyl", "side points+caps"), ("sph", "normals")]
    ):
        rng, pose, pb = _case(obj, kinds, 10 + seed, err_mm, fill)
        try:
            P = pb.polytope
        except EnclosureError as exc:
            assert "do not close" in str(exc)
            continue
        chart = pb.chart("local")
        x_true = chart.coords(pose.rotation[None], pose.position[None])[0]
        C = np.vstack([np.eye(6), -np.eye(6), rng.normal(size=(4, 6))])
        C = C - (C @ P.free_directions.T) @ P.free_directions  # bounded directions only
        X = extreme_consistent_poses(pb, C, start=x_true)
        S = sample_consistent_poses(pb, 20, rng, grow=1.3)
        Xs = chart.coords(
            np.array([s.rotation for s in S]).reshape(-1, 3, 3),
            np.array([s.position for s in S]).reshape(-1, 3),
        )
        X = to_symmetry_slice(pb, np.vstack([X, Xs, x_true[None]]))
        assert np.all(_outside(P, X) <= 0.0), "an exactly consistent pose lies outside"
        closed += 1
    if err_mm <= 3.0:
        assert closed >= 3  # the guarantee is not bought by refusing


def test_posed_cylinder_stays_inside_nominal_plus_margin():
    rng, _, pb = _cylinder_case(20, CYLINDER_SETS["side+caps"], 3.0)
    from safeplan.geometry import Cylinder

    shape = Cylinder(RADIUS, LENGTH)
    model = MarginModel.build(pb.polytope, shape, pb.nominal.rotation)
    D = rng.normal(size=(40, 3))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    bound = model.nominal_support(D) + pb.nominal.position @ D.T + model.margin(D).margin_m
    S = sample_consistent_poses(pb, 40, rng, grow=1.3)
    assert S
    for p in S:
        reach = np.atleast_1d(shape.support(D @ p.rotation)) + p.position @ D.T
        assert np.all(reach <= bound + 1e-12)


# ---------------------------------------------------------------------- input
def _cyl_spec(**over):
    spec = {
        "kind": "cylinder",
        "model": {"point": [0, 0, 0], "axis": [0, 0, 1], "radius": 0.03},
        "point": [0.03, 0.0, 0.01],
        "normal": [1, 0, 0],
        "bounds": {"offset": 1e-3, "tilt": 0.01},
    }
    spec.update(over)
    return spec


@pytest.mark.parametrize(
    ("over", "match"),
    [
        ({"model": {"point": [0, 0, 0], "axis": [0, 0, 1]}}, r'model.radius"?: missing|"radius"'),
        ({"model": {"point": [0, 0, 0], "axis": [0, 0, 1], "radius": -1}}, r"model\.radius"),
        ({"model": {"point": [0, 0, 0], "axis": [0, 0, 0], "radius": 0.03}}, r"model\.axis"),
        ({"model": {"centre": [0, 0, 0], "radius": 0.03}}, r"unknown model field"),
        ({"direction": [1, 0, 0]}, r"takes 'normal', not 'direction'"),
        ({"bounds": {"offset": 1e-3}}, r"missing error bound 'tilt'"),
        ({"bounds": {"offset": 1e-3, "tilt": [0.01, 0.01]}}, r"tilt_axis"),
    ],
)
def test_bad_curved_features_are_refused_with_the_field(over, match):
    with pytest.raises(InvalidInputError, match=match):
        Feature.from_dict(_cyl_spec(**over), 3)


def test_sphere_feature_reads_and_meets_its_datum():
    f = Feature.from_dict(
        {
            "kind": "sphere",
            "model": {"centre": [0, 0, 0.1], "radius": 0.02},
            "point": [0.0, 0.0, 0.12],
            "bounds": {"offset": 1e-3},
        }
    )
    assert f.sense == ("offset",)
    batch = group_features([f])[0]
    assert abs(batch.model.residual(batch.data, np.eye(3), np.zeros(3))[0, 0]) < 1e-15
    # one millimetre closer to the centre: the object must move 1 mm along +z
    r = batch.model.residual(batch.data, np.eye(3), np.array([0.0, 0.0, 0.001]))
    assert abs(r[0, 0] - 0.001) < 1e-12


# ---------------------------------------------------------------------- command line
DATA = Path(__file__).resolve().parent / "data" / "curved"
CAN = str(DATA / "can_scenario.json")
CAN_SCENE = str(DATA / "can_scene.json")


def test_cli_on_a_can_touched_on_its_side_and_lid(capsys):
    from safeplan.cli import main

    # the pose itself keeps its spin free: bounds say so (exit 3, unbounded)
    assert main(["bounds", CAN]) == 3
    assert "free" in capsys.readouterr().out
    # the spin turns the cylinder onto itself: margins and verdicts are bounded
    assert main(["margin", CAN]) == 0
    out = capsys.readouterr().out
    assert "only turning the cylinder onto itself" in out and "padding" in out
    assert main(["check", CAN, "--scene", CAN_SCENE]) == 0
    assert "verdict: SAFE" in capsys.readouterr().out


def test_a_free_spin_of_a_shape_that_it_moves_stays_unbounded(tmp_path, capsys):
    import json

    from safeplan.cli import main

    doc = json.loads(Path(CAN).read_text())
    doc["object"] = {"box": {"size": [0.05, 0.05, 0.12]}}  # a box does move when spun
    path = tmp_path / "box_on_cylinder_data.json"
    path.write_text(json.dumps(doc))
    assert main(["margin", str(path)]) == 3
    assert "unbounded" in capsys.readouterr().err


def test_bounds_says_when_the_free_directions_only_turn_the_object(capsys):
    from safeplan.cli import main

    assert main(["bounds", CAN]) == 3  # the pose is unbounded, and bounds says so
    assert "only turn the cylinder onto itself" in capsys.readouterr().out
