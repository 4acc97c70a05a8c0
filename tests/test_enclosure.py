"""Guaranteed pose bounds (safeplan.pose.enclosure, safeplan.pose.taylor).

Safety claims are checked against poses that satisfy every datum EXACTLY: pushed
to the extremes by a constrained optimiser (SLSQP on the exact residuals) and
rejection-sampled around the polytope. No tolerance beyond floating-point rounding.
"""

from __future__ import annotations

import json
from itertools import product
from pathlib import Path

import numpy as np
import pytest

from safeplan.collision import Obstacle, Scene, check_clearance
from safeplan.errors import EnclosureError
from safeplan.geometry import Box as BoxShape
from safeplan.io.scenario import scenario_from_dict
from safeplan.margins import MarginModel
from safeplan.pose import Feature, compute_pose_bounds
from safeplan.pose.rotations import exp_so3
from safeplan.pose.sampling import extreme_consistent_poses, sample_consistent_poses
from safeplan.pose.synthetic import box_features, random_pose
from safeplan.pose.taylor import Box, Vector
from tests.helpers import FEATURE_SETS

ROUND = 1e-12  # floating-point rounding, relative to the row's scale
DEMO = Path(__file__).resolve().parents[1] / "safeplan" / "data" / "demo" / "contacts.json"


def _case(seed, kinds, err_mm, size=None):
    rng = np.random.default_rng(seed)
    size = rng.uniform(0.03, 0.3, 3) if size is None else np.asarray(size, float)
    pose = random_pose(rng)
    specs = box_features(rng, size, pose, kinds, err_mm * 1e-3, np.radians(err_mm / 2))
    feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]
    pb = compute_pose_bounds(feats, length_scale=float(np.linalg.norm(size) / 2))
    return pose, pb, size


def _canonical(pb, X):
    """Chart coordinates of the poses at X, with the rotation vector of norm < pi."""
    chart = pb.chart("local")
    R, t = chart.poses(X)
    return chart.coords(R, t)


def _outside(P, X):
    return np.max(X @ P.A.T - P.b - ROUND * (1.0 + np.abs(P.b)), axis=1)


def _consistent_points(pb, pose, rng, n_dirs=10):
    x_true = pb.chart("local").coords(pose.rotation[None], pose.position[None])[0]
    C = np.vstack([np.eye(6), -np.eye(6), rng.normal(size=(n_dirs, 6))])
    X = extreme_consistent_poses(pb, C, start=x_true)
    S = sample_consistent_poses(pb, 20, rng, grow=1.3)
    Xs = (
        pb.chart("local").coords(
            np.array([p.rotation for p in S]).reshape(-1, 3, 3), np.array([p.position for p in S])
        )
        if S
        else np.zeros((0, 6))
    )
    return _canonical(pb, np.vstack([X, Xs, x_true[None]]))


@pytest.mark.parametrize("err_mm", [0.1, 1.0, 3.0, 10.0])
@pytest.mark.parametrize("kinds", list(FEATURE_SETS))
def test_every_exactly_consistent_pose_lies_in_the_guaranteed_polytope(kinds, err_mm):
    rng = np.random.default_rng(int(err_mm * 10) + len(kinds))
    checked = refused = 0
    for seed in range(3):
        pose, pb, size = _case(100 + seed, FEATURE_SETS[kinds], err_mm)
        try:
            P = pb.polytope
        except EnclosureError as exc:
            assert "do not close" in str(exc) and "feature" in str(exc)
            refused += 1
            continue
        assert P.guarantee == "rigorous"
        X = _consistent_points(pb, pose, rng)
        assert np.all(_outside(P, X) <= 0.0), "an exactly consistent pose lies outside"
        # ... and the posed object stays within nominal + margin along every direction
        shape = BoxShape(tuple(size))
        model = MarginModel.build(P, shape, pb.nominal.rotation)
        D = np.vstack([np.eye(3), -np.eye(3), rng.normal(size=(20, 3))])
        D /= np.linalg.norm(D, axis=1, keepdims=True)
        bound = model.nominal_support(D) + pb.nominal.position @ D.T + model.margin(D).margin_m
        corners = np.array(list(product(*[(-s / 2, s / 2) for s in size])))
        R, t = pb.chart("local").poses(X)
        for Ri, ti in zip(R, t, strict=True):
            reach = np.max((corners @ Ri.T + ti) @ D.T, axis=0)
            assert np.all(reach <= bound + ROUND)
        checked += 1
    assert checked + refused == 3
    if err_mm <= 1.0 and kinds != "vertices":
        assert refused == 0


