"""Sampling inside the polytope and inside the exact consistent set."""

from __future__ import annotations

import numpy as np

from safeplan.pose.sampling import sample_consistent_poses, sample_polytope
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
