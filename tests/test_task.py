"""Task files: loading, MoveIt motion requests, and every error path."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import yaml

from safeplan.cli.demo_cmd import demo_task_path
from safeplan.errors import InvalidInputError, PlanningError, SafeplanError
from safeplan.io import load_task, read_motion_request


@pytest.fixture
def demo_dir(tmp_path):
    src = demo_task_path().parent
    for f in src.iterdir():
        shutil.copy(f, tmp_path / f.name)
    return tmp_path


def _write(d, doc, name="task.yaml"):
    p = d / name
    p.write_text(yaml.safe_dump(doc))
    return p


def _demo_doc(d):
    return yaml.safe_load((d / "task.yaml").read_text())


def test_demo_task_loads(demo_dir):
    task = load_task(demo_dir / "task.yaml")
    assert task.robot.dof == 6 and task.grasp.link == "tool0"
    assert task.inflation == "swept" and len(task.scene.obstacles) == 6


def test_request_yaml_sets_start_and_goal_by_name_ignoring_extra_joints(demo_dir):
    task = load_task(demo_dir / "task.yaml")
    names = list(task.robot.joint_names)
    req = {
        "start_state": {
            "joint_state": {
                "name": [*reversed(names), "finger_joint1"],
                "position": [*reversed([float(v) for v in task.start]), 0.04],
            }
        },
        "goal_constraints": [
            {
                "joint_constraints": [
                    {"joint_name": n, "position": float(v)}
                    for n, v in zip(names, task.goal, strict=True)
                ]
            }
        ],
    }
    (demo_dir / "request.yaml").write_text(yaml.safe_dump(req))
    doc = _demo_doc(demo_dir)
    del doc["start"], doc["goal"]
    doc["request"] = "request.yaml"
    t2 = load_task(_write(demo_dir, doc, "t2.yaml"))
    np.testing.assert_allclose(t2.start, task.start)
    np.testing.assert_allclose(t2.goal, task.goal)
    req["goal_constraints"][0]["joint_constraints"].pop()
    (demo_dir / "request.yaml").write_text(yaml.safe_dump(req))
    with pytest.raises(InvalidInputError, match=r"goal_constraints\[0\] does not set joint"):
        read_motion_request(demo_dir / "request.yaml", names)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"bogus": 1}, r'unknown field "bogus"'),
        ({"robot": None}, 'field "robot"'),
        ({"inflation": "huge"}, r"unknown inflation 'huge'"),
        ({"start": [0, 0, 0]}, r"start"),
        ({"goal": [0, 0, 0, 0, 0, float("nan")]}, r"goal"),
        ({"time_limit": -1}, r'field "time_limit"'),
        ({"seed": 0}, r'field "seed"'),
        ({"robot": {"builtin": "nosuchbot"}}, r"nosuchbot"),
        ({"scene": "missing_scene.yaml"}, r"file not found"),
    ],
)
def test_task_errors_name_the_field(demo_dir, change, match):
    doc = {**_demo_doc(demo_dir), **change}
    with pytest.raises(SafeplanError, match=match):
        load_task(_write(demo_dir, doc))


def test_grasp_errors(demo_dir):
    doc = _demo_doc(demo_dir)
    bad = {**doc, "grasp": {**doc["grasp"], "link": "no_such_link"}}
    with pytest.raises(SafeplanError, match="no_such_link"):
        load_task(_write(demo_dir, bad))
    bad = {**doc, "grasp": {**doc["grasp"], "touching": ["ghost_finger"]}}
    with pytest.raises(InvalidInputError, match=r"unknown link\(s\) \['ghost_finger'\]"):
        load_task(_write(demo_dir, bad))
    scen = json.loads((demo_dir / "contacts.json").read_text())
    scen["frame"] = "wrist_3_link"
    (demo_dir / "contacts.json").write_text(json.dumps(scen))
    with pytest.raises(InvalidInputError, match=r"frame 'wrist_3_link'.*held by 'tool0'"):
        load_task(_write(demo_dir, doc))


def test_malformed_task_file_and_urdf(demo_dir):
    p = demo_dir / "broken.yaml"
    p.write_text("robot: {builtin: arm6\nstart: [")
    with pytest.raises(InvalidInputError, match="malformed YAML"):
        load_task(p)
    (demo_dir / "bad.urdf").write_text("<robot name='x'><link name='a'></robot")
    doc = {**_demo_doc(demo_dir), "robot": {"urdf": "bad.urdf"}}
    with pytest.raises((PlanningError, InvalidInputError), match=r"bad\.urdf"):
        load_task(_write(demo_dir, doc))


def test_a_mistyped_grasp_link_is_named_before_any_frame_check(tmp_path):
    # the demo's sensing file names frame tool0: the typo, not the frame, is the culprit
    from pathlib import Path

    from safeplan.errors import InvalidInputError
    from safeplan.io import load_task

    demo = Path(__file__).resolve().parents[1] / "safeplan" / "data" / "demo"
    text = (demo / "task.yaml").read_text().replace("link: tool0", "link: tool_0")
    text = text.replace("scene: scene.yaml", f"scene: {demo / 'scene.yaml'}")
    text = text.replace("sensing: contacts.json", f"sensing: {demo / 'contacts.json'}")
    path = tmp_path / "task.yaml"
    path.write_text(text)
    with pytest.raises(InvalidInputError, match=r"grasp.link.*no link or frame 'tool_0'"):
        load_task(path)


def test_joint_limits_narrow_the_robot_and_are_checked(demo_dir):
    doc = _demo_doc(demo_dir)
    base = load_task(_write(demo_dir, doc))
    names = base.robot.joint_names
    doc["joint_limits"] = {names[0]: [-1.0, 2.0], names[5]: [-2.8, 2.8]}
    task = load_task(_write(demo_dir, doc))
    assert task.robot.lower[0] == -1.0 and task.robot.upper[0] == 2.0
    assert task.robot.lower[5] == -2.8 and task.robot.upper[5] == 2.8
    np.testing.assert_array_equal(task.robot.lower[1:5], base.robot.lower[1:5])
    # the planner sees the narrowed limits: a goal outside them is refused
    assert "outside its limits" in (task.robot.limit_violation([2.5, 0, 0, 0, 0, 0]) or "")


@pytest.mark.parametrize(
    ("limits", "match"),
    [
        ({"no_such_joint": [0, 1]}, r'joint_limits.no_such_joint".*unknown joint'),
        ({"J0": [1.0, 0.5]}, r"must be below upper"),
        ({"J0": [-100.0, 0.5]}, r"widens the URDF's limits"),
        ({"J0": [0.0]}, r'joint_limits\.\w+": expected \[lower, upper\]'),
        ({"J0": ["a", 1]}, r"not a number"),
        ([1, 2], r'field "joint_limits"'),
    ],
)
def test_bad_joint_limits_name_the_field(demo_dir, limits, match):
    doc = _demo_doc(demo_dir)
    names = load_task(_write(demo_dir, doc)).robot.joint_names
    if isinstance(limits, dict) and "J0" in limits:
        limits = {names[0]: limits["J0"]}
    doc["joint_limits"] = limits
    with pytest.raises(SafeplanError, match=match):
        load_task(_write(demo_dir, doc))


def test_with_joint_limits_checks_its_input_from_the_api(demo_dir):
    robot = load_task(demo_dir / "task.yaml").robot
    name = robot.joint_names[0]
    with pytest.raises(InvalidInputError, match=rf'joint_limits.{name}".*\[lower, upper\]'):
        robot.with_joint_limits({name: [0.0, 0.5, 1.0]})
    with pytest.raises(InvalidInputError, match="must be finite"):
        robot.with_joint_limits({name: [float("nan"), 0.5]})
    assert robot.with_joint_limits({}) is robot


@pytest.mark.parametrize("frame", ["tool0", "wrist_2_link"])
def test_a_scene_in_a_moving_robot_frame_is_refused(demo_dir, frame):
    """A scene whose frame is a moving link would be read as world coordinates: refused."""
    scene = yaml.safe_load((demo_dir / "scene.yaml").read_text())
    scene["frame"] = frame
    (demo_dir / "scene.yaml").write_text(yaml.safe_dump(scene))
    with pytest.raises(InvalidInputError, match=f'scene.*frame "{frame}" is a link of robot'):
        load_task(demo_dir / "task.yaml")


@pytest.mark.parametrize("frame", ["world", "base_link", "map"])
def test_a_scene_in_the_world_frame_or_the_root_link_is_taken(demo_dir, frame):
    scene = yaml.safe_load((demo_dir / "scene.yaml").read_text())
    scene["frame"] = frame
    (demo_dir / "scene.yaml").write_text(yaml.safe_dump(scene))
    assert load_task(demo_dir / "task.yaml").scene.frame == frame


def test_the_checker_refuses_a_scene_in_a_moving_frame(demo_dir):
    from dataclasses import replace

    from safeplan.planning import SafetyChecker

    task = load_task(demo_dir / "task.yaml")
    with pytest.raises(InvalidInputError, match='frame "tool0" is a link'):
        SafetyChecker(task.robot, replace(task.scene, frame="tool0"))
