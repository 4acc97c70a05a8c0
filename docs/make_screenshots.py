"""Make the tutorial's screenshots of the three views (docs/images/view_*.png).

    python docs/make_screenshots.py [--out docs/images] [--keep-html DIR]

Runs the demo task, writes its plan view, the demo scenario's view in the demo scene
(the box placed inside the shelf) and the plan view of one MotionBenchMaker problem
(the test fixture's tabletop, Panda holding a can), then photographs each page in
headless Chromium at the last frame of its animation. Needs the extras ``view`` and
``robots`` and Debian's ``chromium``. The PNGs are about 100 kB each.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "safeplan" / "data" / "demo"
MBM = ROOT / "tests" / "data" / "mbm" / "tabletop_panda"
#: the demo scenario's frame (tool0) placed in the shelf, as in the tutorial
SHELF_POSE = (0.0, 0.66, 0.62, 0.0, 0.0, 0.0, 1.0)


def _looking_at_object(view, camera):
    """The view with its camera on the held object at the last frame."""
    last = len(view.times_s) - 1 if view.times_s is not None else None
    target = tuple(float(v) for v in view.world_pose("object", last)[:3, 3])
    return dataclasses.replace(view, camera=camera, target=target)


def demo_view():
    """The demo task's plan view, looking at the box in the shelf."""
    from safeplan.io import load_task
    from safeplan.pipeline import run_task
    from safeplan.view import task_view

    task = load_task(DATA / "task.yaml")
    view = task_view(task, run_task(task), title="safeplan demo: plan view")
    return _looking_at_object(view, (0.45, -0.85, 0.55))


def scenario_view():
    """The demo scenario's view, the box placed in the shelf of the demo scene."""
    from safeplan.cli.margin_cmd import load_margin_model
    from safeplan.collision import load_scene, pose_matrix
    from safeplan.view import scenario_view as make

    bounds, model, scen = load_margin_model(str(DATA / "contacts.json"))
    scene = load_scene(DATA / "scene.yaml")
    T = pose_matrix(SHELF_POSE[:3], SHELF_POSE[3:], where="SHELF_POSE")
    view = make(bounds, model, scen, scene, T, title="safeplan demo: scenario view")
    return dataclasses.replace(view, camera=(0.16, -0.36, 0.2), target=SHELF_POSE[:3])


def mbm_view():
    """The plan view of the MotionBenchMaker fixture's tabletop/0001 (Panda, a can)."""
    from safeplan.evaluation.mbm.trial import placement_task
    from safeplan.pipeline import run_task
    from safeplan.view import task_view

    # the campaign's own task for the fixture's tabletop/0001: a can, 1 mm / 0.5 deg
    params = {
        "scene": MBM / "scene0001.yaml",
        "request": MBM / "request0001.yaml",
        "seed": 1,
        "object": "can",
        "time_limit_s": 5.0,
    }
    run = run_task(placement_task(params).task)
    view = task_view(run.task, run, title="MotionBenchMaker tabletop/0001: plan view")
    return _looking_at_object(view, (0.35, -0.45, 0.3))


def main(argv=None) -> int:
    """Write the screenshots; 0 when all three were made."""
    from PIL import Image

    from safeplan.view import browser, write_html

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "images"))
    ap.add_argument("--keep-html", help="also keep the HTML pages in this folder")
    args = ap.parse_args(argv)
    if browser.chromium() is None:
        print("no chromium (apt-get install chromium): no screenshots", file=sys.stderr)
        return 4
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        pages = Path(args.keep_html) if args.keep_html else Path(tmp)
        pages.mkdir(parents=True, exist_ok=True)
        for name, make in (("plan", demo_view), ("scenario", scenario_view), ("mbm", mbm_view)):
            page = pages / f"view_{name}.html"
            write_html(page, make())
            png = out / f"view_{name}.png"
            browser.screenshot(page, png, size=(1100, 700))
            Image.open(png).convert("RGB").save(png, optimize=True)
            kb, mb = png.stat().st_size / 1024, page.stat().st_size / 1e6
            print(f"{png}: {kb:.0f} kB (page {mb:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
