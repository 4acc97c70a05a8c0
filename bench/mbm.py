"""MotionBenchMaker with a held object: none / padding / swept, and discrete vs certified edges.

    python bench/mbm.py --problems 8 --workers 2        # 8 problems per family -> docs/evaluation/
    python bench/mbm.py --quick                         # CI-sized (< 1 min) -> a temp folder
    python bench/mbm.py --families cage,box --problems 3 --time-limit 5
    python bench/mbm.py --problems-dir /path/to/problems   # an unpacked problems folder, offline
    python bench/mbm.py --cluster tcp://scheduler:8786  # an existing Dask cluster

The problems come from the vamp-planner source distribution, downloaded with pip
into --cache (default ~/.cache/safeplan/mbm) on first use; nothing is written into
the repository but the results. --problems counts problems PER FAMILY (the first N
by index). Needs the Panda (pip install 'safeplan[robots]').

Writes mbm.json (every trial and the summary), mbm.md (tables) and, with
matplotlib, mbm.png.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from safeplan.evaluation.fanout import run_tasks
from safeplan.evaluation.mbm import (
    FAMILIES,
    MODES,
    OBJECTS,
    SENSOR_POSITION_ERROR_M,
    SIMPLIFY_TIME_S,
    VAMP_VERSION,
    discover_problems,
    fetch_problems,
    mbm_trial,
    summarise,
    trial_params,
)

QUICK_FAMILIES = ("bookshelf_small", "table_pick")
DEFAULT_CACHE = Path("~/.cache/safeplan/mbm")


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _mm(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def _sec(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def _markdown(summary: dict, meta: dict) -> str:
    rows = summary["rows"]
    n_poses = meta["poses"]
    lines = [
        "# MotionBenchMaker with a held object",
        "",
        f"Produced by `{meta['command']}`: {meta['problems_per_family']} problem(s) per family "
        f"({meta['problems']} in all), RRTConnect, {meta['time_limit_s']:g} s per plan, "
        f"held {meta['object']}, contacts with {meta['sensor_position_error_mm']:g} mm / "
        f"{meta['sensor_tilt_error_deg']:g} deg bounds; {n_poses} true poses sampled per plan "
        f"from the exact consistent set; {meta['seconds']:.0f} s with {meta['fanout']}.",
        "",
        f"Versions: {', '.join(f'{k} {v}' for k, v in meta['versions'].items())}; "
        f"Python {meta['python']}; {meta['machine']}."
        + (
            f" Source: commit {meta['git']['commit']}"
            + (
                f" with local changes to {', '.join(meta['git']['modified'])}"
                if meta["git"]["modified"]
                else ""
            )
            + "."
            if meta.get("git")
            else ""
        ),
        "",
        "Usable: problems whose start and goal are valid for the robot alone (grasped "
        "target removed); rates are over those. Success: exact path within the time limit. "
        "Times: OMPL solve time of the solved runs. P(collide): mean over solved plans of "
        "the fraction of sampled true poses for which the exact object hits the scene "
        "somewhere along a dense interpolation of the path. Any pose: plans for which at "
        f"least one of the {n_poses} sampled poses collides; depth: median over those plans "
        "of the deepest penetration. Invalid s/g: the held (inflated) object makes the start "
        "or goal invalid.",
        "",
    ]
    pad = summary.get("padding_mm")
    if pad:
        lines += [
            f"The `padding` mode's uniform margin: median {pad['median']:.2f} mm "
            f"(from {pad['min']:.2f} to {pad['max']:.2f} mm over the problems).",
            "",
        ]
    if summary.get("slow_trials") is not None:
        lines += [
            "Trials whose solve took more than half the time limit, or whose shortcutting "
            f"more than half of its {SIMPLIFY_TIME_S:g} s budget: {summary['slow_trials']} of "
            f"{summary['trials']} (their outcome can depend on the machine's speed; the others "
            "are reproducible from their seeds).",
            "",
        ]
    errors = sum(r["errors"] for r in rows if r["family"] == "all")
    if errors:
        lines += [f"Trials safeplan refused to plan (status `error`, see mbm.json): {errors}.", ""]
    lines += [
        "## Inflation modes (certified edges)",
        "",
        "| family | mode | usable | success | median t [s] | p90 t [s] | P(collide) "
        "| plans colliding (any pose) | depth [mm] | generator's true pose collides "
        "| invalid s/g |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["mode"] == "discrete":
            continue
        fam = f"**{r['family']}**" if r["family"] == "all" else r["family"]
        lines.append(
            f"| {fam} | {r['mode']} | {r['usable']}/{r['problems']} "
            f"| {_pct(r['success_rate'])} ({r['solved']}/{r['usable']}) "
            f"| {_sec(r['planning_time_median_s'])} | {_sec(r['planning_time_p90_s'])} "
            f"| {_pct(r['collision_rate_sampled_pose'])} | {_pct(r['plans_colliding_any_pose'])} "
            f"| {_mm(r['recheck_depth_median_mm'])} "
            f"| {_pct(r['plans_colliding_true_pose'])} | {r['invalid_start_goal']} |"
        )
    lines += [
        "",
        "## Certified vs discrete edges (`none` inflation)",
        "",
        "Discrete: OMPL's default motion validator (resolution 0.01 of the space extent), "
        "the path as OMPL returns it after shortcutting. Dense re-check: the planning model "
        "(robot links, self-collision pairs, nominal object) at configurations no more than "
        f"{meta['dense_step_rad']:g} rad apart in any joint; robot / object hit: colliding "
        "plans in which a robot link / the object is in an overlapping pair; depth: deepest "
        "penetration per colliding plan. Certifier rejects: the returned path fails "
        "safeplan's certified edge check.",
        "",
        "| family | edges | solved | dense re-check collides | robot / object hit "
        "| depth median / max [mm] | certifier rejects | median solve [s] "
        "| median solve + shortcut [s] | median edge checks |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["mode"] not in ("none", "discrete"):
            continue
        edges = "discrete" if r["mode"] == "discrete" else "certified"
        fam = f"**{r['family']}**" if r["family"] == "all" else r["family"]
        lines.append(
            f"| {fam} | {edges} | {r['solved']}/{r['usable']} | {_pct(r['dense_collides'])} "
            f"| {r['dense_robot_collides']} / {r['dense_object_collides']} "
            f"| {_mm(r['dense_depth_median_mm'])} / {_mm(r['dense_depth_max_mm'])} "
            f"| {r['certifier_rejects']} | {_sec(r['planning_time_median_s'])} "
            f"| {_sec(r['solve_simplify_time_median_s'])} "
            f"| {r['motion_checks_median'] if r['motion_checks_median'] is not None else '-'} |"
        )
    return "\n".join(lines) + "\n"


def _plot(summary: dict, out: Path) -> list[str]:
    from safeplan.adapters.matplotlib_ import pyplot

    plt = pyplot("plot")
    if plt is None:
        return []
    fams = [*summary["families"], "all"]
    cell = {(r["family"], r["mode"]): r for r in summary["rows"]}
    inflation = ("none", "padding", "swept")
    panels = [
        ("success_rate", "success [%]", "success within the time limit", inflation),
        (
            "collision_rate_sampled_pose",
            "P(collide) [%]",
            "collision, sampled true pose",
            inflation,
        ),
        (
            "dense_collides",
            "paths colliding [%]",
            "dense re-check of the plan",
            ("none", "discrete"),
        ),
    ]
    fig, axes = plt.subplots(1, len(panels), figsize=(15, 4.0))
    x = np.arange(len(fams))
    for ax, (key, label, title, wanted) in zip(axes, panels, strict=True):
        modes = [m for m in wanted if m in summary["modes"]]
        w = 0.8 / max(len(modes), 1)
        top = 1.0
        for j, m in enumerate(modes):
            vals = [cell.get((f, m), {}).get(key) for f in fams]
            heights = [100 * v if v is not None else 0.0 for v in vals]
            top = max(top, *heights)
            ax.bar(
                x + (j - (len(modes) - 1) / 2) * w,
                heights,
                w,
                label="none, certified edges" if (m == "none" and key == "dense_collides") else m,
            )
        ax.set_xticks(x, fams, rotation=35, ha="right", fontsize=8)
        ax.set_ylabel(label)
        ax.set_title(title, fontsize=10)
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", framealpha=0.9, ncol=len(modes))
        ax.set_ylim(0, 1.25 * top)  # room for the legend
    fig.tight_layout()
    f = out / "mbm.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    return [f.name]


def _versions() -> dict:
    out = {}
    for dist in ("safeplan", "ompl", "pin", "python-fcl", "numpy", "example-robot-data"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = "not installed"
    out["problems"] = f"vamp-planner {VAMP_VERSION} sdist"
    return out


def _git_state() -> dict:
    """Commit and locally modified tracked files of the source tree (provenance of numbers)."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True
        )
        diff = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
        )
    except OSError:
        return {}
    if head.returncode != 0:
        return {}
    return {
        "commit": head.stdout.strip(),
        "modified": [line[3:] for line in diff.stdout.splitlines() if line.strip()],
    }


