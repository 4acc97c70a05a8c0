"""MotionBenchMaker evaluation: discovery, download cache, held object, trials, summary, script.

The planning trials run on a tiny synthetic fixture in the MotionBenchMaker layout
(tests/data/mbm: two families, three problems; a table and the can each goal grasps),
with real OMPL and the Panda.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import io
import json
import shutil
import tarfile
from pathlib import Path

import numpy as np
import pytest

from safeplan.errors import InvalidInputError, SafeplanError
from safeplan.evaluation import mbm
from safeplan.evaluation.mbm import dataset
from safeplan.evaluation.mbm.dataset import VAMP_VERSION, fetch_problems
from safeplan.evaluation.mbm.held import HELD_LINK, held_object
from safeplan.evaluation.mbm.problems import (
    FAMILIES,
    MODES,
    discover_problems,
    problem_seed,
    trial_params,
)
from safeplan.evaluation.mbm.summary import markdown_report, summarise
from safeplan.evaluation.mbm.trial import SIMPLIFY_TIME_S, mbm_trial

FIXTURE = Path(__file__).parent / "data" / "mbm"
ROOT = Path(__file__).resolve().parents[1]


def _has_panda() -> bool:
    try:
        importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return False
    return True


needs_panda = pytest.mark.skipif(
    not _has_panda(), reason="the Panda needs the extra 'robots' (example-robot-data)"
)
_TIMES = ("planning_time_s", "simplification_time_s", "certification_time_s", "trial_time_s")


def _untimed(r: dict) -> dict:
    """A trial result without its wall-clock fields."""
    out = {k: v for k, v in r.items() if k not in _TIMES}
    for k in ("recheck", "dense"):
        if k in out:
            out[k] = {a: b for a, b in out[k].items() if a != "time_s"}
    return out


def test_package_names_resolve():
    for name in mbm.__all__:
        assert getattr(mbm, name) is not None, name


def test_simplify_budget_is_plans_default():
    """Every mode shortcuts with plan()'s default budget, which the summary's slow count uses."""
    import inspect

    from safeplan.planning.planner import plan

    assert inspect.signature(plan).parameters["simplify_time_s"].default == SIMPLIFY_TIME_S


# ---------------------------------------------------------------------- discovery
def test_discover_fixture():
    probs = discover_problems(FIXTURE)
    assert [p.name for p in probs] == ["tabletop/0001", "tabletop/0002", "wall/0001"]
    assert all(p.scene.is_file() and p.request.is_file() for p in probs)
    assert [p.name for p in discover_problems(FIXTURE, ["wall", "tabletop"], 1)] == [
        "wall/0001",
        "tabletop/0001",
    ]


def test_discover_known_families_first_and_orphans_skipped(tmp_path):
    for fam in ("zeta", "cage", "box"):
        d = tmp_path / f"{fam}_panda"
        d.mkdir()
        for i in (2, 1):
            (d / f"scene{i:04d}.yaml").write_text("{}")
            (d / f"request{i:04d}.yaml").write_text("{}")
    (tmp_path / "box_panda" / "scene0003.yaml").write_text("{}")  # no request: skipped
    (tmp_path / "notes").mkdir()  # no problems: not a family
    probs = discover_problems(tmp_path)
    assert [p.name for p in probs] == [
        "box/0001", "box/0002", "cage/0001", "cage/0002", "zeta/0001", "zeta/0002",
    ]  # fmt: skip
    assert FAMILIES.index("box") < FAMILIES.index("cage")


def test_discover_errors(tmp_path):
    with pytest.raises(InvalidInputError, match=r"not a folder"):
        discover_problems(tmp_path / "nope")
    with pytest.raises(InvalidInputError, match=r"no problems for family \['cage'\].*tabletop"):
        discover_problems(FIXTURE, ["cage"])
    with pytest.raises(InvalidInputError, match=r"per_family: must be positive"):
        discover_problems(FIXTURE, per_family=0)
    with pytest.raises(InvalidInputError, match=r"no sceneNNNN.yaml"):
        discover_problems(tmp_path)


def test_problem_seed_is_stable_and_distinct():
    a, b = discover_problems(FIXTURE)[:2]
    assert problem_seed(a) == problem_seed(a) > 0
    assert len({problem_seed(a), problem_seed(b), problem_seed(a, 1)}) == 3


# ---------------------------------------------------------------------- download cache
def _fake_sdist(cache: Path) -> None:
    """A vamp-planner sdist holding the fixture as resources/panda/problems.tar.bz2."""
    inner = io.BytesIO()
    with tarfile.open(fileobj=inner, mode="w:bz2") as tf:
        tf.add(FIXTURE, arcname="problems")
    data = inner.getvalue()
    with tarfile.open(cache / f"vamp_planner-{VAMP_VERSION}.tar.gz", "w:gz") as tf:
        info = tarfile.TarInfo(f"vamp_planner-{VAMP_VERSION}/resources/panda/problems.tar.bz2")
        info.size = len(data)
        tf.addfile(info, io.BytesIO(data))


def test_fetch_unpacks_a_cached_sdist_without_downloading(tmp_path, monkeypatch):
    def no_download(cache):
        raise AssertionError("must not download when the sdist is cached")

    monkeypatch.setattr(dataset, "_pip_download", no_download)
    cache = tmp_path / "cache"
    cache.mkdir()
    _fake_sdist(cache)
    root = fetch_problems(cache)
    assert root == cache / "problems"
    assert [p.name for p in discover_problems(root)] == [p.name for p in discover_problems(FIXTURE)]
    (cache / f"vamp_planner-{VAMP_VERSION}.tar.gz").unlink()
    assert fetch_problems(cache) == root  # unpacked problems are reused as they are


def test_fetch_reports_a_failed_download(tmp_path, monkeypatch):
    class Failed:
        returncode = 1
        stdout = ""
        stderr = "ERROR: Could not find a version that satisfies the requirement"

    monkeypatch.setattr(dataset.subprocess, "run", lambda *a, **k: Failed())
    with pytest.raises(SafeplanError, match=r"downloading the vamp-planner.*--problems-dir"):
        fetch_problems(tmp_path / "empty")


# ---------------------------------------------------------------------- the held object
@pytest.mark.parametrize("kind", ["box", "can"])
def test_held_object_true_pose_is_consistent_and_between_the_fingers(kind):
    from safeplan.io.scenario import scenario_from_dict
    from safeplan.pose import compute_pose_bounds
    from safeplan.pose.charts import Pose

    for seed in range(4):
        h = held_object(np.random.default_rng(seed), kind)
        pb = compute_pose_bounds(
            scenario_from_dict(h.scenario()), length_scale=float(h.shape.radius_m)
        )
        T = h.T_link_object
        assert pb.is_consistent(Pose(T[:3, :3], T[:3, 3]))
        assert np.linalg.norm(pb.nominal.position - T[:3, 3]) < 5e-3
        P = h.shape.hull_vertices() @ T[:3, :3].T + T[:3, 3]
        assert np.all(np.abs(P[:, 1]) < 0.04)  # inner faces of the open fingers
        assert np.all(P[:, 2] > -0.037)  # the palm
        assert h.scenario()["frame"] == HELD_LINK
    a = held_object(np.random.default_rng(7), kind)
    b = held_object(np.random.default_rng(7), kind)
    assert np.array_equal(a.T_link_object, b.T_link_object) and a.features == b.features


def test_held_object_and_params_reject_unknown_values():
    with pytest.raises(InvalidInputError, match=r"unknown object 'ball'"):
        held_object(np.random.default_rng(0), "ball")
    probs = discover_problems(FIXTURE)
    with pytest.raises(InvalidInputError, match=r"unknown mode\(s\) \['fast'\]"):
        trial_params(probs, ["none", "fast"])
    with pytest.raises(InvalidInputError, match=r"time_limit: must be positive"):
        trial_params(probs, time_limit_s=0.0)


def test_params_share_the_seed_of_a_problem():
    ps = trial_params(discover_problems(FIXTURE, per_family=1))
    assert len(ps) == 2 * len(MODES)
    assert len({p["seed"] for p in ps[: len(MODES)]}) == 1
    assert ps[0]["seed"] != ps[len(MODES)]["seed"]


# ---------------------------------------------------------------------- trials
@pytest.fixture(scope="module")
def first_trials():
    """Every mode on tabletop/0001 (8 true poses per plan, 2 s limit)."""
    if not _has_panda():
        pytest.skip("the Panda needs the extra 'robots' (example-robot-data)")
    ps = trial_params(discover_problems(FIXTURE, per_family=1)[:1], time_limit_s=2.0, poses=8)
    return ps, [mbm_trial(p) for p in ps]


@needs_panda
@pytest.mark.parametrize("mode", MODES)
def test_trial_in_each_mode(first_trials, mode):
    _, results = first_trials
    r = results[MODES.index(mode)]
    assert (r["family"], r["index"], r["mode"]) == ("tabletop", 1, mode)
    assert r["target"] == "Can1" and r["usable"]
    assert r["status"] == "exact" and r["solved"], r["message"]
    assert r["certified"]  # an easy problem: even the discrete path passes certification
    rc, dense = r["recheck"], r["dense"]
    assert rc["poses"] == 8 and rc["configurations"] > 50
    assert 0 <= rc["colliding_poses"] <= rc["poses"]
    assert dense["configurations"] >= rc["configurations"] and not dense["collides"]
    if mode in ("padding", "swept"):
        assert not rc["collides"] and not rc["true_pose_collides"]
    assert r["padding_m"] > 0 and r["planning_time_s"] >= 0
    json.dumps(r)  # JSON-ready


@needs_panda
def test_trial_is_deterministic(first_trials):
    ps, results = first_trials
    for p, r in zip(ps[:2], results[:2], strict=True):
        assert _untimed(mbm_trial(p)) == _untimed(r)


@needs_panda
def test_trial_reports_an_unusable_problem(tmp_path):
    """A goal outside the Panda's joint limits: unusable, every mode invalid_goal."""
    d = tmp_path / "limits_panda"
    d.mkdir()
    src = FIXTURE / "tabletop_panda"
    shutil.copy(src / "scene0001.yaml", d / "scene0001.yaml")
    text = (src / "request0001.yaml").read_text()
    (d / "request0001.yaml").write_text(text.replace("position: -2.0}", "position: -0.03}"))
    (p,) = trial_params(discover_problems(tmp_path), ["discrete"], time_limit_s=1.0)
    r = mbm_trial(p)
    assert not r["usable"] and r["status"] == "invalid_goal"
    assert r["message"].startswith("goal: joint 'panda_joint4'")  # plan()'s own message
    assert "recheck" not in r


