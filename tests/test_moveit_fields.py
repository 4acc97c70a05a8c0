"""MoveIt PlanningScene and MotionPlanRequest fields: each one honoured or refused, none dropped.

Real components throughout: scenes and requests are read from files, the arm6 is loaded
by Pinocchio, the checks run in FCL (issue 9, section 2).
"""

from __future__ import annotations

import copy
import glob
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from margins_support import DATA
from scipy.spatial import ConvexHull

from safeplan.adapters import fcl_
from safeplan.cli import main
from safeplan.collision import load_scene
from safeplan.errors import InvalidInputError, PlanningError, SafeplanWarning
from safeplan.geometry import Box, Capsule, Cone, Cylinder, Mesh, Sphere
from safeplan.io import load_motion_request, load_task, read_motion_request, scene_from_moveit
from safeplan.pipeline import scene_obstacles
from safeplan.planning.bodies import AttachedObject, scaled_padded_piece
from safeplan.planning.hook import SafetyChecker
from safeplan.planning.robot_model import RobotModel

sys.path.insert(0, str(Path(__file__).parent))
from planning_helpers import held_box

ROOT = Path(__file__).resolve().parents[1]
#: arm6 configuration where wrist_1_link is 25.6 mm above the table (closest pair)
Q_NEAR = [-2.256, -1.866, 0.145, -1.459, 0.583, -1.185]
PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def _box(oid, size, pos, frame="world"):
    return {
        "id": oid,
        "header": {"frame_id": frame},
        "primitives": [{"type": 1, "dimensions": list(size)}],
        "primitive_poses": [{"position": list(pos), "orientation": [0, 0, 0, 1]}],
    }


def _world():
    """planning_helpers.table_scene() as MoveIt collision objects."""
    return [
        _box("table", [0.5, 1.0, 0.3], [0.75, 0.0, 0.15]),
        _box("post", [0.1, 0.1, 0.8], [0.0, 0.55, 0.4]),
        _box("shelf", [0.4, 0.3, 0.02], [-0.5, 0.3, 0.9]),
        _box("floor", [3.0, 3.0, 0.1], [0.0, 0.0, -0.05]),
    ]


def _scene_doc(**extra):
    return {"world": {"collision_objects": _world()}, **extra}


def _task(tmp_path, scene_extra=None, **task_extra):
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(_scene_doc(**(scene_extra or {}))))
    doc = {"robot": {"builtin": "arm6"}, "scene": "scene.yaml", "start": Q_NEAR, "goal": Q_NEAR}
    doc.update(task_extra)
    (tmp_path / "task.yaml").write_text(yaml.safe_dump(doc))
    return load_task(tmp_path / "task.yaml")


def _checker(task, attached=None):
    return SafetyChecker(task.robot, scene_obstacles(task.scene), attached)


