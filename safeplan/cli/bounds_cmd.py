"""``safeplan bounds FILE``: nominal pose and per-axis extents of the pose polytope."""

from __future__ import annotations

import argparse
import sys

from safeplan.cli.output import (
    add_method_argument,
    format_pose_bounds,
    method_of,
    print_json,
)
from safeplan.pose.charts import CHARTS
from safeplan.pose.nominal import NOMINAL_METHODS

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``bounds`` arguments."""
    parser.add_argument("scenario", help="scenario file (JSON or YAML)")
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    parser.add_argument("--chart", choices=CHARTS, help="override the scenario's chart")
    parser.add_argument(
        "--nominal", choices=NOMINAL_METHODS, help="override the nominal-pose method"
    )
    add_method_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Compute and print the pose bounds; returns the exit code (3 when unbounded)."""
    from safeplan.cli import EXIT_INCONSISTENT
    from safeplan.io.scenario import load_scenario
    from safeplan.pose import compute_pose_bounds

    scen = load_scenario(args.scenario)
    pb = compute_pose_bounds(scen, chart=args.chart, nominal=args.nominal, method=method_of(args))
    if args.json:
        print_json(pb.as_dict())
    else:
        print(format_pose_bounds(pb))
    P = pb.polytope
    if not P.bounded:
        # the extents are printed (with the free directions); the exit code says it too
        k = P.free_directions.shape[0]
        if not args.json and _only_turns_the_object(pb, scen):
            print(
                f"note: the free direction(s) only turn the {scen.object_shape.kind} onto "
                "itself: its margins, check, plan and inflate are bounded"
            )
        print(
            f"error: unbounded: the data leave {k} pose direction(s) free (listed above)",
            file=sys.stderr,
        )
        return EXIT_INCONSISTENT
    _warn_half_turn(pb)
    return 0


def _only_turns_the_object(pb, scen) -> bool:
    """Whether every free direction only turns the scenario's object onto itself."""
    from safeplan.margins.directional import pin_symmetries

    shape = getattr(scen, "object_shape", None)
    P = pb.polytope
    if shape is None or P.chart != "local":
        return False
    return bool(pin_symmetries(P, shape, pb.nominal.rotation).bounded)


def _warn_half_turn(pb) -> None:
    """Warn when a rotation extent exceeds half a turn: the bounds were probably degrees."""
    import warnings

    import numpy as np

    from safeplan.errors import SafeplanWarning

    P = pb.polytope
    rot = list(pb.chart(P.chart).angular_axes)
    ext = P.extents()[rot]
    widest = float(np.max(ext[:, 1] - ext[:, 0]))
    if widest > np.pi:
        warnings.warn(
            f"a rotation extent of {np.degrees(widest):.0f} deg exceeds half a turn: "
            "the linearisation means little there (bounds are metres and radians)",
            SafeplanWarning,
            stacklevel=2,
        )