def _object(kind: str, rng):
    """(shape, vertices, faces or None) of a seeded test object."""
    import trimesh

    from safeplan.geometry.shapes import Mesh
    from safeplan.pose.synthetic import l_bracket_mesh

    if kind == "rod":  # a long thin part: the rotation terms are large
        size = np.array([0.6, 0.02, 0.02])
        return BoxShape(tuple(size)), np.array(list(product(*[(-h, h) for h in size / 2]))), None
    if kind == "cylinder":
        m = trimesh.creation.cylinder(
            radius=float(rng.uniform(0.02, 0.1)), height=float(rng.uniform(0.05, 0.3)), sections=12
        )
        return Mesh(m.vertices, m.faces, source="faceted cylinder"), m.vertices, m.faces
    V, F = l_bracket_mesh()
    V = V * float(rng.uniform(0.5, 2.0))
    return Mesh(V, F, source="L-bracket"), V, F


EDGE_OF_BOUNDS = 1.0 - 1e-9  # errors drawn up to the bounds themselves


@pytest.mark.parametrize("fill", [0.95, EDGE_OF_BOUNDS], ids=["inside", "edges"])
@pytest.mark.parametrize("err_mm", [1.0, 3.0, 10.0])
@pytest.mark.parametrize("obj", ["rod", "cylinder", "bracket"])
def test_exactly_consistent_poses_of_other_parts_stay_inside(obj, err_mm, fill):
    from safeplan.pose.synthetic import polyhedron_features

    rng = np.random.default_rng(int(10 * err_mm) + 7 * len(obj) + int(fill > 0.99))
    closed = 0
    for kinds in FEATURE_SETS.values():
        shape, V, Fc = _object(obj, rng)
        pose = random_pose(rng)
        args = (pose, kinds, err_mm * 1e-3, np.radians(err_mm / 2), fill)
        if Fc is None:
            specs = box_features(rng, np.ptp(V, axis=0), *args)
        else:
            specs = polyhedron_features(rng, V, Fc, *args)
        feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]
        pb = compute_pose_bounds(feats, length_scale=float(shape.radius_m))
        try:
            P = pb.polytope
        except EnclosureError as exc:
            assert "do not close" in str(exc)
            continue
        X = _consistent_points(pb, pose, rng)
        assert len(X) > 20
        assert np.all(_outside(P, X) <= 0.0), "an exactly consistent pose lies outside"
        model = MarginModel.build(P, shape, pb.nominal.rotation)
        D = np.vstack([np.eye(3), -np.eye(3), rng.normal(size=(30, 3))])
        D /= np.linalg.norm(D, axis=1, keepdims=True)
        bound = model.nominal_support(D) + pb.nominal.position @ D.T + model.margin(D).margin_m
        R, t = pb.chart("local").poses(X)
        posed = np.einsum("kij,vj->kvi", R, V) + t[:, None, :]
        reach = np.max(posed @ D.T, axis=1)
        assert np.all(reach <= bound + ROUND)
        closed += 1
    if err_mm <= 1.0:
        assert closed >= 3  # the guarantee is not bought by refusing


def test_tiny_tilt_bounds_make_the_two_polytopes_coincide():
    # with the rotation pinned by the data only the translations are uncertain, the
    # map is affine in them and nothing is left for the remainders to widen
    rng = np.random.default_rng(3)
    pose = random_pose(rng)
    specs = box_features(rng, (0.1, 0.08, 0.05), pose, ["face"] * 6, 1e-3, 1e-9)
    pb = compute_pose_bounds([Feature.from_dict(s, i) for i, s in enumerate(specs)])
    e, e1 = pb.polytope.extents(), pb.first_order_polytope.extents()
    assert np.all(np.abs(e - e1)[:3] <= 1e-8 * np.max(np.abs(e1[:3])))
    assert np.all(np.abs(e - e1)[3:] <= 1e-6 * 1e-9)
    assert np.max(pb.polytope.widening) <= 1e-8 * 1e-3


