"""Nominal pose (Wahba + least squares + refinement, and the report's Appendix III)."""

from __future__ import annotations

import numpy as np
import pytest

from safeplan.errors import InconsistentDataError, InvalidInputError
from safeplan.pose import Feature, compute_pose_bounds
from safeplan.pose.charts import Pose
from safeplan.pose.synthetic import box_features, random_pose
from tests.helpers import FEATURE_SETS


def _exact_case(seed, kinds):
    rng = np.random.default_rng(seed)
    size = rng.uniform(0.05, 0.3, 3)
    pose = random_pose(rng)
    # fill=0: data exactly on the true pose (bounds still positive)
    specs = box_features(rng, size, pose, kinds, 1e-3, 1e-3, fill=0.0)
    return pose, [Feature.from_dict(s, i) for i, s in enumerate(specs)]


@pytest.mark.parametrize("kinds", list(FEATURE_SETS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_data_recover_the_true_pose(seed, kinds):
    pose, feats = _exact_case(seed, FEATURE_SETS[kinds])
    pb = compute_pose_bounds(feats)
    np.testing.assert_allclose(pb.nominal.rotation, pose.rotation, atol=1e-9)
    np.testing.assert_allclose(pb.nominal.position, pose.position, atol=1e-9)
    assert max(np.abs(r).max() for r in pb.residuals()) < 1e-6
    assert pb.nominal_result.free_directions.shape[0] == 0


def test_noisy_data_nominal_within_bounds():
    rng = np.random.default_rng(5)
    pose = random_pose(rng)
    specs = box_features(rng, [0.1, 0.2, 0.15], pose, ["face"] * 6 + ["vertex"] * 2)
    pb = compute_pose_bounds([Feature.from_dict(s, i) for i, s in enumerate(specs)])
    assert np.linalg.norm(pb.nominal.position - pose.position) < 3e-3
    assert max(np.abs(r).max() for r in pb.residuals()) <= 1.0


def test_appendix3_method_by_name():
    pose, feats = _exact_case(3, ["face", "face", "face", "vertex"])
    pb = compute_pose_bounds(feats, nominal="appendix3")
    assert pb.nominal_result.method == "appendix3"
    np.testing.assert_allclose(pb.nominal.rotation, pose.rotation, atol=1e-9)
    np.testing.assert_allclose(pb.nominal.position, pose.position, atol=1e-9)


def test_appendix3_fails_clearly_when_a_normal_is_unrotated():
    # identity orientation: every m - n is zero, the report's axis formula has nothing to cross
    pose = Pose(np.eye(3), np.zeros(3))
    specs = box_features(np.random.default_rng(0), [0.1, 0.1, 0.1], pose, ["face"] * 3, fill=0.0)
    feats = [Feature.from_dict(s, i) for i, s in enumerate(specs)]
    with pytest.raises(InvalidInputError, match=r"appendix3.*unrotated"):
        compute_pose_bounds(feats, nominal="appendix3")
    pb = compute_pose_bounds(feats)  # the default has no such trouble
    np.testing.assert_allclose(pb.nominal.rotation, np.eye(3), atol=1e-9)


def test_single_face_leaves_three_free_directions():
    f = Feature.from_dict(
        {
            "kind": "face",
            "model": {"normal": [0, 0, 1], "offset": 0.025},
            "point": [0.1, 0.2, 0.3],
            "normal": [0, 0, 1],
            "bounds": {"offset": 0.001, "tilt": 0.009},
        }
    )
    pb = compute_pose_bounds([f])
    # minimum-norm: unrotated, origin straight below the sensed plane point's plane
    np.testing.assert_allclose(pb.nominal.rotation, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(pb.nominal.position, [0, 0, 0.275], atol=1e-12)
    assert pb.nominal_result.free_directions.shape[0] == 3
    assert pb.free_directions.shape[0] == 3
    ext = pb.deviation_extents()
    assert np.isinf(ext[0]).all() and np.isinf(ext[1]).all() and np.isinf(ext[5]).all()
    assert np.all(np.isfinite(ext[2])) and np.all(np.isfinite(ext[3:5]))


def test_two_parallel_edges_leave_the_slide_free():
    feats = []
    for i, (u, p) in enumerate(
        [([0, 0.05, 0], [0.3, 0.05, 0.1]), ([0, -0.05, 0], [0.3, -0.05, 0.1])]
    ):
        feats.append(
            Feature.from_dict(
                {
                    "kind": "edge",
                    "model": {"point": u, "direction": [1, 0, 0]},
                    "point": p,
                    "direction": [1, 0, 0],
                    "bounds": {"position": 1e-3, "tilt": 0.01},
                },
                i,
            )
        )
    pb = compute_pose_bounds(feats)
    fd = pb.free_directions
    assert fd.shape[0] == 1
    assert abs(abs(fd[0, 0]) - 1.0) < 1e-9  # sliding along x
    assert pb.nominal_result.free_directions.shape[0] == 1


def test_contradicting_faces_are_inconsistent_and_named():
    spec = {"kind": "face", "bounds": {"offset": 1e-3, "tilt": 0.01}}
    feats = [
        Feature.from_dict(
            {
                **spec,
                "model": {"normal": [0, 0, 1], "offset": 0.025},
                "point": [0, 0, 0.025],
                "normal": [0, 0, 1],
            },
            0,
        ),
        # the opposite face sensed 5 cm too far away: the box would have to be 10 cm thick
        Feature.from_dict(
            {
                **spec,
                "model": {"normal": [0, 0, -1], "offset": 0.025},
                "point": [0, 0, -0.075],
                "normal": [0, 0, -1],
            },
            1,
        ),
        Feature.from_dict(
            {
                **spec,
                "model": {"normal": [1, 0, 0], "offset": 0.05},
                "point": [0.05, 0, 0],
                "normal": [1, 0, 0],
            },
            2,
        ),
    ]
    pb = compute_pose_bounds(feats)
    # either face explains the conflict alone (safeplan/pose/diagnosis.py)
    with pytest.raises(InconsistentDataError, match=r"removing feature [01] makes") as info:
        _ = pb.polytope
    assert info.value.conflicting in ((0,), (1,))


def test_noisy_faces_around_one_axis_leave_the_axial_slide_free():
    """Four side faces of a box, noisy: the slide along the box's z axis stays free.

    Each feature is linearised at its own pose, so without care the walls would be
    tilted against the exact symmetry by rounding-level amounts and bound the slide
    at a spurious extent of metres; it must be reported as unbounded instead.
    """
    rng = np.random.default_rng(3)
    pose = random_pose(rng)
    specs = box_features(rng, [0.1, 0.2, 0.15], pose, ["face"] * 6)
    side = [s for s in specs if abs(s["model"]["normal"][2]) < 0.5]
    feats = [Feature.from_dict(s, i) for i, s in enumerate(side)]
    pb = compute_pose_bounds(feats)
    fd = pb.free_directions
    assert fd.shape[0] == 1
    axis = pb.nominal.rotation[:, 2]
    assert abs(abs(fd[0, :3] @ axis) - 1.0) < 1e-6  # the slide along the box's axis
    ext = pb.deviation_extents()
    assert np.all(np.isfinite(ext[3:]))  # rotations are bounded
    assert pb.polytope.extent(np.concatenate([axis, np.zeros(3)])) == (-np.inf, np.inf)


def test_residuals_of_bounds_built_from_a_subset_of_the_features():
    """Feature indices are places in the scenario, not in the subset the bounds saw."""
    from pathlib import Path

    from safeplan.io.scenario import load_scenario

    root = Path(__file__).resolve().parents[1]
    scen = load_scenario(root / "safeplan" / "data" / "demo" / "contacts.json")
    feats = list(scen.features)
    full = compute_pose_bounds(feats)
    sub = compute_pose_bounds(feats[1:])
    ratios = sub.bound_ratios()
    assert len(ratios) == len(feats) - 1 and all(r.size for r in ratios)
    assert len(sub.residuals()) == len(feats) - 1
    assert sub.is_consistent(sub.nominal, slack=1e-9) == all(np.all(r <= 1 + 1e-9) for r in ratios)
    # the same feature gives the same ratio at the same pose, wherever it sits
    at = full.nominal
    for a, b in zip(full.bound_ratios(at)[1:], sub.bound_ratios(at), strict=True):
        assert np.allclose(a, b)
