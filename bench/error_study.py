"""Error study: both pose-bound methods (first-order, guaranteed) against sensor error.

    python bench/error_study.py                    # full study -> docs/evaluation/
    python bench/error_study.py --quick            # CI-sized run (< 1 min) -> a temp folder
    python bench/error_study.py --workers 2
    python bench/error_study.py --cluster tcp://scheduler:8786   # an existing Dask cluster
    python bench/error_study.py --cells curved_cylinder cylinder:faces   # some cells only

Per trial both polytopes are built from the same data: the report's first-order
one and the guaranteed one (the default). Writes error_study.json (every trial and
the summary), error_study.md (tables, side by side) and, with matplotlib,
error_study_coverage.png and error_study_tightness.png. A run of some cells only
(``--cells``) writes error_study_cells.json and error_study_cells.md (no plots),
leaving the full study's files alone. The round cylinder sensed on its curved side
(``curved_cylinder``) is reported apart, side by side with the faceted cylinder
sensed with faces, and measured on the slice orthogonal to its free spin. Exits 1
if an exactly consistent pose lies outside the guaranteed polytope or its margins
(a bug).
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

from safeplan.errors import InvalidInputError
from safeplan.evaluation.error_study import (
    ALL_OBJECTS,
    CURVED_OBJECTS,
    ERROR_LEVELS_MM,
    FEATURE_SETS,
    OBJECTS,
    TARGETS,
    error_trial,
    summarise,
    trial_params,
)
from safeplan.evaluation.fanout import run_tasks


def _pct(v: float | None, digits: int = 1) -> str:
    return "-" if v is None else f"{100 * v:.{digits}f}%"


def _num(v: float | None, fmt: str = ".2f") -> str:
    return "-" if v is None else format(v, fmt)


_COLUMNS = """Columns (FO: the report's first-order polytope, `--method first-order`; G: the
guaranteed polytope, `method="rigorous"`, the default; both built from the same data in
every trial):

- *FO unbounded*: trials whose data leave a pose direction free (no bounded claim; left
  out of the FO coverage). *FO empty*: the linearised prisms did not intersect (counted
  as not covered).
