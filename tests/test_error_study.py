"""The error study's trials (safeplan/evaluation/error_study.py), the curved cell in particular."""

from __future__ import annotations

import pytest

from safeplan.errors import InvalidInputError
from safeplan.evaluation.error_study import (
    ALL_OBJECTS,
    CURVED_OBJECTS,
    FEATURE_SETS,
    OBJECTS,
    error_trial,
    summarise,
    trial_params,
)


def test_curved_cells_come_after_the_faceted_ones_and_keep_their_seeds():
    full = trial_params(2, 1, levels=(1.0, 10.0))
    n_faceted = len(OBJECTS) * len(FEATURE_SETS) * 2 * 2
    assert [p["seed"] for p in full] == list(range(len(full)))
    assert {p["object"] for p in full[:n_faceted]} == set(OBJECTS)  # seeds as before
    assert {p["object"] for p in full[n_faceted:]} == set(CURVED_OBJECTS)
    some = trial_params(2, 1, levels=(1.0, 10.0), cells=("curved_cylinder", "cylinder:faces"))
    assert some == [
        p
        for p in full
        if p["object"] == "curved_cylinder" or (p["object"], p["features"]) == ("cylinder", "faces")
    ]
    assert set(ALL_OBJECTS) == set(OBJECTS) | set(CURVED_OBJECTS)


@pytest.mark.parametrize(
    ("cells", "match"),
    [(("can",), "unknown error-study object 'can'"), (("cylinder:side+caps",), "feature set")],
)
def test_unknown_cells_are_refused(cells, match):
    with pytest.raises(InvalidInputError, match=match):
        trial_params(1, 0, cells=cells)


def test_curved_cylinder_is_measured_on_the_slice_and_never_missed():
    # the quick mode's curved cells (bench/error_study.py --quick), both feature sets
    params = trial_params(3, 1, levels=(1.0, 10.0), cells=("curved_cylinder",))
    results = [error_trial(p) for p in params]
    assert not [r for r in results if "error" in r]
    assert all(r["slice"] for r in results)  # the spin is free: metrics on the slice
    summary = summarise(results)
    assert not summary["violations"]
    assert summary["levels"] == [] and summary["targets"] == {}  # reported apart
    cells = summary["cells"]
    assert {(c["features"], c["error_mm"]) for c in cells} == {
        (fs, e) for fs in CURVED_OBJECTS["curved_cylinder"] for e in (1.0, 10.0)
    }
    assert sum(c["rig_exact_missed"] == 0 for c in cells) >= 3  # None: G refused in all
    for c in cells:
        assert c["rig_exact_missed"] in (0, None) and c["rig_coverage"] in (1.0, None)
        assert c["rig_exact_coverage"] in (1.0, None)
        if c["error_mm"] == 1.0:  # closes and is bounded on the slice at 1 mm
            assert c["rig_closed"] == 1.0 and c["tightness_trials"] == 1
            assert c["exact_poses"] > 100 and c["ratio_rig_fo_median"] is not None
            assert c["fo_exact_missed"] > 0  # the first-order polytope misses some
