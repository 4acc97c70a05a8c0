"""Error study: coverage and tightness of the pose polytope and margins vs sensor error.

    python bench/error_study.py                    # full study -> docs/evaluation/
    python bench/error_study.py --quick            # CI-sized run (< 1 min) -> a temp folder
    python bench/error_study.py --workers 2
    python bench/error_study.py --cluster tcp://scheduler:8786   # an existing Dask cluster

Writes error_study.json (every trial and the summary), error_study.md (tables)
and, with matplotlib, error_study_coverage.png and error_study_tightness.png.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from safeplan.evaluation.error_study import (
    ERROR_LEVELS_MM,
    FEATURE_SETS,
    OBJECTS,
    error_trial,
    summarise,
    trial_params,
)
from safeplan.evaluation.fanout import run_tasks


def _markdown(summary: dict, meta: dict) -> str:
    lines = [
        "# Error study",
        "",
        f"Produced by `{meta['command']}` ({meta['trials_per_cell']} trials per cell, "
        f"{meta['tightness_trials']} with tightness sampling; safeplan {meta['safeplan']}, "
        f"numpy {meta['numpy']}, Python {meta['python']}; {meta['seconds']:.0f} s).",
        "",
        "Unbounded: fraction of trials whose data leave a pose direction free (reported as "
        "unbounded, excluded from the other columns). "
        "Coverage: fraction of trials whose true pose lies in the linearised polytope. "
        "Coverage (margins): fraction whose true posed object stays within nominal reach + "
        "margin (linear part + rotation remainder) along 200 directions. Empty: the "
        "linearised prisms did not intersect. Extent ratio: polytope extent / spread of "
        "exactly-consistent sampled poses (median over axes and trials; >= 1 is conservative). "
        "Margin ratio: margin / largest sampled reach (median).",
        "",
        "| object | features | error (mm / deg) | trials | unbounded | coverage "
        "| coverage (margins) | empty | extent ratio | margin ratio |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary["cells"]:
        er = f"{r['extent_ratio_median']:.2f}" if r["extent_ratio_median"] is not None else "-"
        mr = f"{r['margin_ratio_median']:.2f}" if r["margin_ratio_median"] is not None else "-"
        lines.append(
            f"| {r['object']} | {r['features']} | {r['error_mm']:g} / {r['error_deg']:g} | "
            f"{r['trials']} | {r['unbounded']:.1%} | {r['coverage']:.1%} | "
            f"{r['coverage_margin']:.1%} | "
            f"{r['empty']:.1%} | {er} | {mr} |"
        )
    errs = sorted({r["error_mm"] for r in summary["cells"]})
    lines += ["", "Coverage, all objects pooled (bounded trials):", ""]
    lines.append("| features | " + " | ".join(f"{e:g} mm / {e / 2:g} deg" for e in errs) + " |")
    lines.append("|---|" + "---|" * len(errs))
    for fs in FEATURE_SETS:
        cells = []
        for e in errs:
            sel = [r for r in summary["cells"] if r["features"] == fs and r["error_mm"] == e]
            w = [r["trials"] * (1 - r["unbounded"]) for r in sel]
            cov = sum(r["coverage"] * wi for r, wi in zip(sel, w, strict=True)) / max(sum(w), 1)
            cells.append(f"{cov:.1%}")
        lines.append(f"| {fs} | " + " | ".join(cells) + " |")
    lines += ["", "Error size at which coverage (all objects pooled) first drops below 99.9 %:", ""]
    lines += ["| features | first error below 99.9 % (mm) |", "|---|---|"]
    for fs, err in summary["first_below_99_9_mm"].items():
        lines.append(f"| {fs} | {err if err is not None else 'never (up to the largest tested)'} |")
    return "\n".join(lines) + "\n"


def _plots(summary: dict, out: Path) -> list[str]:
    from safeplan.adapters.matplotlib_ import pyplot

    plt = pyplot("plots")
    if plt is None:
        return []
    rows = summary["cells"]
    files = []
    fig, axes = plt.subplots(1, len(OBJECTS), figsize=(4 * len(OBJECTS), 3.4), sharey=True)
    for ax, obj in zip(np.atleast_1d(axes), OBJECTS, strict=True):
        for fs in FEATURE_SETS:
            sel = sorted(
                (r for r in rows if r["object"] == obj and r["features"] == fs),
                key=lambda r: r["error_mm"],
            )
            if sel:
                ax.semilogx(
                    [r["error_mm"] for r in sel], [100 * r["coverage"] for r in sel], "o-", label=fs
                )
        ax.set_title(obj)
        ax.set_xlabel("position error bound [mm] (tilt: half as many deg)")
        ax.grid(True, which="both", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("true pose inside polytope [%]")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.tight_layout()
    f = out / "error_study_coverage.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    files.append(f.name)
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for fs in FEATURE_SETS:
        sel = sorted(
            (r for r in rows if r["features"] == fs and r["margin_ratio_median"] is not None),
            key=lambda r: r["error_mm"],
        )
        errs = sorted({r["error_mm"] for r in sel})
        med = [
            np.median([r["margin_ratio_median"] for r in sel if r["error_mm"] == e]) for e in errs
        ]
        if errs:
            ax.semilogx(errs, med, "o-", label=fs)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("position error bound [mm]")
    ax.set_ylabel("margin / largest sampled reach")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    f = out / "error_study_tightness.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    files.append(f.name)
    return files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="small run for CI (< 1 min)")
    ap.add_argument(
        "--trials", type=int, default=400, help="trials per (object, features, error) cell"
    )
    ap.add_argument(
        "--tightness-trials", type=int, default=10, help="trials per cell with pose sampling"
    )
    ap.add_argument("--workers", type=int, default=1, help="local worker processes")
    ap.add_argument("--cluster", default=None, help="address of an existing Dask scheduler")
    ap.add_argument(
        "--out", type=Path, default=None, help="output folder (default docs/evaluation)"
    )
    ap.add_argument("--from-json", type=Path, default=None, help="re-render tables/plots of a run")
    args = ap.parse_args(argv)
    if args.from_json:
        doc = json.loads(args.from_json.read_text())
        out = args.from_json.parent
        (out / "error_study.md").write_text(_markdown(doc["summary"], doc["meta"]))
        print(_markdown(doc["summary"], doc["meta"]))
        print("wrote", out / "error_study.md", " ".join(_plots(doc["summary"], out)))
        return 0
    levels = ERROR_LEVELS_MM
    if args.quick:
        args.trials, args.tightness_trials, levels = 3, 1, (1.0, 10.0)
    out = args.out or (Path(tempfile.mkdtemp()) if args.quick else Path("docs/evaluation"))
    out.mkdir(parents=True, exist_ok=True)
    params = trial_params(args.trials, args.tightness_trials, levels)
    t0 = time.perf_counter()
    results = run_tasks(
        error_trial, params, workers=args.workers, cluster=args.cluster, desc="error study"
    )
    seconds = time.perf_counter() - t0
    summary = summarise(results)
    import safeplan

    meta = {
        "command": "python bench/error_study.py"
        + (" " + " ".join(argv if argv is not None else sys.argv[1:])).rstrip(),
        "trials_per_cell": args.trials,
        "tightness_trials": args.tightness_trials,
        "safeplan": safeplan.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "seconds": seconds,
    }
    (out / "error_study.json").write_text(
        json.dumps({"meta": meta, "summary": summary, "trials": results}, indent=1)
    )
    (out / "error_study.md").write_text(_markdown(summary, meta))
    plots = _plots(summary, out)
    print(_markdown(summary, meta))
    print(f"wrote {out}/error_study.json, error_study.md {' '.join(plots)}")
    exceeded = sum(r["margin_exceeded"] for r in summary["cells"])
    if exceeded:
        print(f"note: in {exceeded} trial(s) a sampled consistent pose reached beyond the margin")
    return 0


if __name__ == "__main__":
    sys.exit(main())
