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

Run: ``python bench/bench_planning.py [--seeds 20] [--quick]``; ``--sections clearance``
times ``path_clearance`` on planned MotionBenchMaker paths against the old search.
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import sys
import time
from importlib import metadata, resources
from pathlib import Path

import numpy as np

from safeplan.evaluation.mbm.trial import SIMPLIFY_TIME_S
from safeplan.io import load_task
from safeplan.pipeline import prepare_grasp, run_task, scene_obstacles

MODES = ("none", "padding", "swept")
#: The commit whose certifier is run side by side as "today" (before the speed work).
REFERENCE_COMMIT = "fff5e9f"
EDGES = ("certified", "discrete")


def task_paths() -> dict[str, Path]:
    data = Path(str(resources.files("safeplan") / "data"))
    return {
        "demo": data / "demo" / "task.yaml",
        "narrow_shelf": data / "tasks" / "narrow_shelf.yaml",
        "divider": data / "tasks" / "divider.yaml",
        "slot": data / "tasks" / "slot.yaml",
    }


#: Shipped tasks whose passage the swept hull narrows (issue 13, section 2).
NARROW_TASKS = ("divider", "narrow_shelf", "slot")


def versions() -> str:
    names = ("safeplan", "numpy", "numba", "ompl", "python-fcl", "pin")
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


def bench_planning(tasks: dict, seeds: int, time_limit_s: float) -> tuple[str, str, dict]:
    """Plans every task x mode x edge checking for seeds 1..``seeds``.

    Certified and discrete runs of one seed follow each other, so that load changes on a
    shared machine hit both alike.
    """
    rows, summary = [], []
    solve: dict[tuple[str, str, str], list[float]] = {}
    totals: dict[tuple[str, str], list[float]] = {}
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
            totals[name, mode] = total["certified"]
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
    swept_vs_none = {
        name: (
            float(
                np.median(solve[name, "swept", "certified"])
                / np.median(solve[name, "none", "certified"])
            ),
            float(np.median(totals[name, "swept"]) / np.median(totals[name, "none"])),
        )
        for name in tasks
    }
    return plan_table, ratio_table, swept_vs_none


