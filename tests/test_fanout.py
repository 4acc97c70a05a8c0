"""Fan-out of evaluation trials: local process pool and a Dask cluster give the same results."""

from __future__ import annotations

import io

import pytest

from safeplan.evaluation.error_study import error_trial, summarise, trial_params
from safeplan.evaluation.fanout import Progress, run_tasks


def _square(p: dict) -> int:
    return p["x"] ** 2


def _params():
    # a handful of real error-study trials (no tightness sampling: fast)
    return [p for p in trial_params(1, 0, levels=(1.0,)) if p["object"] == "box"]


def test_process_pool_matches_serial_run_in_order():
    params = _params()
    serial = run_tasks(error_trial, params, workers=1, progress=False)
    pooled = run_tasks(error_trial, params, workers=2, progress=False)
    assert serial == pooled
    assert [r["seed"] for r in pooled] == [p["seed"] for p in params]
    assert summarise(serial) == summarise(pooled)


def test_dask_cluster_matches_local_run():
    distributed = pytest.importorskip("dask.distributed", reason="extra 'cluster' not installed")
    params = _params()
    local = run_tasks(error_trial, params, workers=1, progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = run_tasks(error_trial, params, cluster=cluster.scheduler_address, progress=False)
    assert remote == local


def test_progress_bar_reaches_total():
    buf = io.StringIO()
    bar = Progress(3, "x", stream=buf)
    for _ in range(3):
        bar.update()
    assert "3/3" in buf.getvalue() and buf.getvalue().endswith("\n")
    assert run_tasks(_square, [{"x": 2}, {"x": 3}], progress=False) == [4, 9]
