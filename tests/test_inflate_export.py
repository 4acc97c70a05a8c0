"""``safeplan inflate``: every export, read back by its consumer, holds every posed object.

Real readers only: trimesh for the mesh files, safeplan's MoveIt reader for the YAML
documents, Pinocchio for the URDF. The posed objects are the object's hull vertices
at exactly consistent poses (``sample_consistent_poses``), placed in the scenario frame.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from margins_support import DATA
from scipy.spatial import ConvexHull

from safeplan.cli import main
from safeplan.cli.margin_cmd import load_margin_model
from safeplan.collision import pose_matrix
from safeplan.io.files import read_document
from safeplan.io.moveit import scene_from_moveit
from safeplan.pose.sampling import sample_consistent_poses

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "safeplan" / "data" / "demo" / "contacts.json"
MESH_SCENARIO = DATA / "mesh_scenario.json"
#: slack on the facet inequalities of the exported pieces, metres
TOL_M = 1e-9
SAMPLES = 200


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _run_json(capsys, *argv) -> dict:
    code, out, err = _run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


_POSED: dict[str, np.ndarray] = {}


def _posed_points(scenario: Path) -> np.ndarray:
    """Hull vertices of the object at SAMPLES exactly consistent poses, scenario frame."""
    key = str(scenario)
    if key not in _POSED:
        bounds, model, _ = load_margin_model(str(scenario))
        poses = sample_consistent_poses(bounds, SAMPLES, np.random.default_rng(11))
        assert len(poses) == SAMPLES
        q = model.shape.hull_vertices()
        _POSED[key] = np.vstack([q @ p.rotation.T + p.position for p in poses])
    return _POSED[key]


def _nominal_points(scenario: Path) -> np.ndarray:
    bounds, model, _ = load_margin_model(str(scenario))
    T = bounds.nominal.homogeneous()
    return model.shape.hull_vertices() @ T[:3, :3].T + T[:3, 3]


def _inside_union(points: np.ndarray, pieces: list[np.ndarray]) -> np.ndarray:
    """Whether each point lies in the hull of some piece (vertex sets), within TOL_M."""
    inside = np.zeros(len(points), dtype=bool)
    for V in pieces:
        eq = ConvexHull(V).equations
        inside |= np.all(points @ eq[:, :3].T + eq[:, 3] <= TOL_M, axis=1)
    return inside


def _load(path: Path) -> trimesh.Trimesh:
    """A mesh file as written: no vertex merging (trimesh's would join float32 neighbours)."""
    return trimesh.load(str(path), force="mesh", process=False)


def _vertex_count(mesh: trimesh.Trimesh) -> int:
    """Distinct vertices (STL repeats each vertex in every triangle)."""
    return len(np.unique(np.asarray(mesh.vertices), axis=0))


def _bodies(path: Path) -> list[trimesh.Trimesh]:
    mesh = _load(path)
    mesh.merge_vertices(digits_vertex=12)
    return list(mesh.split(only_watertight=False))


# ------------------------------------------------------------------ mesh files
@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply", ".glb"])
def test_mesh_file_contains_every_sampled_pose(tmp_path, capsys, suffix):
    out = tmp_path / f"hull{suffix}"
    doc = _run_json(capsys, "inflate", DEMO, "--out", out)
    assert doc["mode"] == "swept" and doc["frame"] == "tool0"
    assert doc["files"] == [{"path": str(out), "kind": "mesh", "frame": "tool0"}]
    mesh = _load(out)
    closed = mesh.copy()
    closed.merge_vertices(digits_vertex=12)
    assert closed.is_watertight and closed.is_winding_consistent
    assert _vertex_count(mesh) == doc["vertices"]
    assert mesh.volume == pytest.approx(doc["volume_m3"], rel=1e-5)
    assert doc["volume_m3"] > doc["nominal_volume_m3"] > 0.0
    assert _inside_union(_posed_points(DEMO), [mesh.vertices]).all()


def test_pieces_files_one_per_piece_and_cover_every_pose(tmp_path, capsys):
    out = tmp_path / "bracket.stl"
    doc = _run_json(capsys, "inflate", MESH_SCENARIO, "--out", out, "--pieces")
    n = len(doc["pieces"])
    assert n >= 2  # the L bracket is not convex
    paths = [tmp_path / f"bracket_{i}.stl" for i in range(n)]
    assert [f["path"] for f in doc["files"]] == [str(p) for p in paths]
    assert not out.exists() and not (tmp_path / f"bracket_{n}.stl").exists()
    pieces = []
    for path, piece in zip(paths, doc["pieces"], strict=True):
        mesh = _load(path)
        assert _vertex_count(mesh) == piece["vertices"]
        assert len(mesh.faces) == piece["triangles"]
        assert mesh.volume == pytest.approx(piece["volume_m3"], rel=1e-5)
        pieces.append(np.asarray(mesh.vertices))
    assert sum(p["vertices"] for p in doc["pieces"]) == doc["vertices"]
    assert _inside_union(_posed_points(MESH_SCENARIO), pieces).all()
    # the merged file holds the same shells
    merged = tmp_path / "merged.obj"
    doc2 = _run_json(capsys, "inflate", MESH_SCENARIO, "--out", merged)
    bodies = _bodies(merged)
    assert len(bodies) == n
    assert sum(b.volume for b in bodies) == pytest.approx(doc2["volume_m3"], rel=1e-5)
    assert _inside_union(_posed_points(MESH_SCENARIO), [b.vertices for b in bodies]).all()


@pytest.mark.parametrize("mode", ["padding", "swept"])
def test_modes_hold_every_pose_and_grow_in_order(tmp_path, capsys, mode):
    out = tmp_path / f"{mode}.stl"
    doc = _run_json(capsys, "inflate", DEMO, "--out", out, "--mode", mode)
    mesh = _load(out)
    assert _inside_union(_posed_points(DEMO), [mesh.vertices]).all()
    if mode == "padding":
        assert doc["pad_m"] > 0.0
        assert doc["volume_m3"] > doc["nominal_volume_m3"]


def test_mode_none_writes_the_nominal_object(tmp_path, capsys):
    out = tmp_path / "box.stl"
    doc = _run_json(capsys, "inflate", DEMO, "--out", out, "--mode", "none")
    assert doc["mode"] == "none" and doc["pad_m"] == 0.0
    mesh = _load(out)
    assert _vertex_count(mesh) == doc["vertices"] == 8
    # grown about 1 um for the rounding guard (margins/export.py): 1e-4 of the volume
    assert mesh.volume == pytest.approx(doc["volume_m3"], rel=1e-6)
    assert mesh.volume == pytest.approx(0.12 * 0.08 * 0.05, rel=3e-4)
    assert doc["nominal_volume_m3"] == pytest.approx(0.12 * 0.08 * 0.05, rel=1e-12)
    corners = _nominal_points(DEMO)
    # the same corners (the file's only moved out by the rounding guard, a few um)
    d = np.linalg.norm(corners[:, None, :] - np.asarray(mesh.vertices)[None], axis=2)
    assert np.max(np.min(d, axis=1)) < 1e-5
    assert _inside_union(corners, [mesh.vertices]).all()
    # not inflated: some sampled poses leave the nominal box
    assert not _inside_union(_posed_points(DEMO), [mesh.vertices]).all()


# ------------------------------------------------------------------ MoveIt
def test_moveit_documents_read_back_by_safeplan(tmp_path, capsys):
    held = tmp_path / "held.yaml"
    fixture = tmp_path / "fixture.yaml"
    doc = _run_json(
        capsys,
        "inflate",
        MESH_SCENARIO,
        "--moveit",
        "tool0",
        held,
        "--touch",
        "finger_l",
        "finger_r",
        "--moveit-collision-object",
        fixture,
        "--id",
        "part",
    )
    kinds = {f["kind"]: f for f in doc["files"]}
    assert kinds["moveit attached"]["frame"] == "world"
    att = read_document(held)
    co = read_document(fixture)
    assert att["link_name"] == "tool0" and att["touch_links"] == ["finger_l", "finger_r"]
    assert att["object"]["header"]["frame_id"] == "world" and att["object"]["operation"] == 0
    assert co["header"]["frame_id"] == "world" and co["id"] == "part"
    assert len(co["meshes"]) == len(co["mesh_poses"]) == len(doc["pieces"])
    for mesh, piece in zip(co["meshes"], doc["pieces"], strict=True):
        assert len(mesh["vertices"]) == piece["vertices"]
        assert len(mesh["triangles"]) == piece["triangles"]
    att["object"]["id"] = "held"  # one scene may not hold the same id twice
    scene = scene_from_moveit(
        {
            "world": {"collision_objects": [co]},
            "robot_state": {"attached_collision_objects": [att]},
        },
        with_robot=True,
    )
    assert scene.frame == "world"
    (obstacle,) = scene.obstacles
    (body,) = scene.robot_content.attached
    assert body.link == "tool0" and body.frame == "world"
    assert set(body.touch_links) == {"finger_l", "finger_r"}
    points = _posed_points(MESH_SCENARIO)
    for parts in (obstacle.parts, body.parts):
        pieces = [shape.vertices @ T[:3, :3].T + T[:3, 3] for shape, T in parts]
        assert len(pieces) == len(doc["pieces"])
        vols = [ConvexHull(p).volume for p in pieces]
        assert sum(vols) == pytest.approx(doc["volume_m3"], rel=1e-9)
        assert _inside_union(points, pieces).all()


def test_moveit_needs_a_frame_name(tmp_path, capsys):
    doc = json.loads(DEMO.read_text())
    del doc["frame"]
    scen = tmp_path / "noframe.json"
    scen.write_text(json.dumps(doc))
    out = tmp_path / "obj.yaml"
    code, _, err = _run(capsys, "inflate", scen, "--moveit-collision-object", out)
    assert code == 2 and "--frame" in err and not out.exists()
    code, _, err = _run(
        capsys, "inflate", scen, "--moveit-collision-object", out, "--frame", "hand"
    )
    assert code == 0, err
    assert read_document(out)["header"]["frame_id"] == "hand"
    code, _, err = _run(capsys, "inflate", DEMO, "--out", tmp_path / "a.stl", "--frame", "hand")
    assert code == 2 and "--frame" in err and "tool0" in err


# ------------------------------------------------------------------ URDF
def test_urdf_read_back_by_pinocchio_at_the_parent_pose(tmp_path, capsys):
    pin = pytest.importorskip("pinocchio")
    urdf = tmp_path / "held.urdf"
    pose = [0.1, -0.05, 0.2, 0.0, 0.0, np.sin(0.35), np.cos(0.35)]
    doc = _run_json(capsys, "inflate", DEMO, "--urdf", "flange", urdf, "--parent-pose", *pose)
    assert {f["kind"] for f in doc["files"]} == {"urdf", "urdf mesh"}
    assert (tmp_path / "held.stl").exists()
    model = pin.buildModelFromUrdf(str(urdf))
    assert model.existFrame("inflated_object") and model.existFrame("flange")
    gmodel = pin.buildGeomFromUrdf(
        model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(tmp_path)]
    )
    (gobj,) = gmodel.geometryObjects
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    pin.updateFramePlacements(model, data)
    # the geometry's placement in the world: its joint's, times its own
    T_world_geom = (data.oMi[gobj.parentJoint] * gobj.placement).homogeneous
    T_world_flange = data.oMf[model.getFrameId("flange")].homogeneous
    V = np.asarray(gobj.geometry.vertices(), dtype=float)
    V_flange = (V @ T_world_geom[:3, :3].T + T_world_geom[:3, 3] - T_world_flange[:3, 3]) @ (
        T_world_flange[:3, :3]
    )
    assert len(ConvexHull(V_flange).vertices) == doc["vertices"]
    assert ConvexHull(V_flange).volume == pytest.approx(doc["volume_m3"], rel=1e-5)
    T_flange_frame = pose_matrix(pose[:3], pose[3:])
    P = _posed_points(DEMO) @ T_flange_frame[:3, :3].T + T_flange_frame[:3, 3]
    assert _inside_union(P, [V_flange]).all()
    # without the parent pose the same points are elsewhere
    assert not _inside_union(_posed_points(DEMO), [V_flange]).any()


