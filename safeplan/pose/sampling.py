"""Sampling poses for Monte Carlo checks: inside the polytope, and exactly consistent.

Used to test safety claims: poses the data allow are sampled, the object is moved
exactly (no linearisation) and the claim re-checked. When the data leave a free
direction that only turns the sensed surface onto itself (a cylinder's spin, a
sphere's rotations), :func:`to_symmetry_slice` moves such poses by that exact
symmetry onto the slice the guaranteed polytope speaks for.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from safeplan.errors import InvalidInputError, SolverError, UnboundedError
from safeplan.pose.charts import Pose
from safeplan.pose.polytope import PosePolytope
from safeplan.pose.rotations import exp_so3, skew
from safeplan.tolerances import TOL

__all__ = [
    "extreme_consistent_poses",
    "sample_consistent_poses",
    "sample_polytope",
    "to_symmetry_slice",
]

_SPIN_GRID = 73  # spin angles on [-pi, pi] that bracket the slice crossings (5 deg apart)
_SPIN_BISECTIONS = 60  # halvings of a 5 deg bracket: below rounding
_SPHERE_ITERS = 30  # Newton steps onto a sphere's slice (quadratic: a handful suffice)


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


def to_symmetry_slice(bounds, X: ArrayLike, free_directions: ArrayLike | None = None) -> np.ndarray:
    """Local-chart poses moved by the sensed surface's own symmetry onto the guarantee's slice.

    A cylinder sensed on its side and ends leaves its spin free, a sphere its three
    rotations about the centre: the guaranteed polytope then speaks for the slice
    ``F (x - x_nom) = 0`` orthogonal to its free directions ``F``, and every
    consistent pose is an exact symmetry motion (which leaves every residual
    unchanged) of one on that slice. This finds it: for a cylinder the spin about
    the posed axis of least turn from the nominal rotation that crosses the slice
    (bracketed on a grid, then bisected); for a sphere the rotation about the
    posed centre that meets it (Newton).

    Args:
        bounds: a :class:`safeplan.pose.PoseBounds` with a ``cylinder`` /
            ``cylinder_point`` or ``sphere`` / ``sphere_point`` feature.
        X: (k, 6) local-chart coordinates of poses (e.g. exactly consistent ones).
        free_directions: (f, 6) orthonormal free directions ``F``; default those of
            ``bounds.polytope``.

    Returns:
        (k, 6) local-chart coordinates on the slice (``X`` itself when nothing is free).

    Raises:
        InvalidInputError: the free directions are not the symmetry of a sensed
            cylinder (its spin) or sphere (its rotations).
        SolverError: a pose's symmetry orbit does not reach the slice.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    F = np.atleast_2d(
        np.asarray(
            bounds.polytope.free_directions if free_directions is None else free_directions,
            dtype=float,
        )
    ).reshape(-1, 6)
    if not F.shape[0]:
        return X.copy()
    chart = bounds.chart("local")
    batch = next((b for b in bounds.batches if "u" in b.data and "r" in b.data), None)
    if batch is None:
        raise InvalidInputError(
            f"{F.shape[0]} free pose direction(s) but no curved feature (cylinder, sphere) "
            "whose symmetry could move a pose onto the slice"
        )
    u = batch.data["u"][0]
    cylinder = "m" in batch.data
    R_nom = chart.nominal.rotation
    r = R_nom @ u  # nominal axis point / centre relative to the nominal origin
    if cylinder:
        a = R_nom @ batch.data["m"][0]
        gens = np.concatenate([-np.cross(a, r), a])[None, :]  # spin about the posed axis
    else:
        gens = np.hstack([skew(r).T, np.eye(3)])  # (3, 6): rotations about the centre
    Q, _ = np.linalg.qr(gens.T)
    off = F - (F @ Q) @ Q.T
    if F.shape[0] != gens.shape[0] or float(np.max(np.linalg.norm(off, axis=1))) > (
        TOL.symmetry_free
    ):
        what = "cylinder's spin" if cylinder else "sphere's rotations about its centre"
        raise InvalidInputError(
            f"the {F.shape[0]} free pose direction(s) are not the sensed {what}: "
            "no symmetry moves a pose onto the slice"
        )
    x0 = chart.x_nominal
    R, t = chart.poses(X)
    c = t + R @ u  # (k, 3) posed axis point / centre, world
    if cylinder:
        out = _spin_to_slice(chart, F[0], x0, R, c, u, batch.data["m"][0])
    else:
        out = _turn_to_slice(chart, F, x0, R_nom, c, u, len(X))
    left = np.abs((out - x0) @ F.T)
    if not np.all(left <= TOL.symmetry_slice * (1.0 + np.abs(out).max(axis=1))[:, None]):
        raise SolverError(
            f"a pose's symmetry orbit did not reach the slice (|F (x - x_nom)| = "
            f"{float(left.max()):.3g})"
        )
    return out


