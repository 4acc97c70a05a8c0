from __future__ import annotations

import json

import numpy as np
import pytest
from margins_support import DATA, exact_pose, pose_samples, random_polytope

from safeplan.adapters import fcl_
from safeplan.collision import Obstacle, Scene, check_clearance, load_scene
from safeplan.errors import InvalidInputError
from safeplan.geometry import Box, Capsule, Cylinder, Sphere, shape_from_spec
from safeplan.margins import MarginModel, swept_hull
from safeplan.pose.rotations import exp_so3

ROCK = shape_from_spec({"mesh": {"path": "rock.obj"}}, "rock", DATA)
BRACKET = shape_from_spec({"mesh": {"path": "l_bracket.stl"}}, "bracket", DATA)


def _scenario_model():
    from safeplan.io.scenario import load_scenario
    from safeplan.pose import compute_pose_bounds

    scen = load_scenario(DATA / "box_scenario.json")
    bounds = compute_pose_bounds(scen, chart="local")
    model = MarginModel.build(bounds.polytope, scen.object_shape, bounds.nominal.rotation)
    return bounds, model


def test_safe_scene_is_decided_by_the_directional_test():
    bounds, model = _scenario_model()
    rep = check_clearance(model, bounds.nominal.homogeneous(), load_scene(DATA / "scene_safe.json"))
    assert rep.safe and rep.status == "safe"
    table = rep.obstacles[0]
    assert table.name == "table" and table.decided_by == "directional"
    # closer than the scalar pad a user would guess, yet provably clear
    assert table.gap_m < model.padding.padding_m
    assert table.slack_m == pytest.approx(table.gap_m - table.margin_m)
    assert np.allclose(table.normal, [0, 0, -1], atol=0.05)
    json.dumps(rep.as_dict(), allow_nan=False)


def test_tight_scene_falls_back_to_swept_and_fails():
    bounds, model = _scenario_model()
    rep = check_clearance(
        model, bounds.nominal.homogeneous(), load_scene(DATA / "scene_tight.yaml")
    )
    assert not rep.safe and rep.status == "unsafe"
    table = rep.obstacles[0]
    assert table.decided_by == "swept" and table.slack_m < 0 and table.swept_distance_m < 0
    assert rep.obstacles[1].status == "safe"


def test_colliding_nominal_object():
    bounds, model = _scenario_model()
    T = bounds.nominal.homogeneous()
    scene = Scene((Obstacle("inside", ((Sphere(0.01), T.copy()),)),))
    rep = check_clearance(model, T, scene)
    (o,) = rep.obstacles
    assert o.status == "colliding" and o.decided_by == "nominal" and o.distance_m < 0
    assert rep.as_dict()["obstacles"][0]["normal"] is None


def test_report_is_frame_invariant():
    bounds, model = _scenario_model()
    T = bounds.nominal.homogeneous()
    scene = load_scene(DATA / "scene_safe.json")
    G = np.eye(4)
    G[:3, :3] = exp_so3(np.array([0.3, -1.1, 0.7]))
    G[:3, 3] = [1.0, -2.0, 0.5]
    moved = Scene(
        tuple(Obstacle(o.name, tuple((s, G @ Tp) for s, Tp in o.parts)) for o in scene.obstacles)
    )
    a = check_clearance(model, T, scene)
    b = check_clearance(model, G @ T, moved)
    for oa, ob in zip(a.obstacles, b.obstacles, strict=True):
        assert oa.status == ob.status and oa.decided_by == ob.decided_by
        assert oa.distance_m == pytest.approx(ob.distance_m, abs=1e-5)
    # face-to-face pairs find the same separating direction in both frames
    for oa, ob in zip(a.obstacles[:2], b.obstacles[:2], strict=True):
        assert np.allclose(G[:3, :3] @ oa.normal, ob.normal, atol=1e-9)
        assert oa.margin_m == pytest.approx(ob.margin_m, abs=1e-9)
        assert oa.slack_m == pytest.approx(ob.slack_m, abs=1e-9)


def _obstacle_at(rng, shape, model, T_obj, gap):
    """An obstacle of ``shape`` facing the object's extreme point along a random n, ``gap`` off."""
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    R = exp_so3(rng.normal(size=3))
    hull_obj = model.shape.hull_vertices() @ T_obj[:3, :3].T + T_obj[:3, 3]
    p_obj = hull_obj[np.argmax(hull_obj @ n)]
    hull_obs = shape.hull_vertices() @ R.T
    p_obs = hull_obs[np.argmin(hull_obs @ n)]
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p_obj + gap * n - p_obs
    return T


