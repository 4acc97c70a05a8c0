"""Sampling poses for Monte Carlo checks: inside the polytope, and exactly consistent.

Used to test safety claims: poses the data allow are sampled, the object is moved
exactly (no linearisation) and the claim re-checked.
"""

from __future__ import annotations

import numpy as np

from safeplan.errors import UnboundedError
from safeplan.pose.charts import Pose
from safeplan.pose.polytope import PosePolytope
from safeplan.tolerances import TOL

__all__ = ["sample_consistent_poses", "sample_polytope"]


def sample_polytope(
    polytope: PosePolytope, n: int, rng: np.random.Generator, include_vertices: bool = True
) -> np.ndarray:
    """Points (n, dim) of a bounded polytope: its vertices first, then hit-and-run samples.

    Args:
        polytope: a bounded polytope.
        n: number of points wanted.
        rng: seeded generator.
        include_vertices: put (up to n) vertices first; the extremes are where
            safety claims are tightest.

    Raises:
        UnboundedError: the polytope is unbounded.
    """
    if not polytope.bounded:
        raise UnboundedError("cannot sample an unbounded pose polytope", polytope.free_directions)
    out: list = []
    if include_vertices:
        V = polytope.vertices()
        out.extend(V[rng.permutation(len(V))[: n // 2]])
    A, b = polytope.A, polytope.b
    x, _ = polytope.chebyshev
    x = x.copy()
    # directions scaled by the polytope's widths: metres and radians mix well
    ext = polytope.extents()
    scale = np.maximum(ext[:, 1] - ext[:, 0], TOL.zero)
    burn = 20
    while len(out) < n:
        d = rng.normal(size=polytope.n) * scale
        Ad = A @ d
        slack = b - A @ x
        with np.errstate(divide="ignore"):
            ratio = slack / Ad
        hi = np.min(ratio[Ad > 0], initial=np.inf)
        lo = np.max(ratio[Ad < 0], initial=-np.inf)
        x = x + rng.uniform(lo, hi) * d
        if burn > 0:
            burn -= 1
            continue
        out.append(x.copy())
    return np.array(out[:n])


def sample_consistent_poses(
    bounds, n: int, rng: np.random.Generator, grow: float = 1.5
) -> list[Pose]:
    """Poses satisfying every datum's bounds EXACTLY (the non-linearised consistent set).

    Candidates are hit-and-run samples of the polytope grown by ``grow`` about its
    Chebyshev centre (cut to a slab of ``TOL.sampling_scale_rad`` along free
    directions); those passing :meth:`PoseBounds.is_consistent` are kept.

    Args:
        bounds: a :class:`safeplan.pose.PoseBounds`.
        n: number of poses wanted.
        rng: seeded generator.
        grow: growth factor of the candidate region (covers linearisation error).
    """
    P = bounds.polytope
    if not P.bounded:  # free directions: candidates within a slab along them
        P = P.with_free_slab(TOL.sampling_scale_rad)
    c, _ = P.chebyshev
    big = PosePolytope(P.A, P.A @ c + grow * (P.b - P.A @ c), P.x_nominal, P.chart)
    chart = bounds.chart("se2" if bounds.space == "se2" else "local")
    poses: list[Pose] = []
    tries = 0
    while len(poses) < n and tries < 50:
        tries += 1
        for x in sample_polytope(big, 4 * n, rng, include_vertices=False):
            p = chart.pose(x)
            if bounds.is_consistent(p):
                poses.append(p)
                if len(poses) == n:
                    break
    return poses


def extreme_consistent_poses(
    bounds, directions: np.ndarray, start: np.ndarray | None = None, max_iter: int = 200
) -> np.ndarray:
    """Exactly consistent poses pushed as far as the data allow along chart directions.

    For each direction ``c`` (local chart, or se2), maximise ``c . x`` subject to
    every residual within its bound, evaluated exactly (no linearisation), with
    SLSQP from ``start`` (default: the nominal pose). Only results that pass
    :meth:`PoseBounds.is_consistent` with zero slack are returned: these are the
    hardest test points for an enclosure.

    Args:
        bounds: a :class:`safeplan.pose.PoseBounds`.
        directions: (k, n) chart directions.
        start: (n,) chart point to start from.
        max_iter: SLSQP iteration cap.

    Returns:
        (j, n) chart coordinates of the exactly consistent optima (j <= k).
    """
    from scipy.optimize import minimize

    chart = bounds.chart("se2" if bounds.space == "se2" else "local")
    n = chart.dim
    x0 = chart.x_nominal if start is None else np.asarray(start, float)
    scale = _search_scale(bounds, chart)

    def margins(u: np.ndarray) -> np.ndarray:
        pose = chart.pose(x0 + scale * u)
        # box bounds: 1 -+ r per variable; cone / disk / ball bounds: 1 - |r|^2
        parts = [
            b.rows.smooth_margins(
                b.model.residual(b.data, pose.rotation, pose.position) / b.eps
            ).reshape(-1)
            for b in bounds.batches
        ]
        # a hair inside: SLSQP may end a rounding step outside its constraints
        return np.concatenate(parts) - TOL.sampling_inset

    out = []
    for c in np.atleast_2d(np.asarray(directions, float)):
        # the search runs in units of the polytope's half-widths, with an O(1) objective
        cs = c * scale
        cs = cs / max(float(np.linalg.norm(cs)), TOL.tiny)
        res = minimize(
            lambda u, cs=cs: -float(cs @ u),
            np.zeros(n),
            jac=lambda u, cs=cs: -cs,
            constraints=[{"type": "ineq", "fun": margins}],
            method="SLSQP",
            options={"maxiter": max_iter, "ftol": TOL.sampling_ftol},
        )
        x = x0 + scale * res.x
        if np.all(np.isfinite(x)) and bounds.is_consistent(chart.pose(x)):
            out.append(x)
    return np.array(out).reshape(-1, n)


def _search_scale(bounds, chart) -> np.ndarray:
    """(n,) per-axis search units: the first-order polytope's half-widths where finite."""
    from safeplan.errors import SafeplanError

    default = np.where(
        np.isin(np.arange(chart.dim), chart.angular_axes),
        TOL.sampling_scale_rad,
        TOL.sampling_scale_m,
    )
    try:
        ext = bounds.first_order_polytope.extents()
        half = 0.5 * (ext[:, 1] - ext[:, 0])
    except SafeplanError:
        return default
    ok = np.isfinite(half) & (half > 0.0)
    return np.where(ok, half, default)