def _spin_to_slice(chart, f, x0, R, c, u, m) -> np.ndarray:
    """(k, 6) chart points of the poses ``R`` spun about their axes ``(c, R m)`` onto ``f``."""

    def at(th: np.ndarray):
        """Chart points and slice values at spins ``th`` (k, g) of every pose."""
        R2 = R[:, None] @ exp_so3(th[..., None] * m)  # (k, g, 3, 3): R exp(th [m]x)
        t2 = c[:, None] - R2 @ u
        k, g = th.shape
        x = chart.coords(R2.reshape(-1, 3, 3), t2.reshape(-1, 3)).reshape(k, g, -1)
        return x, (x - x0) @ f

    k = len(R)
    grid = np.broadcast_to(np.linspace(-np.pi, np.pi, _SPIN_GRID), (k, _SPIN_GRID))
    x, g = at(grid)
    turn = np.linalg.norm(x[..., 3:], axis=-1)
    crosses = np.sign(g[:, :-1]) != np.sign(g[:, 1:])
    if not np.all(crosses.any(axis=1)):
        raise SolverError("a pose's spin about its axis never crosses the slice")
    # among the crossings the one of least turn: the others are the half-turned
    # pose and the jumps of the rotation vector at pi
    i = np.argmin(np.where(crosses, turn[:, :-1] + turn[:, 1:], np.inf), axis=1)
    lo, hi = grid[np.arange(k), i], grid[np.arange(k), i + 1]
    g_lo = g[np.arange(k), i]
    for _ in range(_SPIN_BISECTIONS):
        mid = 0.5 * (lo + hi)
        _, g_mid = at(mid[:, None])
        same = np.sign(g_mid[:, 0]) == np.sign(g_lo)
        lo, g_lo = np.where(same, mid, lo), np.where(same, g_mid[:, 0], g_lo)
        hi = np.where(same, hi, mid)
    x, _ = at(0.5 * (lo + hi)[:, None])
    return x[:, 0]


def _turn_to_slice(chart, F, x0, R_nom, c, u, k: int) -> np.ndarray:
    """(k, 6) chart points of the sphere turned about its centres ``c`` onto the slice ``F``.

    The unknown is the result's own rotation coordinate ``v`` (``R = exp(v) R_nom``,
    ``t = c - R u``); Newton on ``F (x(v) - x0) = 0`` with the Jacobian
    ``F [[r]x; I]`` (``r = R u``), exact up to the rotation's first order.
    """
    v = np.zeros((k, 3))
    for _ in range(_SPHERE_ITERS):
        Rv = exp_so3(v) @ R_nom
        x = np.hstack([c - Rv @ u - chart.nominal.position, v])
        g = (x - x0) @ F.T
        if np.all(np.abs(g) <= 0.5 * TOL.symmetry_slice):
            break
        rv = Rv @ u
        dx = np.concatenate([skew(rv), np.broadcast_to(np.eye(3), (k, 3, 3))], axis=1)
        J = np.einsum("ij,kjl->kil", F, dx)  # (k, f, 3)
        v = v - np.linalg.solve(J, g[..., None])[..., 0]
    Rv = exp_so3(v) @ R_nom
    return np.hstack([c - Rv @ u - chart.nominal.position, v])