# ------------------------------------------------------------------ output and flags
def test_text_summary_names_counts_volumes_and_files(tmp_path, capsys):
    out = tmp_path / "hull.stl"
    doc = _run_json(capsys, "inflate", DEMO)
    assert doc["files"] == []
    code, text, _ = _run(capsys, "inflate", DEMO, "--out", out)
    assert code == 0
    assert f"{doc['vertices']} vertices" in text and "1 convex piece," in text
    assert f"{1e6 * doc['volume_m3']:.3f} cm^3 inflated" in text
    assert f"{1e6 * doc['nominal_volume_m3']:.3f} cm^3 nominal" in text
    assert f"wrote {out}" in text and "pose bounds: guaranteed" in text


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--out", "{d}/hull.step"], "--out"),
        (["--out", "{d}/hull"], "--out"),
        (["--out", "/nonexistent-dir/hull.stl"], "/nonexistent-dir/hull.stl (flag --out)"),
        (["--moveit", "tool0", "/nonexistent-dir/h.yaml"], "does not exist"),
        (["--pieces"], "--pieces"),
        (["--touch", "finger"], "--touch"),
        (["--parent-pose", "0", "0", "0", "0", "0", "0", "1"], "--parent-pose"),
        (["--moveit", "tool0", "{d}/held.txt"], "--moveit"),
        (["--moveit", "", "{d}/held.yaml"], "--moveit"),
        (["--moveit-collision-object", "{d}/obj.json"], "--moveit-collision-object"),
        (["--urdf", "flange", "{d}/held.xml"], "--urdf"),
        (["--urdf", "flange", "{d}/held.urdf", "--out", "{d}/held.stl"], "--urdf"),
        (
            ["--urdf", "flange", "{d}/a.urdf", "--parent-pose", "0", "0", "0", "0", "0", "0", "0"],
            "--parent-pose",
        ),
        (["--id", "two words", "--moveit-collision-object", "{d}/o.yaml"], "--id"),
        (["--mode", "fat"], "--mode"),
    ],
)
def test_bad_flags_exit_2_naming_the_flag(tmp_path, capsys, argv, flag):
    args = [a.replace("{d}", str(tmp_path)) for a in argv]
    try:
        code, _, err = _run(capsys, "inflate", DEMO, *args)
    except SystemExit as exc:  # argparse's own usage errors
        code, err = exc.code, capsys.readouterr().err
    assert code == 2
    assert flag in err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.parametrize("mode", ["none", "swept"])
def test_unbounded_pose_exits_3(tmp_path, capsys, mode):
    # free directions leave even the nominal pose undetermined: nothing is written
    out = tmp_path / "hull.stl"
    scenario = DATA / "unbounded_scenario.json"
    code, _, err = _run(capsys, "inflate", scenario, "--out", out, "--mode", mode)
    assert code == 3 and "unbounded" in err and not out.exists()


def test_no_object_exits_2(tmp_path, capsys):
    code, _, err = _run(capsys, "inflate", DATA / "no_object_scenario.json")
    assert code == 2 and "object" in err