def _write(tmp_path, doc, name="scene.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc))
    return p


# ---------------------------------------------------------------------- link padding and scale
def test_without_robot_content_the_near_configuration_is_clear(tmp_path):
    task = _task(tmp_path)
    d, pair = _checker(task).closest_pair(Q_NEAR)
    assert pair == ("wrist_1_link_0", "table") and 0.02 < d < 0.03
    assert task.robot is task.robot.base


def test_link_padding_grows_the_link_into_the_table(tmp_path):
    task = _task(tmp_path, {"link_padding": [{"link_name": "wrist_1_link", "padding": 0.03}]})
    checker = _checker(task)
    assert not checker.is_valid(Q_NEAR)
    d, pair = checker.closest_pair(Q_NEAR)
    assert pair == ("wrist_1_link_0", "table") and d < 0.0
    # padding a link that is not near anything changes nothing at Q_NEAR
    other = _task(tmp_path, {"link_padding": [{"link_name": "shoulder_link", "padding": 0.01}]})
    assert _checker(other).is_valid(Q_NEAR)


def test_link_scale_grows_the_link_about_its_own_origin(tmp_path):
    near = _checker(_task(tmp_path)).closest_pair(Q_NEAR)[0]
    task = _task(tmp_path, {"link_scale": [{"link_name": "wrist_1_link", "scale": 1.5}]})
    d, pair = _checker(task).closest_pair(Q_NEAR)
    assert pair[0] == "wrist_1_link_0" and d < near - 0.01
    big = _task(tmp_path, {"link_scale": [{"link_name": "wrist_1_link", "scale": 3.0}]})
    assert not _checker(big).is_valid(Q_NEAR)


def test_real_dumps_list_every_link_at_padding_0_and_scale_1_and_pass_quietly(tmp_path):
    links = RobotModel.builtin("arm6").link_names
    extra = {
        "link_padding": [{"link_name": n, "padding": 0.0} for n in (*links, "other_robot_link")],
        "link_scale": [{"link_name": n, "scale": 1.0} for n in links],
        "object_colors": [{"id": "table", "color": {"r": 1, "g": 0, "b": 0, "a": 1}}],
        "world": {
            "collision_objects": _world(),
            "octomap": {
                "header": {"frame_id": "world"},
                "origin": {"position": [0, 0, 0], "orientation": [0, 0, 0, 1]},
                "octomap": {"binary": True, "id": "OcTree", "resolution": 0.02, "data": []},
            },
        },
        "is_diff": False,
    }
    path = _write(tmp_path, {**_scene_doc(), **extra})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = load_scene(path)
    assert scene.robot_content is None
    task = _task(tmp_path, extra)
    assert task.robot is task.robot.base


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (
            {"link_padding": [{"link_name": "wrist_1_link", "padding": -0.01}]},
            r'link_padding\[0\]", field "padding": expected a link padding in \[0, 1000\] m',
        ),
        (
            {"link_scale": [{"link_name": "wrist_1_link", "scale": 0}]},
            r'field "scale": expected a link scale in \(0, 100\]',
        ),
        (
            {"link_scale": [{"link_name": "wrist_1_link", "scale": 1e6}]},
            r"expected a link scale in \(0, 100\]",
        ),
        (
            {"link_padding": [{"link_name": "wrist_1_link", "padding": True}]},
            r"expected a number, got true",
        ),
        (
            {"link_padding": [{"link_name": "a", "padding": 0}, {"link_name": "a", "padding": 0}]},
            r"link 'a' is listed twice",
        ),
        ({"link_padding": [{"link": "a", "padding": 0}]}, r'unknown key "link"'),
        ({"link_scale": {"wrist_1_link": 2}}, r"expected a list of \{link_name, scale\}"),
    ],
)
def test_bad_link_padding_and_scale_are_refused(tmp_path, extra, match):
    with pytest.raises(InvalidInputError, match=match):
        load_scene(_write(tmp_path, _scene_doc(**extra)))


def test_a_padded_link_the_robot_lacks_is_named_with_the_robot_links(tmp_path):
    with pytest.raises(
        InvalidInputError, match=r"task.yaml.*link_padding.*'wrist_9_link'.*base_link"
    ):
        _task(tmp_path, {"link_padding": [{"link_name": "wrist_9_link", "padding": 0.01}]})


@pytest.mark.parametrize("kind", ["box", "sphere", "cylinder", "capsule", "cone", "convex"])
def test_scaled_padded_pieces_contain_the_minkowski_sum(kind):
    rng = np.random.default_rng(7)
    verts = rng.normal(size=(30, 3)) * [0.1, 0.05, 0.02] + [0.3, 0.0, 0.1]
    shape = {
        "box": lambda: Box((0.2, 0.1, 0.05)),
        "sphere": lambda: Sphere(0.04),
        "cylinder": lambda: Cylinder(0.03, 0.2),
        "capsule": lambda: Capsule(0.03, 0.2),
        "cone": lambda: Cone(0.05, 0.1),
        "convex": lambda: Mesh.from_points(verts),
    }[kind]()
    centre = np.array([0.25, 0.01, 0.1]) if kind == "convex" else np.zeros(3)
    scale, pad = 1.3, 0.02
    piece = scaled_padded_piece(shape, scale, pad, centre if kind == "convex" else None)
    # points of the shape (its circumscribed polytope, which contains it), scaled, then
    # moved by pad in random directions: all inside the piece's hull
    pts = shape.hull_vertices()
    pts = centre + scale * (pts - centre)
    u = rng.normal(size=(len(pts), 3))
    moved = pts + pad * u / np.linalg.norm(u, axis=1, keepdims=True)
    eq = ConvexHull(piece.vertices).equations
    assert np.max(moved @ eq[:, :3].T + eq[:, 3]) <= 1e-9