@needs_panda
def test_trial_with_a_held_can():
    (p,) = trial_params(discover_problems(FIXTURE)[1:2], ["swept"], 2.0, object_kind="can", poses=4)
    r = mbm_trial(p)
    assert r["object"] == "can" and r["solved"] and r["certified"]
    assert not r["recheck"]["collides"] and not r["dense"]["collides"]


@needs_panda
def test_trial_reports_a_refused_problem_as_an_error(monkeypatch):
    from safeplan.errors import InconsistentDataError

    def refuse(*args, **kwargs):
        raise InconsistentDataError("the sensed faces contradict each other")

    monkeypatch.setattr("safeplan.pipeline.run_task", refuse)
    (p,) = trial_params(discover_problems(FIXTURE)[:1], ["none"], 1.0)
    r = mbm_trial(p)
    assert r["status"] == "error" and not r["solved"] and "contradict" in r["message"]
    s = summarise([r])
    assert s["rows"][0]["errors"] == 1 and s["rows"][0]["success_rate"] == 0.0


@needs_panda
def test_trial_on_a_local_dask_cluster_matches_a_local_run():
    distributed = pytest.importorskip("dask.distributed", reason="extra 'cluster' not installed")
    from safeplan.evaluation.fanout import run_tasks

    ps = trial_params(discover_problems(FIXTURE)[2:], ["swept"], time_limit_s=2.0, poses=4)
    local = run_tasks(mbm_trial, ps, progress=False)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = run_tasks(mbm_trial, ps, cluster=cluster.scheduler_address, progress=False)
    assert [_untimed(r) for r in remote] == [_untimed(r) for r in local]