@pytest.mark.parametrize(
    "obj", [Box((0.12, 0.08, 0.05)), Cylinder(0.03, 0.08), BRACKET], ids=lambda s: s.kind
)
def test_never_safe_when_a_sampled_pose_collides(obj):
    rng = np.random.default_rng(30)
    P = random_polytope(rng, scale=2.0)
    R_nom = exp_so3(rng.normal(size=3))
    T_obj = np.eye(4)
    T_obj[:3, :3] = R_nom
    T_obj[:3, 3] = [0.3, -0.2, 0.5]
    model = MarginModel.build(P, obj, R_nom)
    sw = swept_hull(model)
    X = pose_samples(P, 60, rng)
    pad = model.padding.padding_m
    counts = {"safe": 0, "unsafe": 0, "colliding": 0, "hit": 0}
    for k in range(24):
        shape = (
            Box((0.2, 0.1, 0.05)),
            Sphere(0.04),
            Cylinder(0.02, 0.2),
            Capsule(0.02, 0.1),
            ROCK,
        )[k % 5]
        gap = rng.uniform(-0.2, 1.5) * pad
        T = _obstacle_at(rng, shape, model, T_obj, gap)
        scene = Scene((Obstacle(f"o{k}", ((shape, T),)),))
        rep = check_clearance(model, T_obj, scene, swept=sw)
        (o,) = rep.obstacles
        counts[o.status] += 1
        geom = fcl_.collision_object(shape.fcl_geometry(), T)
        hits = 0
        for piece in (
            [obj]
            if obj.is_convex
            else [
                __import__("safeplan.geometry", fromlist=["Mesh"]).Mesh.from_points(p)
                for p in obj.convex_pieces()
            ]
        ):
            body = fcl_.collision_object(piece.fcl_geometry())
            for x in X:
                R, t = exact_pose(x, R_nom, T_obj[:3, 3])
                Tx = np.eye(4)
                Tx[:3, :3], Tx[:3, 3] = R, t
                fcl_.set_transform(body, Tx)
                hits += fcl_.collide(body, geom)
        if hits:
            counts["hit"] += 1
            assert o.status != "safe", (k, gap, o)
    # the cases are not vacuous: some are proven safe, some collide at sampled poses
    assert counts["safe"] >= 3 and counts["hit"] >= 3, counts


def test_non_convex_object_with_obstacle_in_its_concavity():
    pytest.importorskip("coacd")  # without it the bracket is its hull: the ball is inside
    rng = np.random.default_rng(31)
    P = random_polytope(rng, scale=0.5)
    model = MarginModel.build(P, BRACKET)
    # a small ball in the bracket's inner corner: inside the hull, clear of the pieces
    T = np.eye(4)
    T[:3, 3] = [0.02, 0.0, 0.012]
    rep = check_clearance(model, np.eye(4), Scene((Obstacle("ball", ((Sphere(0.005), T),)),)))
    (o,) = rep.obstacles
    assert o.decided_by == "swept" and o.status == "safe", o


def test_bad_transform():
    _, model = _scenario_model()
    scene = load_scene(DATA / "scene_safe.json")
    with pytest.raises(InvalidInputError, match="T_world_object: expected a finite 4x4"):
        check_clearance(model, np.eye(3), scene)
    T = np.eye(4)
    T[0, 0] = 2.0
    with pytest.raises(InvalidInputError, match="not a rotation matrix"):
        check_clearance(model, T, scene)
    T = np.eye(4)
    T[0, 3] = np.nan
    with pytest.raises(InvalidInputError, match="finite"):
        check_clearance(model, T, scene)


def test_reported_distance_never_exceeds_the_truth():
    # FCL's GJK answered 702.01 m for this pair (true: 699.96 m, the hull's pole vertex
    # straight below the box); the exact support gap caps it
    import trimesh

    from safeplan.geometry import Mesh

    rng = np.random.default_rng(32)
    model = MarginModel.build(random_polytope(rng, scale=0.5), Box((0.12, 0.08, 0.05)))
    ball = Mesh.from_points(trimesh.creation.icosphere(subdivisions=4, radius=500.0).vertices)
    assert ball.vertices[:, 1].max() == pytest.approx(500.0)
    for y, exact in ((-1200.0, 699.96), (-501.0, 0.96)):
        T = np.eye(4)
        T[:3, 3] = [0.0, y, 0.0]
        rep = check_clearance(model, np.eye(4), Scene((Obstacle("ball", ((ball, T),)),)))
        (o,) = rep.obstacles
        assert o.status == "safe"
        assert exact - 1e-6 <= o.distance_m <= exact + 1e-9