# ---------------------------------------------------------------------- allowed collision matrix
def _acm(names, allowed_pairs, rows_as="enabled", defaults=None):
    rows = [[frozenset((a, b)) in allowed_pairs for b in names] for a in names]
    doc = {
        "entry_names": list(names),
        "entry_values": [{"enabled": r} for r in rows] if rows_as == "enabled" else rows,
    }
    if defaults:
        doc["default_entry_names"] = list(defaults)
        doc["default_entry_values"] = list(defaults.values())
    return doc


@pytest.mark.parametrize("rows_as", ["enabled", "plain"])
def test_acm_allowing_a_link_to_touch_an_obstacle_makes_a_touching_start_valid(tmp_path, rows_as):
    pad = {"link_padding": [{"link_name": "wrist_1_link", "padding": 0.03}]}
    blocked = _checker(_task(tmp_path, pad))
    assert not blocked.is_valid(Q_NEAR)
    acm = _acm(["wrist_1_link", "table"], {frozenset(("wrist_1_link", "table"))}, rows_as)
    task = _task(tmp_path, {**pad, "allowed_collision_matrix": acm})
    checker = _checker(task)
    assert checker.is_valid(Q_NEAR)
    assert ("wrist_1_link", "table") in task.robot.allowed_contacts
    assert checker.validity.n_pairs == blocked.validity.n_pairs - 1
    # the exempt pair is gone from every query, distances included
    labels = {checker.validity.pair_label(p) for p in range(checker.validity.n_pairs)}
    assert ("wrist_1_link_0", "table") not in labels
    assert checker.clearance(Q_NEAR) > 0.0
    assert checker.check_motion(Q_NEAR, Q_NEAR)


def test_acm_default_entries_follow_moveit(tmp_path):
    pad = {"link_padding": [{"link_name": "wrist_1_link", "padding": 0.03}]}
    # the table's default allows anything to touch it, unless an explicit entry says no
    allow = _acm([], set(), defaults={"table": True})
    assert _checker(_task(tmp_path, {**pad, "allowed_collision_matrix": allow})).is_valid(Q_NEAR)
    explicit_no = _acm(["wrist_1_link", "table"], set(), defaults={"table": True})
    task = _task(tmp_path, {**pad, "allowed_collision_matrix": explicit_no})
    assert not _checker(task).is_valid(Q_NEAR)
    # both defaults found: allowed only if both allow
    both = _acm([], set(), defaults={"table": True, "wrist_1_link": False})
    assert not _checker(_task(tmp_path, {**pad, "allowed_collision_matrix": both})).is_valid(Q_NEAR)


def test_acm_never_exempts_the_held_object(tmp_path):
    # the grasp link may touch the table, and the table anything; the box it holds may not
    acm = _acm(["tool0", "table"], {frozenset(("tool0", "table"))}, defaults={"table": True})
    task = _task(tmp_path, {"allowed_collision_matrix": acm})
    in_table = np.linalg.inv(_tool0_at(Q_NEAR)) @ np.r_[0.75, 0.0, 0.25, 1.0]
    T = np.eye(4)
    T[:3, 3] = in_table[:3]
    held = AttachedObject("tool0", T, [fcl_.box([0.04, 0.04, 0.04])])
    checker = _checker(task, held)
    assert not checker.is_valid(Q_NEAR)
    d, pair = checker.closest_pair(Q_NEAR)
    assert d < 0 and pair == ("<attached>_0", "table")
    # every link may touch the table (its default), the held object is still checked
    assert {(p.body, "table") for p in task.robot.pieces} <= task.robot.allowed_contacts


def test_acm_decides_robot_self_pairs(tmp_path):
    base = RobotModel.builtin("arm6")
    names = {(base.pieces[a].body, base.pieces[b].body) for a, b in base.self_pairs}
    a, b = sorted(names)[0]
    acm = _acm([a, b], {frozenset((a, b))})
    task = _task(tmp_path, {"allowed_collision_matrix": acm})
    after = {
        (task.robot.pieces[i].body, task.robot.pieces[j].body) for i, j in task.robot.self_pairs
    }
    assert (a, b) not in after and len(after) == len(names) - 1
    # a pair the SRDF skips but the matrix marks as not allowed is checked
    joint = {p.body: p.joint for p in base.pieces}
    skipped = next(
        (x, y)
        for x in joint
        for y in joint
        if x < y and joint[x] != joint[y] and (x, y) not in names and (y, x) not in names
    )
    acm = _acm(list(skipped), set())
    task = _task(tmp_path, {"allowed_collision_matrix": acm})
    after = {
        (task.robot.pieces[i].body, task.robot.pieces[j].body) for i, j in task.robot.self_pairs
    }
    assert skipped in after or skipped[::-1] in after