def _render_again(path: Path, out: Path) -> int:
    doc = json.loads(path.read_text())
    summary = summarise(doc["trials"], doc["meta"]["time_limit_s"])
    out.mkdir(parents=True, exist_ok=True)
    if out.resolve() == path.parent.resolve():
        doc["summary"] = summary
        path.write_text(json.dumps(doc, indent=1))
    md = _markdown(summary, doc["meta"])
    (out / "mbm.md").write_text(md)
    plots = _plot(summary, out)
    print(md)
    print(f"re-rendered {out}/mbm.md {' '.join(plots)} from {path}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="CI-sized run (< 1 min)")
    ap.add_argument(
        "--problems", type=int, default=10, help="problems PER FAMILY (first N by index)"
    )
    ap.add_argument(
        "--families",
        default=None,
        help=f"comma-separated families (default: all; known: {', '.join(FAMILIES)})",
    )
    ap.add_argument("--modes", default=",".join(MODES), help="comma-separated trial modes")
    ap.add_argument("--time-limit", type=float, default=10.0, help="seconds per plan")
    ap.add_argument("--object", choices=OBJECTS, default="box", help="the held object")
    ap.add_argument("--poses", type=int, default=16, help="true poses sampled per plan")
    ap.add_argument(
        "--error-mm",
        type=float,
        default=SENSOR_POSITION_ERROR_M * 1e3,
        help="sensor position bound in mm (tilt bound: half as many degrees)",
    )
    ap.add_argument("--seed", type=int, default=0, help="base seed of the held objects")
    ap.add_argument("--workers", type=int, default=1, help="local worker processes")
    ap.add_argument("--cluster", default=None, help="address of an existing Dask scheduler")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="download cache folder")
    ap.add_argument(
        "--problems-dir", type=Path, default=None, help="an unpacked problems folder (no download)"
    )
    ap.add_argument(
        "--out", type=Path, default=None, help="output folder (default docs/evaluation)"
    )
    ap.add_argument(
        "--from-json",
        type=Path,
        default=None,
        help="re-render mbm.md / mbm.png from the trials of an earlier mbm.json (no planning)",
    )
    args = ap.parse_args(argv)
    if args.from_json is not None:
        return _render_again(args.from_json, args.out or args.from_json.parent)
    families = args.families.split(",") if args.families else None
    poses, time_limit = args.poses, args.time_limit
    root = args.problems_dir or fetch_problems(args.cache)
    if args.quick:
        args.problems, poses, time_limit = 1, min(poses, 4), min(time_limit, 2.0)
        if families is None:
            found = list(dict.fromkeys(p.family for p in discover_problems(root, per_family=1)))
            families = [f for f in QUICK_FAMILIES if f in found] or found[:2]
    problems = discover_problems(root, families, per_family=args.problems)
    out = args.out or (Path(tempfile.mkdtemp()) if args.quick else Path("docs/evaluation"))
    out.mkdir(parents=True, exist_ok=True)
    params = trial_params(
        problems,
        args.modes.split(","),
        time_limit,
        args.seed,
        args.object,
        poses,
        error_mm=args.error_mm,
    )
    t0 = time.perf_counter()
    results = run_tasks(mbm_trial, params, workers=args.workers, cluster=args.cluster, desc="mbm")
    seconds = time.perf_counter() - t0
    summary = summarise(results, time_limit)
    fams = list(dict.fromkeys(p.family for p in problems))
    meta = {
        "command": "python bench/mbm.py"
        + (" " + " ".join(argv if argv is not None else sys.argv[1:])).rstrip(),
        "families": fams,
        "problems_per_family": args.problems,
        "problems": len(problems),
        "modes": args.modes.split(","),
        "time_limit_s": time_limit,
        "object": args.object,
        "poses": poses,
        "seed": args.seed,
        "sensor_position_error_mm": float(args.error_mm),
        "sensor_tilt_error_deg": 0.5 * float(args.error_mm),
        "dense_step_rad": params[0]["dense_step_rad"] if params else None,
        "recheck_step_rad": params[0]["recheck_step_rad"] if params else None,
        "fanout": f"Dask cluster {args.cluster}"
        if args.cluster
        else f"{args.workers} local worker(s)",
        "seconds": seconds,
        "versions": _versions(),
        "git": _git_state(),
        "python": platform.python_version(),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
    }
    (out / "mbm.json").write_text(
        json.dumps({"meta": meta, "summary": summary, "trials": results}, indent=1)
    )
    md = _markdown(summary, meta)
    (out / "mbm.md").write_text(md)
    plots = _plot(summary, out)
    print(md)
    print(f"wrote {out}/mbm.json, mbm.md {' '.join(plots)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