# ---------------------------------------------------------------------- 4. MotionBenchMaker speed
class CoalBaseline:
    """What users run today: OMPL RRTConnect, Pinocchio/coal state checks, discrete edges.

    The Panda's collision model from its URDF (fingers locked open, SRDF pairs), the
    scene's boxes and cylinders as coal objects on the universe, and the held box at its
    nominal (estimated) pose as a geometry object on the TCP's joint. A state is valid
    when ``pin.computeCollisions`` finds no colliding pair (stopping at the first);
    edges are OMPL's discrete validator at its default resolution; the path is
    shortcut with OMPL's simplifier under the same budget as ``plan()``.
    """

    def __init__(self, task, T_link_object: np.ndarray) -> None:
        import coal
        import pinocchio as pin

        from safeplan.geometry.primitives import Box, Cylinder, Sphere
        from safeplan.planning.robots import builtin_robot_files

        files = builtin_robot_files("panda")
        dirs = [str(d) for d in files.package_dirs]
        full, gfull, _ = pin.buildModelsFromUrdf(str(files.urdf), package_dirs=dirs)
        q0 = pin.neutral(full)
        locked = []
        for name, value in files.locked_joints.items():
            jid = full.getJointId(name)
            q0[full.joints[jid].idx_q] = value
            locked.append(jid)
        model, gmodel = pin.buildReducedModel(full, gfull, locked, q0)
        robot_geoms = len(gmodel.geometryObjects)
        gmodel.addAllCollisionPairs()
        pin.removeCollisionPairs(model, gmodel, str(files.srdf))
        self_pairs = [(p.first, p.second) for p in gmodel.collisionPairs]
        gmodel.removeAllCollisionPairs()
        for a, b in self_pairs:
            gmodel.addCollisionPair(pin.CollisionPair(a, b))
        moving = [i for i in range(robot_geoms) if gmodel.geometryObjects[i].parentJoint != 0]
        ids = []
        for obs in task.scene.obstacles:
            for k, (shape, T_part) in enumerate(obs.parts):
                if isinstance(shape, Box):
                    geom = coal.Box(*(float(v) for v in shape.size))
                elif isinstance(shape, Cylinder):
                    geom = coal.Cylinder(float(shape.radius), float(shape.length))
                elif isinstance(shape, Sphere):
                    geom = coal.Sphere(float(shape.radius))
                else:
                    raise ValueError(f"baseline: no coal shape for {type(shape).__name__}")
                T = pin.SE3(obs.T_world @ T_part)
                ids.append(
                    gmodel.addGeometryObject(pin.GeometryObject(f"{obs.name}_{k}", 0, T, geom))
                )
        fid = model.getFrameId(task.grasp.link)
        frame = model.frames[fid]
        held = task.grasp.shape
        box = coal.Box(*(float(v) for v in held.size))
        placement = frame.placement * pin.SE3(T_link_object)
        hid = gmodel.addGeometryObject(
            pin.GeometryObject("held", frame.parentJoint, placement, box)
        )
        touching = set(task.grasp.touching) | {task.grasp.link}
        for i in [*moving, hid]:
            for o in ids:
                gmodel.addCollisionPair(pin.CollisionPair(i, o))
        for i in range(robot_geoms):
            g = gmodel.geometryObjects[i]
            link = model.frames[g.parentFrame].name
            if link in touching or g.parentJoint == frame.parentJoint:
                continue
            gmodel.addCollisionPair(pin.CollisionPair(i, hid))
        self._pin = pin
        self.model, self.gmodel = model, gmodel
        self.data, self.gdata = model.createData(), pin.GeometryData(gmodel)
        self.lower, self.upper = model.lowerPositionLimit, model.upperPositionLimit

    def is_valid(self, q: np.ndarray) -> bool:
        return not self._pin.computeCollisions(
            self.model, self.data, self.gmodel, self.gdata, q, True
        )

    def plan(self, start, goal, seed: int, time_limit_s: float) -> tuple[bool, float, np.ndarray]:
        """(solved, solve + simplify seconds, path)."""
        from safeplan.adapters.ompl_ import JointSpaceProblem

        problem = JointSpaceProblem(self.lower, self.upper, self.is_valid)
        out = problem.solve(np.asarray(start), np.asarray(goal), time_limit_s, seed)
        if out.status != "exact":
            return False, out.time_s, out.path
        path, t_simplify = problem.simplify(SIMPLIFY_TIME_S)
        return True, out.time_s + t_simplify, path


def reference_certifier(commit: str = REFERENCE_COMMIT):
    """The state checker and certifier classes of ``commit`` (``git show``), to run side by side.

    Both modules of that commit (``validity.py`` and ``motion.py``) are loaded, so the
    reference runs that commit's FCL-and-numpy path as it was. Returns
    ``(ValidityChecker, MotionCertifier)``, or None without git.
    """
    import subprocess
    import types

    here = Path(__file__).resolve().parent
    classes = []
    for name, cls in (("validity", "ValidityChecker"), ("motion", "MotionCertifier")):
        try:
            src = subprocess.run(
                ["git", "show", f"{commit}:safeplan/planning/{name}.py"],
                cwd=here,
                capture_output=True,
                text=True,
                check=True,
            ).stdout
        except (OSError, subprocess.CalledProcessError):
            return None
        module = types.ModuleType(f"safeplan_{name}_{commit}")
        sys.modules[module.__name__] = module  # dataclasses look their module up
        exec(compile(src, f"{commit}:safeplan/planning/{name}.py", "exec"), module.__dict__)
        classes.append(getattr(module, cls))
    return tuple(classes)


MBM_VARIANTS = ("discrete", "certified", "reference", "baseline")


def mbm_tasks(per_family: int, families, root: Path | None):
    from safeplan.evaluation.mbm import discover_problems, fetch_problems, trial_params
    from safeplan.evaluation.mbm.trial import placement_task

    root = root or fetch_problems(Path("~/.cache/safeplan/mbm").expanduser())
    problems = discover_problems(root, families, per_family=per_family)
    params = trial_params(problems, ("swept",), 10.0)
    return [(f"{p['family']}/{p['index']:04d}", placement_task(p)) for p in params]