@pytest.mark.parametrize(
    ("acm", "match"),
    [
        (
            {"entry_names": ["a", "b"], "entry_values": [[False, True], [False, False]]},
            r"not symmetric: 'a' - 'b' is True in row 0 but False in row 1",
        ),
        ({"entry_names": ["a", "b"], "entry_values": [[False, True]]}, r"expected 2 rows"),
        ({"entry_names": ["a"], "entry_values": [[1]]}, r"expected true or false, got 1"),
        ({"entry_names": ["a"], "entry_values": [{"enable": [False]}]}, r'unknown key "enable"'),
        ({"entry_names": ["a", "a"], "entry_values": [[False] * 2] * 2}, r"'a' is listed twice"),
        ({"default_entry_names": ["a"], "default_entry_values": []}, r"expected 1 booleans"),
        ({"entries": []}, r'unknown key "entries"'),
    ],
)
def test_bad_acms_are_refused(tmp_path, acm, match):
    with pytest.raises(InvalidInputError, match=match):
        load_scene(_write(tmp_path, _scene_doc(allowed_collision_matrix=acm)))


def test_an_acm_name_that_is_nothing_is_refused(tmp_path):
    acm = _acm(["wrist_1_link", "tabel"], {frozenset(("wrist_1_link", "tabel"))})
    with pytest.raises(InvalidInputError, match=r"entry 'tabel' names no link.*table, post"):
        _task(tmp_path, {"allowed_collision_matrix": acm})


# ---------------------------------------------------------------------- attached objects
def _attached(frame="tool0", pos=(0.0, 0.0, 0.1), size=(0.04, 0.04, 0.04), touch=(), oid="tool"):
    return {
        "link_name": "tool0",
        "object": _box(oid, size, pos, frame),
        "touch_links": list(touch),
        "weight": 0.2,
    }


def _tool0_at(q):
    return RobotModel.builtin("arm6").frame_pose(q, "tool0")


def test_an_attached_object_moves_with_its_link_and_blocks_the_start(tmp_path):
    T = _tool0_at(Q_NEAR)
    # a box 5 cm below the table top (in the world), attached to tool0 at Q_NEAR
    in_table = np.array([0.75, 0.0, 0.25])
    in_link = (np.linalg.inv(T) @ np.r_[in_table, 1.0])[:3]
    state = {"attached_collision_objects": [_attached(pos=in_link.tolist())]}
    task = _task(tmp_path, {"robot_state": state})
    checker = _checker(task)
    assert not checker.is_valid(Q_NEAR)
    d, pair = checker.closest_pair(Q_NEAR)
    assert pair == ("tool_0", "table") and d < 0
    # elsewhere the object has moved away with the link
    q_up = np.zeros(6)
    far = _tool0_at(q_up) @ np.r_[in_link, 1.0]
    assert np.linalg.norm(far[:3] - in_table) > 0.2


def test_an_attached_object_in_the_scene_frame_is_placed_with_the_scene_joint_state(tmp_path):
    names = list(RobotModel.builtin("arm6").joint_names)
    in_table = [0.75, 0.0, 0.25]
    state = {
        "joint_state": {"name": names, "position": Q_NEAR},
        "attached_collision_objects": [_attached(frame="world", pos=in_table)],
    }
    task = _task(tmp_path, {"robot_state": state})
    link_frame = _task(
        tmp_path,
        {
            "robot_state": {
                "attached_collision_objects": [
                    _attached(
                        pos=(np.linalg.inv(_tool0_at(Q_NEAR)) @ np.r_[in_table, 1.0])[:3].tolist()
                    )
                ]
            }
        },
    )
    # same place (the orientations differ: identity in the world vs in the link)
    a = task.robot.pieces[-1].T_joint_piece
    b = link_frame.robot.pieces[-1].T_joint_piece
    np.testing.assert_allclose(a[:3, 3], b[:3, 3], atol=1e-9)
    assert not _checker(task).is_valid(Q_NEAR)
    # without the joint values the pose cannot be placed
    state = {"attached_collision_objects": [_attached(frame="world", pos=in_table)]}
    with pytest.raises(InvalidInputError, match=r"placing it needs the robot's configuration"):
        _task(tmp_path, {"robot_state": state})


