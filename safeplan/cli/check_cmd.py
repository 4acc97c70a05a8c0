"""``safeplan check``: clearance of a sensed object, wherever it really is.

Two forms:

- ``safeplan check SCENARIO --scene SCENE [--pose X Y Z QX QY QZ QW]``: the object at
  its nominal pose, the scenario's frame placed in the scene's frame by ``--pose``
  (required when the two files name different frames).
- ``safeplan check TASK --at start|goal|J1 J2 ...``: the task's robot, grasp and scene;
  the held object placed by forward kinematics at that configuration, and the robot
  checked too (links against the scene and each other, the held object, grown by its
  margins as the planner grows it, against the links it may not touch).

Exit codes: 0 safe (proven for every pose of the polytope), 1 unsafe or colliding,
2 invalid input, 3 inconsistent data or unbounded pose (the full list is in
:mod:`safeplan.cli`).
"""

from __future__ import annotations

import argparse

import numpy as np

from safeplan.cli.output import (
    add_method_argument,
    guarantee_json,
    guarantee_line,
    method_of,
    print_json,
    sensed_json,
    sensed_lines,
    symmetry_line,
    table_cell,
)
from safeplan.errors import InvalidInputError

__all__ = ["add_arguments", "print_obstacle_table", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``check`` arguments."""
    parser.add_argument(
        "scenario",
        help="scenario file (JSON or YAML) with an 'object'; with --at, a task file",
    )
    parser.add_argument(
        "--scene",
        help="scene file (safeplan JSON/YAML or MoveIt PlanningScene); required for a "
        "scenario, replaces the task's scene with --at",
    )
    parser.add_argument(
        "--at",
        nargs="+",
        metavar="Q",
        help="check a task file's held object and robot at a configuration: 'start', "
        "'goal' or the joint values J1 J2 ... (rad or m, in the robot's joint order)",
    )
    parser.add_argument(
        "--package-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="folder holding ROS packages for package:// mesh URIs (repeatable)",
    )
    parser.add_argument(
        "--pose",
        nargs=7,
        type=float,
        metavar=("X", "Y", "Z", "QX", "QY", "QZ", "QW"),
        help="pose of the scenario's frame in the scene's frame (metres, quaternion); "
        "required when the two files name different frames",
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_method_argument(parser)


def _mm(v) -> str:
    """A 10-character millimetre cell; large values keep a space before them."""
    return f"{'-':>10}" if v is None else table_cell(1e3 * v, 10, 3)


def print_obstacle_table(report) -> None:
    """The per-obstacle table of a :class:`~safeplan.collision.ClearanceReport`.

    With obstacles located by sensing, two more columns: the obstacle's own margin
    along the separating direction and whose uncertainty weighs more there.
    """
    sensed = any(o.obstacle_margin_m is not None for o in report.obstacles)
    extra = f"{'obst. mm':>10}  {'larger margin'}" if sensed else ""
    print(
        f"{'obstacle':<20}{'status':<11}{'test':<13}{'dist mm':>10}{'gap mm':>10}"
        f"{'margin mm':>10}{'slack mm':>10}{extra}"
    )
    for o in report.obstacles:
        more = ""
        if sensed:
            more = f"{_mm(o.obstacle_margin_m)}  {o.uncertainty or '-'}"
        print(
            f"{o.name[:19]:<20}{o.status:<11}{o.decided_by:<13}{_mm(o.distance_m)}"
            f"{_mm(o.gap_m)}{_mm(o.margin_m)}{_mm(o.slack_m)}{more}"
        )


def _placement(args: argparse.Namespace, data_frame: str | None, scene_frame: str):
    """The scenario frame's pose in the scene frame, and what was assumed (for the output).

    Raises:
        InvalidInputError: the two files name different frames and no ``--pose`` is
            given: hand coordinates read as world coordinates would give a verdict
            about the wrong place.
    """
    from safeplan.collision import pose_matrix

    if args.pose is not None:
        T = pose_matrix(args.pose[:3], args.pose[3:], where="--pose")
        note = (
            f'scenario frame "{data_frame or "(unnamed)"}" placed in scene frame '
            f'"{scene_frame}" by --pose'
        )
        return T, {"scenario": data_frame, "scene": scene_frame, "pose": True, "note": note}
    if data_frame is not None and data_frame != scene_frame:
        raise InvalidInputError(
            f'the scenario\'s data are in frame "{data_frame}" but the scene is in frame '
            f'"{scene_frame}": give the pose of "{data_frame}" in "{scene_frame}" with '
            "--pose X Y Z QX QY QZ QW, or express both files in one frame",
            where=args.scenario,
        )
    if data_frame is None:
        note = f'the scenario names no frame: its data are taken in scene frame "{scene_frame}"'
    else:
        note = f'scenario and scene both in frame "{scene_frame}"'
    return np.eye(4), {"scenario": data_frame, "scene": scene_frame, "pose": False, "note": note}


def _refuse_task_file(path: str) -> None:
    """A task file given as a scenario gets a pointer to ``--at``, not an unknown-field error."""
    from safeplan.io.files import read_document

    doc = read_document(path)
    if isinstance(doc, dict) and "robot" in doc and ("grasp" in doc or "scene" in doc):
        raise InvalidInputError(
            "this is a task file (it names a robot): check it at a configuration with "
            "--at start, --at goal or --at J1 J2 ...",
            where=path,
        )


def run(args: argparse.Namespace) -> int:
    """Run the clearance check and print the report; 0 when safe, 1 otherwise."""
    from safeplan.cli.margin_cmd import load_margin_model
    from safeplan.collision import check_clearance, load_scene

    if args.at is not None:
        from safeplan.cli.check_task import run_at

        return run_at(args)
    if args.scene is None:
        raise InvalidInputError(
            "--scene SCENE is required (or give a task file and --at start|goal|J1 J2 ...)",
            where="check",
        )
    _refuse_task_file(args.scenario)
    scene = load_scene(args.scene, package_dirs=args.package_dir)
    bounds, model, scen = load_margin_model(args.scenario, pose_method=method_of(args))
    T_scene_data, frames = _placement(args, scen.frame, scene.frame)
    report = check_clearance(model, T_scene_data @ bounds.nominal.homogeneous(), scene)
    if args.json:
        doc = {**report.as_dict(), **guarantee_json(model.polytope), "frames": frames}
        doc["sensed_obstacles"] = sensed_json(scene)
        print_json(doc)
    else:
        print(f"scene: {args.scene} ({len(scene.obstacles)} obstacles, frame {scene.frame})")
        print(f"frames: {frames['note']}")
        print(guarantee_line(model.polytope))
        for line in sensed_lines(scene):
            print(line)
        if symmetry_line(model):
            print(symmetry_line(model))
        print_obstacle_table(report)
        if report.safe:
            print("verdict: SAFE: clear of every obstacle at every pose consistent with the data")
        else:
            print(
                f"verdict: {report.status.upper()}: clearance is not proven for every pose "
                "consistent with the data"
            )
    return 0 if report.safe else 1
