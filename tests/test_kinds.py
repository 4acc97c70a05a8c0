"""Pose functions and analytic pose Jacobians of every feature kind, against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from safeplan.pose import Feature, compute_pose_bounds
from safeplan.pose.constraints import gram_schmidt_normals, pose_jacobians
from tests.helpers import bounds_for

H = 1e-6
KINDS_3D = ["face", "face_point", "edge", "edge_point", "vertex"]


def _fd_jacobian(batch, chart, R_y, t_y):
    k, n = batch.k, batch.model.n_vars
    J = np.empty((k, chart.dim, n))
    for j in range(n):
        z = np.zeros((k, n))
        z[:, j] = H
        xp = chart.coords(*batch.model.apply(batch.data, R_y, t_y, z))
        xm = chart.coords(*batch.model.apply(batch.data, R_y, t_y, -z))
        J[:, :, j] = (xp - xm) / (2 * H)
    return J


def _fd_residual_gradient(batch, chart, R_y, t_y):
    """d g / d x at each y (k, m, n), by central differences in the chart."""
    m = len(batch.model.sense)
    out = np.empty((batch.k, m, chart.dim))
    x_y = chart.coords(R_y, t_y)
    for i in range(batch.k):
        for j in range(chart.dim):
            e = np.zeros(chart.dim)
            e[j] = H
            Rp, tp = chart.pose(x_y[i] + e).rotation, chart.pose(x_y[i] + e).position
            Rm, tm = chart.pose(x_y[i] - e).rotation, chart.pose(x_y[i] - e).position
            gp = batch.model.residual(_one(batch.data, i), Rp, tp)[0]
            gm = batch.model.residual(_one(batch.data, i), Rm, tm)[0]
            out[i, :, j] = (gp - gm) / (2 * H)
    return out


def _one(data, i):
    return {k: v[i : i + 1] for k, v in data.items()}


@pytest.mark.parametrize("boxes", [False, True])
@pytest.mark.parametrize("chart_name", ["local", "euler_zyz"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_analytic_jacobians_match_finite_differences(seed, chart_name, boxes):
    _, pb = bounds_for(seed, KINDS_3D + KINDS_3D, boxes=boxes)
    chart = pb.chart(chart_name)
    for batch, (R_y, t_y) in zip(pb.batches, pb.projected, strict=True):
        J = pose_jacobians(batch, chart, R_y, t_y)
        J_fd = _fd_jacobian(batch, chart, R_y, t_y)
        np.testing.assert_allclose(J, J_fd, atol=1e-6 * max(1.0, np.abs(J).max()))


@pytest.mark.parametrize("boxes", [False, True])
@pytest.mark.parametrize("seed", [3, 4])
def test_sense_rows_of_inverse_jacobian_are_residual_gradients(seed, boxes):
    """Row j of J^-1 is the gradient of sense variable j: the residual is f's inverse."""
    _, pb = bounds_for(seed, KINDS_3D, boxes=boxes)
    chart = pb.chart("local")
    for batch, (R_y, t_y) in zip(pb.batches, pb.projected, strict=True):
        m = len(batch.model.sense)
        # y lies on the hypersurface of the nominal datum: zero residual
        assert np.abs(batch.model.residual(batch.data, R_y[0], t_y[0])[0]).max() < 1e-9
        Jinv = np.linalg.inv(pose_jacobians(batch, chart, R_y, t_y))
        G = _fd_residual_gradient(batch, chart, R_y, t_y)
        np.testing.assert_allclose(G, Jinv[:, :m, :], atol=1e-5 * max(1.0, np.abs(Jinv).max()))


@pytest.mark.parametrize("seed", [5, 6])
def test_gram_schmidt_normals_orthogonal_and_equal_normalised_inverse_rows(seed):
    _, pb = bounds_for(seed, [*KINDS_3D, "face"])
    chart = pb.chart("local")
    for batch, (R_y, t_y) in zip(pb.batches, pb.projected, strict=True):
        J = pose_jacobians(batch, chart, R_y, t_y)
        m = len(batch.model.sense)
        N, _ = gram_schmidt_normals(J, m)
        Jinv = np.linalg.inv(J)
        for j in range(m):
            others = [i for i in range(chart.dim) if i != j]
            dots = np.einsum("kn,kno->ko", N[:, j], J[:, :, others])
            assert np.abs(dots).max() < 1e-9 * np.abs(J).max()
            assert np.all(np.einsum("kn,kn->k", N[:, j], J[:, :, j]) > 0)
            row = Jinv[:, j] / np.linalg.norm(Jinv[:, j], axis=1, keepdims=True)
            np.testing.assert_allclose(N[:, j], row, atol=1e-9)


def test_polar_angles_jacobian_and_pole_singularity():
    base = {
        "kind": "face",
        "model": {"normal": [1, 0, 0], "offset": 0.02},
        "point": [0.02, 0.0, 0.0],
        "bounds": {"offset": 1e-3, "tilt": [0.01, 0.01]},
        "tilt_param": "polar",
    }
    # away from the pole: FD agrees
    f = Feature.from_dict({**base, "normal": [1, 0, 0]})
    pb = compute_pose_bounds([f])
    batch, (R_y, t_y) = pb.batches[0], pb.projected[0]
    chart = pb.chart("local")
    np.testing.assert_allclose(
        pose_jacobians(batch, chart, R_y, t_y), _fd_jacobian(batch, chart, R_y, t_y), atol=1e-6
    )
    # at the pole (normal along z) the polar parametrisation is singular: a clear error
    g = Feature.from_dict(
        {
            **base,
            "model": {"normal": [0, 0, 1], "offset": 0.02},
            "normal": [0, 0, 1],
            "point": [0, 0, 0.02],
        }
    )
    from safeplan.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match=r"feature 0.*singular.*polar"):
        _ = compute_pose_bounds([g]).polytope


def test_an_exactly_opposite_sensed_direction_has_the_largest_tilt():
    # a face sensed with its normal flipped: the tilt is half a turn, never zero
    from safeplan.pose import Feature

    spec = {
        "kind": "face",
        "model": {"normal": [0, 0, 1], "offset": 0.025},
        "point": [0, 0, 0.025],
        "normal": [0, 0, -1],
        "bounds": {"offset": 1e-3, "tilt": 0.01},
    }
    from safeplan.pose.features import group_features
    from safeplan.pose.kinds import _rotvec_between

    f = Feature.from_dict(spec, 0)
    batch = group_features([f])[0]
    r = batch.model.residual(batch.data, np.eye(3), np.zeros(3))[0]
    assert np.hypot(r[1], r[2]) == pytest.approx(np.pi)  # the tilt: half a turn

    a = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    w = _rotvec_between(a, -a)
    assert np.allclose(np.linalg.norm(w, axis=1), np.pi)
    assert np.allclose(np.sum(w * a, axis=1), 0.0)
    assert np.allclose(_rotvec_between(a, a), 0.0)


def test_kind_models_are_abstract_until_every_method_is_given():
    from safeplan.pose.kinds import KINDS, KindModel

    with pytest.raises(TypeError, match="abstract"):
        KindModel()  # type: ignore[abstract]
    for model in KINDS.values():
        assert isinstance(model, KindModel)
        assert not getattr(type(model), "__abstractmethods__", frozenset())
