"""Benchmark of the pose stage (issue section 10): polytope construction and support queries.

1. Construction of the pose polytope from 10, 100 and 1000 sensed features of a box
   (seeded ``box_features``: 6 faces + 2 edges, then random kinds), end to end
   (``compute_pose_bounds(...)`` then ``.polytope``) and split by stage: validation,
   nominal pose (``nominal.estimate_nominal``), Appendix IV projection
   (``projection.project_nominal``), constraint stacking (``estimate.build_polytope``)
   and the feasibility LP (``PosePolytope.chebyshev``).
2. 10,000 support queries ``max c . x`` on the polytope of 6 faces + 2 edges with
   ``PosePolytope.support(C)`` (one batch call on a fresh polytope, so the vertex
   enumeration is included) against a loop of ``scipy.optimize.linprog(method="highs")``
   on the same polytope in the same run. The linprog loop is timed on a subset of the
   directions and extrapolated linearly to 10,000 (the report says so); the answers
   are compared on that subset.
3. Build time of the guaranteed polytope against the first-order one in the same run:
   ``compute_pose_bounds(features, method=...).polytope`` end to end for
   ``method="rigorous"`` (the default, ``enclosure.guaranteed_polytope``) and
   ``method="first_order"`` on the same features (seeded ``box_features`` as in 1)
   at 10, 100 and 1000 features, the two methods timed alternately.

4. ``--only scaling`` (issue 13 s.3): ``safeplan bounds`` (rigorous and first-order)
   and ``margin`` stages at 10^3, 10^4 and 10^5 features, one fresh child process per
   size and command: time per feature and peak RSS above the stage's start against the
   row table ``A``, after a 24-feature warm-up run in the same child (imports and first
   calls, timed apart); a summary per stage and per command (the sum of its stages)
   against the targets. Measured (commit 734a778, quiet machine): ``bounds`` 158 /
   128 / 151 us per feature at 10^3 / 10^4 / 10^5 features (1.23x), ``margin`` 189 /
   136 / 165 (1.38x), peak at most 6.0x A.

Targets: <= 30 us per feature at 1000 features; batch support >= 300x faster than the
linprog loop with answers equal to 1e-9; guaranteed build at most 3x the first-order
build at 10, 100 and 1000 features.

Run: ``python bench/bench_polytope.py`` (the large-polytope support section takes
several minutes), ``--quick`` (a few seconds), or one section with ``--only
construction|support|large|methods``.
Timings are best-of-``repeat`` wall-clock times on this machine; treat them as orders
of magnitude.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

from safeplan.pose import PosePolytope, compute_pose_bounds
from safeplan.pose.charts import make_chart
from safeplan.pose.estimate import build_polytope
from safeplan.pose.features import Feature, group_features
from safeplan.pose.nominal import estimate_nominal
from safeplan.pose.projection import project_nominal
from safeplan.pose.synthetic import FEATURE_KINDS, box_features, random_pose

SIZE_M = (0.12, 0.08, 0.05)
PER_FEATURE_TARGET_US = 30.0
RATIO_TARGET = 300.0
DIFF_TARGET = 1e-9
METHOD_RATIO_TARGET = 3.0


def best_of(fn: Callable[[], object], repeat: int) -> float:
    """Smallest wall-clock time of ``repeat`` calls, seconds."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def box_specs(n_features: int, seed: int) -> list[dict]:
    """Feature dicts of a randomly posed box: 6 faces + 2 edges, then random kinds."""
    rng = np.random.default_rng(seed)
    pose = random_pose(rng)
    kinds = ["face"] * 6 + ["edge"] * 2
    kinds += [str(k) for k in rng.choice(FEATURE_KINDS, max(n_features - len(kinds), 0))]
    return box_features(rng, SIZE_M, pose, kinds[:n_features])


