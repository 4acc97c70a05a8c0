"""``safeplan margin SCENARIO``: directional margins of the scenario's object.

Margins (docs/margins.md) along given world directions, or along the six axis
directions plus a summary over a sphere of directions, with the linear part, the
rotation remainder and the scalar padding.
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
    symmetry_line,
    table_cell,
)
from safeplan.errors import InvalidInputError, UnboundedError
from safeplan.margins import METHODS

__all__ = ["SPHERE_DIRECTIONS", "add_arguments", "load_margin_model", "run"]

#: directions of the default summary over the sphere
SPHERE_DIRECTIONS = 1000

_AXES = (
    ("+x", (1.0, 0.0, 0.0)),
    ("-x", (-1.0, 0.0, 0.0)),
    ("+y", (0.0, 1.0, 0.0)),
    ("-y", (0.0, -1.0, 0.0)),
    ("+z", (0.0, 0.0, 1.0)),
    ("-z", (0.0, 0.0, -1.0)),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``margin`` arguments."""
    parser.add_argument("scenario", help="scenario file (JSON or YAML) with an 'object'")
    parser.add_argument(
        "--direction",
        nargs=3,
        type=float,
        action="append",
        metavar=("DX", "DY", "DZ"),
        help="world direction (repeatable; default: the 6 axis directions and a sphere summary)",
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    parser.add_argument(
        "--support",
        choices=METHODS,
        default="auto",
        help="polytope vertices or LPs (default: vertices unless the polytope is large)",
    )
    add_method_argument(parser)


def load_margin_model(scenario_path: str, method: str = "auto", pose_method: str | None = None):
    """Load a scenario and build the margin model of its object.

    Args:
        scenario_path: the scenario file.
        method: how supports are computed (``auto``, ``vertices``, ``lp``).
        pose_method: ``"rigorous"`` or ``"first_order"`` (default: the scenario's).

    Returns:
        ``(pose_bounds, model, scenario)``.

    Raises:
        InvalidInputError: no object, planar scenario, bad file.
        InconsistentDataError: contradictory data.
        UnboundedError: the rotation is left free.
    """
    from safeplan.io.scenario import load_scenario
    from safeplan.margins import MarginModel
    from safeplan.pose import compute_pose_bounds

    scen = load_scenario(scenario_path)
    if scen.space != "se3":
        raise InvalidInputError(
            "margins need a 3-D (se3) scenario", where=f'{scenario_path}, field "space"'
        )
    shape = scen.object_shape
    if shape is None:
        raise InvalidInputError(
            'the scenario has no "object": margins need the object\'s shape, e.g. '
            '{"box": {"size": [0.12, 0.08, 0.05]}}',
            where=scenario_path,
        )
    bounds = compute_pose_bounds(scen, chart="local", method=pose_method)
    model = MarginModel.build(bounds.polytope, shape, bounds.nominal.rotation, method)
    return bounds, model, scen


def _mm(v: float) -> str:
    return table_cell(1e3 * v, 10, 3)


def run(args: argparse.Namespace) -> int:
    """Compute and print the margins; returns the exit code."""
    from safeplan.margins import fibonacci_directions

    _, model, _ = load_margin_model(args.scenario, args.support, method_of(args))
    if args.direction:
        labels: list[str | None] = [None] * len(args.direction)
        report = model.margin(np.array(args.direction, dtype=float))
        sphere = None
    else:
        labels = [name for name, _ in _AXES]
        axes = np.array([d for _, d in _AXES])
        report = model.margin(axes)
        # the summary covers the printed axes too: its min is never above one shown
        sphere = model.margin(np.vstack([axes, fibonacci_directions(SPHERE_DIRECTIONS)]))
    try:
        pad = model.padding
        pad_note = None
    except UnboundedError as exc:
        pad, pad_note = None, str(exc)
    if args.json:
        out = {
            "directions": report.as_dict()["directions"],
            "padding_m": None if pad is None else float(pad.padding_m),
            "padding_exact": None if pad is None else bool(pad.exact),
            "method": model.method,
            **guarantee_json(model.polytope),
            "remainder_m": float(model.remainder_m),
            "w_max_rad": float(model.w_max_rad),
        }
        if pad_note:
            out["padding_note"] = pad_note
        if sphere is not None:
            out["sphere"] = _sphere_summary(sphere)
        print_json(out)
        return 0
    shape = model.shape
    print(f"object: {shape.kind}, radius {1e3 * shape.radius_m:.1f} mm about its origin")
    nv = "" if model.vertices is None else f", {len(model.vertices)} polytope vertices"
    print(guarantee_line(model.polytope))
    if symmetry_line(model):
        print(symmetry_line(model))
    print(f"method: {model.method}{nv}; max |w| = {np.degrees(model.w_max_rad):.3f} deg")
    print(f"{'direction':<26}{'margin mm':>10}{'linear mm':>10}{'remain mm':>10}")
    for label, d, m, lin in zip(
        labels, report.directions, report.margin_m, report.linear_m, strict=True
    ):
        name = f"{label} " if label else ""
        name += "[" + ", ".join(f"{v:.3f}" for v in d) + "]"
        print(f"{name:<26}{_mm(m)}{_mm(lin)}{_mm(report.remainder_m)}")
    if sphere is not None:
        s = _sphere_summary(sphere)
        print(
            f"over {s['count']} directions (the {len(_AXES)} above and "
            f"{s['count'] - len(_AXES)} spread over the sphere): "
            f"min {1e3 * s['min_m']:.3f} mm along "
            f"{np.round(s['argmin'], 3).tolist()}, max {1e3 * s['max_m']:.3f} mm along "
            f"{np.round(s['argmax'], 3).tolist()}"
        )
    if pad is None:
        print(f"padding: unbounded ({pad_note})")
    else:
        kind = "" if pad.exact else " (upper bound)"
        print(f"padding (max margin over all directions): {1e3 * pad.padding_m:.3f} mm{kind}")
    return 0


def _sphere_summary(rep) -> dict:
    i_min = int(np.argmin(rep.margin_m))
    i_max = int(np.argmax(rep.margin_m))
    return {
        "count": len(rep.margin_m),
        "min_m": float(rep.margin_m[i_min]),
        "argmin": [float(v) for v in rep.directions[i_min]],
        "max_m": float(rep.margin_m[i_max]),
        "argmax": [float(v) for v in rep.directions[i_max]],
    }