def test_touch_links_and_rigid_overlaps(tmp_path):
    # a box between the fingers overlaps them: refused unless they are touch links
    between = _attached(pos=(0.0, 0.0, 0.0), size=(0.12, 0.08, 0.05))
    with pytest.raises(PlanningError, match=r"attached object 'tool' \(on link 'tool0'\) overlaps"):
        _task(tmp_path, {"robot_state": {"attached_collision_objects": [between]}})
    ok = _attached(
        pos=(0.0, 0.0, 0.0), size=(0.12, 0.08, 0.05), touch=["finger_left", "finger_right"]
    )
    task = _task(tmp_path, {"robot_state": {"attached_collision_objects": [ok]}})
    assert [p.body for p in task.robot.pieces][-1] == "tool"
    # the held part attached in the MoveIt scene too: named as such
    checker_args = (task.robot, scene_obstacles(task.scene))
    with pytest.raises(PlanningError, match=r"if that object is the held part itself"):
        SafetyChecker(*checker_args, held_box())
    # an attached object far from the held one is checked against it without complaint
    away = _attached(pos=(0.0, 0.0, 0.3))
    task = _task(tmp_path, {"robot_state": {"attached_collision_objects": [away]}})
    assert SafetyChecker(task.robot, scene_obstacles(task.scene), held_box()).validity.n_pairs


def test_link_padding_applies_to_objects_attached_to_the_link(tmp_path):
    state = {"attached_collision_objects": [_attached(pos=(0.0, 0.0, 0.3))]}
    plain = _task(tmp_path, {"robot_state": state})
    padded = _task(
        tmp_path,
        {"robot_state": state, "link_padding": [{"link_name": "tool0", "padding": 0.01}]},
    )
    a = plain.robot.pieces[-1].piece.vertices
    b = padded.robot.pieces[-1].piece.vertices
    assert np.ptp(b, axis=0).min() >= np.ptp(a, axis=0).min() + 0.02 - 1e-9


@pytest.mark.parametrize(
    ("state", "match"),
    [
        (
            {
                "attached_collision_objects": [
                    {**_attached(), "object": {**_box("t", [0.1] * 3, [0] * 3), "header": {}}}
                ]
            },
            r"object.header.frame_id\" is needed",
        ),
        ({"attached_collision_objects": [{**_attached(), "colour": 1}]}, r'unknown key "colour"'),
        (
            {"attached_collision_objects": [_attached(oid="table")]},
            r'"table" is both a world object',
        ),
        (
            {"attached_collision_objects": [_attached(), _attached()]},
            r"duplicate attached object id",
        ),
        ({"attached_collision_objects": [{**_attached(), "weight": -1}]}, r"expected a weight"),
        ({"is_diff": True}, r"robot state diff"),
        ({"joint_states": {}}, r'unknown key "joint_states"'),
        (
            {"joint_state": {"name": ["a", "b"], "position": [0.0]}},
            r"2 names but \[0.0\]",
        ),
        (
            {
                "multi_dof_joint_state": {
                    "joint_names": ["virtual_joint"],
                    "transforms": [{"translation": [1, 0, 0], "rotation": [0, 0, 0, 1]}],
                }
            },
            r"virtual_joint places the robot's base away from the world origin",
        ),
    ],
)
def test_bad_robot_states_are_refused(tmp_path, state, match):
    with pytest.raises(InvalidInputError, match=match):
        load_scene(_write(tmp_path, _scene_doc(robot_state=state)))


def test_attached_object_names_are_checked_against_the_robot(tmp_path):
    bad_link = {**_attached(), "link_name": "hand"}
    with pytest.raises(InvalidInputError, match=r'"link_name" \'hand\' is not a link.*tool0'):
        _task(tmp_path, {"robot_state": {"attached_collision_objects": [bad_link]}})
    bad_touch = _attached(touch=["finger_middle"])
    with pytest.raises(InvalidInputError, match=r"touch_links\" names 'finger_middle'"):
        _task(tmp_path, {"robot_state": {"attached_collision_objects": [bad_touch]}})


