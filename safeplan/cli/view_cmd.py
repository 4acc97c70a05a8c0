"""``safeplan view``: a 3-D view as one self-contained HTML file (extra ``view``).

Two forms, told apart by the file (a task names a robot):

- ``safeplan view TASK [--plan PLAN.json] --html OUT``: the robot's links, the scene's
  obstacles, the held object at its nominal pose and its swept hull, animated along
  the plan's path (a file written by ``safeplan plan --json-out``; without one, the
  robot at the task's start), and the closest approach marked.
- ``safeplan view SCENARIO [--scene SCENE] [--pose X Y Z QX QY QZ QW] --html OUT``:
  the object, its swept hull, the sensed features with their error bounds and, with
  a scene, each obstacle with the directional test's separating direction and slack.

The page opens offline in any browser (no server). Exit codes: 0 written, 2 invalid
input or an unwritable OUT, 3 inconsistent data or unbounded pose, 4 the extra
``view`` (meshcat) missing; the full list is in :mod:`safeplan.cli`.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping

import numpy as np

from safeplan.cli.output import add_method_argument, check_writable, method_of
from safeplan.errors import InvalidInputError

__all__ = ["add_arguments", "read_plan", "run", "write_run_view"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``view`` arguments."""
    parser.add_argument("file", help="a task file (YAML or JSON) or a scenario file")
    parser.add_argument("--html", required=True, metavar="OUT", help="the HTML file to write")
    parser.add_argument(
        "--plan",
        metavar="PLAN",
        help="task only: a plan written by 'safeplan plan --json-out' to animate",
    )
    parser.add_argument(
        "--scene",
        help="scenario only: a scene file; each obstacle is drawn with the directional "
        "test's separating direction and slack",
    )
    parser.add_argument(
        "--pose",
        nargs=7,
        type=float,
        metavar=("X", "Y", "Z", "QX", "QY", "QZ", "QW"),
        help="scenario only: pose of the scenario's frame in the scene's frame",
    )
    parser.add_argument(
        "--package-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="folder holding ROS packages for package:// mesh URIs (repeatable)",
    )
    add_method_argument(parser)


def read_plan(path: str, robot) -> tuple[np.ndarray, Mapping]:
    """The joint path of a plan file and the document, checked against ``robot``.

    Raises:
        InvalidInputError: not a plan file, other joints than the robot's, a bad path.
    """
    from safeplan.io.files import read_document
    from safeplan.io.values import JOINT_VALUE, read_mapping, read_vector

    doc = read_mapping(read_document(path), path, "a plan file (safeplan plan --json-out)")
    for key in ("joint_names", "path"):
        if key not in doc:
            raise InvalidInputError(
                "missing (is this a 'safeplan plan' JSON file?)", f'{path}, field "{key}"'
            )
    names = doc["joint_names"]
    if not isinstance(names, list) or names != list(robot.joint_names):
        raise InvalidInputError(
            f"the plan's joints {names!r} are not the task robot's {list(robot.joint_names)}",
            f'{path}, field "joint_names"',
        )
    raw = doc["path"]
    if not isinstance(raw, list) or not raw:
        if isinstance(raw, list):
            raise InvalidInputError(
                f"the plan has no path (status {doc.get('status')!r}): nothing to animate",
                f'{path}, field "path"',
            )
        raise InvalidInputError("expected a list of configurations", f'{path}, field "path"')
    rows = []
    for i, q in enumerate(raw):
        where = f'{path}, field "path[{i}]"'
        # as a task's start: numbers within the joint-value range, the robot's joint
        # count, and (a path of this robot) within its joint limits
        q = robot.configuration(
            read_vector(q, None, where, JOINT_VALUE, what="joint values"), where
        )
        why = robot.limit_violation(q)
        if why is not None:
            raise InvalidInputError(f"{why}: not a path of this robot", where)
        rows.append(q)
    return np.array(rows), doc


def _is_task(path: str) -> bool:
    from safeplan.io.files import read_document

    doc = read_document(path)
    return isinstance(doc, dict) and "robot" in doc


def write_run_view(out: str, run, quiet: bool = False) -> None:
    """Write the view of a planned task (``plan --html`` and ``demo --html``).

    Args:
        out: the HTML file.
        run: the :class:`~safeplan.pipeline.TaskRun`.
        quiet: say nothing on stdout (it carries JSON).
    """
    import sys

    from safeplan.view import write_html

    write_html(out, run)
    print(f"wrote {out} (3-D view)", file=sys.stderr if quiet else sys.stdout)


def run(args: argparse.Namespace) -> int:
    """Build the view and write it; 0 when written."""
    from safeplan.adapters.meshcat_ import viewer_script

    viewer_script()  # the extra first: exit 4 before any work
    check_writable(args.html)
    if _is_task(args.file):
        return _task(args)
    return _scenario(args)


def _task(args: argparse.Namespace) -> int:
    from safeplan.io import load_task
    from safeplan.view import task_view, write_html

    for flag, value in (("--scene", args.scene), ("--pose", args.pose)):
        if value is not None:
            raise InvalidInputError(
                f"{flag} is for a scenario file; a task names its own scene", where="view"
            )
    task = load_task(args.file)
    path, inflation, certified = None, None, None
    if args.plan is not None:
        path, doc = read_plan(args.plan, task.robot)
        inflation = (
            doc.get("inflation") if doc.get("inflation") in ("none", "padding", "swept") else None
        )
        value = doc.get("min_clearance_m")
        certified = (
            float(value) if isinstance(value, int | float) and doc.get("certified") else None
        )
    if method_of(args) is not None:
        from dataclasses import replace

        task = replace(task, method=method_of(args))
    view = task_view(task, path=path, inflation=inflation, certified_min_m=certified)
    write_html(args.html, view)
    print(f"wrote {args.html}: {len(view.parts)} meshes, {len(view.entries)} named objects")
    return 0


def _scenario(args: argparse.Namespace) -> int:
    from safeplan.cli.check_cmd import _placement
    from safeplan.cli.margin_cmd import load_margin_model
    from safeplan.collision import load_scene
    from safeplan.view import scenario_view, write_html

    if args.plan is not None:
        raise InvalidInputError("--plan is for a task file (it animates the robot)", where="view")
    bounds, model, scen = load_margin_model(args.file, pose_method=method_of(args))
    scene, T = None, None
    if args.scene is not None:
        scene = load_scene(args.scene, package_dirs=args.package_dir)
        where = argparse.Namespace(pose=args.pose, scenario=args.file)
        T, _ = _placement(where, scen.frame, scene.frame)
    elif args.pose is not None:
        raise InvalidInputError(
            "--pose places the scenario in a scene: give --scene too", where="view"
        )
    view = scenario_view(bounds, model, scen, scene, T, title=f"safeplan view: {args.file}")
    write_html(args.html, view)
    print(f"wrote {args.html}: {len(view.parts)} meshes, {len(view.entries)} named objects")
    return 0
