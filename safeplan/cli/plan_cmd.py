"""``safeplan plan TASK``: plan a certified path for a task file."""

from __future__ import annotations

import argparse
import time

import numpy as np

from safeplan.cli.output import (
    add_method_argument,
    check_writable,
    guarantee_line,
    json_text,
    kernel_notice,
    method_of,
    print_json,
    sensed_lines,
    write_atomic,
)
from safeplan.errors import InvalidInputError
from safeplan.margins.inflation import INFLATION_MODES
from safeplan.tolerances import TOL

__all__ = ["MAX_SEED", "MAX_TIME_LIMIT_S", "add_arguments", "check_seed", "format_run", "run"]

#: largest ``--seed``: OMPL takes a ``std::uint_fast32_t``, at least 32 bits everywhere
MAX_SEED = TOL.max_seed
#: largest ``--time-limit`` (one day; OMPL's clock overflows on huge limits and stops at once)
MAX_TIME_LIMIT_S = TOL.max_time_limit_s


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``plan`` arguments."""
    parser.add_argument("task", help="task file (YAML or JSON)")
    out = parser.add_mutually_exclusive_group()
    out.add_argument(
        "--json",
        nargs="?",
        const="-",
        metavar="OUT",
        help="print the result as JSON instead of the report (with OUT: write the report "
        "and the JSON to OUT; '-': stdout)",
    )
    out.add_argument(
        "--json-out",
        dest="json",
        metavar="FILE",
        help="print the report and write the result as JSON to FILE",
    )
    parser.add_argument(
        "--html", metavar="OUT", help="also write a 3-D view of the result (extra 'view')"
    )
    parser.add_argument("--inflation", choices=INFLATION_MODES, help="override the task's mode")
    parser.add_argument("--planner", help="override the task's OMPL planner")
    parser.add_argument(
        "--time-limit",
        type=float,
        help=f"override the task's time limit (s, at most {MAX_TIME_LIMIT_S:g})",
    )
    parser.add_argument("--seed", type=int, help=f"override the task's seed (1 .. {MAX_SEED})")
    add_method_argument(parser)


def format_run(run, load_s: float | None = None) -> str:
    """A short human-readable report of a planned task (``load_s``: reading the task)."""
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
    if run.task.scene is not None:
        lines.extend(sensed_lines(run.task.scene, run.inflation))
    if r.solved:
        lines.append(
            f"path: {len(r.path)} waypoints   certified: {'yes' if r.certified else 'NO'}   "
            f"min clearance: {r.min_clearance_m * 1000:.3f} mm (whole path, edges included)"
        )
        lines.append(
            f"time: planning {r.planning_time_s:.3f} s, "
            f"simplification {r.simplification_time_s:.3f} s, "
            f"certification {r.certification_time_s:.3f} s   "
            f"checks: {r.state_checks} states, {r.motion_checks} edges"
        )
    stages = dict(run.stage_times_s)
    if load_s is not None:
        stages = {"load": load_s, **stages}
    if stages:
        lines.append("stages [s]: " + ", ".join(f"{name} {t:.3f}" for name, t in stages.items()))
    return "\n".join(lines)


def check_seed(seed: int | None, where: str = "--seed") -> int | None:
    """``seed`` if it is None or an OMPL seed (``1 .. MAX_SEED``).

    Raises:
        InvalidInputError: the seed is out of range.
    """
    if seed is not None and not 1 <= seed <= MAX_SEED:
        raise InvalidInputError(f"must be an integer in 1 .. {MAX_SEED}, got {seed}", where=where)
    return seed


def run(args: argparse.Namespace) -> int:
    """Plan and report; 0 when a certified exact path was found, 1 otherwise."""
    from dataclasses import replace

    from safeplan.io import load_task
    from safeplan.pipeline import run_task

    check_seed(args.seed)
    t = args.time_limit
    if t is not None and not 0.0 < t <= MAX_TIME_LIMIT_S:  # also refuses nan
        raise InvalidInputError(
            f"must be a number of seconds in (0, {MAX_TIME_LIMIT_S:g}], got {t:g}",
            where="--time-limit",
        )
    if args.json is not None and args.json != "-":
        check_writable(args.json)  # before planning, not after
    if args.html is not None:
        from safeplan.adapters.meshcat_ import viewer_script

        viewer_script()  # a missing extra is said before planning
        check_writable(args.html)
    t0 = time.perf_counter()
    task = load_task(args.task)  # validates the file's seed in the same range
    load_s = time.perf_counter() - t0
    if args.planner is not None:
        task = replace(task, planner=args.planner)
    kernel_notice()
    result = run_task(
        task,
        inflation=args.inflation,
        time_limit_s=args.time_limit,
        seed=args.seed,
        method=method_of(args),
    )
    doc = result.as_dict()
    doc["stage_times_s"] = {"load": load_s, **doc["stage_times_s"]}
    if args.json == "-":
        print_json(doc, indent=1)
    else:
        print(format_run(result, load_s))
        if args.json is not None:
            write_atomic(args.json, json_text(doc, indent=1) + "\n")
            print(f"wrote {args.json}")
    if args.html is not None:
        from safeplan.cli.view_cmd import write_run_view

        write_run_view(args.html, result, quiet=args.json == "-")
    ok = result.result.status.value == "exact" and result.result.certified
    return 0 if ok else 1