# ---------------------------------------------------------------------- scene-only checks
def test_a_scene_only_load_names_the_robot_content_it_does_not_use(tmp_path):
    extra = {
        "link_padding": [{"link_name": "wrist_1_link", "padding": 0.01}],
        "allowed_collision_matrix": _acm(["a", "table"], {frozenset(("a", "table"))}),
        "robot_state": {"attached_collision_objects": [_attached()]},
    }
    path = _write(tmp_path, _scene_doc(**extra))
    with pytest.warns(SafeplanWarning, match=r"link_padding \(1 links\), allowed_collision_matrix, "
                      r"attached_collision_objects \(tool\) apply to the robot"):  # fmt: skip
        scene = load_scene(path)
    assert [o.name for o in scene.obstacles] == ["table", "post", "shelf", "floor"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_scene(path, with_robot=True)
    # a matrix that allows nothing changes no check without a robot: quiet
    quiet = _write(tmp_path, _scene_doc(allowed_collision_matrix=_acm(["a", "b"], set())), "q.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_scene(quiet).robot_content.collision_matrix.checked


def test_cli_check_prints_the_note_on_stderr(tmp_path):
    path = _write(tmp_path, _scene_doc(link_scale=[{"link_name": "x", "scale": 1.1}]))
    code = "from safeplan.cli import main; raise SystemExit(main())"
    run = subprocess.run(
        [sys.executable, "-c", code, "check", str(DATA / "box_scenario.json"), "--scene", path],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    notes = [line for line in run.stderr.splitlines() if "link_scale" in line]
    assert len(notes) == 1 and notes[0].startswith("warning: SafeplanWarning: ")
    assert "link_scale (1 links) applies to the robot and not to a check without one" in notes[0]


# ---------------------------------------------------------------------- refused scene content
def _octomap_scene(data):
    doc = _scene_doc()
    doc["world"]["octomap"] = {
        "header": {"frame_id": "world"},
        "origin": {"position": [0, 0, 0], "orientation": [0, 0, 0, 1]},
        "octomap": {"binary": True, "id": "OcTree", "resolution": 0.05, "data": data},
    }
    return doc


def test_a_non_empty_octomap_is_refused(tmp_path):
    with pytest.raises(InvalidInputError, match=r"world.octomap.*octomaps are not supported.*box"):
        load_scene(_write(tmp_path, _octomap_scene([0, 3, 17, 255])))
    assert load_scene(_write(tmp_path, _octomap_scene([]))).obstacles


def test_cli_exits_2_on_an_octomap(tmp_path, capsys):
    path = _write(tmp_path, _octomap_scene([1, 2, 3]))
    code = main(["check", str(DATA / "box_scenario.json"), "--scene", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and "octomaps are not supported" in err


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"is_diff": True}, r"a diff lists changes to a scene safeplan does not have"),
        ({"planning_frame": "world"}, r'unknown PlanningScene field "planning_frame"'),
        (
            {
                "fixed_frame_transforms": [
                    {
                        "header": {"frame_id": "elsewhere"},
                        "child_frame_id": "shelf_frame",
                        "transform": {"translation": [0, 0, 0], "rotation": [0, 0, 0, 1]},
                    }
                ]
            },
            r'"shelf_frame" is given relative to "elsewhere", not to the scene frame "world"',
        ),
        ({"world": {"collision_objects": _world(), "octomap": 3}}, r"expected an OctomapWithPose"),
    ],
)
def test_other_scene_fields_are_refused(tmp_path, change, match):
    doc = {**_scene_doc(), **change}
    with pytest.raises(InvalidInputError, match=match):
        scene_from_moveit(doc, tmp_path)


def test_every_shipped_and_cached_mbm_scene_still_loads():
    files = sorted(glob.glob(str(ROOT / "tests" / "data" / "**" / "*scene*.yaml"), recursive=True))
    cache = sorted(glob.glob(str(Path.home() / ".cache/safeplan/mbm/problems/*/scene*.yaml")))
    files += cache[::50]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SafeplanWarning)
        for f in files:
            assert load_scene(f, with_robot=True).obstacles


