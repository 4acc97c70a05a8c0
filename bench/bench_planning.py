"""Planning benchmark (issue 4, section 7) on the shipped tasks, through the real pipeline.

Every number comes from ``load_task`` -> pose stage -> margins stage (inflation
``none`` / ``padding`` / ``swept``) -> ``SafetyChecker`` -> ``plan``, as
``safeplan plan`` runs it. Three shipped tasks (arm6 holding the demo's box, known
from six noisy contacts): ``demo`` (the ``safeplan demo`` task), ``narrow_shelf``
(a narrower, lower shelf) and ``divider`` (over a thin divider under a canopy).

1. State checks per second on the demo scene, holding the swept-inflated box against
   holding nothing (target: the object costs at most 1.3x), same configurations.
2. Edge checks: the edges RRTConnect asked for while planning the demo task, replayed
   through the certified validator and through OMPL's discrete validator (resolution
   0.01), same edges; the discrete validator's extra accepts are re-checked densely.
3. Planning time (OMPL solve, RRTConnect) per task, inflation mode and edge checking
   over many seeds: median and spread; certified vs discrete (target: at most 3x) and
   swept vs none, within the same run.

Run: ``python bench/bench_planning.py [--seeds 20] [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from importlib import metadata, resources
from pathlib import Path

import numpy as np

from safeplan.io import load_task
from safeplan.pipeline import prepare_grasp, run_task, scene_obstacles

MODES = ("none", "padding", "swept")
EDGES = ("certified", "discrete")


def task_paths() -> dict[str, Path]:
    data = Path(str(resources.files("safeplan") / "data"))
    return {
        "demo": data / "demo" / "task.yaml",
        "narrow_shelf": data / "tasks" / "narrow_shelf.yaml",
        "divider": data / "tasks" / "divider.yaml",
    }


def versions() -> str:
    names = ("safeplan", "numpy", "ompl", "python-fcl", "pin")
    found = []
    for n in names:
        try:
            found.append(f"{n} {metadata.version(n)}")
        except metadata.PackageNotFoundError:
            found.append(f"{n} ?")
    return (
        f"Python {platform.python_version()}, {platform.machine()}, "
        f"{os.cpu_count()} CPUs; " + ", ".join(found)
    )


def spread(xs) -> tuple[float, float, float]:
    p10, p50, p90 = np.percentile(np.asarray(xs, float), [10, 50, 90])
    return float(p50), float(p10), float(p90)


def best_rate(fn, qs, repeat: int) -> float:
    """Calls per second, best of ``repeat`` passes (the machine is shared and noisy)."""
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        for q in qs:
            fn(q)
        best = min(best, time.perf_counter() - t)
    return len(qs) / best


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------- 1. state checks
def bench_state_checks(task, n: int, repeat: int) -> str:
    from safeplan.planning import SafetyChecker

    robot = task.robot
    obstacles = scene_obstacles(task.scene)
    qs = np.random.default_rng(0).uniform(robot.lower, robot.upper, (n, robot.dof))
    bare = SafetyChecker(robot, obstacles)
    rows, rates = [], {}
    checkers = {"no object": bare}
    for mode in MODES:
        g = prepare_grasp(task.grasp, mode)
        checkers[f"box, {mode}"] = SafetyChecker(robot, obstacles, g.attached)
    # Interleave the passes so that load changes hit every variant alike.
    best = dict.fromkeys(checkers, 0.0)
    for _ in range(repeat):
        for name, ch in checkers.items():
            best[name] = max(best[name], best_rate(ch.is_valid_trusted, qs, 1))
    valid = {name: np.mean([ch.is_valid_trusted(q) for q in qs]) for name, ch in checkers.items()}
    for name, ch in checkers.items():
        rates[name] = best[name]
        hull = ch.validity.body_points[-1].shape[0] if ch.validity.attached else 0
        rows.append(
            [
                name,
                str(hull) if hull else "-",
                f"{rates[name]:,.0f}",
                f"{1e6 / rates[name]:.1f}",
                f"{valid[name]:.1%}",
                f"{rates['no object'] / rates[name]:.2f}x",
            ]
        )
    head = ["held object", "hull vertices", "checks/s", "us/check", "valid", "cost vs none"]
    return (
        f"### State checks (demo scene, {n} uniform random configurations, best of {repeat})\n\n"
        + table(head, rows)
        + "\n\nTarget: the held (swept) object costs at most 1.3x."
    )


# ---------------------------------------------------------------------- 2. edge checks
def record_edges(task, seeds: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """The edges RRTConnect asks the certified validator for on ``task`` (swept)."""
    from safeplan.planning import SafetyChecker, plan

    g = prepare_grasp(task.grasp, "swept")
    edges: list[tuple[np.ndarray, np.ndarray]] = []
    for seed in range(1, seeds + 1):
        checker = SafetyChecker(task.robot, scene_obstacles(task.scene), g.attached)
        inner = checker.check_motion_trusted

        def recording(qa, qb, inner=inner):
            edges.append((qa.copy(), qb.copy()))
            return inner(qa, qb)

        checker.check_motion_trusted = recording  # plan() hands this bound method to OMPL
        plan(checker, task.start, task.goal, seed=seed, time_limit_s=task.time_limit_s)
    return edges


def densely_free(checker, qa, qb, step_rad: float) -> bool:
    n = max(1, int(np.ceil(np.max(np.abs(qb - qa)) / step_rad)))
    return all(checker.is_valid_trusted(qa + (qb - qa) * (k / n)) for k in range(n + 1))


def bench_edges(task, seeds: int, dense_limit: int) -> str:
    from safeplan.adapters.ompl_ import JointSpaceProblem
    from safeplan.planning import SafetyChecker

    edges = record_edges(task, seeds)
    g = prepare_grasp(task.grasp, "swept")
    obstacles = scene_obstacles(task.scene)
    certified = SafetyChecker(task.robot, obstacles, g.attached)
    discrete = JointSpaceProblem(task.robot.lower, task.robot.upper, certified.is_valid_trusted)
    # Alternate chunks of edges between the validators: load changes hit both alike.
    vc, vd, tc, td = [], [], 0.0, 0.0
    for i in range(0, len(edges), 200):
        chunk = edges[i : i + 200]
        t = time.perf_counter()
        vc += [certified.check_motion_trusted(a, b) for a, b in chunk]
        tc += time.perf_counter() - t
        t = time.perf_counter()
        vd += [discrete.check_motion(a, b) for a, b in chunk]
        td += time.perf_counter() - t
    vc, vd = np.array(vc), np.array(vd)
    extra = [e for e, c, d in zip(edges, vc, vd, strict=True) if d and not c]
    wrong = [e for e, c, d in zip(edges, vc, vd, strict=True) if c and not d]
    checked = extra[:dense_limit]
    colliding = sum(not densely_free(certified, a, b, 1e-3) for a, b in checked)
    lengths = np.array([np.linalg.norm(b - a) for a, b in edges])
    rows = [
        ["discrete (OMPL, 0.01)", f"{td / len(edges) * 1e6:.0f}", str(int(vd.sum())), "1.00x"],
        [
            "certified",
            f"{tc / len(edges) * 1e6:.0f}",
            str(int(vc.sum())),
            f"{tc / td:.2f}x",
        ],
    ]
    return (
        f"### Edge checks ({len(edges)} edges RRTConnect asked for on the demo task, swept box, "
        f"{seeds} seeds; median length {np.median(lengths):.2f} rad)\n\n"
        + table(["validator", "us/edge", "accepted", "time vs discrete"], rows)
        + f"\n\nAccepted by the discrete validator only: {len(extra)}; of the first "
        f"{len(checked)}, {colliding} collide on a 0.001 rad re-check. Accepted by the "
        f"certified validator only: {len(wrong)} (must be 0)."
    )


# ---------------------------------------------------------------------- 3. planning
PLAN_HEAD = ["task", "inflation", "edges", "solved", "path certified", "median ms", "p10 ms"]
PLAN_HEAD += ["p90 ms", "median ms incl. simplify"]
RATIO_HEAD = ["task", "inflation", "certified / discrete (median)"]
RATIO_HEAD += ["certified / discrete (mean)", "certified: mode / none (median)"]


def bench_planning(tasks: dict, seeds: int, time_limit_s: float) -> tuple[str, str]:
    """Plans every task x mode x edge checking for seeds 1..``seeds``.

    Certified and discrete runs of one seed follow each other, so that load changes on a
    shared machine hit both alike.
    """
    rows, summary = [], []
    solve: dict[tuple[str, str, str], list[float]] = {}
    for name, task in tasks.items():
        for mode in MODES:
            total: dict[str, list[float]] = {e: [] for e in EDGES}
            solved = dict.fromkeys(EDGES, 0)
            certified = dict.fromkeys(EDGES, 0)
            for edge in EDGES:
                solve[name, mode, edge] = []
            for seed in range(1, seeds + 1):
                for edge in EDGES:
                    r = run_task(
                        task,
                        inflation=mode,
                        edge_checking=edge,
                        seed=seed,
                        time_limit_s=time_limit_s,
                    ).result
                    solve[name, mode, edge].append(r.planning_time_s)
                    total[edge].append(r.planning_time_s + r.simplification_time_s)
                    solved[edge] += r.solved
                    certified[edge] += r.certified
            for edge in EDGES:
                m, lo, hi = spread(solve[name, mode, edge])
                ms = spread(total[edge])[0]
                ms_cols = [f"{x * 1e3:.1f}" for x in (m, lo, hi, ms)]
                counts = [f"{solved[edge]}/{seeds}", f"{certified[edge]}/{seeds}"]
                rows.append([name, mode, edge, *counts, *ms_cols])
                print(f"  {name:13s} {mode:8s} {edge:9s} median {m * 1e3:8.1f} ms", file=sys.stderr)
        for mode in MODES:
            c, d = solve[name, mode, "certified"], solve[name, mode, "discrete"]
            vs_none = np.median(c) / np.median(solve[name, "none", "certified"])
            ratios = [np.median(c) / np.median(d), np.mean(c) / np.mean(d), vs_none]
            summary.append([name, mode, *(f"{x:.2f}x" for x in ratios)])
    plan_table = (
        f"### Planning time (RRTConnect, OMPL solve time, seeds 1-{seeds}, "
        f"time limit {time_limit_s:g} s)\n\n" + table(PLAN_HEAD, rows)
    )
    ratio_table = (
        "### Ratios (over the same seeds)\n\n"
        + table(RATIO_HEAD, summary)
        + "\n\nTarget: certified edge checking at most 3x the discrete validator's planning "
        "time. 'path certified' counts returned paths that pass `certify_path` (a path "
        "planned with discrete edges may cross an obstacle between two samples)."
    )
    return plan_table, ratio_table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None, help="planning seeds (default 20)")
    ap.add_argument("--time-limit", type=float, default=10.0, help="seconds per plan")
    ap.add_argument("--quick", action="store_true", help="fewer seeds, states and edges")
    args = ap.parse_args()
    seeds = args.seeds or (5 if args.quick else 20)
    n_states, repeat = (1000, 2) if args.quick else (5000, 3)
    edge_seeds, dense = (3, 10) if args.quick else (10, 50)
    tasks = {name: load_task(p) for name, p in task_paths().items()}
    cmd = "python bench/bench_planning.py " + " ".join(sys.argv[1:])
    print(f"## Planning benchmark\n\n`{cmd.strip()}`\n\n{versions()}\n")
    print(bench_state_checks(tasks["demo"], n_states, repeat) + "\n")
    print(bench_edges(tasks["demo"], edge_seeds, dense) + "\n")
    plan_table, ratio_table = bench_planning(tasks, seeds, args.time_limit)
    print(plan_table + "\n")
    print(ratio_table)


if __name__ == "__main__":
    main()