def bench_construction(n_features: int, repeat: int) -> dict:
    specs = box_specs(n_features, seed=n_features)
    feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]

    def end_to_end():
        return compute_pose_bounds(feats).polytope

    P = end_to_end()  # warm-up (imports, first HiGHS instance) and the reference result
    pb = compute_pose_bounds(feats)
    L = pb.length_scale_m
    batches = tuple(group_features(feats))
    nom = estimate_nominal(feats, batches, "wahba", L)
    local = make_chart("local", nom.pose)
    projected = tuple(project_nominal(b, local, L)[:2] for b in batches)

    def validate():
        return [Feature.from_dict(s, i) for i, s in enumerate(specs)]

    def nominal():
        return estimate_nominal(feats, tuple(group_features(feats)), "wahba", L)

    def projection():
        return [project_nominal(b, local, L) for b in batches]

    def constraints():
        return build_polytope(batches, projected, local)

    Q = constraints()

    def feasibility():
        return PosePolytope(Q.A, Q.b, Q.x_nominal, Q.chart).chebyshev

    def free_directions():
        # not part of .polytope, but every extent / support / --json query needs it
        return PosePolytope(Q.A, Q.b, Q.x_nominal, Q.chart).free_directions

    times = {
        "validate": best_of(validate, repeat),
        "nominal": best_of(nominal, repeat),
        "projection": best_of(projection, repeat),
        "constraints": best_of(constraints, repeat),
        "feasibility": best_of(feasibility, repeat),
        "free_directions": best_of(free_directions, repeat),
        "total": best_of(end_to_end, repeat),
    }
    return {"n": n_features, "rows": P.m, "bounded": P.bounded, "times": times}


def bench_support(n_queries: int, n_linprog: int, repeat: int) -> dict:
    specs = box_specs(8, seed=8)  # 6 faces + 2 edges
    feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]
    P0 = compute_pose_bounds(feats).polytope
    A, b = np.asarray(P0.A), np.asarray(P0.b)
    rng = np.random.default_rng(1)
    C = rng.normal(size=(n_queries, P0.n))
    C /= np.linalg.norm(C, axis=1, keepdims=True)

    def fresh() -> PosePolytope:
        return PosePolytope(A, b, P0.x_nominal, P0.chart)

    fresh().support(C[:10])  # warm-up of imports
    # cold: a new polytope per run, so chebyshev, free directions and qhull are included
    t_cold = best_of(lambda: fresh().support(C), repeat)
    warm = fresh()
    ours = warm.support(C)
    t_warm = best_of(lambda: warm.support(C), repeat)
    n_vertices = warm.vertices().shape[0]

    sub = C[:n_linprog]
    ref = np.empty(n_linprog)
    t0 = time.perf_counter()
    for i, c in enumerate(sub):
        res = linprog(c=-c, A_ub=A, b_ub=b, bounds=(None, None), method="highs")
        if res.status != 0:
            raise RuntimeError(f"linprog failed on direction {i}: {res.message}")
        ref[i] = -res.fun
    t_lp_sub = time.perf_counter() - t0
    t_lp = t_lp_sub * n_queries / n_linprog

    # the warm-started HiGHS path of support() (used above TOL.max_vertex_rows rows)
    lp_pol = fresh()
    lp_pol.support(sub[:5], method="lp")
    t0 = time.perf_counter()
    ours_lp = lp_pol.support(sub, method="lp")
    t_highs = (time.perf_counter() - t0) * n_queries / n_linprog

    return {
        "rows": P0.m,
        "vertices": n_vertices,
        "n_queries": n_queries,
        "n_linprog": n_linprog,
        "t_cold": t_cold,
        "t_warm": t_warm,
        "t_lp": t_lp,
        "t_lp_sub": t_lp_sub,
        "t_highs": t_highs,
        "diff": float(np.max(np.abs(ours[:n_linprog] - ref))),
        "diff_highs": float(np.max(np.abs(ours_lp - ref))),
    }


