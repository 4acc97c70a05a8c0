"""``safeplan plan TASK``: plan a certified path for a task file."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from safeplan.cli.output import add_method_argument, guarantee_line, method_of

__all__ = ["add_arguments", "format_run", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``plan`` arguments."""
    parser.add_argument("task", help="task file (YAML or JSON)")
    parser.add_argument(
        "--json", metavar="OUT", help="write the result as JSON to OUT ('-': stdout)"
    )
    parser.add_argument(
        "--inflation", choices=("none", "padding", "swept"), help="override the task's mode"
    )
    parser.add_argument("--planner", help="override the task's OMPL planner")
    parser.add_argument("--time-limit", type=float, help="override the task's time limit (s)")
    parser.add_argument("--seed", type=int, help="override the task's seed")
    add_method_argument(parser)


def format_run(run) -> str:
    """A short human-readable report of a planned task."""
    r = run.result
    lines = [
        f"planner: {r.planner} ({r.edge_checking} edges)   inflation: {run.inflation}",
        f"status: {r.status.value}" + (f" ({r.message})" if r.message else ""),
    ]
    if run.grasp is not None:
        nom = run.grasp.bounds.nominal
        pad = run.grasp.margins.padding
        lines.append(guarantee_line(run.grasp.margins.polytope))
        lines.append(
            f"object in {run.task.grasp.link} [mm]: "
            f"{np.array2string(nom.position * 1000, precision=2, suppress_small=True)}   "
            f"scalar padding equivalent: {pad.padding_m * 1000:.2f} mm"
        )
    if r.solved:
        lines.append(
            f"path: {len(r.path)} waypoints   certified: {'yes' if r.certified else 'NO'}   "
            f"min clearance: {r.min_clearance_m * 1000:.2f} mm"
        )
        lines.append(
            f"time: planning {r.planning_time_s:.3f} s, "
            f"simplification {r.simplification_time_s:.3f} s, "
            f"certification {r.certification_time_s:.3f} s   "
            f"checks: {r.state_checks} states, {r.motion_checks} edges"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Plan and report; 0 when a certified exact path was found, 1 otherwise."""
    from dataclasses import replace

    from safeplan.planning.task import load_task, run_task

    task = load_task(args.task)
    if args.planner:
        task = replace(task, planner=args.planner)
    result = run_task(
        task,
        inflation=args.inflation,
        time_limit_s=args.time_limit,
        seed=args.seed,
        method=method_of(args),
    )
    doc = result.to_json()
    if args.json == "-":
        print(json.dumps(doc, indent=1, allow_nan=False))
    else:
        print(format_run(result))
        if args.json:
            Path(args.json).write_text(json.dumps(doc, indent=1, allow_nan=False))
            print(f"wrote {args.json}")
    ok = result.result.status.value == "exact" and result.result.certified
    return 0 if ok else 1
