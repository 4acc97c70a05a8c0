"""Text tables and JSON documents shared by the CLI commands."""

from __future__ import annotations

import numpy as np

from safeplan.pose.estimate import PoseBounds

__all__ = [
    "add_method_argument",
    "format_pose_bounds",
    "guarantee_json",
    "guarantee_line",
    "method_of",
    "pose_bounds_json",
]


def add_method_argument(parser) -> None:
    """Register ``--method rigorous|first-order`` (the pose-bound method) on ``parser``."""
    parser.add_argument(
        "--method",
        choices=("rigorous", "first-order"),
        help="pose bounds: the guaranteed enclosure (default) or the report's first-order "
        "polytope (not guaranteed)",
    )


def method_of(args) -> str | None:
    """The API name of ``--method`` (None when not given: the file's choice stands)."""
    m = getattr(args, "method", None)
    return None if m is None else m.replace("-", "_")


def guarantee_json(P) -> dict:
    """What a polytope guarantees, for JSON documents (trust region and per-row widening)."""
    doc: dict = {"guarantee": P.guarantee}
    if P.trust_region is not None:
        doc["trust_region"] = {
            "basis": P.trust_region.tolist(),
            "half_widths": np.sum(np.abs(P.trust_region), axis=1).tolist(),
        }
        doc["widening"] = P.widening.tolist()
    return doc


def guarantee_line(P) -> str:
    """One line saying which polytope this is."""
    if P.guarantee != "rigorous":
        return "pose bounds: first order (the report's linearisation; not guaranteed)"
    from safeplan.pose.enclosure import describe_trust_region

    free = "" if P.bounded else ", in the slice orthogonal to the free directions"
    return (
        "pose bounds: guaranteed (every exactly consistent pose within the trust region "
        f"{describe_trust_region(P.trust_region, P.chart)}{free})"
    )


def _finite_or_none(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def pose_bounds_json(pb: PoseBounds) -> dict:
    """The ``safeplan bounds --json`` document (SI units: metres, radians)."""
    P = pb.polytope_in_chart
    ext = pb.deviation_extents()
    free = P.free_directions
    return {
        "nominal": {
            "position": pb.nominal.position.tolist(),
            "rotation": pb.nominal.rotation.tolist(),
            "x": P.x_nominal.tolist(),
        },
        "chart": P.chart,
        "axes": list(P.axis_names),
        "extents": [[_finite_or_none(lo), _finite_or_none(hi)] for lo, hi in ext],
        "bounded": bool(P.bounded),
        "free_directions": free.tolist(),
        "polytope": {
            "A": P.A.tolist(),
            "b": P.b.tolist(),
            "rows": [
                {"feature": r.feature, "variable": r.variable, "side": r.side} for r in P.rows
            ],
        },
        "residuals": [
            {"feature": i, "weighted": r.tolist(), "max_abs": float(np.max(np.abs(r)))}
            for i, r in enumerate(pb.residuals())
        ],
        **guarantee_json(P),
        "nominal_method": pb.nominal_result.method,
        "length_scale_m": pb.length_scale_m,
        "warnings": list(pb.warnings),
    }


def format_pose_bounds(pb: PoseBounds) -> str:
    """Human-readable nominal pose and extent table (mm and degrees)."""
    P = pb.polytope_in_chart
    ext = pb.deviation_extents()
    ang = set(pb.chart(P.chart).angular_axes)
    lines = []
    pos = pb.nominal.position * 1000.0
    lines.append(f"nominal position [mm]: {np.array2string(pos, precision=3, suppress_small=True)}")
    if pb.nominal.rotation.shape == (3, 3):
        from safeplan.pose.rotations import log_so3

        rv = np.degrees(log_so3(pb.nominal.rotation))
        rv_text = np.array2string(rv, precision=3, suppress_small=True)
        lines.append(f"nominal rotation vector [deg]: {rv_text}")
    else:
        th = np.degrees(np.arctan2(pb.nominal.rotation[1, 0], pb.nominal.rotation[0, 0]))
        lines.append(f"nominal rotation [deg]: {th:.3f}")
    lines.append(f"chart: {P.chart}   features: {len(pb.features)}   constraints: {P.m}")
    lines.append(guarantee_line(P))
    lines.append("")
    lines.append(f"{'axis':<8}{'unit':<6}{'min':>12}{'max':>12}")
    for i, name in enumerate(P.axis_names):
        unit, k = ("deg", np.degrees(1.0)) if i in ang else ("mm", 1000.0)
        lo, hi = ext[i]
        slo = f"{lo * k:12.4f}" if np.isfinite(lo) else f"{'unbounded':>12}"
        shi = f"{hi * k:12.4f}" if np.isfinite(hi) else f"{'unbounded':>12}"
        lines.append(f"{name:<8}{unit:<6}{slo}{shi}")
    if not P.bounded:
        lines.append("")
        lines.append(
            f"UNBOUNDED: the data leave {P.free_directions.shape[0]} pose direction(s) free:"
        )
        for d in P.free_directions:
            lines.append("  " + np.array2string(d, precision=3, suppress_small=True))
    worst = max(float(np.max(np.abs(r))) for r in pb.residuals())
    lines.append("")
    lines.append(f"worst weighted residual at the nominal pose: {worst:.3f} (<= 1 fits the bounds)")
    for w in pb.warnings:
        lines.append(f"WARNING: {w}")
    return "\n".join(lines)
