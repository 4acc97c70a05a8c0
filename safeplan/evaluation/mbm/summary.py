"""Summary of MotionBenchMaker trials: statistics, the report's tables and its figure.

:func:`summarise` turns the trial results of
:func:`safeplan.evaluation.mbm.trial.mbm_trial` into per (family, mode) statistics;
:func:`markdown_report` renders them as the tables of ``docs/evaluation/mbm.md`` and
:func:`plot_summary` as ``mbm.png`` (with matplotlib). Both work from the JSON-ready
summary alone, so a report re-renders from an earlier run's ``mbm.json``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from safeplan.evaluation.mbm.problems import MODES
from safeplan.evaluation.mbm.trial import SIMPLIFY_TIME_S

__all__ = ["markdown_report", "plot_summary", "summarise"]


def _quantile(values: list[float], q: float) -> float | None:
    return float(np.quantile(values, q)) if values else None


def _stats(rs: list[dict]) -> dict:
    usable = [r for r in rs if r["usable"]]
    solved = [r for r in usable if r["solved"]]
    times = [r["planning_time_s"] for r in solved]
    rechecked = [r for r in solved if "recheck" in r]
    pose_rate = [
        r["recheck"]["colliding_poses"] / r["recheck"]["poses"]
        for r in rechecked
        if r["recheck"]["poses"]
    ]
    depth = [-1e3 * r["recheck"]["min_distance_m"] for r in rechecked if r["recheck"]["collides"]]
    dense_depth = [-1e3 * r["dense"]["min_distance_m"] for r in rechecked if r["dense"]["collides"]]
    n = len(usable)
    return {
        "problems": len(rs),
        "usable": n,
        "solved": len(solved),
        "success_rate": len(solved) / n if n else None,
        "invalid_start_goal": sum(r["status"] in ("invalid_start", "invalid_goal") for r in usable),
        "errors": sum(r["status"] == "error" for r in rs),
        "planning_time_median_s": _quantile(times, 0.5),
        "planning_time_p90_s": _quantile(times, 0.9),
        "collision_rate_sampled_pose": float(np.mean(pose_rate)) if pose_rate else None,
        "plans_colliding_any_pose": (
            sum(r["recheck"]["collides"] for r in rechecked) / len(rechecked) if rechecked else None
        ),
        "plans_colliding_true_pose": (
            sum(r["recheck"]["true_pose_collides"] for r in rechecked) / len(rechecked)
            if rechecked
            else None
        ),
        "recheck_depth_median_mm": _quantile(depth, 0.5),
        "dense_collides": (
            sum(r["dense"]["collides"] for r in rechecked) / len(rechecked) if rechecked else None
        ),
        "dense_robot_collides": sum(r["dense"]["robot_collides"] for r in rechecked),
        "dense_object_collides": sum(r["dense"]["object_collides"] for r in rechecked),
        "dense_depth_median_mm": _quantile(dense_depth, 0.5),
        "dense_depth_max_mm": max(dense_depth) if dense_depth else None,
        "certifier_rejects": sum(not r.get("certified", True) for r in solved),
        "solve_time_mean_s": float(np.mean(times)) if times else None,
        "solve_simplify_time_median_s": _quantile(
            [r["planning_time_s"] + r["simplification_time_s"] for r in solved], 0.5
        ),
        "motion_checks_median": _quantile([r["motion_checks"] for r in solved], 0.5),
    }


def summarise(results: Sequence[dict], time_limit_s: float | None = None) -> dict:
    """Per (family, mode) and per mode overall: the statistics the report tables show.

    Rates are over *usable* problems (the robot alone has a valid start and goal);
    times over solved ones; collision rates over solved (exact) paths. Depths
    (mm) are penetration depths of the colliding plans: the deepest over the sampled
    poses (``recheck_depth``) or over the dense configurations (``dense_depth``).
    ``collision_rate_sampled_pose`` is the mean over plans of the fraction of
    sampled consistent poses that collide: the probability that a plan collides
    for a true pose drawn from the consistent set.

    Also: the padding mode's margin over the problems (``padding_mm``: median, min,
    max) and, given ``time_limit_s``, the trials whose solve took more than half of it
    or whose shortcutting took more than half of :data:`SIMPLIFY_TIME_S`
    (``slow_trials``): their outcome may depend on the machine's speed.
    """
    families = list(dict.fromkeys(r["family"] for r in results))
    modes = [m for m in MODES if any(r["mode"] == m for r in results)]
    rows = []
    for fam in [*families, "all"]:
        for mode in modes:
            rs = [r for r in results if r["mode"] == mode and fam in ("all", r["family"])]
            if rs:
                rows.append({"family": fam, "mode": mode, **_stats(rs)})
    pad = [1e3 * r["padding_m"] for r in results if "padding_m" in r]
    out = {
        "families": families,
        "modes": modes,
        "rows": rows,
        "trials": len(results),
        "padding_mm": (
            {"median": float(np.median(pad)), "min": min(pad), "max": max(pad)} if pad else None
        ),
    }
    if time_limit_s is not None:
        out["slow_trials"] = sum(
            r["planning_time_s"] > 0.5 * time_limit_s
            or r.get("simplification_time_s", 0.0) > 0.5 * SIMPLIFY_TIME_S
            for r in results
        )
    return out


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _mm(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def _sec(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def markdown_report(summary: dict, meta: dict) -> str:
    """The report's tables (``mbm.md``) of a :func:`summarise` summary and a run's ``meta``."""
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


def plot_summary(summary: dict, out: Path) -> list[str]:
    """Write ``mbm.png`` into ``out``; the names of the files written (none without matplotlib)."""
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