def run_variant(variant: str, placement, reference_cls) -> dict:
    """Plan one MBM placement with one variant; solve + shortcut seconds and verdicts."""
    from safeplan.planning import SafetyChecker, plan

    task = placement.task
    if variant == "baseline":
        g = prepare_grasp(task.grasp, "none")
        base = CoalBaseline(task, g.attached.T_link_object)
        solved, t, path = base.plan(task.start, task.goal, task.seed, task.time_limit_s)
        certified = False
        if solved:
            checker = SafetyChecker(
                task.robot, task.scene, prepare_grasp(task.grasp, "swept").attached
            )
            certified = checker.certify_path(path).valid
        return {"solved": solved, "time_s": t, "certified": certified, "edges": None}
    mode, edges = ("none", "discrete") if variant == "discrete" else ("swept", "certified")
    g = prepare_grasp(task.grasp, mode)
    checker = SafetyChecker(task.robot, task.scene, g.attached)
    planner = task.planner
    if variant == "reference":
        validity_cls, certifier_cls = reference_cls
        current = checker.motion
        checker.validity = validity_cls(task.robot, task.scene, g.attached)
        checker.motion = certifier_cls(checker.validity, current.settings)
        if not hasattr(checker.motion, "path_min_clearance"):
            # the reported path clearance (after planning, not timed) postdates the
            # reference commit: today's search gives it
            checker.motion.path_min_clearance = current.path_min_clearance
        planner = "RRTConnect"  # the default of the reference commit
    r = plan(
        checker,
        task.start,
        task.goal,
        planner=planner,
        time_limit_s=task.time_limit_s,
        seed=task.seed,
        edge_checking=edges,
    )
    return {
        "solved": r.solved,
        "time_s": r.planning_time_s + r.simplification_time_s,
        "certified": r.certified,
        "edges": r.motion_checks,
    }


def bench_mbm(per_family: int, families, root: Path | None) -> tuple[str, dict]:
    """Solve + shortcut time of every variant on the same MBM problems, same seeds.

    Returns the report and, per variant, the median over the problems every variant
    solved (``"ratios"``: medians of the per-problem ratios).
    """
    reference_cls = reference_certifier()
    variants = [v for v in MBM_VARIANTS if v != "reference" or reference_cls is not None]
    placements = [(n, p) for n, p in mbm_tasks(per_family, families, root) if p.usable]
    res: dict[str, dict[str, dict]] = {}
    for k, (name, placement) in enumerate(placements):
        res[name] = {}
        order = variants[k % len(variants) :] + variants[: k % len(variants)]
        for v in order:  # rotated per problem: load changes hit every variant alike
            res[name][v] = run_variant(v, placement, reference_cls)
        line = " ".join(f"{v} {res[name][v]['time_s'] * 1e3:7.1f}" for v in variants)
        print(f"  {name:24s} {line} ms", file=sys.stderr)
    fams = list(dict.fromkeys(n.split("/")[0] for n in res))
    rows = []
    both = {v: [] for v in variants}
    for fam in [*fams, "all"]:
        names = [n for n in res if fam == "all" or n.startswith(fam + "/")]
        # problems every variant solved: the medians compare the same problems
        common = [n for n in names if all(res[n][v]["solved"] for v in variants)]
        med = {
            v: float(np.median([res[n][v]["time_s"] for n in common])) if common else np.nan
            for v in variants
        }
        if fam == "all":
            both = med
        solved = [f"{sum(res[n][v]['solved'] for n in names)}" for v in variants]
        cells = [f"{med[v] * 1e3:.1f}" for v in variants]
        rows.append([fam, str(len(names)), "/".join(solved), *cells])
    head = ["family", "problems", "solved (" + "/".join(variants) + ")"]
    head += [f"{v} median ms" for v in variants]
    out = (
        "### MotionBenchMaker Panda, held box: solve + shortcut "
        f"({per_family} problems per family)\n\n" + table(head, rows)
    )
    common = [n for n in res if all(res[n][v]["solved"] for v in variants)]

    def per_problem(a: str, b: str) -> float:
        return float(np.median([res[n][a]["time_s"] / res[n][b]["time_s"] for n in common]))

    both["ratios"] = {
        (a, b): per_problem(a, b)
        for a, b in (
            ("certified", "discrete"),
            ("certified", "baseline"),
            ("reference", "certified"),
        )
        if a in variants and b in variants
    }
    n_cert = sum(res[n]["baseline"]["certified"] for n in res if res[n]["baseline"]["solved"])
    n_base = sum(res[n]["baseline"]["solved"] for n in res)
    out += (
        "\n\nMedians over the problems every variant solved. `discrete`: safeplan's discrete "
        "validator, nominal object (`none`); `certified`: certified edges, `swept` object (the "
        "default); `reference`: the same with the state checker and certifier of commit "
        f"`{REFERENCE_COMMIT}` (before this work: numpy and FCL) and RRTConnect; "
        "`baseline`: plain OMPL "
        "RRTConnect + Pinocchio/coal `computeCollisions`, discrete edges, nominal box. "
        "Baseline paths that pass safeplan's certified check with the swept box: "
        f"{n_cert}/{n_base}."
    )
    return out, both


