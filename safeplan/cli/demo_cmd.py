"""``safeplan demo``: the shipped default task end to end.

The arm6 holds a box it knows from six noisy contacts; the demo prints the pose
bounds, the margins, a plan from above the table into the shelf with certified
edges, a Monte Carlo re-check of that plan with the object moved exactly, and
(with the ``viz`` extra) writes a PNG of the clearance along the path.
"""

from __future__ import annotations

import argparse
import sys
import time
from importlib import resources
from pathlib import Path

import numpy as np

from safeplan.errors import InvalidInputError
from safeplan.io.values import short_repr
from safeplan.tolerances import TOL

__all__ = ["add_arguments", "demo_task_path", "run"]


def demo_task_path() -> Path:
    """Path of the shipped demo task file."""
    return Path(str(resources.files("safeplan") / "data" / "demo" / "task.yaml"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``demo`` arguments."""
    parser.add_argument(
        "--png", default="safeplan-demo-clearance.png", help="clearance plot to write (viz extra)"
    )
    parser.add_argument("--no-png", action="store_true", help="do not write the plot")
    parser.add_argument(
        "--html", metavar="OUT", help="also write a 3-D view of the plan (extra 'view')"
    )
    parser.add_argument(
        "--samples",
        type=int,
        default=40,
        help=f"object poses in the re-check (1 .. {TOL.max_demo_samples})",
    )


def _plot(s: np.ndarray, d: np.ndarray, out: str) -> str | None:
    """Write the clearance plot to ``out`` (PNG); None without matplotlib.

    Raises:
        OutputError: ``out`` cannot be written (the previous file stays intact).
    """
    from safeplan.adapters.matplotlib_ import pyplot
    from safeplan.cli.output import write_atomic

    plt = pyplot("clearance plot")
    if plt is None:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 3.2))
    ax.plot(s, d * 1000.0, lw=1.5)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("joint-space arc length [rad]")
    ax.set_ylabel("clearance [mm]")
    ax.set_title("safeplan demo: clearance of robot + inflated object along the path")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    try:
        write_atomic(out, lambda f: fig.savefig(f, format="png", dpi=110))
    finally:
        plt.close(fig)
    return out


def run(args: argparse.Namespace) -> int:
    """Run the demo; 0 when the plan is found, certified and survives the re-check."""
    from safeplan.cli.output import OutputError, format_pose_bounds, kernel_notice
    from safeplan.cli.plan_cmd import format_run
    from safeplan.io import load_task
    from safeplan.pipeline import run_task
    from safeplan.planning.recheck import recheck_path
    from safeplan.pose.sampling import sample_polytope

    if not 1 <= args.samples <= TOL.max_demo_samples:
        raise InvalidInputError(
            f"must be an integer in 1 .. {TOL.max_demo_samples}, got {short_repr(args.samples)}",
            "--samples",
        )
    if args.html is not None:
        from safeplan.adapters.meshcat_ import viewer_script
        from safeplan.cli.output import check_writable

        viewer_script()  # a missing extra is said before the demo runs
        check_writable(args.html)
    t0 = time.perf_counter()
    path = demo_task_path()
    task = load_task(path)
    print(f"safeplan demo: {path.parent}")
    print("robot arm6 (6 DOF), scene: table + shelf, object: box 120 x 80 x 50 mm in tool0\n")
    kernel_notice()
    run_ = run_task(task)
    g = run_.grasp
    assert g is not None and task.grasp is not None  # the demo task holds a box
    print("== 1. pose bounds of the box in tool0 (from 6 sensed contacts) ==")
    print(format_pose_bounds(g.bounds))
    print("\n== 2. margins: how far the box can reach beyond its nominal pose ==")
    D = np.vstack([np.eye(3), -np.eye(3)])
    rep = g.margins.margin(D)
    names = ["+x", "+y", "+z", "-x", "-y", "-z"]
    for name, m, lin in zip(names, rep.margin_m, rep.linear_m, strict=True):
        print(
            f"  {name} (tool0): {m * 1000:7.3f} mm  (linear {lin * 1000:.3f} "
            f"+ rotation remainder {rep.remainder_m * 1000:.4f})"
        )
    pad = g.margins.padding
    print(f"  scalar padding a user would need instead: {pad.padding_m * 1000:.3f} mm")
    print("\n== 3. plan (certified edges, swept-hull inflation) ==")
    print(format_run(run_))
    r = run_.result
    ok = r.status.value == "exact" and r.certified
    if r.solved:
        print(
            f"\n== 4. Monte Carlo re-check: {args.samples} object poses "
            "(vertices + interior), exact motion =="
        )
        X = sample_polytope(g.bounds.polytope, args.samples, np.random.default_rng(0))
        chart = g.bounds.chart("local")
        poses = [chart.pose(x).homogeneous() for x in X]
        rc = recheck_path(task.robot, task.grasp.link, task.grasp.shape, task.scene, r.path, poses)
        print(
            f"  {rc.poses} poses x {rc.configurations} configurations: "
            f"{'COLLISION' if rc.collides else 'no collision'}; "
            f"closest object-obstacle distance {rc.min_distance_m * 1000:.2f} mm"
        )
        ok = ok and not rc.collides
        if not args.no_png:
            s, d = run_.checker.clearance_profile(r.path, 0.01)
            try:
                out = _plot(s, d, args.png)
            except OutputError as exc:  # the demo itself succeeded; only the figure is lost
                print(f"warning: clearance plot not written: {exc}", file=sys.stderr)
            else:
                print(
                    f"  clearance plot: {out}"
                    if out
                    else "  (pip install 'safeplan[viz]' for the clearance plot)"
                )
    if args.html is not None:
        from safeplan.cli.view_cmd import write_run_view

        write_run_view(args.html, run_)
    print(f"\ndemo {'OK' if ok else 'FAILED'} in {time.perf_counter() - t0:.1f} s")
    return 0 if ok else 1