def test_mbm_collision_matrix_configures_the_panda():
    pytest.importorskip("pinocchio")
    cache = sorted(
        glob.glob(str(Path.home() / ".cache/safeplan/mbm/problems/box_panda/scene*.yaml"))
    )
    if not cache:
        pytest.skip("MotionBenchMaker problems not cached")
    try:
        panda = RobotModel.builtin("panda")
    except Exception as exc:  # the robots extra is optional
        pytest.skip(str(exc))
    scene = load_scene(cache[0], with_robot=True)
    robot = panda.with_scene(scene.robot_content)
    start, goal = read_motion_request(cache[0].replace("scene", "request"), robot.joint_names)
    bare = SafetyChecker(panda, scene_obstacles(scene))
    configured = SafetyChecker(robot, scene_obstacles(scene))
    for q in (start, goal):
        assert bare.is_valid(q) == configured.is_valid(q)


# ---------------------------------------------------------------------- MotionPlanRequest
REQUEST = ROOT / "tests" / "data" / "mbm" / "tabletop_panda" / "request0001.yaml"


def _request(tmp_path, change):
    doc = yaml.safe_load(REQUEST.read_text())
    change(doc)
    return _write(tmp_path, doc, "request.yaml")


def test_request_tolerances_are_honoured_by_the_exact_goal(tmp_path):
    def tolerances(doc):
        for c in doc["goal_constraints"][0]["joint_constraints"]:
            c.update(tolerance_above=1e-4, tolerance_below=0.0, weight=1.0)

    req = load_motion_request(_request(tmp_path, tolerances), PANDA_JOINTS)
    _, goal = read_motion_request(REQUEST, PANDA_JOINTS)
    np.testing.assert_array_equal(req.goal, goal)
    assert req.allowed_planning_time_s == 10.0 and req.planner_id == "RRTConnect"


def _set(path, value):
    def change(doc):
        node = doc
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value

    return change


GOAL = ["goal_constraints", 0, "joint_constraints"]


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (
            _set([*GOAL, 1, "joint_name"], "panda_joint1"),
            r"joint 'panda_joint1' is set twice in goal",
        ),
        (
            _set(["start_state", "joint_state", "name", 1], "panda_joint1"),
            r"joint 'panda_joint1' is set twice in start_state",
        ),
        (
            lambda d: d["goal_constraints"].append(copy.deepcopy(d["goal_constraints"][0])),
            r"2 goal constraints: MoveIt plans to any one of them",
        ),
        (
            _set([*GOAL, 0, "tolerance_above"], -0.1),
            r"tolerance_above\": expected a joint tolerance",
        ),
        (_set([*GOAL, 0, "tolerance_below"], "0.1"), r"tolerance_below\": expected a number"),
        (_set([*GOAL, 0, "weight"], -1), r"weight\": expected a joint tolerance"),
        (_set([*GOAL, 0, "tolerance"], 0.1), r'unknown key "tolerance"'),
        (
            _set(["goal_constraints", 0, "position_constraints"], [{"link_name": "panda_hand"}]),
            r"position_constraints are not supported: safeplan plans to a joint goal",
        ),
        (
            _set(["goal_constraints", 0, "orientation_constraints"], [{"link_name": "x"}]),
            r"orientation_constraints are not supported",
        ),
        (
            _set(["path_constraints"], {"joint_constraints": [{"joint_name": "panda_joint1"}]}),
            r"path constraints \(joint_constraints\) are not supported",
        ),
        (
            _set(["trajectory_constraints"], {"constraints": [{"name": "c"}]}),
            r"trajectory constraints are not supported",
        ),
        (_set(["reference_trajectories"], [{}]), r"reference trajectories are not supported"),
        (_set(["goal_tolerance"], 0.1), r'unknown MotionPlanRequest field "goal_tolerance"'),
        (
            _set(["start_state", "attached_collision_objects"], [{"link_name": "panda_hand"}]),
            r"attached objects in a request's start state are not supported",
        ),
        (
            _set([*GOAL, 0, "joint_name"], "panda_finger_joint1"),
            r"constrains joint\(s\) \['panda_finger_joint1'\] the robot model does not have",
        ),
        (_set(["allowed_planning_time"], -1), r"allowed_planning_time\": expected a time limit"),
        (_set(["num_planning_attempts"], 1.5), r"num_planning_attempts\": expected an integer"),
        (_set(["max_velocity_scaling_factor"], 2), r"expected a scaling factor in \[0, 1\]"),
        (_set(["planner_id"], 3), r"planner_id\": expected a name"),
        (_set(["goal_constraints"], []), r"missing or malformed: 'goal_constraints'"),
        (
            _set(
                ["start_state", "multi_dof_joint_state"],
                {"joint_names": ["v"], "transforms": [{"translation": [0, 0, 1]}]},
            ),
            r"v places the robot's base away from the world origin",
        ),
        (
            _set(["workspace_parameters"], {"min_corner": [0, 0], "max_corner": [1, 1, 1]}),
            r"min_corner\": expected 3 numbers",
        ),
    ],
)
def test_request_content_is_used_or_refused(tmp_path, change, match):
    with pytest.raises(InvalidInputError, match=match):
        read_motion_request(_request(tmp_path, change), PANDA_JOINTS)