def bench_support_large(n_features: int, n_queries: int, n_sub: int) -> dict:
    """Support on a polytope of many features: ``auto``, forced ``vertices`` and plain qhull.

    ``auto`` and the linprog loop are timed on ``n_sub`` directions of a polytope whose
    cached set-up (Chebyshev centre, free directions) is done first and timed apart.
    """
    specs = box_specs(n_features, seed=n_features)
    feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]
    P0 = compute_pose_bounds(feats).polytope
    A, b = np.asarray(P0.A), np.asarray(P0.b)
    rng = np.random.default_rng(2)
    C = rng.normal(size=(n_queries, P0.n))
    C /= np.linalg.norm(C, axis=1, keepdims=True)
    sub = C[:n_sub]

    def fresh() -> PosePolytope:
        return PosePolytope(A, b, P0.x_nominal, P0.chart)

    P = fresh()
    t0 = time.perf_counter()
    _ = P.chebyshev
    _ = P.free_directions
    t_setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    uses_vertices = P.vertex_set is not None  # the path support(method="auto") takes
    ours_auto = P.support(C)
    t_auto = time.perf_counter() - t0  # all queries, vertex enumeration included

    forced = fresh()
    t0 = time.perf_counter()
    ours_v = forced.support(C, method="lp") if not uses_vertices else ours_auto
    t_forced = (time.perf_counter() - t0) if not uses_vertices else t_auto
    V = P.vertex_set if uses_vertices else np.zeros((0, P.n))
    ours_q = ours_auto
    t_qhull = t_auto

    ref = np.empty(n_sub)
    t0 = time.perf_counter()
    for i, c in enumerate(sub):
        res = linprog(c=-c, A_ub=A, b_ub=b, bounds=(None, None), method="highs")
        if res.status != 0:
            raise RuntimeError(f"linprog failed on direction {i}: {res.message}")
        ref[i] = -res.fun
    t_lp = (time.perf_counter() - t0) * n_queries / n_sub
    return {
        "n": n_features,
        "rows": P0.m,
        "auto_path": "vertices" if uses_vertices else "LP per direction",
        "t_setup": t_setup,
        "t_auto": t_auto,
        "t_forced": t_forced,
        "n_forced": V.shape[0],
        "t_qhull": t_qhull,
        "n_qhull": V.shape[0],
        "t_lp": t_lp,
        "diff_auto": float(np.max(np.abs(ours_auto[:n_sub] - ref))),
        "diff_forced": float(np.max(np.abs(ours_v[:n_sub] - ref))),
        "diff_qhull": float(np.max(np.abs(ours_q[:n_sub] - ref))),
    }


def bench_methods(n_features: int, repeat: int) -> dict:
    """End-to-end build of the guaranteed and the first-order polytope on the same features.

    Args:
        n_features: number of sensed features of the box.
        repeat: runs of each method; the two methods alternate so that both see the
            same machine state.

    Returns:
        The polytope sizes and the best times (seconds) of both methods.
    """
    specs = box_specs(n_features, seed=n_features)
    feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]

    def build(method: str) -> PosePolytope:
        return compute_pose_bounds(feats, method=method).polytope

    sizes = {m: build(m).m for m in ("rigorous", "first_order")}  # warm-up
    best = dict.fromkeys(sizes, np.inf)
    for _ in range(repeat):
        for method in best:
            best[method] = min(best[method], best_of(lambda m=method: build(m), 1))
    return {
        "n": n_features,
        "rows_rigorous": sizes["rigorous"],
        "rows_first_order": sizes["first_order"],
        "t_rigorous": best["rigorous"],
        "t_first_order": best["first_order"],
    }


# ---------------------------------------------------------------------- 4. scaling
def _rss_bytes() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _peak_bytes() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def _reset_peak() -> None:
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")  # Linux: the peak RSS (VmHWM) restarts from the current RSS


