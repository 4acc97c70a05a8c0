"""Pose charts: local (default) and the report's Euler ZYZ with its singularity."""

from __future__ import annotations

import numpy as np
import pytest

from safeplan.errors import SingularChartError
from safeplan.pose import Feature, compute_pose_bounds
from safeplan.pose.charts import Pose, make_chart
from safeplan.pose.rotations import exp_so3, left_jacobian_inv, log_so3, matrix_from_euler_zyz
from safeplan.pose.synthetic import box_features


def test_local_chart_round_trip_and_left_jacobian():
    rng = np.random.default_rng(0)
    nom = Pose(exp_so3(rng.normal(size=3)), rng.normal(size=3))
    ch = make_chart("local", nom)
    x = rng.normal(size=6) * 0.1
    p = ch.pose(x)
    np.testing.assert_allclose(ch.coords(p.rotation[None], p.position[None])[0], x, atol=1e-12)
    w, d = rng.normal(size=3) * 0.3, rng.normal(size=3) * 1e-7
    fd = log_so3(exp_so3(d) @ exp_so3(w)) - w
    np.testing.assert_allclose(fd, left_jacobian_inv(w) @ d, atol=1e-13)


def _scenario_at(R):
    pose = Pose(R, np.array([0.1, 0.2, 0.3]))
    specs = box_features(
        np.random.default_rng(1), [0.1, 0.08, 0.05], pose, ["face"] * 3 + ["vertex"]
    )
    return [Feature.from_dict(s, i) for i, s in enumerate(specs)]


def test_euler_chart_agrees_with_local_chart_away_from_singularity():
    feats = _scenario_at(matrix_from_euler_zyz(np.array([0.3, 1.0, -0.5])))
    pb = compute_pose_bounds(feats, chart="euler_zyz", method="first_order")
    assert not pb.warnings or "euler" not in " ".join(pb.warnings)
    ext_e = pb.deviation_extents()
    ext_l = pb.polytope.extents()
    # the same set to first order (the charts differ at second order)
    np.testing.assert_allclose(ext_e[:3], ext_l[:3], rtol=2e-2, atol=1e-5)


def test_euler_chart_near_identity_warns():
    feats = _scenario_at(matrix_from_euler_zyz(np.array([0.2, 0.01, 0.1])))
    pb = compute_pose_bounds(feats, chart="euler_zyz", method="first_order")
    assert any("singular" in w for w in pb.warnings)


def test_euler_chart_exactly_singular_raises_clear_error():
    nom = Pose(np.eye(3), np.zeros(3))
    ch = make_chart("euler_zyz", nom)
    with pytest.raises(SingularChartError, match="singular at theta = 0"):
        ch.columns(np.eye(3)[None], np.zeros((1, 6, 3)), np.zeros((1, 6, 3)))