def test_every_shipped_and_cached_mbm_request_loads():
    files = sorted(glob.glob(str(ROOT / "tests" / "data" / "**" / "request*.yaml"), recursive=True))
    cache = sorted(glob.glob(str(Path.home() / ".cache/safeplan/mbm/problems/*/request*.yaml")))
    for f in files + cache[::10]:
        req = load_motion_request(f, PANDA_JOINTS)
        assert req.start.shape == req.goal.shape == (7,)


def test_allowed_planning_time_is_the_task_time_limit_unless_the_task_gives_one(tmp_path):
    names = list(RobotModel.builtin("arm6").joint_names)
    req = {
        "start_state": {"joint_state": {"name": names, "position": Q_NEAR}},
        "goal_constraints": [
            {
                "joint_constraints": [
                    {
                        "joint_name": n,
                        "position": v,
                        "tolerance_above": 1e-4,
                        "tolerance_below": 1e-4,
                    }
                    for n, v in zip(names, Q_NEAR, strict=True)
                ]
            }
        ],
        "allowed_planning_time": 3.5,
        "planner_id": "RRTConnectkConfigDefault",
    }
    _write(tmp_path, req, "request.yaml")
    doc = {"robot": {"builtin": "arm6"}, "request": "request.yaml"}
    _write(tmp_path, doc, "task.yaml")
    task = load_task(tmp_path / "task.yaml")
    assert task.time_limit_s == 3.5
    np.testing.assert_allclose(task.goal, Q_NEAR)
    _write(tmp_path, {**doc, "time_limit": 2}, "task.yaml")
    assert load_task(tmp_path / "task.yaml").time_limit_s == 2.0


def test_plan_refuses_a_start_the_padded_link_makes_touch_the_table(tmp_path):
    from safeplan.pipeline import run_task

    goal = [0.0, -0.5, 0.5, 0.0, 0.0, 0.0]
    clear = _task(tmp_path, goal=goal, time_limit=2)
    assert _checker(clear).is_valid(Q_NEAR) and _checker(clear).is_valid(goal)
    padded = _task(
        tmp_path,
        {"link_padding": [{"link_name": "wrist_1_link", "padding": 0.03}]},
        goal=goal,
        time_limit=2,
    )
    run = run_task(padded)
    assert run.result.status.value == "invalid_start"
    assert run.checker.robot is padded.robot


def test_base_bodies_are_checked_once_where_the_scene_says_so(tmp_path):
    pedestal = _box("pedestal", [0.4, 0.4, 0.1], [0.0, 0.0, 0.02])
    world = {"world": {"collision_objects": [*_world(), pedestal]}}
    # the base resting on its pedestal: not checked, as before
    task = _task(tmp_path, world)
    assert _checker(task).is_valid(Q_NEAR)
    # the matrix says base_link and the pedestal must not touch: refused at once
    acm = _acm(["base_link", "pedestal"], set())
    task = _task(tmp_path, {**world, "allowed_collision_matrix": acm})
    with pytest.raises(PlanningError, match=r"link 'base_link' .* overlaps obstacle 'pedestal'"):
        _checker(task)
    # an object attached to the base is checked against the scene, unless allowed
    on_base = {**_attached(pos=(0.15, 0.0, 0.05)), "link_name": "base_link"}
    on_base["object"]["header"]["frame_id"] = "base_link"
    state = {"robot_state": {"attached_collision_objects": [on_base]}}
    task = _task(tmp_path, {**world, **state})
    with pytest.raises(PlanningError, match=r"attached collision object 'tool' .* 'pedestal'"):
        _checker(task)
    allow = _acm(["tool", "pedestal"], {frozenset(("tool", "pedestal"))})
    task = _task(tmp_path, {**world, **state, "allowed_collision_matrix": allow})
    assert _checker(task).is_valid(Q_NEAR)
