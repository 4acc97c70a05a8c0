import importlib.metadata
import importlib.util

import numpy as np
import pytest

from safeplan.errors import InvalidInputError, MissingExtraError, PlanningError
from safeplan.planning import RobotModel, SafetyChecker, builtin_robot
from safeplan.planning import robots as robots_mod


def has_example_robot_data() -> bool:
    try:
        importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return False
    return True


def test_arm6_files_and_model():
    urdf, srdf = builtin_robot("arm6")
    assert urdf.is_file() and srdf.is_file()
    robot = RobotModel.builtin("arm6")
    assert robot.dof == 6
    assert robot.joint_names == (
        "shoulder_pan",
        "shoulder_lift",
        "elbow",
        "wrist_1",
        "wrist_2",
        "wrist_3",
    )
    for link in ("tool0", "finger_left", "finger_right", "gripper_base"):
        assert link in robot.link_names
    np.testing.assert_allclose(robot.lower, [-2.9, -2.0, -2.6, -2.9, -2.1, -2.9])
    T = robot.frame_pose(np.zeros(6), "tool0")
    np.testing.assert_allclose(T[:3, 3], [0.0, 0.0, 1.225], atol=1e-12)
    # stretched sideways: reach 0.925 m from the shoulder axis
    T = robot.frame_pose([0.0, np.pi / 2, 0, 0, 0, 0], "tool0")
    np.testing.assert_allclose(T[:3, 3], [0.925, 0.0, 0.30], atol=1e-12)
    assert SafetyChecker(robot).is_valid(np.zeros(6))


def test_srdf_removes_adjacent_pairs():
    urdf, srdf = builtin_robot("arm6")
    with_srdf = RobotModel.from_urdf(urdf, srdf)
    without = RobotModel.from_urdf(urdf)
    assert len(with_srdf.self_pairs) < len(without.self_pairs)
    names = {(with_srdf.pieces[a].link, with_srdf.pieces[b].link) for a, b in with_srdf.self_pairs}
    assert ("base_link", "shoulder_link") not in names
    assert ("base_link", "upper_arm_link") in names
    # adjacent links touch by design: without the SRDF the home pose is in self-collision
    assert not SafetyChecker(without).is_valid(np.zeros(6))


def test_unknown_builtin():
    with pytest.raises(InvalidInputError, match=r"unknown built-in robot 'ur5'.*arm6, panda"):
        builtin_robot("ur5")


def test_panda_missing_extra(monkeypatch):
    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(robots_mod.importlib.metadata, "distribution", missing)
    with pytest.raises(MissingExtraError, match=r"Panda.*safeplan\[robots\]"):
        builtin_robot("panda")


@pytest.mark.skipif(not has_example_robot_data(), reason="extra 'robots' not installed")
def test_panda():
    robot = RobotModel.builtin("panda")
    assert robot.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    for link in ("panda_link0", "panda_link8", "panda_hand", "panda_hand_tcp", "panda_leftfinger"):
        assert link in robot.link_names
    assert all(p.piece.vertices is not None for p in robot.pieces)  # meshes -> hulls
    ready = [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
    assert SafetyChecker(robot).is_valid(ready)


def test_malformed_and_missing_files(tmp_path):
    with pytest.raises(PlanningError, match=r"not found"):
        RobotModel.from_urdf(tmp_path / "nope.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(PlanningError, match=r"cannot load robot URDF"):
        RobotModel.from_urdf(bad)
    urdf, _ = builtin_robot("arm6")
    with pytest.raises(PlanningError, match=r"SRDF not found"):
        RobotModel.from_urdf(urdf, tmp_path / "nope.srdf")
    with pytest.raises(PlanningError, match=r"cannot lock joint 'nope'"):
        RobotModel.from_urdf(urdf, locked_joints={"nope": 0.0})


def _one_joint_urdf(joint: str, geometry: str) -> str:
    return f"""<robot name="one">
  <link name="base"/>
  <joint name="j" type="{joint}"><parent link="base"/><child link="l"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <link name="l"><collision><origin xyz="0.2 0 0"/><geometry>{geometry}</geometry>
  </collision></link>
</robot>"""


def test_continuous_joint_is_rejected(tmp_path):
    f = tmp_path / "c.urdf"
    f.write_text(_one_joint_urdf("continuous", '<box size="0.1 0.1 0.1"/>'))
    with pytest.raises(PlanningError, match=r"joint 'j'.*not supported"):
        RobotModel.from_urdf(f)


@pytest.mark.skipif(importlib.util.find_spec("trimesh") is None, reason="trimesh missing")
def test_relative_mesh_becomes_convex_hull(tmp_path):
    import trimesh

    (tmp_path / "meshes").mkdir()
    trimesh.creation.icosphere(subdivisions=1, radius=0.05).export(tmp_path / "meshes" / "ball.stl")
    f = tmp_path / "m.urdf"
    f.write_text(_one_joint_urdf("revolute", '<mesh filename="meshes/ball.stl" scale="2 1 1"/>'))
    robot = RobotModel.from_urdf(f)  # relative path, resolved against the URDF's folder
    (piece,) = robot.pieces
    v = piece.piece.vertices
    np.testing.assert_allclose(v.max(axis=0), [0.1, 0.05, 0.05], atol=1e-9)
    assert len(v) == 42  # all icosphere vertices are on the hull
    np.testing.assert_allclose(piece.T_joint_piece[:3, 3], [0.2, 0.0, 0.0])
