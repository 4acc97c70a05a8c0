"""Sampling inside the polytope and inside the exact consistent set."""

from __future__ import annotations

import numpy as np
import pytest

from safeplan.errors import InvalidInputError
from safeplan.pose.sampling import sample_consistent_poses, sample_polytope, to_symmetry_slice
from tests.helpers import FEATURE_SETS, bounds_for


def test_polytope_samples_are_inside_and_spread():
    _, pb = bounds_for(2, FEATURE_SETS["faces+edges"])
    X = sample_polytope(pb.polytope, 300, np.random.default_rng(0))
    assert X.shape == (300, 6)
    assert np.all(pb.polytope.contains(X, tol=1e-7))
    ext = pb.polytope.extents()
    assert np.all(X.max(0) - X.min(0) > 0.5 * (ext[:, 1] - ext[:, 0]))


def test_consistent_samples_satisfy_every_datum_exactly():
    _, pb = bounds_for(3, FEATURE_SETS["mixed"])
    poses = sample_consistent_poses(pb, 50, np.random.default_rng(1))
    assert len(poses) == 50
    assert all(pb.is_consistent(p) for p in poses)


def _curved_bounds(seed: int, sphere: bool = False, centre=(0.0, 0.0, 0.0)):
    from safeplan.pose import Feature, compute_pose_bounds
    from safeplan.pose.synthetic import cylinder_features, random_pose, sphere_features

    rng = np.random.default_rng(seed)
    pose = random_pose(rng)
    if sphere:
        specs = sphere_features(rng, 0.03, pose, ["sphere"] * 6, 3e-3, np.radians(1.5), 1.0, centre)
    else:
        kinds = ["cylinder"] * 6 + ["cap", "cap"]
        specs = cylinder_features(rng, 0.03, 0.16, pose, kinds, 3e-3, np.radians(1.5), 1.0)
    feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]
    return rng, compute_pose_bounds(feats, length_scale=0.08)


def _spun(pb, X, rng):
    """The poses at X turned by large random exact symmetries (spin or centre rotation)."""
    from safeplan.pose.rotations import exp_so3

    chart = pb.chart("local")
    b = next(b for b in pb.batches if "u" in b.data)
    u = b.data["u"][0]
    R, t = chart.poses(X)
    c = t + R @ u
    if "m" in b.data:
        S = exp_so3(rng.uniform(-3.0, 3.0, (len(X), 1)) * (R @ b.data["m"][0]))
    else:
        S = exp_so3(rng.normal(size=(len(X), 3)))
    R2 = S @ R
    return chart.coords(R2, c - R2 @ u)


@pytest.mark.parametrize(
    ("sphere", "centre"), [(False, None), (True, (0.0, 0.0, 0.0)), (True, (0.02, -0.01, 0.05))]
)
def test_symmetry_slice_keeps_poses_consistent_and_puts_them_in_the_polytope(sphere, centre):
    rng, pb = _curved_bounds(30, sphere, centre or (0.0, 0.0, 0.0))
    P = pb.polytope
    F = P.free_directions
    assert F.shape[0] == (3 if sphere else 1)
    chart = pb.chart("local")
    S = sample_consistent_poses(pb, 20, rng, grow=1.3)
    X = chart.coords(np.array([q.rotation for q in S]), np.array([q.position for q in S]))
    X = _spun(pb, X, rng)  # far along the orbit: the slice is reached from anywhere on it
    Y = to_symmetry_slice(pb, X)
    assert np.abs((Y - chart.x_nominal) @ F.T).max() <= 1e-12
    for y in Y:  # a symmetry: every residual unchanged, so still consistent
        assert pb.is_consistent(chart.pose(y))
    assert np.all(P.contains(Y, tol=1e-12))
    # the same slice point from two places of one orbit
    np.testing.assert_allclose(to_symmetry_slice(pb, _spun(pb, X, rng)), Y, atol=1e-9)


def test_symmetry_slice_refuses_free_directions_that_move_the_shape():
    _, pb = bounds_for(2, FEATURE_SETS["faces+edges"])
    x = np.zeros((1, 6))
    assert to_symmetry_slice(pb, x).tolist() == x.tolist()  # nothing free: unchanged
    with pytest.raises(InvalidInputError, match="no curved feature"):
        to_symmetry_slice(pb, x, free_directions=np.eye(6)[:1])
    _, pb = _curved_bounds(31)
    slide = np.concatenate([pb.nominal.rotation[:, 2], np.zeros(3)])[None]
    with pytest.raises(InvalidInputError, match="not the sensed cylinder's spin"):
        to_symmetry_slice(pb, x, free_directions=slide)