def bench_mbm_edges(placements, per_problem: int) -> tuple[str, float]:
    """Per-edge cost on the Panda: edges RRTConnect asked for, certified vs discrete."""
    from safeplan.adapters.ompl_ import JointSpaceProblem
    from safeplan.planning import SafetyChecker, plan

    tc = td = 0.0
    n = 0
    for _, placement in placements:
        task = placement.task
        g = prepare_grasp(task.grasp, "swept")
        checker = SafetyChecker(task.robot, task.scene, g.attached)
        edges: list = []
        inner = checker.check_motion_trusted

        def recording(qa, qb, inner=inner, edges=edges):
            edges.append((qa.copy(), qb.copy()))
            return inner(qa, qb)

        checker.check_motion_trusted = recording
        plan(checker, task.start, task.goal, seed=task.seed, time_limit_s=task.time_limit_s)
        edges = edges[:per_problem]
        fresh = SafetyChecker(task.robot, task.scene, g.attached)
        discrete = JointSpaceProblem(task.robot.lower, task.robot.upper, fresh.is_valid_trusted)
        for i in range(0, len(edges), 100):
            chunk = edges[i : i + 100]
            t = time.perf_counter()
            for a, b in chunk:
                fresh.check_motion_trusted(a, b)
            tc += time.perf_counter() - t
            t = time.perf_counter()
            for a, b in chunk:
                discrete.check_motion(a, b)
            td += time.perf_counter() - t
        n += len(edges)
    rows = [
        ["discrete (OMPL, 0.01)", f"{td / n * 1e6:.0f}", "1.00x"],
        ["certified", f"{tc / n * 1e6:.0f}", f"{tc / td:.2f}x"],
    ]
    return (
        f"### Panda edge checks ({n} edges RRTConnect asked for on {len(placements)} "
        "MotionBenchMaker problems, swept box, same checker)\n\n"
        + table(["validator", "us/edge", "time vs discrete"], rows)
    ), tc / td


#: The commit whose clearance search (``min_clearance`` edge by edge) is timed as "old".
CLEARANCE_COMMIT = "0f9d324"


def reference_path_clearance(motion, P: np.ndarray) -> tuple[float, float]:
    """``SafetyChecker.path_clearance`` as of :data:`CLEARANCE_COMMIT`: edge by edge."""
    budget = motion.settings.max_evaluations
    lower, upper = np.inf, np.inf
    for a, b in itertools.pairwise(P):
        before = motion.evaluations
        lo, up, pair = motion.min_clearance(a, b, upper, budget)
        budget = max(budget - (motion.evaluations - before), 0)
        lower = min(lower, lo)
        if pair >= 0:
            upper = up
    return float(lower), float(upper)


