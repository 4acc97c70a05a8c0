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
    out = []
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
    Chebyshev centre; those passing :meth:`PoseBounds.is_consistent` are kept.

    Args:
        bounds: a :class:`safeplan.pose.PoseBounds`.
        n: number of poses wanted.
        rng: seeded generator.
        grow: growth factor of the candidate region (covers linearisation error).
    """
    P = bounds.polytope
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
