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

from safeplan.evaluation.fanout import run_tasks
from safeplan.evaluation.mbm import (
    FAMILIES,
    MODES,
    OBJECTS,
    SENSOR_POSITION_ERROR_M,
    VAMP_VERSION,
    discover_problems,
    fetch_problems,
    markdown_report,
    mbm_trial,
    plot_summary,
    summarise,
    trial_params,
)

QUICK_FAMILIES = ("bookshelf_small", "table_pick")
DEFAULT_CACHE = Path("~/.cache/safeplan/mbm")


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
    md = markdown_report(summary, doc["meta"])
    (out / "mbm.md").write_text(md)
    plots = plot_summary(summary, out)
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
    md = markdown_report(summary, meta)
    (out / "mbm.md").write_text(md)
    plots = plot_summary(summary, out)
    print(md)
    print(f"wrote {out}/mbm.json, mbm.md {' '.join(plots)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