def bench_clearance(per_family: int, families, root: Path | None, repeat: int) -> tuple[str, float]:
    """``path_clearance`` on planned MBM paths: this tree's search vs :data:`CLEARANCE_COMMIT`'s.

    Each problem is planned once (certified, swept box); its path is then bracketed by
    both searches, alternating, ``repeat`` times each (best time kept), each right after
    ``certify_path`` as in ``plan()``. Both brackets must overlap: each lower bound is
    at most the other's upper bound (a distance FCL computed on the path).
    """
    from safeplan.planning import SafetyChecker, plan

    old_cls = reference_certifier(CLEARANCE_COMMIT)
    if old_cls is None:
        return "### Path clearance: no git, no reference certifier\n", np.nan
    rows, ratios, bad = [], [], 0
    for name, placement in mbm_tasks(per_family, families, root):
        if not placement.usable:
            continue
        task = placement.task
        g = prepare_grasp(task.grasp, "swept")
        checker = SafetyChecker(task.robot, task.scene, g.attached)
        r = plan(checker, task.start, task.goal, seed=task.seed, time_limit_s=task.time_limit_s)
        if not r.solved:
            continue
        P = r.path
        best = {"old": np.inf, "new": np.inf}
        for _ in range(repeat):
            for variant in ("old", "new"):  # alternating: load changes hit both alike
                fresh = SafetyChecker(task.robot, task.scene, g.attached)
                if variant == "old":
                    fresh.motion = old_cls(fresh.validity, fresh.motion.settings)
                fresh.certify_path(P)
                t = time.perf_counter()
                if variant == "old":
                    lo_old, up_old = reference_path_clearance(fresh.motion, P)
                else:
                    pc = fresh.path_clearance(P)
                best[variant] = min(best[variant], time.perf_counter() - t)
        overlap = pc.lower_m <= up_old and lo_old <= pc.upper_m
        bad += not overlap
        ratio = best["new"] / best["old"]
        ratios.append(ratio)
        rows.append(
            [
                name,
                str(len(P)),
                f"{best['old'] * 1e3:.1f}",
                f"{best['new'] * 1e3:.1f}",
                f"{ratio:.3f}",
                f"[{lo_old * 1e3:.5f}, {up_old * 1e3:.5f}]",
                f"[{pc.lower_m * 1e3:.5f}, {pc.upper_m * 1e3:.5f}]",
                "yes" if overlap else "NO",
            ]
        )
        print(
            f"  {name:24s} old {best['old'] * 1e3:7.1f} new {best['new'] * 1e3:7.1f} ms",
            file=sys.stderr,
        )
    head = ["problem", "waypoints", "old ms", "new ms", "new / old", "old bracket mm"]
    head += ["new bracket mm", "overlap"]
    med = float(np.median(ratios)) if ratios else np.nan
    return (
        f"### Path clearance (MBM paths, certified + swept; best of {repeat}, alternating)\n\n"
        + table(head, rows)
        + f"\n\nMedian new / old: {med:.3f} (target <= 0.33). `old`: the edge-by-edge "
        f"search of commit `{CLEARANCE_COMMIT}`; both at `clearance_tol_m`. Brackets that "
        f"do not overlap: {bad} (must be 0)."
    ), med


