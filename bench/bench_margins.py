"""Benchmark of the margin stage (issue 3, section 7).

Margins along 1,000 directions of a 1,000-vertex mesh, by the batched vertex method
(one swept-cloud hull, then a matrix product) against a per-direction loop of
``scipy.optimize.linprog(method="highs")`` (one LP per direction and hull vertex),
in the same run; plus the swept-hull construction time.

    python bench/bench_margins.py [--loop-directions 3]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

from safeplan.geometry import Mesh
from safeplan.io.scenario import load_scenario
from safeplan.margins import MarginModel, fibonacci_directions, swept_hull
from safeplan.pose import compute_pose_bounds

ROOT = Path(__file__).resolve().parents[1]


def ellipsoid_mesh(n: int) -> Mesh:
    """A convex mesh with ``n`` vertices, every one on its hull."""
    pts = fibonacci_directions(n) * np.array([0.06, 0.04, 0.025])
    return Mesh.from_points(pts, source=f"ellipsoid, {n} vertices")


def best_of(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def linprog_margin(P, r: np.ndarray, d: np.ndarray, h_nom: float) -> float:
    """Linear margin along ``d`` by one linprog per hull vertex ``r_q``."""
    best = -np.inf
    for rq in r:
        c = np.concatenate([d, np.cross(rq, d)])
        res = linprog(-c, A_ub=P.A, b_ub=P.b, bounds=[(None, None)] * 6, method="highs")
        assert res.status == 0, res.message
        best = max(best, float(d @ rq) - res.fun)
    return best - h_nom


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vertices", type=int, default=1000)
    ap.add_argument("--directions", type=int, default=1000)
    ap.add_argument(
        "--loop-directions",
        type=int,
        default=3,
        help="directions timed with the linprog loop (it costs ~1.5 s each)",
    )
    args = ap.parse_args()

    scen = load_scenario(ROOT / "tests" / "data" / "margins" / "box_scenario.json")
    bounds = compute_pose_bounds(scen, chart="local")
    P, R = bounds.polytope, bounds.nominal.rotation
    shape = ellipsoid_mesh(args.vertices)
    D = fibonacci_directions(args.directions)
    print(
        f"polytope: {P.m} rows; mesh: {len(shape.hull_vertices())} hull vertices; "
        f"{args.directions} directions"
    )

    t_build, model = best_of(lambda: MarginModel.build(P, shape, R), 3)
    print(
        f"margin model (vertex enumeration + swept cloud hull): {1e3 * t_build:8.1f} ms "
        f"({len(model.vertices)} polytope vertices, {len(model.swept_points)} cloud-hull points)"
    )
    t_batch, rep = best_of(lambda: model.margin(D), 10)
    print(
        f"batch margins, {args.directions} directions:           {1e3 * t_batch:8.2f} ms "
        f"({1e6 * t_batch / args.directions:.1f} us per direction)"
    )
    t_sweep, sw = best_of(lambda: swept_hull(model), 3)
    print(
        f"swept hull (FCL-ready convex pieces):              {1e3 * t_sweep:8.1f} ms "
        f"({sum(len(p) for p in sw.pieces)} vertices)"
    )
    t_pad, _ = best_of(lambda: MarginModel.build(P, shape, R).padding, 1)
    print(f"model + exact padding:                             {1e3 * t_pad:8.1f} ms")

    r = shape.hull_vertices() @ R.T
    k = args.loop_directions
    t0 = time.perf_counter()
    loop = [linprog_margin(P, r, d, float(shape.support(R.T @ d))) for d in D[:k]]
    t_loop = (time.perf_counter() - t0) / k
    err = np.max(np.abs(np.array(loop) - rep.linear_m[:k]))
    print(
        f"linprog loop: {1e3 * t_loop:8.1f} ms per direction ({len(r)} LPs); "
        f"{args.directions} directions extrapolated: {t_loop * args.directions:7.1f} s"
    )
    print(f"largest difference batch vs loop on {k} directions: {err:.2e} m")
    print(
        f"speed-up of the batch over the loop: {t_loop * args.directions / t_batch:,.0f}x "
        f"(margins only), {t_loop * args.directions / (t_batch + t_build):,.0f}x "
        f"(including the model build)"
    )


if __name__ == "__main__":
    main()
