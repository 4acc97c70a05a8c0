"""Benchmark of the margin stage (issue 3, section 7).

Margins along 1,000 directions of a 1,000-vertex mesh, by the batched vertex method
(one swept-cloud hull, then a matrix product) against a per-direction loop of
``scipy.optimize.linprog(method="highs")`` (one LP per direction and hull vertex),
in the same run; plus the swept-hull construction time.

    python bench/bench_margins.py [--loop-directions 3]
    python bench/bench_margins.py --large-mesh 1000000   # issue 13 s.3
    python bench/bench_margins.py --decomp-cache         # issue 13 s.3

``--large-mesh N``: a convex mesh of N vertices, every one on its hull (the worst
case: no vertex is dropped by taking the hull), in a fresh child process: hull,
margin model, margins along 1,006 directions, padding and both inflations, each
with its time and its peak RSS above the stage's start against the vertex array.
``--decomp-cache``: ``Mesh.convex_pieces()`` of a non-convex mesh in two fresh
processes sharing one empty cache folder: the first runs coacd, the second reads
the on-disk entry (safeplan/geometry/decomp_cache.py); the ratio of the two.

Measured (shared 2-core machine): 10^6 vertices: hull 17.6 s (peak 27x the 24 MB
vertex array), margin model 46.8 s (14x), 1,006 margins 7.5 s, padding 3.5 s (19x),
padding / swept inflation 33.6 / 28.6 s (18x). Cache: first 0.49 s, second 5.9 ms (83x).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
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


def _stage_meter():
    """``stage(name, fn)`` timing ``fn`` and its peak RSS above its start (Linux VmHWM)."""
    page = os.sysconf("SC_PAGE_SIZE")
    stages: dict = {}

    def stage(name, fn):
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")  # the peak RSS restarts from the current RSS
        with open("/proc/self/statm") as fh:
            start = int(fh.read().split()[1]) * page
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        with open("/proc/self/status") as fh:
            hwm = next(int(x.split()[1]) * 1024 for x in fh if x.startswith("VmHWM"))
        stages[name] = {"s": dt, "peak": hwm - start}
        return out

    return stage, stages


def large_mesh_child(n: int) -> dict:
    from safeplan.margins import inflate

    stage, stages = _stage_meter()
    scen = load_scenario(ROOT / "tests" / "data" / "margins" / "box_scenario.json")
    bounds = compute_pose_bounds(scen, chart="local")
    P, R = bounds.polytope, bounds.nominal.rotation
    pts = fibonacci_directions(n) * np.array([0.06, 0.04, 0.025])
    mesh = stage("hull (Mesh.from_points)", lambda: Mesh.from_points(pts, source="ellipsoid"))
    model = stage("MarginModel.build", lambda: MarginModel.build(P, mesh, R))
    D = np.vstack([np.eye(3), -np.eye(3), fibonacci_directions(1000)])
    stage("margins, 1006 directions", lambda: model.margin(D))
    stage("padding (exact)", lambda: model.padding)
    stage("inflate padding", lambda: inflate(model, "padding"))
    stage("inflate swept", lambda: inflate(model, "swept"))
    return {"vertices": n, "vertex_bytes": int(pts.nbytes), "stages": stages}


def _l_plate() -> Mesh:
    """A non-convex mesh: an L-shaped plate (coacd splits it into a few pieces)."""
    from safeplan.pose.synthetic import l_bracket_mesh

    V, F = l_bracket_mesh(length=0.1, height=0.1, thickness=0.01, depth=0.01)
    return Mesh(V, F, source="L plate")


def decomp_child() -> dict:
    mesh = _l_plate()
    _ = mesh.is_convex  # imports (trimesh, qhull) are not part of a decomposition
    t0 = time.perf_counter()
    pieces = mesh.convex_pieces()
    return {"s": time.perf_counter() - t0, "pieces": len(pieces)}


def _child(args: list[str], env: dict | None = None) -> dict:
    proc = subprocess.run(
        [sys.executable, __file__, *args], capture_output=True, text=True, check=True, env=env
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def bench_large_mesh(n: int) -> None:
    r = _child(["--large-mesh-child", str(n)])
    print(f"## Mesh of {n:,} vertices, all on the hull (one fresh process)")
    print()
    print("| stage | time | peak above start | peak / vertex array |")
    print("|---|---:|---:|---:|")
    for name, st in r["stages"].items():
        print(
            f"| {name} | {st['s']:.2f} s | {st['peak'] / 1e6:.0f} MB "
            f"| {st['peak'] / r['vertex_bytes']:.1f}x |"
        )
    print()
    print(f"vertex array: {r['vertex_bytes'] / 1e6:.0f} MB ({n:,} x 3 float64)")


def bench_decomp_cache() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "SAFEPLAN_CACHE_DIR": tmp}
        first = _child(["--decomp-child"], env)
        second = _child(["--decomp-child"], env)
    print(
        f"convex_pieces() of a non-convex mesh ({first['pieces']} pieces): first run "
        f"(coacd) {first['s']:.2f} s, second run (on-disk cache) {second['s'] * 1e3:.1f} ms: "
        f"{first['s'] / second['s']:.0f}x"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--large-mesh", type=int, default=None, help="vertices of the large mesh")
    ap.add_argument("--decomp-cache", action="store_true", help="decomposition cache line")
    ap.add_argument("--large-mesh-child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--decomp-child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--vertices", type=int, default=1000)
    ap.add_argument("--directions", type=int, default=1000)
    ap.add_argument(
        "--loop-directions",
        type=int,
        default=3,
        help="directions timed with the linprog loop (it costs ~1.5 s each)",
    )
    args = ap.parse_args()
    if args.large_mesh_child:
        print(json.dumps(large_mesh_child(args.large_mesh_child)))
        return
    if args.decomp_child:
        print(json.dumps(decomp_child()))
        return
    if args.large_mesh or args.decomp_cache:
        if args.large_mesh:
            bench_large_mesh(args.large_mesh)
        if args.decomp_cache:
            bench_decomp_cache()
        return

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
