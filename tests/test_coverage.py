"""Monte Carlo coverage: the true pose lies in the polytope built from perturbed data.

Every datum is perturbed uniformly inside 95 % of its bounds (see
``safeplan.pose.synthetic.box_features``). At 1 mm / 0.5 degree errors the true
pose must lie in the polytope in every trial, with a stated linearisation slack
of 1e-9 relative to each row's half-width. Larger errors are measured and
printed (the error study in bench/ does this in full).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import FEATURE_SETS, bounds_for

SLACK = 1e-9  # relative to each row's distance from the nominal pose


def _violation(pose, pb) -> float:
    P = (
        pb.first_order_polytope
    )  # the report's first-order claim (tests/test_enclosure.py: rigorous)
    x = pb.chart("local").coords(pose.rotation[None], pose.position[None])[0]
    half = np.abs(P.b - P.A @ P.x_nominal)
    return float(np.max((P.A @ x - P.b) / half))


@pytest.mark.parametrize("kinds", list(FEATURE_SETS))
def test_true_pose_inside_polytope_at_1mm_half_degree(kinds):
    worst = max(_violation(*bounds_for(seed, FEATURE_SETS[kinds])) for seed in range(40))
    assert worst <= SLACK, f"true pose outside the polytope by {worst:.3g} of a row half-width"


def test_true_pose_is_exactly_consistent():
    # (the least-squares nominal itself may miss one datum slightly: it is a compromise)
    for seed in range(10):
        pose, pb = bounds_for(seed, FEATURE_SETS["mixed"])
        assert pb.is_consistent(pose)


def test_coverage_degrades_gracefully_with_larger_errors(capsys):
    rows = []
    for err_mm, err_deg in [(1.0, 0.5), (5.0, 2.5), (10.0, 5.0)]:
        inside = total = 0
        for seed in range(25):
            try:
                v = _violation(
                    *bounds_for(
                        seed,
                        FEATURE_SETS["faces+edges"],
                        err_m=err_mm * 1e-3,
                        err_rad=np.radians(err_deg),
                    )
                )
            except Exception:
                v = np.inf
            inside += v <= SLACK
            total += 1
        rows.append((err_mm, err_deg, inside / total))
    with capsys.disabled():
        for err_mm, err_deg, cov in rows:
            print(f"\ncoverage at {err_mm} mm / {err_deg} deg (faces+edges): {cov:.0%}")
    assert rows[0][2] == 1.0
    assert rows[-1][2] >= 0.7  # measured ~0.98; first-order method, large errors
