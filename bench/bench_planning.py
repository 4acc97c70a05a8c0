"""Planning benchmark (issue 4, section 7).

Measures, on arm6 among boxes (table, post, shelf, floor, and a wall between
start and goal):

1. state checks per second with and without the held object (target: the
   object costs at most 1.3x);
2. planning time over many seeds for three held-object geometries, standing in
   for the inflation modes until the margins stage provides them (``none``: the
   nominal box; ``padding``: grown 1 cm; ``swept``: grown 2 cm), each with
   certified and with OMPL's discrete edge checking (target: certified at most
   3x discrete);
3. the cost of one edge check, certified vs discrete, on random edges.

Run: ``python bench/bench_planning.py [--seeds 20]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # for tests.planning_helpers

from safeplan.adapters import fcl_
from safeplan.adapters.ompl_ import JointSpaceProblem
from safeplan.planning import AttachedObject, Obstacle, SafetyChecker, plan
from tests.planning_helpers import arm6, pose, table_scene

START = np.zeros(6)
GOAL = np.array([0.2, 1.4, -0.1, 0.8, -0.8, 0.7])
BOX = np.array([0.12, 0.08, 0.05])
MODES = {"none": 0.0, "padding": 0.01, "swept": 0.02}


def scene():
    return [*table_scene(), Obstacle("wall", fcl_.box([0.05, 0.6, 0.5]), pose(0.45, 0.0, 0.75))]


def held(grow: float) -> AttachedObject:
    # the fingers clamp the box across y: grow it in x and z only, and away from the palm
    size = BOX + np.array([2 * grow, 0.0, 2 * grow])
    return AttachedObject(
        "tool0", pose(0.0, 0.0, grow), [fcl_.box(size)], touching=("finger_left", "finger_right")
    )


def rate(fn, qs) -> float:
    t = time.perf_counter()
    for q in qs:
        fn(q)
    return len(qs) / (time.perf_counter() - t)


def stats(xs) -> str:
    xs = np.asarray(xs)
    p10, p50, p90 = np.percentile(xs, [10, 50, 90])
    return f"median {p50:7.3f}  p10 {p10:7.3f}  p90 {p90:7.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--time-limit", type=float, default=10.0)
    args = ap.parse_args()
    robot = arm6()
    rng = np.random.default_rng(0)
    qs = rng.uniform(robot.lower, robot.upper, (5000, robot.dof))

    print("== state checks ==")
    bare = SafetyChecker(robot, scene())
    holding = SafetyChecker(robot, scene(), held(0.02))
    r0, r1 = rate(bare.is_valid_trusted, qs), rate(holding.is_valid_trusted, qs)
    print(
        f"without object {r0:9.0f} /s   with object {r1:9.0f} /s   "
        f"cost {r0 / r1:.2f}x (target <= 1.3x)"
    )

    print("== edge checks (random edges of length <= 1 rad, both ends valid) ==")
    edges = []
    while len(edges) < 300:
        a = rng.uniform(robot.lower, robot.upper)
        b = np.clip(a + rng.normal(size=6) * 0.4, robot.lower, robot.upper)
        if holding.is_valid_trusted(a) and holding.is_valid_trusted(b):
            edges.append((a, b))
    discrete = JointSpaceProblem(robot.lower, robot.upper, holding.is_valid_trusted)
    t = time.perf_counter()
    vd = [discrete.check_motion(a, b) for a, b in edges]
    td = (time.perf_counter() - t) / len(edges)
    t = time.perf_counter()
    vc = [holding.check_motion_trusted(a, b) for a, b in edges]
    tc = (time.perf_counter() - t) / len(edges)
    wrong = sum(c and not d for c, d in zip(vc, vd, strict=True))
    print(
        f"discrete {td * 1e6:8.0f} us/edge ({sum(vd)} accepted)   "
        f"certified {tc * 1e6:8.0f} us/edge "
        f"({sum(vc)} accepted)   ratio {tc / td:.2f}x; certified-only accepts: {wrong}"
    )

    print(f"== planning, RRTConnect, {args.seeds} seeds (time in s) ==")
    for mode, grow in MODES.items():
        checker = SafetyChecker(robot, scene(), held(grow))
        for edge in ("discrete", "certified"):
            times, solved, cert = [], 0, 0
            for seed in range(1, args.seeds + 1):
                res = plan(
                    checker,
                    START,
                    GOAL,
                    seed=seed,
                    time_limit_s=args.time_limit,
                    edge_checking=edge,
                )
                times.append(res.planning_time_s + res.simplification_time_s)
                solved += res.solved
                cert += res.certified
            print(
                f"{mode:8s} {edge:9s} {stats(times)}  "
                f"solved {solved}/{args.seeds}  certified {cert}/{args.seeds}"
            )


if __name__ == "__main__":
    main()