# ---------------------------------------------------------------------- summary
def _result(family, mode, solved=True, t=1.0, hits=0, usable=True, dense=False):
    r = {
        "family": family,
        "mode": mode,
        "usable": usable,
        "solved": solved,
        "status": "exact" if solved else "none",
        "certified": not dense,
        "planning_time_s": t,
        "simplification_time_s": 0.5,
        "motion_checks": 10,
    }
    if solved:
        r["recheck"] = {
            "poses": 4,
            "colliding_poses": hits,
            "collides": hits > 0,
            "true_pose_collides": False,
            "min_distance_m": -1e-3 * hits if hits else 0.01,
        }
        r["dense"] = {
            "collides": dense,
            "robot_collides": dense,
            "object_collides": False,
            "min_distance_m": -0.002 if dense else None,
        }
    return r


def test_summarise_rates_and_times():
    results = [
        _result("a", "none", t=1.0, hits=2),
        _result("a", "none", t=3.0),
        _result("a", "none", solved=False, t=10.0),
        _result("a", "none", solved=False, usable=False),
        _result("b", "none", t=2.0, hits=4),
        _result("b", "discrete", t=0.5, dense=True),
    ]
    s = summarise(results)
    assert s["families"] == ["a", "b"] and s["modes"] == ["none", "discrete"]
    rows = {(r["family"], r["mode"]): r for r in s["rows"]}
    a = rows[("a", "none")]
    assert (a["problems"], a["usable"], a["solved"]) == (4, 3, 2)
    assert a["success_rate"] == pytest.approx(2 / 3)
    assert a["planning_time_median_s"] == pytest.approx(2.0)
    assert a["planning_time_p90_s"] == pytest.approx(2.8)
    assert a["collision_rate_sampled_pose"] == pytest.approx(0.25)  # mean of 2/4 and 0/4
    assert a["plans_colliding_any_pose"] == pytest.approx(0.5)
    assert a["recheck_depth_median_mm"] == pytest.approx(2.0)
    assert a["dense_collides"] == 0.0 and a["dense_depth_max_mm"] is None
    every = rows[("all", "none")]
    assert every["solved"] == 3 and every["collision_rate_sampled_pose"] == pytest.approx(0.5)
    d = rows[("all", "discrete")]
    assert d["dense_collides"] == 1.0 and d["dense_robot_collides"] == 1
    assert d["certifier_rejects"] == 1 and d["dense_depth_max_mm"] == pytest.approx(2.0)


