"""3-D views (``safeplan view``, ``plan --html``, ``demo --html``, ``safeplan.view``).

Unit tests read the written HTML; the browser tests open each kind of view in
headless Chromium (skipped with a message where it is absent), check the page's own
scene graph, step the animation to the last frame and look at a screenshot.

Sizes measured (meshcat 0.3.2, whose bundled viewer is 853 kB of the page): the demo's
plan view 1.25 MB, a MotionBenchMaker (Panda) plan view with the Panda's visual meshes
1.63 MB, the demo scenario view with its scene 0.99 MB; the limit asserted is 2.5 MB.
"""

from __future__ import annotations

import html
import importlib.metadata
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from safeplan.cli import main

pytest.importorskip("meshcat", reason="the 3-D view needs the extra 'view' (meshcat)")

from safeplan.view import browser

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "safeplan" / "data"
DEMO_TASK = DATA / "demo" / "task.yaml"
DEMO_SCENARIO = DATA / "demo" / "contacts.json"
DEMO_SCENE = DATA / "demo" / "scene.yaml"
MBM = ROOT / "tests" / "data" / "mbm" / "tabletop_panda"
#: a reasonable size for one view (the bundled viewer alone is 853 kB)
MAX_BYTES = 2_500_000
#: the one URL the bundled viewer holds: an XML namespace name, never loaded
NAMESPACE_URLS = {"http://www.w3.org/1999/xhtml"}
#: pose of the demo scenario's frame (tool0) in the scene: the box inside the shelf
SHELF_POSE = ["0.0", "0.66", "0.62", "0", "0", "0", "1"]


def _has_panda() -> bool:
    try:
        importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return False
    return True


needs_chromium = pytest.mark.skipif(
    browser.chromium() is None,
    reason="no chromium: the browser tests need Debian's 'chromium' package (.ci/run installs it)",
)


def _labels(text: str) -> dict:
    m = re.search(r"var safeplanPage = (\{.*?\});\n", text)
    assert m, "no page data in the HTML"
    return json.loads(m.group(1))["labels"]


def _side_list(text: str) -> list[str]:
    return [html.unescape(n) for n in re.findall(r'<span class="sp-name">(.*?)</span>', text)]


@pytest.fixture(scope="module")
def demo_run():
    from safeplan.io import load_task
    from safeplan.pipeline import run_task

    return run_task(load_task(DEMO_TASK))


@pytest.fixture(scope="module")
def demo_html(tmp_path_factory, demo_run):
    from safeplan.view import write_html

    out = tmp_path_factory.mktemp("view") / "demo.html"
    write_html(out, demo_run)
    return out


