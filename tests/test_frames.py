"""Frame invariance of the pose bounds (issue 9 section 1) and the cone / disk / ball bounds.

The same contacts rigidly moved to another frame (points, normals, directions and
named bound axes moved, the frame declared) must give the same polytope, moved:
its support along every moved direction is the same. One-number bounds are norm
bounds (cone of tilts, disk of edge offsets, ball of vertex errors) drawn as
polygons / polyhedra anchored to the object; two-value tilt and edge-offset
bounds name their axes.
"""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import HalfspaceIntersection
from scipy.spatial.transform import Rotation

from safeplan.errors import InvalidInputError
from safeplan.pose import Feature, compute_pose_bounds
from safeplan.pose.bound_shapes import BALL_DIRECTIONS, BALL_FACTOR, disk_directions, disk_factor
from safeplan.pose.charts import Pose
from safeplan.pose.rotations import exp_so3
from safeplan.pose.sampling import extreme_consistent_poses, sample_consistent_poses
from safeplan.pose.synthetic import box_features, random_pose
from safeplan.tolerances import TOL
from tests.helpers import FEATURE_SETS

ROUND = 1e-12
DATA = Path(__file__).resolve().parent / "data" / "margins"
SETS = {
    "faces": FEATURE_SETS["faces"],
    "edges": ["edge"] * 4,
    "vertices": FEATURE_SETS["vertices"],
    "mixed": FEATURE_SETS["mixed"],
}


def _moved_spec(spec: dict, Q: np.ndarray, c: np.ndarray) -> dict:
    """A feature dict rigidly moved by ``x -> Q x + c`` (model elements stay in the object)."""
    out = copy.deepcopy(spec)
    out["point"] = (Q @ np.asarray(spec["point"], float) + c).tolist()
    for key in ("normal", "direction", "tilt_axis", "offset_axis"):
        if spec.get(key) is not None:
            out[key] = (Q @ np.asarray(spec[key], float)).tolist()
    return out


def _specs(seed: int, kinds, err_mm: float = 1.0) -> tuple[list[dict], float]:
    rng = np.random.default_rng(seed)
    size = rng.uniform(0.05, 0.2, 3)
    specs = box_features(rng, size, random_pose(rng), kinds, err_mm * 1e-3, np.radians(err_mm / 2))
    return specs, float(np.linalg.norm(size) / 2)


def _bounds(specs, L, method):
    feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]
    return compute_pose_bounds(feats, length_scale=L, method=method)