def test_first_order_polytope_lies_inside_the_guaranteed_one():
    # the widened walls hold the first-order polytope by construction; the walls of
    # the surrogates linearised at the nominal are moved out until they hold it too
    closed = 0
    for seed in range(5):
        for kinds in ("faces+edges", "faces", "vertices", "mixed"):
            _, pb, _ = _case(seed, FEATURE_SETS[kinds], 3.0)
            try:
                P = pb.polytope
            except EnclosureError:
                continue  # refused: there is no guaranteed polytope to hold it
            V = pb.first_order_polytope.vertices()
            assert np.all(_outside(P, V) <= 0.0)
            closed += 1
    assert closed >= 15


def test_first_order_polytope_misses_exact_poses_that_the_guaranteed_one_holds():
    rng = np.random.default_rng(5)
    missed = 0
    for seed in range(4):
        pose, pb, _ = _case(seed, FEATURE_SETS["faces"], 3.0)
        X = _consistent_points(pb, pose, rng)
        missed += int(np.sum(_outside(pb.first_order_polytope, X) > 0.0))
        assert np.all(_outside(pb.polytope, X) <= 0.0)
    assert missed > 0  # the first-order method really is not enough


# ---------------------------------------------------------------------- remainders
def _box_points(box: Box, rng, n=40):
    corners = np.array(list(product((-1.0, 1.0), repeat=box.n)))
    inner = rng.uniform(-1, 1, size=(n, box.n))
    return np.vstack([corners, inner]) @ box.T.T


def _random_box(rng, space="se3"):
    n = 6 if space == "se3" else 3
    T = np.diag(
        np.concatenate(
            [
                rng.uniform(1e-3, 0.05, n - (3 if n == 6 else 1)),
                rng.uniform(0.01, 0.4, 3 if n == 6 else 1),
            ]
        )
    )
    T = T + 0.3 * rng.normal(size=(n, n)) * np.diag(T)[None, :]
    return Box(T, space)


def test_rotation_primitive_remainder_holds_at_corners_and_inside():
    rng = np.random.default_rng(0)
    for _ in range(20):
        box = _random_box(rng)
        v = rng.normal(size=(4, 3)) * 0.2
        V = Vector.rotated(v, box)
        for xi in _box_points(box, rng):
            exact = v @ exp_so3(xi[3:]).T
            lin = V.c + V.G @ xi
            assert np.all(np.linalg.norm(exact - lin, axis=1) <= V.M * (1 + 1e-12) + 1e-15)


def test_products_of_models_keep_rigorous_remainders():
    rng = np.random.default_rng(1)
    for _ in range(20):
        box = _random_box(rng)
        a, b = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        p = rng.normal(size=(3, 3))
        A = Vector.rotated(a, box) + Vector.translation(3, box)
        B = Vector.rotated(b, box).shift(p)
        s = A.dot(B)
        s2 = s * B.dot_const(p)
        W = A.times(s)
        for xi in _box_points(box, rng):
            Ae = a @ exp_so3(xi[3:]).T + xi[:3]
            Be = b @ exp_so3(xi[3:]).T + p
            se = np.sum(Ae * Be, 1)
            for model, exact in ((s, se), (s2, se * np.sum(Be * p, 1))):
                assert np.all(np.abs(exact - model.c - model.g @ xi) <= model.M + 1e-14)
            We = Ae * se[:, None]
            assert np.all(np.linalg.norm(We - W.c - W.G @ xi, axis=1) <= W.M + 1e-14)


@pytest.mark.parametrize("kinds", [["face"] * 3, ["face_point"] * 3, ["edge"] * 3, ["vertex"] * 3])
def test_kind_surrogates_are_bounded_by_their_models_over_the_box(kinds):
    """Each kind's surrogate, recomputed exactly at a pose of the box, stays in c + g.xi +- M."""
    rng = np.random.default_rng(2)
    _, pb, _ = _case(3, kinds, 3.0)
    batch = pb.batches[0]
    nom = pb.nominal
    for _ in range(5):
        box = _random_box(rng)
        models, _, _ = batch.model.enclosure(batch.data, batch.eps, nom.rotation, nom.position, box)
        for xi in _box_points(box, rng, n=10):
            R = exp_so3(xi[3:]) @ nom.rotation
            t = nom.position + xi[:3]
            zero = Box(np.zeros((6, 6)), "se3")
            exact, _, _ = batch.model.enclosure(batch.data, batch.eps, R, t, zero)
            for m, e in zip(models, exact, strict=True):
                assert np.all(np.abs(e.c - m.c - m.g @ xi) <= m.M * (1 + 1e-12) + 1e-15)