def bench_planners(tasks: dict, planners, seeds: int, time_limit_s: float) -> str:
    """Swept vs none per OMPL planner on the narrow tasks (the default planner's evidence)."""
    import dataclasses

    rows = []
    for planner in planners:
        for name in NARROW_TASKS:
            if name not in tasks:
                continue
            task = dataclasses.replace(tasks[name], planner=planner)
            got: dict[str, list] = {"none": [], "swept": []}
            for seed in range(1, seeds + 1):
                for mode in ("none", "swept"):
                    r = run_task(task, inflation=mode, seed=seed, time_limit_s=time_limit_s).result
                    got[mode].append(
                        (r.solved, r.planning_time_s, r.planning_time_s + r.simplification_time_s)
                    )
            cells, med = [], {}
            for mode in ("none", "swept"):
                solve = float(np.median([x[1] for x in got[mode]]))
                total = float(np.median([x[2] for x in got[mode]]))
                med[mode] = (solve, total)
                n = sum(x[0] for x in got[mode])
                cells.append(f"{n}/{seeds}, {solve * 1e3:.1f} ({total * 1e3:.1f})")
            ratio = (
                f"{med['swept'][0] / med['none'][0]:.2f}x ({med['swept'][1] / med['none'][1]:.2f}x)"
            )
            rows.append([planner, f"`{name}`", *cells, ratio])
            print(f"  {planner:12s} {name:13s} {ratio}", file=sys.stderr)
    head = ["planner", "task", "none: solved, median solve (solve + shortcut) ms"]
    head += ["swept: solved, median solve (solve + shortcut) ms", "swept / none"]
    return (
        "### Planners on the narrow tasks "
        f"(certified edges, seeds 1-{seeds}, modes alternating)\n\n" + table(head, rows)
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None, help="planning seeds (default 20)")
    ap.add_argument("--time-limit", type=float, default=10.0, help="seconds per plan")
    ap.add_argument("--quick", action="store_true", help="fewer seeds, states, edges, problems")
    ap.add_argument(
        "--sections",
        default="state,edges,planning,mbm",
        help="comma-separated: state, edges, planning (shipped tasks), mbm (MotionBenchMaker), "
        "planners (swept vs none per planner on the narrow tasks; not in the default), "
        "clearance (path_clearance on MBM paths vs the old search; not in the default)",
    )
    ap.add_argument(
        "--planners", default="RRTConnect,BKPIECE1,LBKPIECE1", help="for --sections planners"
    )
    ap.add_argument("--mbm-problems", type=int, default=None, help="MBM problems per family (25)")
    ap.add_argument("--mbm-families", default=None, help="comma-separated MBM families (all)")
    ap.add_argument("--mbm-dir", type=Path, default=None, help="unpacked MBM problems folder")
    args = ap.parse_args()
    sections = set(args.sections.split(","))
    seeds = args.seeds or (5 if args.quick else 20)
    n_states, repeat = (1000, 2) if args.quick else (5000, 3)
    edge_seeds, dense = (3, 10) if args.quick else (10, 50)
    per_family = args.mbm_problems or (2 if args.quick else 25)
    tasks = {name: load_task(p) for name, p in task_paths().items() if p.is_file()}
    cmd = "python bench/bench_planning.py " + " ".join(sys.argv[1:])
    print(f"## Planning benchmark\n\n`{cmd.strip()}`\n\n{versions()}\n")
    targets: list[list[str]] = []
    if "state" in sections:
        print(bench_state_checks(tasks["demo"], n_states, repeat) + "\n")
    if "edges" in sections:
        print(bench_edges(tasks["demo"], edge_seeds, dense) + "\n")
    if "planning" in sections:
        plan_table, ratio_table, swept_vs_none = bench_planning(tasks, seeds, args.time_limit)
        print(plan_table + "\n")
        print(ratio_table + "\n")
        for name in NARROW_TASKS:
            if name in swept_vs_none:
                solve, total = swept_vs_none[name]
                targets.append(
                    [
                        f"{name}: swept / none, certified, median solve (solve + shortcut)",
                        f"{solve:.2f}x ({total:.2f}x)",
                        "<= 1.5x",
                    ]
                )
    if "mbm" in sections:
        families = args.mbm_families.split(",") if args.mbm_families else None
        text, med = bench_mbm(per_family, families, args.mbm_dir)
        print(text + "\n")
        placements = [p for p in mbm_tasks(1, families, args.mbm_dir) if p[1].usable]
        edge_text, per_edge = bench_mbm_edges(placements, 400 if args.quick else 1500)
        print(edge_text + "\n")
        r = med["ratios"]

        def ratio(a: str, b: str) -> str:
            return f"{med[a] / med[b]:.2f}x (per problem: {r[a, b]:.2f}x)"

        targets.append(
            [
                "MBM: certified + swept / discrete + nominal, median solve + shortcut",
                ratio("certified", "discrete"),
                "<= 1.0x",
            ]
        )
        targets.append(
            [
                "MBM: certified + swept / plain OMPL + coal baseline",
                ratio("certified", "baseline"),
                "<= 1.5x",
            ]
        )
        if "reference" in med:
            targets.append(
                [
                    f"MBM: reference ({REFERENCE_COMMIT}) / now, certified + swept (speed-up)",
                    ratio("reference", "certified"),
                    ">= 3x",
                ]
            )
        targets.append(
            ["Panda per-edge certification / discrete validator", f"{per_edge:.2f}x", "<= 1.2x"]
        )
    if "planners" in sections:
        print(
            bench_planners(tasks, args.planners.split(","), args.seeds or 8, args.time_limit) + "\n"
        )
    if "clearance" in sections:
        families = args.mbm_families.split(",") if args.mbm_families else None
        text, med_clearance = bench_clearance(
            args.mbm_problems or 2, families, args.mbm_dir, 2 if args.quick else 3
        )
        print(text + "\n")
        targets.append(
            ["MBM: path_clearance, new / old search (median)", f"{med_clearance:.2f}x", "<= 0.33x"]
        )
    if targets:
        print(
            "### Targets (ratios from this run)\n\n"
            + table(["measure", "ratio", "target"], targets)
        )


if __name__ == "__main__":
    main()