- *FO cov. (true)*: trials whose true pose lies in the first-order polytope (within 1e-9
  of each row's half-width): the report's claim. *FO cov. (margins)*: trials whose true
  posed object stays within nominal reach + margin (linear part + rotation remainder)
  along 200 directions.
- *exact poses*: in the tightness trials, poses that satisfy every datum EXACTLY
  (residuals evaluated without linearisation, within their bounds): SLSQP extremes
  along the 12 +-chart axes and 8 random chart directions, 200 rejection samples
  around the first-order polytope grown 1.5x, and the true pose. *cov. (exact)*: the
  fraction of them inside the polytope (`max(A x - b) <= 1e-12 (1 + |b|)`), also split
  into the SLSQP extremes and the rejection samples; *all exact in*: the fraction of
  tightness trials with every one inside.
- *G closes*: the trust-region iteration closed (bounded or not); *G refused*: it did
  not (`EnclosureError`: no bound is claimed); *G inconsistent*: the data conflict.
  *G cov. (true)*, *G cov. (exact)*: as for FO, over the trials where it closes; both
  must be 100 %: any miss is a bug, listed at the end.
- *G/FO*: guaranteed extent width / first-order extent width, median over the six
  chart axes, then over trials (both bounded, G closed).
- *extent/spread*: extent width / spread of the exact poses, median over axes and
  trials (>= 1: the polytope spans the consistent set along that axis; the extremes
  make the spread nearly the true one, so FO below 1 means it misses consistent
  poses). *margin ratio*: margin / largest reach of the exact poses (median over
  directions and trials). *margins exceeded*: tightness trials in which an exact posed
  object reached beyond nominal + margin (worst excess in um)."""


def _markdown(summary: dict, meta: dict) -> str:
    lines = [
        "# Error study",
        "",
        f"Produced by `{meta['command']}` ({meta['trials_per_cell']} trials per cell, "
        f"{meta['tightness_trials']} with exact consistent poses; safeplan "
        f"{meta['safeplan']}, numpy {meta['numpy']}, Python {meta['python']}; "
        f"{meta['seconds']:.0f} s).",
        "",
        _COLUMNS,
        "",
    ]
    bad = summary["violations"]
    if summary["levels"]:  # the study of OBJECTS (absent from a run of curved cells only)
        lines += _faceted_sections(summary)
    else:
        lines += [
            "Exactly consistent poses outside the guaranteed polytope or its margins: "
            + ("none." if not bad else f"**{len(bad)} trial(s), a bug** (listed at the end)."),
        ]
    lines += _curved_section(summary["cells"])
    errors, notes = summary.get("errors", []), summary.get("notes", [])
    if errors or notes:
        lines += ["", "## Trials with a solver failure", ""]
        lines += [
            f"{len(errors)} trial(s) raised an unexpected exception (left out of every "
            f"column above); in {len(notes)} a part failed (that part is left out: e.g. "
            "the margins of one method) or needed a fallback (fresh LPs for the extents).",
            "",
            "| object | features | error (mm) | seed | what |",
            "|---|---|---|---|---|",
        ]
        for r in errors:
            lines.append(
                f"| {r['object']} | {r['features']} | {r['error_mm']:g} | {r['seed']} | "
                f"{r['error']} |"
            )
        for r in notes:
            lines.append(
                f"| {r['object']} | {r['features']} | {r['error_mm']:g} | {r['seed']} | "
                f"{'; '.join(r['notes'])} |"
            )
    if bad:
        lines += ["", "## Guarantee violations (bugs)", ""]
        lines += ["| object | features | error (mm) | seed | what |", "|---|---|---|---|---|"]
        for v in bad:
            lines.append(
                f"| {v['object']} | {v['features']} | {v['error_mm']:g} | {v['seed']} | "
                f"{v['why']} |"
            )
    return "\n".join(lines) + "\n"


def _faceted_sections(summary: dict) -> list[str]:
    """Targets, per-level, per-feature-set and per-cell tables of the objects of ``OBJECTS``."""
    levels = summary["levels"]
    errs = [lv["error_mm"] for lv in levels]
    lines = [
        "## Targets",
        "",
        "Median over trials (all objects and feature sets pooled, G closed) of the "
        "guaranteed / first-order extent ratio:",
        "",
        "| error (mm / deg) | trials with a ratio | median G/FO | target | met "
        "| 90th percentile G/FO | G refused |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in summary["targets"].values():
        lv = next(g for g in levels if g["error_mm"] == t["error_mm"])
        lines.append(
            f"| {t['error_mm']:g} / {t['error_mm'] / 2:g} | {t['trials']} | "
            f"{_num(t['median_ratio'], '.3f')} | <= {t['target']:g} | "
            f"{'yes' if t['met'] else 'NO'} | {_num(lv['ratio_rig_fo_p90'], '.3f')} | "
            f"{_pct(t['refused'])} |"
        )
    bad = summary["violations"]
    lines += [
        "",
        "Exactly consistent poses outside the guaranteed polytope or its margins: "
        + ("none." if not bad else f"**{len(bad)} trial(s), a bug** (listed at the end)."),
        "",
        "## Per error level (all objects and feature sets pooled)",
        "",
        "| error (mm / deg) | trials | exact poses (extremes + samples) | FO cov. (true) "
        "| FO cov. (exact) | FO cov. (extremes / samples) | FO all exact in "
        "| FO margins exceeded | G closes | G refused | G inconsistent | G cov. (true) "
        "| G cov. (exact) | G/FO | extent/spread FO / G | margin ratio FO / G |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for lv in levels:
        worst = lv["fo_margin_worst_m"]
        exceeded = f"{lv['fo_margin_exceeded']} / {lv['tightness_trials']}" + (
            f" ({1e6 * worst:.3g} um)" if lv["fo_margin_exceeded"] else ""
        )
        lines.append(
            f"| {lv['error_mm']:g} / {lv['error_deg']:g} | {lv['trials']} | "
            f"{lv['exact_poses']} ({lv['extremes']} + {lv['samples']}) | "
            f"{_pct(lv['fo_coverage'])} | {_pct(lv['fo_exact_coverage'])} | "
            f"{_pct(lv['fo_extremes_coverage'])} / {_pct(lv['fo_samples_coverage'])} | "
            f"{_pct(lv['fo_exact_all'])} | {exceeded} | {_pct(lv['rig_closed'])} | "
            f"{_pct(lv['rig_refused'])} | {_pct(lv['rig_inconsistent'])} | "
            f"{_pct(lv['rig_coverage'])} | {_pct(lv['rig_exact_coverage'])} | "
            f"{_num(lv['ratio_rig_fo_median'], '.3f')} | "
            f"{_num(lv['fo_extent_vs_spread_median'])} / "
            f"{_num(lv['rig_extent_vs_spread_median'])} | "
            f"{_num(lv['fo_margin_ratio_median'])} / {_num(lv['rig_margin_ratio_median'])} |"
        )
    cells = summary["cells"]

    def by_features(title: str, key: str, fmt) -> list[str]:
        out = ["", title, ""]
        out.append("| features | " + " | ".join(f"{e:g} mm / {e / 2:g} deg" for e in errs) + " |")
        out.append("|---|" + "---|" * len(errs))
        for fs in FEATURE_SETS:
            row = [fmt(summary["by_features"][fs].get(f"{e:g}", {}).get(key)) for e in errs]
            out.append(f"| {fs} | " + " | ".join(row) + " |")
        return out

    lines += ["", "## Per feature set (all objects pooled)"]
    lines += by_features(
        "Median guaranteed / first-order extent ratio:",
        "ratio_rig_fo_median",
        lambda v: _num(v, ".3f"),
    )
    lines += by_features("Guaranteed bounds refused:", "rig_refused", _pct)
    lines += by_features(
        "First-order coverage of the true pose (bounded trials):", "fo_coverage", _pct
    )
    lines += [
        "",
        "Error size at which first-order coverage of the true pose first drops below 99.9 %:",
        "",
    ]
    lines += ["| features | first error below 99.9 % (mm) |", "|---|---|"]
    for fs, err in summary["first_below_99_9_mm"].items():
        lines.append(f"| {fs} | {err if err is not None else 'never (up to the largest tested)'} |")
    lines += [
        "",
        "## Per cell",
        "",
        "| object | features | error (mm / deg) | trials | FO unbounded | FO empty "
        "| FO cov. (true) | FO cov. (margins) | FO cov. (exact) | G closes | G refused "
        "| G cov. (true) | G cov. (exact) | G/FO | extent/spread FO / G "
        "| margin ratio FO / G | FO margins exceeded |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in cells:
        if r["object"] not in OBJECTS:
            continue  # in the curved section below
        lines.append(
            f"| {r['object']} | {r['features']} | {r['error_mm']:g} / {r['error_deg']:g} | "
            f"{r['trials']} | {_pct(r['fo_unbounded'])} | {_pct(r['fo_empty'])} | "
            f"{_pct(r['fo_coverage'])} | {_pct(r['fo_coverage_margin'])} | "
            f"{_pct(r['fo_exact_coverage'])} | {_pct(r['rig_closed'])} | "
            f"{_pct(r['rig_refused'])} | {_pct(r['rig_coverage'])} | "
            f"{_pct(r['rig_exact_coverage'])} | {_num(r['ratio_rig_fo_median'], '.3f')} | "
            f"{_num(r['fo_extent_vs_spread_median'])} / "
            f"{_num(r['rig_extent_vs_spread_median'])} | "
            f"{_num(r['fo_margin_ratio_median'])} / {_num(r['rig_margin_ratio_median'])} | "
            f"{r['fo_margin_exceeded']} / {r['tightness_trials']} |"
        )
    return lines


#: the faceted cell the curved cylinder is set against
_FACETED = ("cylinder", "faces")


def _curved_section(cells: list[dict]) -> list[str]:
    """The round cylinder's cells beside the faceted cylinder's ``faces`` cells, by error."""
    curved = [r for r in cells if r["object"] in CURVED_OBJECTS]
    if not curved:
        return []
    faceted = [r for r in cells if (r["object"], r["features"]) == _FACETED]
    order = {
        (obj, fs): i
        for i, (obj, fs) in enumerate(
            [_FACETED] + [(o, fs) for o, sets in CURVED_OBJECTS.items() for fs in sets]
        )
    }
    rows = sorted(
        faceted + curved, key=lambda r: (r["error_mm"], order[r["object"], r["features"]])
    )
    sets = "; ".join(
        f"`{fs}`: " + ", ".join(f"{kinds.count(k)} `{k}`" for k in dict.fromkeys(kinds))
        for sets_ in CURVED_OBJECTS.values()
        for fs, kinds in sets_.items()
    )
    lines = [
        "",
        "## Round cylinder sensed on its curved side, against the faceted one",
        "",
        "`curved_cylinder`: a round cylinder of the faceted one's sizes (radius 2-10 cm, "
        "length 5-30 cm), sensed with `cylinder` features (a point and normal on the "
        f"side) and `face` features on its caps ({sets}); `cylinder` / `faces`: the "
        "faceted cylinder (16 flats) with 5 faces, from the same run. The round one's "
        "spin is free in both polytopes: its metrics are taken on the slice orthogonal "
        "to the free direction (*on slice*: trials measured so). Every pose (the true "
        "one, the exact ones) is first spun about its own axis onto the slice (the "
        "spin changes no residual and no occupied point), extents and margins are "
        "those of the polytope pinned to the slice, and the SLSQP directions are "
        "orthogonal to the spin. *G misses*: exact poses outside the guaranteed "
        "polytope (must be 0).",
        "",
        "| object | features | error (mm / deg) | trials | on slice | G closes | G refused "
        "| G cov. (true) | exact poses | G misses | G cov. (exact) | G/FO (90th pct) "
        "| FO cov. (true) | FO cov. (exact) | extent/spread FO / G | margin ratio FO / G "
        "| FO margins exceeded |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['object']} | {r['features']} | {r['error_mm']:g} / {r['error_deg']:g} | "
            f"{r['trials']} | {r.get('slice_trials', 0)} | {_pct(r['rig_closed'])} | "
            f"{_pct(r['rig_refused'])} | {_pct(r['rig_coverage'])} | {r['exact_poses']} | "
            f"{r.get('rig_exact_missed', '-')} | {_pct(r['rig_exact_coverage'])} | "
            f"{_num(r['ratio_rig_fo_median'], '.3f')} ({_num(r['ratio_rig_fo_p90'], '.2f')}) | "
            f"{_pct(r['fo_coverage'])} | {_pct(r['fo_exact_coverage'])} | "
            f"{_num(r['fo_extent_vs_spread_median'])} / "
            f"{_num(r['rig_extent_vs_spread_median'])} | "
            f"{_num(r['fo_margin_ratio_median'])} / {_num(r['rig_margin_ratio_median'])} | "
            f"{r['fo_margin_exceeded']} / {r['tightness_trials']} |"
        )
    return lines


def _series(rows: list[dict], key: str, **match) -> tuple[list[float], list[float]]:
    """(errors, values) of ``key`` over the rows matching ``match``, by error."""
    sel = sorted(
        (r for r in rows if all(r[k] == v for k, v in match.items()) and r[key] is not None),
        key=lambda r: r["error_mm"],
    )
    return [r["error_mm"] for r in sel], [r[key] for r in sel]


def _plots(summary: dict, out: Path) -> list[str]:
    from safeplan.adapters.matplotlib_ import pyplot

    plt = pyplot("plots")
    if plt is None:
        return []
    rows = summary["cells"]
    colours = dict(
        zip(FEATURE_SETS, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False)
    )
    files = []
    fig, axes = plt.subplots(1, len(OBJECTS), figsize=(4 * len(OBJECTS), 3.6), sharey=True)
    for ax, obj in zip(np.atleast_1d(axes), OBJECTS, strict=True):
        for fs in FEATURE_SETS:
            e, v = _series(rows, "fo_coverage", object=obj, features=fs)
            ax.semilogx(e, [100 * x for x in v], "o-", color=colours[fs], label=f"{fs}: FO")
            e, v = _series(rows, "rig_closed", object=obj, features=fs)
            ax.semilogx(
                e, [100 * x for x in v], "s--", color=colours[fs], mfc="none", label=f"{fs}: G"
            )
        ax.set_title(obj)
        ax.set_xlabel("position error bound [mm] (tilt: half as many deg)")
        ax.grid(True, which="both", alpha=0.3)
    ax0 = np.atleast_1d(axes)[0]
    ax0.set_ylabel("trials [%]")
    ax0.legend(fontsize=6, ncol=2)
    fig.suptitle(
        "FO (solid): true pose inside the first-order polytope; "
        "G (dashed): guaranteed bounds close (then every exact pose is inside)",
        fontsize=9,
    )
    fig.tight_layout()
    f = out / "error_study_coverage.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    files.append(f.name)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    byf = summary["by_features"]
    for fs in FEATURE_SETS:
        errs = sorted(byf[fs].values(), key=lambda g: g["error_mm"])
        for key, style, name in (
            ("fo_margin_ratio_median", "o-", "FO"),
            ("rig_margin_ratio_median", "s--", "G"),
        ):
            e, v = _series(errs, key)
            ax1.semilogx(
                e,
                v,
                style,
                color=colours[fs],
                mfc="none" if name == "G" else None,
                label=f"{fs}: {name}",
            )
        e, v = _series(errs, "ratio_rig_fo_median")
        ax2.semilogx(e, v, "o-", color=colours[fs], label=fs)
    ax1.axhline(1.0, color="k", lw=0.8)
    ax1.set_xlabel("position error bound [mm]")
    ax1.set_ylabel("margin / largest exact reach (median)")
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=6, ncol=2)
    for err, target in TARGETS.items():
        ax2.plot([err], [target], "kv", ms=8)
        ax2.annotate(
            f"target {target:g}",
            (err, target),
            textcoords="offset points",
            xytext=(-30, 8),
            fontsize=7,
        )
    ax2.axhline(1.0, color="k", lw=0.8)
    ax2.set_xlabel("position error bound [mm]")
    ax2.set_ylabel("guaranteed / first-order extent (median)")
    ax2.grid(True, which="both", alpha=0.3)
    ax2.legend(fontsize=7)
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
        "--trials", type=int, default=200, help="trials per (object, features, error) cell"
    )
    ap.add_argument(
        "--tightness-trials",
        type=int,
        default=20,
        help="trials per cell that also gather exactly consistent poses (SLSQP extremes, "
        "rejection samples)",
    )
    ap.add_argument("--workers", type=int, default=1, help="local worker processes")
    ap.add_argument("--cluster", default=None, help="address of an existing Dask scheduler")
    ap.add_argument(
        "--out", type=Path, default=None, help="output folder (default docs/evaluation)"
    )
    ap.add_argument("--from-json", type=Path, default=None, help="re-render tables/plots of a run")
    ap.add_argument(
        "--cells",
        nargs="+",
        default=None,
        metavar="OBJECT[:FEATURES]",
        help=f"run only these cells (objects: {', '.join(ALL_OBJECTS)}; features of "
        f"{', '.join(OBJECTS)}: {', '.join(FEATURE_SETS)}; of "
        + "; of ".join(f"{o}: {', '.join(fs)}" for o, fs in CURVED_OBJECTS.items())
        + "); writes error_study_cells.{json,md}",
    )
    args = ap.parse_args(argv)
    if args.from_json:
        doc = json.loads(args.from_json.read_text())
        out = args.from_json.parent
        md = args.from_json.with_suffix(".md")  # error_study_cells.json: no plots
        md.write_text(_markdown(doc["summary"], doc["meta"]))
        print(_markdown(doc["summary"], doc["meta"]))
        plots = _plots(doc["summary"], out) if md.name == "error_study.md" else []
        print("wrote", md, " ".join(plots))
        return 0
    levels = ERROR_LEVELS_MM
    if args.quick:
        args.trials, args.tightness_trials, levels = 3, 1, (1.0, 10.0)
    out = args.out or (Path(tempfile.mkdtemp()) if args.quick else Path("docs/evaluation"))
    try:
        params = trial_params(
            args.trials, args.tightness_trials, levels, tuple(args.cells) if args.cells else None
        )
    except InvalidInputError as exc:
        ap.error(str(exc))
    stem = "error_study_cells" if args.cells else "error_study"
    out.mkdir(parents=True, exist_ok=True)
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
    (out / f"{stem}.json").write_text(
        json.dumps({"meta": meta, "summary": summary, "trials": results}, indent=1)
    )
    (out / f"{stem}.md").write_text(_markdown(summary, meta))
    plots = [] if args.cells else _plots(summary, out)
    print(_markdown(summary, meta))
    print(f"wrote {out}/{stem}.json, {stem}.md {' '.join(plots)}")
    for t in summary["targets"].values():
        print(
            f"target at {t['error_mm']:g} mm: median guaranteed/first-order extent ratio "
            f"{_num(t['median_ratio'], '.3f')} (target <= {t['target']:g}: "
            f"{'met' if t['met'] else 'NOT met'}; refused in {_pct(t['refused'])} of trials)"
        )
    exceeded = sum(r["fo_margin_exceeded"] for r in summary["cells"])
    if exceeded:
        print(
            f"note: in {exceeded} trial(s) an exactly consistent pose reached beyond the "
            "first-order margin"
        )
    if summary["errors"]:
        print(f"note: {len(summary['errors'])} trial(s) failed (listed in error_study.md)")
    if summary["violations"]:
        for v in summary["violations"]:
            print(f"BUG: guaranteed bounds missed an exact pose: {v}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