def test_surrogate_bounds_hold_for_exactly_consistent_poses():
    """lo <= each design row's surrogate combination <= hi whenever every bound holds."""
    rng = np.random.default_rng(4)
    _, pb, _ = _case(7, FEATURE_SETS["mixed"], 3.0)
    zero = Box(np.zeros((6, 6)), "se3")
    S = sample_consistent_poses(pb, 30, rng, grow=1.3)
    assert S
    for p in S:
        for batch in pb.batches:
            models, lo, hi = batch.model.enclosure(
                batch.data, batch.eps, p.rotation, p.position, zero
            )
            design = batch.rows
            # the rows of a cone / disk / ball combine their group's surrogates
            vals = np.stack([m.c for m in models], 1) @ design.W.T
            hi_r = hi[:, design.var]
            lo_r = np.where(design.ball, -hi_r, lo[:, design.var])
            assert np.all(vals >= lo_r - 1e-15) and np.all(vals <= hi_r + 1e-15)


# ---------------------------------------------------------------------- verdicts
def _demo_scenario(err_mm: float) -> dict:
    doc = json.loads(DEMO.read_text())
    for f in doc["features"]:
        for k, v in f["bounds"].items():
            scale = np.radians(err_mm / 2) / np.radians(0.5) if k == "tilt" else err_mm
            f["bounds"][k] = (np.asarray(v, float) * scale).tolist()
    return doc


@pytest.mark.parametrize("err_mm", [3.0, 5.0])
def test_check_refuses_a_plate_just_beyond_the_first_order_margin(err_mm):
    doc = _demo_scenario(err_mm)
    scen = scenario_from_dict(doc)
    shape = scen.object_shape
    first = compute_pose_bounds(scen, method="first_order")
    rig = compute_pose_bounds(scen)
    d = np.array([0.0, -1.0, 0.0])
    m1 = MarginModel.build(first.polytope, shape, first.nominal.rotation)
    reach = float(m1.nominal_support(d)[0] + first.nominal.position @ d + m1.margin(d).margin_m[0])
    # a thin plate whose face sits 0.05 mm beyond the first-order reach along -y
    plate = BoxShape((0.5, 0.01, 0.5))
    T = np.eye(4)
    T[1, 3] = -(reach + 0.05e-3 + 0.005)
    scene = Scene((Obstacle("plate", ((plate, T),)),), frame="tool0")
    assert check_clearance(m1, first.nominal.homogeneous(), scene).safe
    m = MarginModel.build(rig.polytope, shape, rig.nominal.rotation)
    report = check_clearance(m, rig.nominal.homogeneous(), scene)
    assert not report.safe