def _moved_directions(C: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Local-chart directions moved with the frame: dt -> Q dt, w -> Q w."""
    return np.hstack([C[:, :3] @ Q.T, C[:, 3:] @ Q.T])


# ------------------------------------------------------------------ (a) the polytope
@pytest.mark.parametrize("method", ["rigorous", "first_order"])
@pytest.mark.parametrize("kinds", list(SETS))
def test_rigidly_moved_data_give_the_same_polytope_moved(kinds, method):
    rng = np.random.default_rng(11)
    specs, L = _specs(3, SETS[kinds])
    base_pb = _bounds(specs, L, method)
    base = base_pb.polytope
    C = rng.normal(size=(40, 6))
    C[:, 3:] *= L  # rotations weighed by the object's size
    ref = base.support(C) - C @ base.x_nominal
    for _ in range(3):
        T = random_pose(rng)
        Q, c = T.rotation, T.position
        pb = _bounds([_moved_spec(s, Q, c) for s in specs], L, method)
        np.testing.assert_allclose(pb.nominal.rotation, Q @ base_pb.nominal.rotation, atol=1e-9)
        P = pb.polytope
        assert P.guarantee == method
        got = P.support(_moved_directions(C, Q)) - _moved_directions(C, Q) @ P.x_nominal
        assert np.max(np.abs(got - ref)) <= 1e-6 * np.max(np.abs(ref))


def test_named_box_axes_move_with_the_frame():
    specs, L = _specs(5, FEATURE_SETS["faces+edges"])
    for s in specs:  # boxes about named axes: a face's first tilt about a model-ish axis
        if s["kind"] == "face":
            s["bounds"]["tilt"] = [0.009, 0.03]
            s["tilt_axis"] = [1.0, 0.3, -0.2]
        else:
            s["bounds"]["position"] = [0.001, 0.003]
            s["offset_axis"] = [0.2, 1.0, 0.1]
    base = _bounds(specs, L, "rigorous").polytope
    C = np.random.default_rng(1).normal(size=(30, 6))
    ref = base.support(C)
    T = random_pose(np.random.default_rng(2))
    P = _bounds([_moved_spec(s, T.rotation, T.position) for s in specs], L, "rigorous").polytope
    got = P.support(_moved_directions(C, T.rotation))
    assert np.max(np.abs(got - ref)) <= 1e-6 * np.max(np.abs(ref))


def test_a_square_of_tilt_bounds_in_the_data_frame_would_turn_with_it():
    """Without anchoring the answer depends on the frame: the box about named axes that
    stay put in the data frame (not moved) gives different extents once the data turn."""
    specs, L = _specs(5, FEATURE_SETS["faces"])
    for s in specs:
        s["bounds"]["tilt"] = [0.009, 0.03]
        s["tilt_axis"] = [0.3, 0.4, 1.0]
    T = random_pose(np.random.default_rng(3))
    moved = [_moved_spec(s, T.rotation, T.position) for s in specs]
    for s, m in zip(specs, moved, strict=True):
        m["tilt_axis"] = s["tilt_axis"]  # the axis left in the old frame's coordinates
    C = np.random.default_rng(4).normal(size=(30, 6))
    ref = _bounds(specs, L, "first_order").polytope.support(C)
    got = _bounds(moved, L, "first_order").polytope.support(_moved_directions(C, T.rotation))
    assert np.max(np.abs(got - ref)) > 1e-3 * np.max(np.abs(ref))


# ------------------------------------------------------------------ (b) the CLI verdict
def _move_scene(doc: dict, Q: np.ndarray, c: np.ndarray, frame: str) -> dict:
    out = copy.deepcopy(doc)
    out["frame"] = frame
    rot = Rotation.from_matrix(Q)
    for ob in out["obstacles"]:
        ob["position"] = (Q @ np.asarray(ob.get("position", [0, 0, 0]), float) + c).tolist()
        q = Rotation.from_quat(ob.get("quaternion", [0, 0, 0, 1]))
        ob["quaternion"] = (rot * q).as_quat().tolist()
    return out


def test_check_gives_the_same_verdict_and_margins_in_a_moved_frame(tmp_path, capsys):
    from safeplan.cli import main

    scen = json.loads((DATA / "box_scenario.json").read_text())
    scene = json.loads((DATA / "scene_safe.json").read_text())
    frame = scene.get("frame", "world")
    scen["frame"] = frame
    shutil.copy(DATA / "rock.obj", tmp_path / "rock.obj")  # the scene's mesh obstacle
    (tmp_path / "a.json").write_text(json.dumps(scen))
    (tmp_path / "a_scene.json").write_text(json.dumps(scene))
    rng = np.random.default_rng(8)
    runs = []
    D = np.vstack([np.eye(3), -np.eye(3), rng.normal(size=(4, 3))])
    for k in range(3):
        Q, c = np.eye(3), np.zeros(3)
        paths = (tmp_path / "a.json", tmp_path / "a_scene.json")
        if k:
            T = random_pose(rng)
            Q, c = T.rotation, T.position
            moved = copy.deepcopy(scen)
            moved["frame"] = "elsewhere"
            moved["features"] = [_moved_spec(f, Q, c) for f in scen["features"]]
            paths = (tmp_path / f"s{k}.json", tmp_path / f"s{k}_scene.json")
            paths[0].write_text(json.dumps(moved))
            paths[1].write_text(json.dumps(_move_scene(scene, Q, c, "elsewhere")))
        code = main(["check", str(paths[0]), "--scene", str(paths[1]), "--json"])
        out = capsys.readouterr()
        assert out.out, out.err
        dirs = [a for d in D @ Q.T for a in ("--direction", *map(str, d))]
        assert main(["margin", str(paths[0]), "--json", *dirs]) == 0
        margins = [d["margin_m"] for d in json.loads(capsys.readouterr().out)["directions"]]
        runs.append((code, json.loads(out.out), np.array(margins), Q))
    code0, doc0, m0, _ = runs[0]
    for code, doc, m, Q in runs[1:]:
        assert code == code0 and doc["safe"] == doc0["safe"]
        np.testing.assert_allclose(m, m0, rtol=1e-6)
        same_normal = 0
        for a, b in zip(doc["obstacles"], doc0["obstacles"], strict=True):
            assert a["name"] == b["name"] and a["status"] == b["status"]
            assert a["distance_m"] == pytest.approx(b["distance_m"], rel=1e-6)
            # the margin is taken along the closest points' normal; FCL's witness points
            # of a sphere are approximate (its distance is not), so compare where the
            # normal moved with the frame
            if np.linalg.norm(Q @ np.array(b["normal"]) - np.array(a["normal"])) < 1e-6:
                same_normal += 1
                assert a["margin_m"] == pytest.approx(b["margin_m"], rel=1e-6)
        assert same_normal >= 2


# ------------------------------------------------------------------ (c) exact consistency
@pytest.mark.parametrize("err_mm", [1.0, 3.0])
def test_poses_meeting_the_cones_exactly_lie_in_the_guaranteed_polytope(err_mm):
    rng = np.random.default_rng(int(err_mm))
    pose = random_pose(rng)
    size = np.array([0.12, 0.08, 0.05])
    kinds = ["face", "face", "face", "edge", "edge_point", "vertex"]
    specs = box_features(rng, size, pose, kinds, err_mm * 1e-3, np.radians(err_mm / 2))
    pb = compute_pose_bounds(
        [Feature.from_dict(s, i) for i, s in enumerate(specs)], length_scale=0.08
    )
    assert pb.is_consistent(pose)
    P = pb.polytope
    chart = pb.chart("local")
    C = np.vstack([np.eye(6), -np.eye(6), rng.normal(size=(16, 6))])
    X = extreme_consistent_poses(pb, C)
    S = sample_consistent_poses(pb, 60, rng, grow=1.3)
    assert len(X) >= 20 and len(S) >= 30
    Xs = chart.coords(np.array([p.rotation for p in S]), np.array([p.position for p in S]))
    # the extremes reach the cones' rims: some ratio is at its bound
    rims = [max(float(np.max(r)) for r in pb.bound_ratios(chart.pose(x))) for x in X]
    assert max(rims) > 0.999
    for x in np.vstack([X, Xs]):
        assert np.all(P.A @ x <= P.b + ROUND * (1.0 + np.abs(P.b)))


def test_tilts_drawn_in_the_cone_are_consistent_and_corners_of_the_square_are_not():
    spec = {
        "kind": "face",
        "model": {"normal": [0.0, 0.0, 1.0], "offset": 0.0},
        "point": [0.0, 0.0, 0.0],
        "normal": [0.0, 0.0, 1.0],
        "bounds": {"offset": 1e-3, "tilt": 0.01},
    }
    f = Feature.from_dict(spec, 0)
    from safeplan.pose.features import group_features

    data = group_features([f])[0].data
    rng = np.random.default_rng(0)
    for _ in range(200):
        r = 0.01 * np.sqrt(rng.uniform()) * 0.999
        a = rng.uniform(0, 2 * np.pi)
        R = exp_so3(r * np.array([np.cos(a), np.sin(a), 0.0]))
        res = f.model_kind.residual(data, R, np.zeros(3))[0]
        assert np.all(f.bound_ratios(res) <= 1.0)
        assert np.hypot(res[1], res[2]) == pytest.approx(r, rel=1e-9)
    R = exp_so3(0.009 * np.array([1.0, 1.0, 0.0]))  # inside the square, outside the cone
    assert np.max(f.bound_ratios(f.model_kind.residual(data, R, np.zeros(3))[0])) > 1.2


# ------------------------------------------------------------------ polygon and polyhedron
@pytest.mark.parametrize("sides", [4, 8, 12])
def test_the_polygon_circumscribes_the_disk_with_its_stated_factor(sides):
    W = disk_directions(sides)
    H = np.vstack([np.hstack([W, -np.ones((len(W), 1))]), np.hstack([-W, -np.ones((len(W), 1))])])
    V = HalfspaceIntersection(H, np.zeros(2)).intersections
    r = np.linalg.norm(V, axis=1)
    assert len(V) == sides
    np.testing.assert_allclose(r, disk_factor(sides), rtol=1e-12)


def test_the_polyhedron_circumscribes_the_ball_with_its_stated_factor():
    W = BALL_DIRECTIONS
    np.testing.assert_allclose(np.linalg.norm(W, axis=1), 1.0)
    H = np.vstack([np.hstack([W, -np.ones((13, 1))]), np.hstack([-W, -np.ones((13, 1))])])
    V = HalfspaceIntersection(H, np.zeros(3)).intersections
    np.testing.assert_allclose(np.max(np.linalg.norm(V, axis=1)), BALL_FACTOR, rtol=1e-12)
    assert BALL_FACTOR == pytest.approx(1.1281, abs=1e-4)
    # the unit ball is inside: every slab holds it
    assert np.min(np.linalg.norm(V, axis=1)) >= 1.0


def test_a_cone_puts_its_polygon_rows_into_the_polytope():
    specs, L = _specs(2, ["face"] * 3 + ["vertex"] * 2)
    P = _bounds(specs, L, "first_order").polytope
    names = {str(v) for v in P.rows.variable}
    angles = np.degrees(np.arctan2(*disk_directions()[:, ::-1].T))
    assert len(angles) == TOL.cone_sides // 2
    assert {f"tilt@{a:.4g}deg" for a in angles} <= names
    assert {f"position@{j}" for j in range(13)} <= names
    assert "tilt1" not in names


# ------------------------------------------------------------------ (d) error paths
def _face(**kw) -> dict:
    spec = {
        "kind": "face",
        "model": {"normal": [0.0, 0.0, 1.0], "offset": 0.025},
        "point": [0.1, 0.2, 0.3],
        "normal": [0.0, 0.0, 1.0],
        "bounds": {"offset": 1e-3, "tilt": 0.01},
    }
    spec.update(kw)
    return spec


def _edge(**kw) -> dict:
    spec = {
        "kind": "edge",
        "model": {"point": [0.06, 0.04, 0.0], "direction": [0.0, 0.0, 1.0]},
        "point": [0.1, 0.2, 0.3],
        "direction": [0.0, 0.0, 1.0],
        "bounds": {"position": 1e-3, "tilt": 0.01},
    }
    spec.update(kw)
    return spec


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        (
            _face(bounds={"offset": 1e-3, "tilt": [0.01, 0.01]}),
            r'feature 4, field "bounds.tilt": a two-value tilt bound .* needs field "tilt_axis".*'
            r"give one number for a cone, or tilt_axis for the first tilt's axis",
        ),
        (
            _edge(bounds={"position": [1e-3, 2e-3], "tilt": 0.01}),
            r'feature 4, field "bounds.position": .* needs field "offset_axis".*'
            r"give one number for a disk, or offset_axis",
        ),
        (
            _face(bounds={"offset": 1e-3, "tilt": [0.01, 0.02]}, tilt_axis=[0.0, 0.0, -2.0]),
            r'feature 4, field "tilt_axis": tilt_axis is parallel to the sensed normal',
        ),
        (
            _edge(bounds={"position": 1e-3, "tilt": [0.01, 0.02]}, tilt_axis=[0, 1e-5, 1]),
            r'feature 4, field "tilt_axis": tilt_axis is parallel to the sensed direction',
        ),
        (
            _face(bounds={"offset": 1e-3, "tilt": [0.01, 0.02]}, tilt_axis=[0, 0, 0]),
            r'feature 4, field "tilt_axis": .*zero',
        ),
        (
            _face(tilt_axis=[1.0, 0.0, 0.0]),
            r'feature 4, field "tilt_axis": tilt_axis applies to a two-value tilt bound only; '
            r"bounds.tilt is one number \(a cone",
        ),
        (
            _face(offset_axis=[1.0, 0.0, 0.0]),
            r'feature 4, field "offset_axis": offset_axis applies to a two-value position',
        ),
        (
            _face(tilt_axis=[1.0, 0.0], bounds={"offset": 1e-3, "tilt": [0.01, 0.02]}),
            r'feature 4, field "tilt_axis": expected 3 numbers',
        ),
    ],
)
def test_bound_axis_errors_name_the_field(spec, match):
    with pytest.raises(InvalidInputError, match=match):
        Feature.from_dict(spec, 4)


def test_a_point_only_edge_offset_axis_along_the_edge_is_refused_at_the_nominal():
    specs, L = _specs(6, FEATURE_SETS["faces"])
    edge = {
        "kind": "edge",
        "model": {"point": [0.0, 0.0, 0.0], "direction": [0.0, 0.0, 1.0]},
        "point": [0.0, 0.0, 0.0],
        "bounds": {"position": [1e-3, 2e-3]},
        "offset_axis": [0.0, 0.0, 1.0],
    }
    # put the model edge through the true pose: its direction there is R e_z
    feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]
    pb = compute_pose_bounds(feats, length_scale=L)
    R, t = pb.nominal.rotation, pb.nominal.position
    edge["point"] = t.tolist()
    edge["offset_axis"] = (R @ np.array([0.0, 0.0, 1.0])).tolist()
    with pytest.raises(InvalidInputError, match=r'feature 6, field "offset_axis": .*parallel'):
        compute_pose_bounds([*feats, Feature.from_dict(edge, 6)], length_scale=L)


def test_moved_data_keep_the_nominal_fit_and_consistency():
    specs, L = _specs(9, FEATURE_SETS["mixed"])
    pb = _bounds(specs, L, "first_order")
    T = random_pose(np.random.default_rng(5))
    moved = _bounds([_moved_spec(s, T.rotation, T.position) for s in specs], L, "first_order")
    a = np.concatenate(pb.bound_ratios())
    b = np.concatenate(moved.bound_ratios())
    np.testing.assert_allclose(a, b, atol=1e-8)
    q = Pose(T.rotation @ pb.nominal.rotation, T.rotation @ pb.nominal.position + T.position)
    np.testing.assert_allclose(moved.nominal.position, q.position, atol=1e-9)


@pytest.mark.parametrize("err_mm", [1.0, 3.0])
def test_poses_meeting_boxes_about_named_axes_lie_in_the_guaranteed_polytope(err_mm):
    from tests.helpers import random_box_case

    kinds = ["face", "face", "edge", "edge_point", "edge_point", "vertex"]
    pose, feats, size = random_box_case(
        int(10 * err_mm), kinds, err_mm * 1e-3, np.radians(err_mm / 2), boxes=True
    )
    pb = compute_pose_bounds(feats, length_scale=float(np.linalg.norm(size) / 2))
    assert pb.is_consistent(pose) and not any(f.ball and any(f.ball) for f in feats)
    rng = np.random.default_rng(3)
    chart = pb.chart("local")
    C = np.vstack([np.eye(6), -np.eye(6), rng.normal(size=(10, 6))])
    X = extreme_consistent_poses(pb, C)
    S = sample_consistent_poses(pb, 40, rng, grow=1.3)
    Xs = chart.coords(np.array([p.rotation for p in S]), np.array([p.position for p in S]))
    X = np.vstack([X, Xs])
    assert len(X) >= 30
    P = pb.polytope
    for x in X:
        assert np.all(P.A @ x <= P.b + ROUND * (1.0 + np.abs(P.b)))
