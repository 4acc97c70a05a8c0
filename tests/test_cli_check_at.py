"""``safeplan check TASK --at ...``: the held object placed by forward kinematics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from safeplan.cli import main
from safeplan.io.files import read_document
from safeplan.planning.robot_model import RobotModel

TASKS = Path(__file__).resolve().parents[1] / "safeplan" / "data" / "tasks"
DIVIDER = TASKS / "divider.yaml"
BOX = np.array([0.12, 0.08, 0.05])


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _task_with_scene(tmp_path: Path, obstacles: list[dict], **changes) -> Path:
    doc = dict(read_document(DIVIDER))
    doc["scene"] = {"frame": "world", "obstacles": obstacles}
    doc["grasp"] = dict(doc["grasp"])
    doc["grasp"]["sensing"] = str((TASKS / doc["grasp"]["sensing"]).resolve())
    doc.update(changes)
    path = tmp_path / "task.json"
    path.write_text(json.dumps(doc))
    return path


def _object_pose(capsys, task: Path, *at) -> np.ndarray:
    _, out, _ = _run(capsys, "check", task, "--at", *at, "--json")
    doc = json.loads(out)
    T = np.eye(4)
    T[:3, :3] = doc["object_pose_in_world"]["rotation"]
    T[:3, 3] = doc["object_pose_in_world"]["position"]
    return T


def test_start_and_goal_are_safe_and_the_object_follows_forward_kinematics(capsys):
    doc = read_document(DIVIDER)
    robot = RobotModel.builtin("arm6")
    for which in ("start", "goal"):
        code, out, err = _run(capsys, "check", DIVIDER, "--at", which, "--json")
        assert code == 0, err
        rep = json.loads(out)
        assert rep["safe"] is True and rep["robot"]["ok"] is True
        assert rep["configuration"]["q"] == pytest.approx(doc[which])
        # the object's pose is the link's pose (Pinocchio FK) times the nominal grasp
        T_link = robot.frame_pose(np.array(doc[which], float), "tool0")
        T_obj = np.eye(4)
        T_obj[:3, :3] = rep["object_pose_in_world"]["rotation"]
        T_obj[:3, 3] = rep["object_pose_in_world"]["position"]
        T_link_obj = np.linalg.inv(T_link) @ T_obj
        # the held box sits a few centimetres from the flange, not at the world origin
        assert 0.0 < np.linalg.norm(T_link_obj[:3, 3]) < 0.3
        assert {o["name"] for o in rep["object"]["obstacles"]} >= {"table", "divider"}
    code, out, _ = _run(capsys, "check", DIVIDER, "--at", "start")
    assert code == 0
    assert "robot: links vs scene: clear" in out and "verdict: SAFE" in out


def test_an_obstacle_through_the_held_object_is_colliding(capsys, tmp_path):
    probe = _task_with_scene(tmp_path, [{"name": "far", "sphere": {"radius": 0.01},
                                         "position": [5, 5, 5]}])  # fmt: skip
    T = _object_pose(capsys, probe, "start")
    task = _task_with_scene(
        tmp_path,
        [{"name": "post", "box": {"size": [0.02, 0.02, 0.02]}, "position": T[:3, 3].tolist()}],
    )
    code, out, _ = _run(capsys, "check", task, "--at", "start")
    assert code == 1
    assert "post" in out and "colliding" in out
    assert "verdict: UNSAFE" in out and "held object colliding" in out


def test_a_plate_inside_the_margin_is_not_proven_safe(capsys, tmp_path):
    probe = _task_with_scene(tmp_path, [{"name": "far", "sphere": {"radius": 0.01},
                                         "position": [5, 5, 5]}])  # fmt: skip
    T = _object_pose(capsys, probe, "start")
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    world = (T[:3, :3] @ (0.5 * BOX * corners).T).T + T[:3, 3]
    low = world[np.argmin(world[:, 2])]
    # a small plate under the lowest corner, 0.2 mm below it: nominally clear, but the
    # pose uncertainty (about 1 mm) can bring the corner onto it
    plate = {"name": "plate", "box": {"size": [0.004, 0.004, 0.002]},
             "position": [low[0], low[1], low[2] - 0.0002 - 0.001]}  # fmt: skip
    task = _task_with_scene(tmp_path, [plate])
    code, out, err = _run(capsys, "check", task, "--at", "start", "--json")
    assert code == 1, err
    rep = json.loads(out)
    (ob,) = rep["object"]["obstacles"]
    assert ob["status"] == "unsafe" and 0.0 < ob["distance_m"] < ob["margin_m"]


def test_a_link_in_an_obstacle_is_reported(capsys, tmp_path):
    robot = RobotModel.builtin("arm6")
    q = np.array(read_document(DIVIDER)["start"], float)
    elbow = robot.frame_pose(q, robot.link_names[3])[:3, 3]
    pillar = {"name": "pillar", "box": {"size": [0.05, 0.05, 0.05]}, "position": elbow.tolist()}
    task = _task_with_scene(tmp_path, [pillar])
    code, out, _ = _run(capsys, "check", task, "--at", "start")
    assert code == 1
    assert "robot: links vs scene: COLLIDING" in out and "pillar" in out
    assert "links vs scene overlap" in out


def test_joint_values_and_limits(capsys):
    robot = RobotModel.builtin("arm6")
    code, out, _ = _run(capsys, "check", DIVIDER, "--at", *([0.0] * robot.dof))
    assert code == 0 and "configuration given by --at" in out
    over = [0.0] * robot.dof
    over[0] = robot.joints[0].upper + 0.5
    code, out, _ = _run(capsys, "check", DIVIDER, "--at", *over)
    assert code == 1 and f"joint {robot.joints[0].name!r}" in out and "outside its limits" in out


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--at", "1", "2"], "2 joint value\\(s\\) given; robot 'arm6' has 6"),
        (["--at", "middle"], "'middle' is not a number: give 'start', 'goal' or 6"),
        (["--at", "nan", "0", "0", "0", "0", "0"], "--at"),
        (["--at", "start", "--pose", "0", "0", "0", "0", "0", "0", "1"], "--pose places"),
    ],
)
def test_bad_at_arguments_are_input_errors(capsys, argv, match):
    code, _, err = _run(capsys, "check", DIVIDER, *argv)
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    import re

    assert re.search(match, err), err


def test_a_task_file_without_at_points_to_it(capsys):
    code, _, err = _run(capsys, "check", DIVIDER, "--scene", TASKS / "divider.scene.yaml")
    assert code == 2 and "this is a task file" in err and "--at start" in err
    code, _, err = _run(capsys, "check", DIVIDER)
    assert code == 2 and "--scene SCENE is required" in err


def test_a_task_without_scene_needs_one(capsys, tmp_path):
    doc = dict(read_document(DIVIDER))
    del doc["scene"]
    doc["grasp"] = dict(doc["grasp"])
    doc["grasp"]["sensing"] = str((TASKS / doc["grasp"]["sensing"]).resolve())
    path = tmp_path / "noscene.json"
    path.write_text(json.dumps(doc))
    code, _, err = _run(capsys, "check", path, "--at", "start")
    assert code == 2 and "the task has no scene" in err
    scene = TASKS / "divider.scene.yaml"
    code, out, _ = _run(capsys, "check", path, "--at", "start", "--scene", scene)
    assert code == 0 and "verdict: SAFE" in out


def test_a_replacement_moveit_scene_configures_the_robot(capsys, tmp_path):
    """``--scene`` with MoveIt link padding: the padded link is checked, not the bare one."""
    robot = RobotModel.builtin("arm6")

    def scene(link: str, padding: float) -> Path:
        text = (
            "world:\n"
            "  collision_objects:\n"
            "    - id: table\n"
            "      header: {frame_id: world}\n"
            "      primitives: [{type: 1, dimensions: [0.6, 1.0, 0.4]}]\n"
            "      primitive_poses: [{position: [0.65, 0.0, 0.2], orientation: [0, 0, 0, 1]}]\n"
            f"link_padding:\n  - {{link_name: {link}, padding: {padding}}}\n"
        )
        path = tmp_path / f"scene_{padding}.yaml"
        path.write_text(text)
        return path

    base = scene(robot.link_names[-1], 0.0)
    code, out, err = _run(capsys, "check", DIVIDER, "--at", "start", "--scene", base, "--json")
    assert code == 0, err
    closest = json.loads(out)["robot"]["groups"]["links vs scene"]
    gap, body = closest["distance_m"], closest["bodies"][0]
    link = next(n for n in sorted(robot.link_names, key=len, reverse=True) if body.startswith(n))
    assert 0.0 < gap < 0.2
    padded = scene(link, gap + 0.01)
    code, out, err = _run(capsys, "check", DIVIDER, "--at", "start", "--scene", padded)
    assert code == 1, err
    assert "robot: links vs scene: COLLIDING" in out
