"""``safeplan check TASK --at start|goal|J1 J2 ...``: a held part where the robot holds it.

The task's robot, grasp and scene (``--scene`` replaces the scene). At the configuration
``q`` the held object's nominal pose in the world is ``T_world_link(q) @ T_link_object``
(forward kinematics by Pinocchio); its clearance to every obstacle is proven for every
pose of the grasp's pose polytope exactly as in ``safeplan check SCENARIO``. The robot is
checked at ``q`` as the planner checks a state: joint limits, links against the scene and
against each other (the robot's self-collision pairs), and the held object, grown by its
margins for the task's inflation mode, against every link it may not touch. The verdict
is SAFE only when all of these hold.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass

import numpy as np

from safeplan.cli.output import (
    guarantee_json,
    guarantee_line,
    method_of,
    print_json,
    sensed_json,
    sensed_lines,
)
from safeplan.errors import InvalidInputError

__all__ = ["RobotCheck", "parse_configuration", "robot_check", "run_at"]


@dataclass(frozen=True)
class RobotCheck:
    """The robot's own checks at one configuration.

    Attributes:
        limit_violation: a message naming a joint outside its limits, or None.
        groups: per group (``"links vs scene"``, ``"links vs links"``, ``"held object vs
            links"``): ``(distance_m, body_a, body_b)`` of its closest checked pair, or
            None when the group has no pair.
    """

    limit_violation: str | None
    groups: dict

    @property
    def ok(self) -> bool:
        """True when the configuration is within the limits and no checked pair overlaps."""
        return self.limit_violation is None and all(
            g is None or g[0] > 0.0 for g in self.groups.values()
        )


def parse_configuration(values: list[str], task) -> tuple[np.ndarray, str]:
    """The configuration named by ``--at`` values and a label for the output.

    Raises:
        InvalidInputError: neither ``start``/``goal`` nor ``dof`` numbers.
    """
    from safeplan.io.values import JOINT_VALUE, read_vector

    robot = task.robot
    if len(values) == 1 and values[0] in ("start", "goal"):
        q = task.start if values[0] == "start" else task.goal
        return np.asarray(q, float), f"the task's {values[0]} configuration"
    names = ", ".join(robot.joint_names)
    nums = []
    for i, v in enumerate(values):
        try:
            nums.append(float(v))
        except ValueError:
            raise InvalidInputError(
                f"value {i + 1} {v!r} is not a number: give 'start', 'goal' or "
                f"{robot.dof} joint values ({names})",
                where="--at",
            ) from None
    if len(nums) != robot.dof:
        raise InvalidInputError(
            f"{len(nums)} joint value(s) given; robot {robot.name!r} has {robot.dof} "
            f"({names}), or give 'start' or 'goal'",
            where="--at",
        )
    q = read_vector(nums, robot.dof, "--at", JOINT_VALUE, what="joint values")
    q = robot.configuration(q, where="--at")
    return q, "the configuration given by --at"


def robot_check(checker, q: np.ndarray) -> RobotCheck:
    """Joint limits and the closest pair of every checked group at ``q``.

    Args:
        checker: a :class:`~safeplan.planning.hook.SafetyChecker` (with the held object
            attached, grown as the planner grows it, or none).
        q: (dof,) configuration.
    """
    from safeplan.planning.validity import ATTACHED_NAME

    why = checker.robot.limit_violation(q)
    v = checker.validity
    state = v.state(q)
    pairs = list(range(v.n_pairs))
    dists = v.distances(state, pairs) if pairs else []
    groups: dict = {"links vs scene": None, "links vs links": None}
    if v.attached is not None:
        groups["held object vs links"] = None
    for p, d in zip(pairs, dists, strict=True):
        a, b = v.pair_label(p)
        obstacle = v.pair_b[p] >= len(v.body_names)
        held = a.startswith(ATTACHED_NAME) or b.startswith(ATTACHED_NAME)
        if held and obstacle:
            continue  # the held object against the scene: the clearance table proves it
        key = "held object vs links" if held else "links vs scene" if obstacle else "links vs links"
        if groups[key] is None or d < groups[key][0]:
            groups[key] = (float(d), a, b)
    return RobotCheck(why, groups)


def _words(name: str) -> str:
    from safeplan.planning.validity import ATTACHED_NAME

    return "held object (grown)" if name.startswith(ATTACHED_NAME) else name


def _robot_lines(rc: RobotCheck) -> list[str]:
    out = [f"joint limits: {'within' if rc.limit_violation is None else rc.limit_violation}"]
    for key, g in rc.groups.items():
        if g is None:
            out.append(f"{key}: no pair checked")
            continue
        d, a, b = g
        state = "clear" if d > 0.0 else "COLLIDING"
        out.append(
            f"{key}: {state}, closest {_words(a)} - {_words(b)} at {1e3 * d:.3f} mm"
            if np.isfinite(d)
            else f"{key}: clear"
        )
    return out


def _robot_json(rc: RobotCheck) -> dict:
    doc: dict = {"ok": rc.ok, "limit_violation": rc.limit_violation, "groups": {}}
    for key, g in rc.groups.items():
        doc["groups"][key] = (
            None if g is None else {"distance_m": g[0], "bodies": [_words(g[1]), _words(g[2])]}
        )
    return doc


def run_at(args: argparse.Namespace) -> int:
    """``check TASK --at ...``: print the report; 0 when safe, 1 otherwise."""
    from safeplan.collision import check_clearance, load_scene
    from safeplan.io import load_task
    from safeplan.pipeline import prepare_grasp
    from safeplan.planning.hook import SafetyChecker

    if args.pose is not None:
        raise InvalidInputError(
            "--pose places a scenario's frame; with --at the robot's forward kinematics "
            "places the held object",
            where="check",
        )
    task = load_task(args.scenario)
    q, label = parse_configuration(args.at, task)
    scene = task.scene
    if args.scene is not None:
        scene = load_scene(args.scene, package_dirs=args.package_dir, with_robot=True)
        # the robot as this scene configures it (MoveIt link padding, allowed pairs, ...)
        task = dataclasses.replace(task, robot=task.robot.base.with_scene(scene.robot_content))
    if scene is None:
        raise InvalidInputError(
            "the task has no scene: give one with --scene SCENE", where=args.scenario
        )
    method = method_of(args) or task.method
    grasp = None
    if task.grasp is not None:
        grasp = prepare_grasp(task.grasp, task.inflation, method)
    # robot links against sensed obstacles inflated as the planner inflates them
    from safeplan.cli.output import kernel_notice

    kernel_notice()
    checker = SafetyChecker(
        task.robot,
        scene.with_inflation(task.inflation),
        grasp.attached if grasp is not None else None,
    )
    rc = robot_check(checker, q)
    report = None
    if grasp is not None:
        assert task.grasp is not None  # grasp was prepared from it
        T_world_link = task.robot.frame_pose(q, task.grasp.link)
        T_world_object = T_world_link @ grasp.bounds.nominal.homogeneous()
        report = check_clearance(grasp.margins, T_world_object, scene)
    safe = rc.ok and (report is None or report.safe)
    frames = {
        "scene": scene.frame,
        "note": f'scene frame "{scene.frame}" is the robot\'s world frame (as in plan); '
        f'the held object is placed by link "{task.grasp.link}"'
        if task.grasp is not None
        else f'scene frame "{scene.frame}" is the robot\'s world frame (as in plan)',
    }
    if args.json:
        doc: dict = {
            "safe": bool(safe),
            "configuration": {"joint_names": list(task.robot.joint_names), "q": q.tolist()},
            "robot": _robot_json(rc),
            "frames": frames,
            "inflation": task.inflation,
            "sensed_obstacles": sensed_json(scene),
        }
        if report is not None:
            assert grasp is not None  # a report exists only with a grasp
            doc["object"] = {**report.as_dict(), **guarantee_json(grasp.margins.polytope)}
            doc["object_pose_in_world"] = {
                "position": T_world_object[:3, 3].tolist(),
                "rotation": T_world_object[:3, :3].tolist(),
            }
        print_json(doc)
        return 0 if safe else 1
    from safeplan.cli.check_cmd import print_obstacle_table

    print(f"task: {args.scenario} (robot {task.robot.name}, {task.robot.dof} joints)")
    print(f"at: {label}: " + " ".join(f"{v:.6g}" for v in q))
    print(f"scene: {len(scene.obstacles)} obstacles, frame {scene.frame}")
    print(f"frames: {frames['note']}")
    for line in sensed_lines(scene):
        print(line)
    for line in _robot_lines(rc):
        print(f"robot: {line}")
    if report is not None:
        assert grasp is not None  # a report exists only with a grasp
        print(guarantee_line(grasp.margins.polytope))
        print_obstacle_table(report)
    if safe:
        if report is not None:
            print(
                "verdict: SAFE: the robot and the held object are clear at this "
                "configuration, for every pose consistent with the data"
            )
        else:
            print("verdict: SAFE: the robot is clear at this configuration")
    else:
        reasons = []
        if rc.limit_violation is not None:
            reasons.append(rc.limit_violation)
        for key, g in rc.groups.items():
            if g is not None and g[0] <= 0.0:
                reasons.append(f"{key} overlap")
        if report is not None and not report.safe:
            reasons.append(f"held object {report.status}")
        print(f"verdict: UNSAFE: {'; '.join(reasons)}")
    return 0 if safe else 1