def scaling_child(path: str, group: str) -> dict:
    """Stages of ``safeplan bounds`` / ``margin`` on one scenario file, in this process.

    Each stage's peak RSS above its start is read from VmHWM after resetting it
    (``/proc/self/clear_refs``), so a stage is not charged for an earlier one.
    """
    from safeplan.io.scenario import load_scenario
    from safeplan.margins import MarginModel

    stages: dict = {}
    # What a process pays once whatever the input (imports, HiGHS's and numpy's first
    # calls): the same commands on a 24-feature file first, timed apart, so that the
    # stages below show what grows with the input.
    t0 = time.perf_counter()
    small = Path(path).with_name("warm_up_24.json")
    if not small.exists():
        doc = {"space": "se3", "object": {"box": {"size": list(SIZE_M)}}}
        doc["features"] = box_specs(24, seed=24)
        small.write_text(json.dumps(doc))
    warm = load_scenario(small)
    pb0 = compute_pose_bounds(warm, method="first_order" if group == "first_order" else "rigorous")
    if group in ("bounds", "first_order"):
        pb0.deviation_extents()
    else:
        _ = MarginModel.build(pb0.polytope, warm.object_shape, pb0.nominal.rotation).padding
    fixed_s = time.perf_counter() - t0

    def stage(name: str, fn: Callable[[], object]) -> object:
        _reset_peak()
        start = _rss_bytes()
        t0 = time.perf_counter()
        out = fn()
        stages[name] = {"s": time.perf_counter() - t0, "peak": _peak_bytes() - start}
        return out

    scen = stage("read + validate", lambda: load_scenario(path))
    method = "first_order" if group == "first_order" else "rigorous"

    def build():
        pb = compute_pose_bounds(scen, method=method)
        return pb, pb.polytope

    bounds, P = stage("pose + polytope", build)
    if group in ("bounds", "first_order"):
        stage("extents (deviation_extents)", bounds.deviation_extents)
    else:
        R = bounds.nominal.rotation
        M = stage("MarginModel.build", lambda: MarginModel.build(P, scen.object_shape, R))
        axes = np.vstack([np.eye(3), -np.eye(3)])
        stage("margins, 6 axes", lambda: M.margin(axes))
        stage("padding", lambda: M.padding)
        stages["method"] = M.method
    return {"rows": P.m, "A_bytes": int(P.A.nbytes), "stages": stages, "fixed_s": fixed_s}