@pytest.fixture(scope="module")
def scenario_html(tmp_path_factory):
    out = tmp_path_factory.mktemp("view") / "scenario.html"
    args = ["view", str(DEMO_SCENARIO), "--scene", str(DEMO_SCENE), "--pose", *SHELF_POSE]
    assert main([*args, "--html", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def mbm_run():
    if not _has_panda():
        pytest.skip("the Panda needs the extra 'robots' (example-robot-data)")
    from safeplan.evaluation.mbm.trial import placement_task
    from safeplan.pipeline import run_task

    # the campaign's own task for the fixture's tabletop/0001: a can, 1 mm / 0.5 deg
    params = {
        "scene": MBM / "scene0001.yaml",
        "request": MBM / "request0001.yaml",
        "seed": 1,
        "object": "can",
        "time_limit_s": 5.0,
    }
    run = run_task(placement_task(params).task)
    assert run.result.solved
    return run


@pytest.fixture(scope="module")
def mbm_html(tmp_path_factory, mbm_run):
    from safeplan.view import write_html

    out = tmp_path_factory.mktemp("view") / "mbm.html"
    write_html(out, mbm_run)
    return out


def _expected_task_names(task) -> set[str]:
    names = {lp.body for lp in task.robot.pieces}
    names |= {o.name for o in task.scene.obstacles}
    return names | {"held object", "closest approach"}


# ------------------------------------------------------------------------ unit tests
@pytest.mark.parametrize("which", ["demo_html", "scenario_html", "mbm_html"])
def test_the_file_is_self_contained_and_small(which, request):
    text = Path(request.getfixturevalue(which)).read_text(encoding="utf-8")
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", text))
    assert urls <= NAMESPACE_URLS, f"URLs in the page: {sorted(urls - NAMESPACE_URLS)[:5]}"
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|<img[^>]+src=", text)
    assert "WebSocket(" not in text.split("var viewer = new MeshCat.Viewer")[1]
    assert ".connect(" not in text.split("var viewer = new MeshCat.Viewer")[1]
    assert len(text.encode()) < MAX_BYTES


def test_task_view_lists_every_object(demo_html, demo_run):
    text = demo_html.read_text(encoding="utf-8")
    listed = set(_side_list(text))
    assert _expected_task_names(demo_run.task) <= listed
    labels = set(_labels(text).values())
    assert {o.name for o in demo_run.task.scene.obstacles} <= {
        lab.removeprefix("obstacle ") for lab in labels
    }
    assert any(lab.startswith("closest approach:") for lab in labels)
    assert "inflated: swept hull" in text  # the legend


def test_task_view_closest_approach_is_the_path_minimum(demo_run):
    from safeplan.view import task_view

    view = task_view(demo_run.task, demo_run)
    (note,) = [n for n in view.notes if n.startswith("closest approach")]
    sampled_mm = float(re.search(r": ([0-9.]+) mm \(", note).group(1))
    certified_mm = 1e3 * demo_run.result.min_clearance_m
    # the certified bound is below every sampled distance, and the sample finds it closely
    assert certified_mm <= sampled_mm + 0.005
    assert sampled_mm - certified_mm < 0.5
    assert view.times_s is not None and len(view.times_s) > 10
    first = view.world_pose("object", 0)
    last = view.world_pose("object", len(view.times_s) - 1)
    assert not np.allclose(first, last)
    # the animated object ends where forward kinematics puts it at the goal
    T_link = demo_run.task.robot.frame_pose(demo_run.task.goal, demo_run.task.grasp.link)
    assert np.allclose(last, T_link @ demo_run.grasp.attached.T_link_object, atol=1e-9)


def test_scenario_view_lists_features_and_slacks(scenario_html):
    text = scenario_html.read_text(encoding="utf-8")
    listed = _side_list(text)
    assert "object" in listed and "swept hull" in listed
    assert sum(n.startswith("feature ") for n in listed) == 6
    for name in ("table", "shelf_board_low", "shelf_back"):
        assert name in listed
    assert "slack" in text and "separating direction" in text


def test_scenario_view_without_scene(tmp_path):
    out = tmp_path / "s.html"
    assert main(["view", str(DEMO_SCENARIO), "--html", str(out)]) == 0
    assert len(_side_list(out.read_text(encoding="utf-8"))) == 8


def test_view_of_a_plan_file_is_the_plan_commands(tmp_path, capsys):
    plan, a, b = tmp_path / "p.json", tmp_path / "a.html", tmp_path / "b.html"
    task = str(DATA / "tasks" / "narrow_shelf.yaml")
    assert main(["plan", task, "--json-out", str(plan), "--html", str(a)]) == 0
    assert main(["view", task, "--plan", str(plan), "--html", str(b)]) == 0
    la, lb = _labels(a.read_text()), _labels(b.read_text())
    assert la.keys() == lb.keys()
    assert set(_side_list(a.read_text())) == set(_side_list(b.read_text()))


def test_task_without_plan_shows_the_start(tmp_path):
    out = tmp_path / "t.html"
    assert main(["view", str(DATA / "tasks" / "divider.yaml"), "--html", str(out)]) == 0
    text = out.read_text(encoding="utf-8")
    assert "no path: the robot at the task" in html.unescape(text)


def test_demo_writes_the_view(tmp_path, capsys):
    out = tmp_path / "demo.html"
    assert main(["demo", "--no-png", "--samples", "2", "--html", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert "held object" in _side_list(out.read_text(encoding="utf-8"))


def test_bad_inputs_exit_2(tmp_path, capsys):
    task = str(DEMO_TASK)
    out = str(tmp_path / "x.html")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"joint_names": ["a", "b"], "path": [[0, 0]]}))
    assert main(["view", task, "--plan", str(bad), "--html", out]) == 2
    assert 'field "joint_names"' in capsys.readouterr().err
    from safeplan.io import load_task

    names = list(load_task(DEMO_TASK).robot.joint_names)
    bad.write_text(json.dumps({"joint_names": names, "path": [[0.0] * 5]}))
    assert main(["view", task, "--plan", str(bad), "--html", out]) == 2
    assert 'field "path[0]"' in capsys.readouterr().err
    # checked as a task's start: joint values in range, and within the robot's limits
    for q0, says in ((5000.0, "path[1]"), (9.0, "outside its limits")):
        bad.write_text(json.dumps({"joint_names": names, "path": [[0.0] * 6, [q0] + [0.0] * 5]}))
        assert main(["view", task, "--plan", str(bad), "--html", out]) == 2
        assert says in capsys.readouterr().err
    assert main(["view", task, "--scene", str(DEMO_SCENE), "--html", out]) == 2
    assert "--scene is for a scenario" in capsys.readouterr().err
    assert main(["view", str(DEMO_SCENARIO), "--scene", str(DEMO_SCENE), "--html", out]) == 2
    assert "--pose" in capsys.readouterr().err
    assert main(["view", task, "--html", str(tmp_path / "no" / "dir" / "x.html")]) == 2


def test_missing_extra_exits_4(tmp_path, capsys, monkeypatch):
    for name in [m for m in sys.modules if m == "meshcat" or m.startswith("meshcat.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "meshcat", None)  # import meshcat raises ImportError
    out = tmp_path / "x.html"
    assert main(["view", str(DEMO_TASK), "--html", str(out)]) == 4
    assert "pip install 'safeplan[view]'" in capsys.readouterr().err
    assert main(["plan", str(DEMO_TASK), "--html", str(out)]) == 4
    assert not out.exists()


def test_write_html_refuses_other_subjects(tmp_path):
    from safeplan.errors import InvalidInputError
    from safeplan.view import write_html

    with pytest.raises(InvalidInputError, match="expected a ViewScene, a Task or a TaskRun"):
        write_html(tmp_path / "x.html", 42)


def test_view_part_needs_a_palette_category():
    from safeplan.errors import InvalidInputError
    from safeplan.view import ViewPart

    with pytest.raises(InvalidInputError, match="unknown category 'pink'"):
        ViewPart("n", "p", "pink", np.zeros((3, 3)), [[0, 1, 2]])


# ---------------------------------------------------------------------- in a browser
def _pixels(png: Path):
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255.0
    return img


def _hue_mask(img: np.ndarray, rgb: int, hue_tol_deg: float = 14.0) -> np.ndarray:
    """Pixels of about the hue of ``rgb`` and clearly saturated (lighting keeps the hue)."""
    import colorsys

    r, g, b = ((rgb >> 16) & 255) / 255, ((rgb >> 8) & 255) / 255, (rgb & 255) / 255
    h0 = colorsys.rgb_to_hsv(r, g, b)[0] * 360.0
    mx, mn = img.max(axis=2), img.min(axis=2)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0.0)
    R, G, B = img[..., 0], img[..., 1], img[..., 2]
    d = np.maximum(mx - mn, 1e-9)
    hue = np.where(
        mx == R, (G - B) / d % 6.0, np.where(mx == G, (B - R) / d + 2.0, (R - G) / d + 4.0)
    )
    hue = hue * 60.0
    diff = np.abs((hue - h0 + 180.0) % 360.0 - 180.0)
    return (diff < hue_tol_deg) & (sat > 0.3) & (mx > 0.3)


def _check_in_browser(page: Path, names: set[str], labels_expected: int, tmp_path: Path):
    from safeplan.view.palette import PALETTE

    report = browser.probe(page)
    assert report["webgl"] and report["frames_rendered"] > 0 and report["calls"] > 0
    paths = set(report["paths"])
    labels = _labels(page.read_text(encoding="utf-8"))
    assert len(labels) == labels_expected
    missing = [p for p in labels if p not in paths]
    assert not missing, f"not in the page's scene graph: {missing[:5]}"
    segments = {seg for p in paths for seg in p.split("/")}
    assert {n.replace("/", "_") for n in names} <= segments
    png = browser.screenshot(page, tmp_path / "shot.png")
    img = _pixels(png)
    background = np.all(img > 0.97, axis=2)
    assert (~background).mean() > 0.05, "the screenshot is nearly blank"
    assert _hue_mask(img, PALETTE["swept"].rgb).sum() > 40, "no swept-hull colour in the picture"
    return report


@needs_chromium
def test_task_view_in_chromium(demo_html, demo_run, tmp_path):
    names = {lp.body for lp in demo_run.task.robot.pieces}
    names |= {o.name for o in demo_run.task.scene.obstacles} | {"object", "closest"}
    n_parts = len(_labels(demo_html.read_text(encoding="utf-8")))
    report = _check_in_browser(demo_html, names, n_parts, tmp_path)
    assert report["probe_node"] == "meshcat/object" and report["animation_actions"] > 1
    first, last = np.array(report["pose_first"]), np.array(report["pose_last"])
    assert np.abs(first - last).max() > 0.05, "stepping to the last frame moved nothing"
    # the page's last frame is the goal: three.js world is safeplan's turned z-up -> y-up
    T = demo_run.task.robot.frame_pose(demo_run.task.goal, demo_run.task.grasp.link)
    p = (T @ demo_run.grasp.attached.T_link_object)[:3, 3]
    assert np.allclose(last[12:15], [p[0], p[2], -p[1]], atol=1e-4)
    assert report["duration"] == pytest.approx((len(demo_run.result.path) > 1) * report["duration"])


@needs_chromium
def test_scenario_view_in_chromium(scenario_html, tmp_path):
    names = {"object", "nominal", "swept", "table", "shelf_back"} | {
        f"feature_{k}" for k in range(6)
    }
    n_parts = len(_labels(scenario_html.read_text(encoding="utf-8")))
    report = _check_in_browser(scenario_html, names, n_parts, tmp_path)
    assert report["animation_actions"] == 0


@needs_chromium
def test_mbm_view_in_chromium(mbm_html, mbm_run, tmp_path):
    names = {lp.body for lp in mbm_run.task.robot.pieces} | {
        o.name for o in mbm_run.task.scene.obstacles
    }
    n_parts = len(_labels(mbm_html.read_text(encoding="utf-8")))
    report = _check_in_browser(mbm_html, names, n_parts, tmp_path)
    first, last = np.array(report["pose_first"]), np.array(report["pose_last"])
    assert np.abs(first - last).max() > 0.01


def test_sensed_obstacles_are_drawn_at_their_nominal_pose_with_their_swept_hull(tmp_path):
    out = tmp_path / "p.html"
    assert main(["view", str(DATA / "tasks" / "probed_post.yaml"), "--html", str(out)]) == 0
    labels = set(_labels(out.read_text(encoding="utf-8")).values())
    assert "obstacle post (nominal pose)" in labels
    assert any(lab.startswith("obstacle post: swept hull") for lab in labels)
    assert "obstacle table" in labels
    sensed = ROOT / "tests" / "data" / "sensed"
    out = tmp_path / "s.html"
    args = ["view", str(sensed / "held_box.json"), "--scene", str(sensed / "scene.yaml")]
    assert main([*args, "--html", str(out)]) == 0
    text = html.unescape(out.read_text(encoding="utf-8"))
    assert "located by sensing: margins object" in text and "+ obstacle" in text


def test_visual_meshes_are_drawn_within_the_triangle_budget(mbm_html):
    from safeplan.tolerances import TOL

    text = mbm_html.read_text(encoding="utf-8")
    labels = _labels(text)
    visual = [lab for lab in labels.values() if lab.endswith("(visual mesh)")]
    assert len(visual) >= 8  # the Panda's links, hand and fingers
    assert "visual meshes merged on a" in html.unescape(text)
    n = int(re.search(r"\(([0-9]+) triangles\)", html.unescape(text)).group(1))
    assert 0 < n <= TOL.view_visual_triangles


def test_cluster_mesh_moves_no_vertex_beyond_its_cell():
    import trimesh

    from safeplan.view.model import cluster_mesh

    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.1)
    V, F = cluster_mesh(sphere.vertices, sphere.faces, 0.01)
    assert 0 < len(F) < len(sphere.faces) / 4
    # every merged vertex lies within a cell's diagonal of the original surface
    r = np.linalg.norm(V, axis=1)
    assert np.all(np.abs(r - 0.1) <= np.sqrt(3) * 0.01)
    assert F.min() >= 0 and F.max() < len(V)