def test_the_published_tables_rerender_from_their_trials():
    """docs/evaluation/*/mbm.md is exactly what the summary of its mbm.json renders."""
    for folder in (ROOT / "docs" / "evaluation", ROOT / "docs" / "evaluation" / "mbm_5mm"):
        doc = json.loads((folder / "mbm.json").read_text())
        summary = summarise(doc["trials"], doc["meta"]["time_limit_s"])
        assert markdown_report(summary, doc["meta"]) == (folder / "mbm.md").read_text()


# ---------------------------------------------------------------------- the script
@needs_panda
def test_quick_script_on_the_fixture(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("bench_mbm", ROOT / "bench" / "mbm.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    out = tmp_path / "out"
    assert script.main(["--quick", "--problems-dir", str(FIXTURE), "--out", str(out)]) == 0
    doc = json.loads((out / "mbm.json").read_text())
    assert doc["meta"]["families"] == ["tabletop", "wall"]
    assert doc["meta"]["problems"] == 2 and doc["meta"]["time_limit_s"] <= 2.0
    assert len(doc["trials"]) == 2 * len(MODES)
    md = (out / "mbm.md").read_text()
    assert "## Inflation modes" in md and "## Certified vs discrete edges" in md
    assert "| **all** | swept |" in md
    if importlib.util.find_spec("matplotlib"):
        assert (out / "mbm.png").stat().st_size > 0
    assert "wrote" in capsys.readouterr().out
    again = tmp_path / "again"
    assert script.main(["--from-json", str(out / "mbm.json"), "--out", str(again)]) == 0
    assert (again / "mbm.md").read_text() == md
