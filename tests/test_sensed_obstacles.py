"""Obstacles located by sensing (issue 11 §2): loading, guaranteed geometry, combined checks.

Safety claims are tested by Monte Carlo with *both* poses sampled from their exactly
consistent sets (every datum met exactly, not the linearised one), the two bodies
moved exactly and re-checked with FCL.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from safeplan.adapters import fcl_
from safeplan.collision import (
    Scene,
    SensedObstacle,
    check_clearance,
    load_scene,
    scene_from_dict,
)
from safeplan.errors import InconsistentDataError, InvalidInputError, UnboundedError
from safeplan.geometry import Box
from safeplan.margins import MarginModel
from safeplan.pose import compute_pose_bounds
from safeplan.pose.charts import Pose
from safeplan.pose.rotations import exp_so3
from safeplan.pose.sampling import extreme_consistent_poses, sample_consistent_poses
from safeplan.pose.synthetic import box_features, cylinder_features

DATA = Path(__file__).parent / "data" / "sensed"
FIXTURE = (0.20, 0.15, 0.10)
HELD = (0.12, 0.08, 0.05)


def _scenario(tmp: Path, name: str, feats, obj=None, frame="world") -> Path:
    doc = {"space": "se3", "frame": frame, "features": feats}
    if obj is not None:
        doc["object"] = obj
    path = tmp / name
    path.write_text(json.dumps(doc))
    return path


def _fixture_feats(seed: int, err_m=1e-3, err_rad=None, pose=None):
    err_rad = np.radians(0.5) if err_rad is None else err_rad
    rng = np.random.default_rng(seed)
    pose = pose or Pose(exp_so3(np.array([0.0, 0.0, 0.35])), np.array([0.6, 0.1, 0.45]))
    kinds = ["face", "face", "face", "face_point", "face_point", "edge", "vertex"]
    return box_features(rng, FIXTURE, pose, kinds, err_m, err_rad), pose


def _scene(tmp: Path, feats, **entry) -> Scene:
    _scenario(tmp, "fix.json", feats)
    item = {"name": "fixture", "box": {"size": list(FIXTURE)}, "sensing": "fix.json", **entry}
    return scene_from_dict({"frame": "world", "obstacles": [item]}, tmp)


def _samples(bounds, n: int, rng) -> list[np.ndarray]:
    """Exactly consistent poses (4, 4): hit-and-run samples and extremes along every axis."""
    poses = [p.homogeneous() for p in sample_consistent_poses(bounds, n, rng, grow=1.3)]
    chart = bounds.chart("local")
    D = np.vstack([np.eye(6), -np.eye(6)])
    for x in extreme_consistent_poses(bounds, D):
        poses.append(chart.pose(x).homogeneous())
    assert len(poses) >= n  # the sampler found them: the test is not vacuous
    return poses


# ---------------------------------------------------------------------- loading
def test_shipped_scene_loads_with_a_sensed_fixture():
    scene = load_scene(DATA / "scene.yaml")
    s = scene.sensed_obstacle("fixture")
    assert isinstance(s, SensedObstacle)
    assert scene.sensed_obstacle("table") is None
    assert s.margins.polytope.guarantee == "rigorous"
    # what the scene holds for it is its swept hull, in the scene frame
    ob = scene.obstacle("fixture")
    assert len(ob.parts) == len(s.swept.pieces)
    np.testing.assert_allclose(ob.T_world, s.T_nominal)


def test_swept_obstacle_contains_the_fixture_at_every_consistent_pose(tmp_path):
    feats, _ = _fixture_feats(3)
    scene = _scene(tmp_path, feats)
    s = scene.sensed[0]
    rng = np.random.default_rng(0)
    corners = np.array(np.meshgrid(*[[-h / 2, h / 2] for h in FIXTURE])).reshape(3, -1).T
    T_inv = np.linalg.inv(s.T_nominal)
    for T in _samples(s.bounds, 150, rng):
        world = corners @ T[:3, :3].T + T[:3, 3]
        local = world @ T_inv[:3, :3].T + T_inv[:3, 3]
        assert np.all(s.swept.contains(local)), "a consistent fixture pose leaves its hull"


def test_curved_fixture_with_a_free_spin_gets_a_bounded_hull(tmp_path):
    """A round post probed on its side and top: the spin is free, the hull is bounded."""
    rng = np.random.default_rng(5)
    pose = Pose(exp_so3(np.array([0.1, -0.05, 0.0])), np.array([0.4, -0.2, 0.5]))
    feats = cylinder_features(
        rng, 0.03, 0.2, pose, ["cylinder"] * 5 + ["cap", "cap_point"], 1e-3, np.radians(0.5)
    )
    _scenario(tmp_path, "post.json", feats)
    item = {"name": "post", "cylinder": {"radius": 0.03, "length": 0.2}, "sensing": "post.json"}
    scene = scene_from_dict({"obstacles": [item]}, tmp_path)
    s = scene.sensed[0]
    assert s.bounds.polytope.free_directions.shape[0] == 1  # the spin
    T_inv = np.linalg.inv(s.T_nominal)
    th = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    rim = np.array([[0.03 * np.cos(a), 0.03 * np.sin(a), z] for a in th for z in (-0.1, 0.1)])
    for p in sample_consistent_poses(s.bounds, 60, np.random.default_rng(1), grow=1.3):
        world = rim @ p.rotation.T + p.position
        local = world @ T_inv[:3, :3].T + T_inv[:3, 3]
        assert np.all(s.swept.contains(local))


@pytest.mark.parametrize(
    ("entry", "files", "error", "words"),
    [
        ({"position": [0, 0, 0]}, None, InvalidInputError, 'field "position"'),
        ({"sensing": "missing.json"}, None, InvalidInputError, "no such file"),
        ({"sensing": 3}, None, InvalidInputError, 'field "sensing"'),
        ({}, {"object": {"box": {"size": [0.1, 0.1, 0.1]}}}, InvalidInputError, "twice"),
        ({}, {"frame": "tool0"}, InvalidInputError, 'frame "tool0"'),
    ],
)
def test_bad_sensed_obstacles_are_refused_by_name(tmp_path, entry, files, error, words):
    feats, _ = _fixture_feats(1)
    doc = {"space": "se3", "frame": "world", "features": feats, **(files or {})}
    (tmp_path / "fix.json").write_text(json.dumps(doc))
    item = {"name": "fixture", "box": {"size": list(FIXTURE)}, "sensing": "fix.json", **entry}
    with pytest.raises(error) as exc:
        scene_from_dict({"frame": "world", "obstacles": [item]}, tmp_path)
    assert words in str(exc.value)
    assert 'obstacle "fixture"' in str(exc.value)


def test_sensed_obstacle_without_any_shape_is_refused(tmp_path):
    feats, _ = _fixture_feats(1)
    _scenario(tmp_path, "fix.json", feats)
    with pytest.raises(InvalidInputError, match="needs a shape"):
        scene_from_dict({"obstacles": [{"name": "f", "sensing": "fix.json"}]}, tmp_path)


def test_inconsistent_and_unbounded_fixture_data_name_the_obstacle(tmp_path):
    feats, _ = _fixture_feats(2)
    bad = json.loads(json.dumps(feats))
    bad[0]["point"] = (np.array(bad[0]["point"]) + 0.05 * np.array(bad[0]["normal"])).tolist()
    bad[3]["point"] = (np.array(bad[3]["point"]) - 0.05 * np.array(bad[0]["normal"])).tolist()
    with pytest.raises(InconsistentDataError, match='obstacle "fixture"'):
        _scene(tmp_path, [bad[0], *feats[1:3], bad[0] | {"point": bad[3]["point"]}])
    with pytest.raises(UnboundedError, match='obstacle "fixture"'):
        _scene(tmp_path, feats[:1])


def test_cli_exit_codes_for_sensed_scenes(tmp_path, capsys):
    from safeplan.cli import main

    shutil.copytree(DATA, tmp_path / "d")
    d = tmp_path / "d"
    assert main(["check", str(d / "held_box.json"), "--scene", str(d / "scene.yaml")]) == 0
    out = capsys.readouterr().out
    assert 'sensed obstacle "fixture"' in out and "obst. mm" in out
    # the fixture's data contradicting each other: exit 3 with the obstacle named
    doc = json.loads((d / "fixture_contacts.json").read_text())
    f0 = doc["features"][0]
    f0["point"] = (np.array(f0["point"]) + 0.05 * np.array(f0["normal"])).tolist()
    (d / "fixture_contacts.json").write_text(json.dumps(doc))
    assert main(["check", str(d / "held_box.json"), "--scene", str(d / "scene.yaml")]) == 3
    assert 'obstacle "fixture"' in capsys.readouterr().err


# ---------------------------------------------------------------------- clearance
def _held_model(seed: int):
    rng = np.random.default_rng(seed)
    pose = Pose(exp_so3(np.array([0.0, 0.0, -0.2])), np.zeros(3))
    kinds = ["face"] * 3 + ["edge", "vertex", "face_point"]
    feats = box_features(rng, HELD, pose, kinds, 1e-3, np.radians(0.5))
    from safeplan.pose.features import Feature

    fs = [Feature.from_dict(f, i) for i, f in enumerate(feats)]
    pb = compute_pose_bounds(fs, length_scale=float(Box(HELD).radius_m))
    return pb, MarginModel.build(pb.polytope, Box(HELD), pb.nominal.rotation)


def test_combined_verdicts_hold_for_both_poses_sampled_exactly(tmp_path):
    """The held box above the fixture at gaps around the two margins' sum.

    Every SAFE verdict is re-checked with FCL for pairs of exactly consistent poses
    (both sampled); the sweep must give both verdicts, and where the gap lies below the
    object's margin plus the fixture's, the directional test must not pass.
    """
    feats, _ = _fixture_feats(4)
    scene = _scene(tmp_path, feats)
    s = scene.sensed[0]
    pb, model = _held_model(7)
    rng = np.random.default_rng(2)
    obs_poses = _samples(s.bounds, 40, rng)
    obj_poses = _samples(pb, 40, rng)
    top = s.T_nominal[:3, 3] + s.T_nominal[:3, :3] @ np.array([0, 0, FIXTURE[2] / 2])
    verdicts = set()
    fixture_box, held_box = Box(FIXTURE), Box(HELD)
    T_nom = pb.nominal.homogeneous()
    for gap_mm in (0.5, 1.5, 2.5, 3.5, 5.0, 8.0):
        # the held box's nominal pose: its bottom face gap_mm above the fixture's top
        T_world = np.eye(4)
        T_world[:3, :3] = pb.nominal.rotation
        T_world[:3, 3] = top + np.array([0, 0, HELD[2] / 2 + 1e-3 * gap_mm])
        report = check_clearance(model, T_world, scene)
        e = report.obstacles[0]
        verdicts.add(e.status)
        assert e.obstacle_margin_m is not None and e.obstacle_margin_m > 0.0
        assert e.uncertainty in ("object", "obstacle")
        if e.decided_by == "directional" and e.status == "safe":
            assert e.gap_m > e.margin_m + e.obstacle_margin_m
        if e.status != "safe":
            continue
        # the reference frame of the held polytope, placed in the world
        T_ref = T_world @ np.linalg.inv(T_nom)
        for To in obs_poses:
            a = fcl_.shape_object(fixture_box, To)
            for Tk in obj_poses:
                b = fcl_.shape_object(held_box, T_ref @ Tk)
                assert not fcl_.collide(a, b), f"SAFE at {gap_mm} mm, yet a pose pair collides"
    assert "safe" in verdicts and verdicts - {"safe"}, verdicts


def test_sum_of_margins_is_needed(tmp_path):
    """Between the object's margin and the two margins' sum, the directional test fails."""
    feats, _ = _fixture_feats(6, err_m=2e-3, err_rad=np.radians(1.0))
    scene = _scene(tmp_path, feats)
    pb, model = _held_model(8)
    s = scene.sensed[0]
    top = s.T_nominal[:3, 3] + s.T_nominal[:3, :3] @ np.array([0, 0, FIXTURE[2] / 2])
    T_world = np.eye(4)
    T_world[:3, :3] = pb.nominal.rotation
    T_world[:3, 3] = top + np.array([0, 0, HELD[2] / 2 + 0.05])
    far = check_clearance(model, T_world, scene).obstacles[0]
    n = far.normal
    # move the held box to leave a gap along n of the object's margin plus a third of the
    # fixture's: enough for a fixed fixture, not for this one
    want = far.margin_m + far.obstacle_margin_m / 3
    T_world[:3, 3] += n * (far.gap_m - want)
    e = check_clearance(model, T_world, scene).obstacles[0]
    assert e.gap_m < e.margin_m + e.obstacle_margin_m
    assert e.decided_by != "directional" or e.status != "safe"
    fixed = Scene((s.nominal,))
    assert check_clearance(model, T_world, fixed).obstacles[0].status == "safe"


def test_scene_views_for_planning_and_recheck(tmp_path):
    feats, _ = _fixture_feats(9)
    scene = _scene(tmp_path, feats)
    s = scene.sensed[0]
    assert scene.with_inflation("swept") is scene
    pad = scene.with_inflation("padding")
    assert not pad.sensed and len(pad.obstacles[0].parts) == 1
    none = scene.with_inflation("none")
    assert isinstance(none.obstacles[0].parts[0][0], Box)
    T = np.eye(4)
    moved = scene.at_poses({"fixture": T})
    np.testing.assert_allclose(moved.obstacle("fixture").T_world, T)
    with pytest.raises(InvalidInputError):
        scene.at_poses({"nope": T})
    with pytest.raises(InvalidInputError):
        s.inflated("fat")


# ---------------------------------------------------------------------- planning
def test_planned_path_clears_every_pair_of_consistent_poses():
    """Plan the demo with a probed post in the way; re-check densely with both sampled."""
    from safeplan.io import load_task
    from safeplan.pipeline import run_task
    from safeplan.planning.recheck import recheck_path

    task = load_task(Path(__file__).parents[1] / "safeplan" / "data" / "tasks" / "probed_post.yaml")
    run = run_task(task)
    r = run.result
    assert r.status.value == "exact" and r.certified
    doc = run.as_dict()
    assert doc["sensed_obstacles"][0]["name"] == "post"
    s = task.scene.sensed_obstacle("post")
    assert s is not None
    rng = np.random.default_rng(3)
    post_poses = _samples(s.bounds, 6, rng)
    grasp = run.grasp
    assert grasp is not None and task.grasp is not None
    obj = [p.homogeneous() for p in sample_consistent_poses(grasp.bounds, 10, rng, grow=1.3)]
    hit = []
    for To in post_poses:
        res = recheck_path(
            task.robot,
            task.grasp.link,
            task.grasp.shape,
            task.scene.at_poses({"post": To}),
            r.path,
            obj,
            step_rad=0.01,
        )
        hit.append(res.collides)
    assert not any(hit), "a certified path collides for a consistent pair of poses"


def test_python_api_builds_a_scene_with_a_sensed_obstacle(tmp_path):
    from safeplan.collision import sense_obstacle
    from safeplan.io import load_scenario

    feats, _ = _fixture_feats(12)
    scen = load_scenario(_scenario(tmp_path, "fix.json", feats))
    s = sense_obstacle("fixture", Box(FIXTURE), scen)
    scene = Scene((s.inflated(),), sensed=(s,))
    pb, model = _held_model(3)
    T = pb.nominal.homogeneous()
    T[:3, 3] = s.T_nominal[:3, 3] + np.array([0.0, 0.0, 0.2])
    report = check_clearance(model, T, scene)
    assert report.safe and report.obstacles[0].obstacle_margin_m > 0.0
    with pytest.raises(InvalidInputError, match="not one of the scene"):
        Scene((s.inflated(),), sensed=(s, sense_obstacle("x", Box(FIXTURE), scen)))