def test_check_refuses_a_rod_whose_exact_pose_reaches_past_the_first_order_margin():
    # a 0.6 m rod at the default 1 mm / 0.5 deg: long parts amplify the rotation terms
    from safeplan.adapters import fcl_
    from safeplan.margins import fibonacci_directions

    size = np.array([0.6, 0.02, 0.02])
    shape = BoxShape(tuple(size))
    corners = np.array(list(product(*[(-h, h) for h in size / 2])))
    D = fibonacci_directions(400)
    found = None
    for seed in range(8):
        rng = np.random.default_rng(seed)
        pose = random_pose(rng)
        kinds = ["face"] * 3 + ["edge"] * 3
        specs = box_features(rng, size, pose, kinds, 1e-3, np.radians(0.5), EDGE_OF_BOUNDS)
        feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]
        first = compute_pose_bounds(feats, method="first_order")
        m1 = MarginModel.build(first.polytope, shape, first.nominal.rotation)
        bound = m1.nominal_support(D) + D @ first.nominal.position + m1.margin(D).margin_m
        X = _consistent_points(first, pose, rng, n_dirs=20)
        R, t = first.chart("local").poses(X)
        reach = np.max(np.einsum("kij,vj->kvi", R, corners) @ D.T, axis=1) + t @ D.T
        k, j = np.unravel_index(np.argmax(reach - bound), reach.shape)
        if reach[k, j] - bound[j] > 1e-6:
            found = feats, first, m1, R[k], t[k], D[j], bound[j], reach[k, j]
            break
    assert found is not None, "no exactly consistent pose beyond the first-order margin"
    feats, first, m1, Rk, tk, d, b1, r = found
    # a plate whose face lies half-way between the first-order reach and the exact one
    tip = (corners @ Rk.T + tk)[np.argmax(corners @ Rk.T @ d)]
    frame = np.linalg.qr(np.column_stack([d, np.eye(3)]))[0][:, :3]
    frame = frame[:, [1, 2, 0]] * np.sign(frame[:, 0] @ d)
    if np.linalg.det(frame) < 0:
        frame[:, 0] *= -1
    T = np.eye(4)
    T[:3, :3] = frame
    T[:3, 3] = tip + d * (0.005 - (tip @ d - b1) + 0.5 * (r - b1))
    plate = BoxShape((0.1, 0.1, 0.01))
    scene = Scene((Obstacle("plate", ((plate, T),)),), frame="tool0")
    assert check_clearance(m1, first.nominal.homogeneous(), scene).safe  # the wrong SAFE
    Tk = np.eye(4)
    Tk[:3, :3], Tk[:3, 3] = Rk, tk
    rod = fcl_.collision_object(shape.fcl_geometry(), Tk)
    assert fcl_.signed_distance(rod, fcl_.collision_object(plate.fcl_geometry(), T)) < 0.0
    rig = compute_pose_bounds(feats)
    m = MarginModel.build(rig.polytope, shape, rig.nominal.rotation)
    assert not check_clearance(m, rig.nominal.homogeneous(), scene).safe


def test_bounds_that_cannot_close_say_so_and_exit_3(tmp_path, capsys):
    from safeplan.cli import EXIT_INCONSISTENT, main

    doc = _demo_scenario(40.0)
    path = tmp_path / "wide.json"
    path.write_text(json.dumps(doc))
    code = main(["bounds", str(path)])
    err = capsys.readouterr().err
    assert code == EXIT_INCONSISTENT
    assert "do not close" in err and "feature" in err and "Traceback" not in err
    assert main(["bounds", str(path), "--method", "first-order"]) == 0


def test_outputs_name_their_guarantee(capsys):
    from safeplan.cli import main

    assert main(["bounds", str(DEMO), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["guarantee"] == "rigorous"
    assert len(doc["widening"]) <= len(doc["polytope"]["b"])
    assert np.all(np.array(doc["trust_region"]["half_widths"]) > 0)
    assert main(["bounds", str(DEMO)]) == 0
    assert "pose bounds: guaranteed" in capsys.readouterr().out
    assert main(["bounds", str(DEMO), "--method", "first-order", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["guarantee"] == "first_order"
    assert main(["margin", str(DEMO), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["guarantee"] == "rigorous"


def test_many_consistent_face_contacts_are_not_called_inconsistent():
    rng = np.random.default_rng(11)
    pose = random_pose(rng)
    specs = box_features(rng, (0.12, 0.08, 0.05), pose, ["face"] * 2000, 1e-3, np.radians(0.5))
    pb = compute_pose_bounds([Feature.from_dict(s, i) for i, s in enumerate(specs)])
    x = pb.chart("local").coords(pose.rotation[None], pose.position[None])[0]
    assert pb.polytope.contains(x, tol=0.0)


def test_guaranteed_margins_refuse_free_directions():
    from safeplan.errors import UnboundedError

    spec = {
        "kind": "face",
        "model": {"normal": [0, 0, 1], "offset": 0.025},
        "point": [0, 0, 0.025],
        "normal": [0, 0, 1],
        "bounds": {"offset": 1e-3, "tilt": 0.01},
    }
    pb = compute_pose_bounds([Feature.from_dict(spec, 0)])
    assert not pb.polytope.bounded
    with pytest.raises(UnboundedError, match="guaranteed margin"):
        MarginModel.build(pb.polytope, BoxShape((0.1, 0.1, 0.05)))