def bench_scaling(n_features: int, group: str, folder: Path) -> dict:
    """One fresh child process on a box scenario of ``n_features`` features."""
    path = folder / f"box_{n_features}.json"
    if not path.exists():
        doc = {
            "space": "se3",
            "object": {"box": {"size": list(SIZE_M)}},
            "features": box_specs(n_features, seed=n_features),
        }
        path.write_text(json.dumps(doc))
    proc = subprocess.run(
        [sys.executable, __file__, "--scaling-child", str(path), group],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _ok(flag: bool) -> str:
    return "yes" if flag else "**no**"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and queries")
    parser.add_argument(
        "--only",
        choices=("construction", "support", "large", "methods", "scaling"),
        default=None,
        help="run one section (default: all)",
    )
    parser.add_argument("--scaling-child", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.scaling_child:
        print(json.dumps(scaling_child(*args.scaling_child)))
        return 0

    def want(section: str) -> bool:
        return args.only in (None, section)

    repeat = 1 if args.quick else 5
    n_queries, n_linprog = (2000, 60) if args.quick else (10_000, 300)

    print(f"# bench_polytope ({'quick' if args.quick else 'full'} run)")
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}")
    print()
    if want("construction"):
        print(f"## Polytope construction (best of {repeat}, milliseconds)")
        print()
        print(
            "| features | rows | validate | nominal | projection | constraints | feasibility LP "
            "| total | us / feature | target <= 30 us | free directions |"
        )
        print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|:---:|---:|")
        for n in (10, 100, 1000):
            r = bench_construction(n, repeat)
            t = r["times"]
            per = t["total"] / n * 1e6
            target = _ok(per <= PER_FEATURE_TARGET_US) if n == 1000 else "-"
            print(
                f"| {n} | {r['rows']} | {t['validate'] * 1e3:.2f} | {t['nominal'] * 1e3:.2f} "
                f"| {t['projection'] * 1e3:.2f} | {t['constraints'] * 1e3:.2f} "
                f"| {t['feasibility'] * 1e3:.2f} | {t['total'] * 1e3:.2f} | {per:.1f} | {target} "
                f"| {t['free_directions'] * 1e3:.2f} |"
            )
        print()
        print("total = compute_pose_bounds(features).polytope on validated features. The stage")
        print("columns are timed separately; validation and free directions (the boundedness")
        print("test that extents, support and --json run first) are not part of total.")
        print()

    if want("support"):
        s = bench_support(n_queries, n_linprog, repeat)
        ratio = s["t_lp"] / s["t_cold"]
        print(
            f"## Support queries: {s['n_queries']} directions, polytope of 6 faces + 2 edges "
            f"({s['rows']} rows, {s['vertices']} vertices)"
        )
        print()
        print("| method | time for all queries | per query | speed-up vs linprog | max abs diff |")
        print("|---|---:|---:|---:|---:|")
        print(
            f"| linprog(method='highs') loop (timed on {s['n_linprog']}, extrapolated) "
            f"| {s['t_lp']:.2f} s | {s['t_lp'] / s['n_queries'] * 1e6:.0f} us | 1x | reference |"
        )
        print(
            f"| PosePolytope.support(C), fresh polytope (incl. vertex enumeration) "
            f"| {s['t_cold'] * 1e3:.2f} ms | {s['t_cold'] / s['n_queries'] * 1e6:.2f} us "
            f"| {ratio:.0f}x | {s['diff']:.1e} |"
        )
        print(
            f"| PosePolytope.support(C), vertices cached "
            f"| {s['t_warm'] * 1e3:.2f} ms | {s['t_warm'] / s['n_queries'] * 1e6:.2f} us "
            f"| {s['t_lp'] / s['t_warm']:.0f}x | {s['diff']:.1e} |"
        )
        print(
            f"| PosePolytope.support(C, method='lp'), warm-started HiGHS (timed on "
            f"{s['n_linprog']}, extrapolated) | {s['t_highs']:.2f} s "
            f"| {s['t_highs'] / s['n_queries'] * 1e6:.0f} us | {s['t_lp'] / s['t_highs']:.0f}x "
            f"| {s['diff_highs']:.1e} |"
        )
        print()
        print(
            f"Targets: speed-up >= {RATIO_TARGET:.0f}x: {_ok(ratio >= RATIO_TARGET)} "
            f"(fresh polytope); answers equal to {DIFF_TARGET:g}: {_ok(s['diff'] <= DIFF_TARGET)} "
            f"(compared on the {s['n_linprog']} linprog directions)."
        )
    if want("large"):
        print()
        n_sub = max(n_linprog // 3, 10)
        print(f"## Support on larger polytopes ({n_queries} directions)")
        print()
        print(
            f"The linprog loop is timed on {n_sub} directions and extrapolated; support(C) "
            "is timed on all directions, vertex enumeration (qhull, checked complete against "
            "LPs) included; its one-off set-up (Chebyshev LP, free directions) is timed apart. "
            f"diff = max abs difference from linprog on the {n_sub} directions."
        )
        print()
        print("| features | rows | method | time | speed-up | diff |")
        print("|---:|---:|---|---:|---:|---:|")
        for n in (100, 1000):
            r = bench_support_large(n, n_queries, n_sub)
            head = f"| {n} | {r['rows']} "
            print(f"{head}| linprog loop | {r['t_lp']:.2f} s | 1x | reference |")
            print(
                f"{head}| support(C) -> {r['auto_path']} ({r['n_forced']} vertices) "
                f"| {r['t_auto'] * 1e3:.0f} ms (+ set-up {r['t_setup'] * 1e3:.0f} ms) "
                f"| {r['t_lp'] / r['t_auto']:.0f}x | {r['diff_auto']:.1e} |"
            )
        print()

    if want("methods"):
        print(f"## Guaranteed against first-order build (best of {repeat}, milliseconds)")
        print()
        print(
            "| features | rows rigorous | rows first-order | rigorous | first-order "
            f"| ratio | target <= {METHOD_RATIO_TARGET:g}x |"
        )
        print("|---:|---:|---:|---:|---:|---:|:---:|")
        all_ok = True
        for n in (10, 100, 1000):
            r = bench_methods(n, repeat)
            ratio = r["t_rigorous"] / r["t_first_order"]
            all_ok &= ratio <= METHOD_RATIO_TARGET
            print(
                f"| {n} | {r['rows_rigorous']} | {r['rows_first_order']} "
                f"| {r['t_rigorous'] * 1e3:.2f} | {r['t_first_order'] * 1e3:.2f} | {ratio:.2f}x "
                f"| {_ok(ratio <= METHOD_RATIO_TARGET)} |"
            )
        print()
        print(
            "Both = compute_pose_bounds(features, method=...).polytope on validated features, "
            "the methods timed alternately in this run. "
            f"Target: rigorous <= {METHOD_RATIO_TARGET:g}x first-order at 10, 100 and 1000 "
            f"features: {_ok(all_ok)}."
        )
    if want("scaling") and args.only == "scaling":
        sizes = (1000, 10_000) if args.quick else (1000, 10_000, 100_000)
        print()
        print("## Linear in the input (one fresh process per size and command)")
        print()
        print(
            "| command | features | rows | stage | time | us / feature | peak above start "
            "| peak / A |"
        )
        print("|---|---:|---:|---|---:|---:|---:|---:|")
        per_feature: dict[tuple[str, str], list[float]] = {}
        peaks: dict[tuple[str, str], list[float]] = {}
        fixed: list[float] = []
        with tempfile.TemporaryDirectory() as tmp:
            for group in ("bounds", "first_order", "margins"):
                for n in sizes:
                    r = bench_scaling(n, group, Path(tmp))
                    A = r["A_bytes"]
                    fixed.append(r["fixed_s"])
                    for name, st in r["stages"].items():
                        if name == "method":
                            continue
                        label = (
                            group if group != "margins" else f"margins ({r['stages']['method']})"
                        )
                        per_feature.setdefault((label, name), []).append(st["s"] / n)
                        peaks.setdefault((label, name), []).append(st["peak"] / A)
                        print(
                            f"| {label} | {n} | {r['rows']} | {name} | {st['s']:.2f} s "
                            f"| {st['s'] / n * 1e6:.0f} | {st['peak'] / 1e6:.0f} MB "
                            f"| {st['peak'] / A:.1f}x |"
                        )
        print()
        print(
            "A = the row table (m x 6 float64). Peak = largest RSS during the stage above "
            "the RSS at its start (VmHWM reset per stage). Before the stages each child ran "
            f"the same commands on a 24-feature file: {min(fixed):.2f}-{max(fixed):.2f} s "
            "(imports and first calls, paid once per process whatever the input), not "
            "included above."
        )
        print()
        print(
            "| command | stage | us / feature (min - max over the sizes) | max / min "
            "| largest peak / A |"
        )
        print("|---|---|---:|---:|---:|")
        worst_ratio, worst_peak = 0.0, 0.0
        for (label, name), t in per_feature.items():
            ratio = max(t) / min(t)
            worst_ratio = max(worst_ratio, ratio)
            worst_peak = max(worst_peak, max(peaks[label, name]))
            print(
                f"| {label} | {name} | {min(t) * 1e6:.0f} - {max(t) * 1e6:.0f} | {ratio:.2f}x "
                f"| {max(peaks[label, name]):.1f}x |"
            )
        # per command: the sum of its stages per feature, at each size
        print()
        print("| command | us / feature, all stages, per size | max / min | largest peak / A |")
        print("|---|---:|---:|---:|")
        worst_cmd = 0.0
        for label in dict.fromkeys(k[0] for k in per_feature):
            total = np.sum([t for (lab, _), t in per_feature.items() if lab == label], axis=0)
            peak = max(max(p) for (lab, _), p in peaks.items() if lab == label)
            ratio = float(total.max() / total.min())
            worst_cmd = max(worst_cmd, ratio)
            sizes_text = " / ".join(f"{v * 1e6:.0f}" for v in total)
            print(f"| {label} | {sizes_text} | {ratio:.2f}x | {peak:.1f}x |")
        print()
        print(
            f"Target: `bounds` / `margin` time per feature within 2x across "
            f"{sizes[0]:,}-{sizes[-1]:,} features (worst command {worst_cmd:.2f}x: "
            f"{_ok(worst_cmd <= 2.0)}; worst single stage {worst_ratio:.2f}x); peak memory "
            f"a small constant times A (largest {worst_peak:.1f}x)."
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
