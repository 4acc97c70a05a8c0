"""``safeplan check SCENARIO --scene SCENE``: clearance of the object at its nominal pose.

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
)
from safeplan.errors import InvalidInputError

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``check`` arguments."""
    parser.add_argument("scenario", help="scenario file (JSON or YAML) with an 'object'")
    parser.add_argument(
        "--scene", required=True, help="scene file (safeplan JSON/YAML or MoveIt PlanningScene)"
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
    return "         -" if v is None else f"{1e3 * v:10.3f}"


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


def run(args: argparse.Namespace) -> int:
    """Run the clearance check and print the report; 0 when safe, 1 otherwise."""
    from safeplan.cli.margin_cmd import load_margin_model
    from safeplan.collision import check_clearance, load_scene

    scene = load_scene(args.scene, package_dirs=args.package_dir)
    bounds, model, scen = load_margin_model(args.scenario, pose_method=method_of(args))
    T_scene_data, frames = _placement(args, scen.frame, scene.frame)
    report = check_clearance(model, T_scene_data @ bounds.nominal.homogeneous(), scene)
    if args.json:
        doc = {**report.as_dict(), **guarantee_json(model.polytope), "frames": frames}
        print_json(doc)
    else:
        print(f"scene: {args.scene} ({len(scene.obstacles)} obstacles, frame {scene.frame})")
        print(f"frames: {frames['note']}")
        print(guarantee_line(model.polytope))
        print(
            f"{'obstacle':<20}{'status':<11}{'test':<13}{'dist mm':>10}{'gap mm':>10}"
            f"{'margin mm':>10}{'slack mm':>10}"
        )
        for o in report.obstacles:
            print(
                f"{o.name[:19]:<20}{o.status:<11}{o.decided_by:<13}{_mm(o.distance_m)}"
                f"{_mm(o.gap_m)}{_mm(o.margin_m)}{_mm(o.slack_m)}"
            )
        if report.safe:
            print("verdict: SAFE: clear of every obstacle at every pose consistent with the data")
        else:
            print(
                f"verdict: {report.status.upper()}: clearance is not proven for every pose "
                "consistent with the data"
            )
    return 0 if report.safe else 1
