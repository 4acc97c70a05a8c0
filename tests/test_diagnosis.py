"""Diagnosis of inconsistent data (safeplan.pose.diagnosis): the real culprits, named briefly.

Every case runs the real pipeline (HiGHS LPs, the guaranteed enclosure by default) on
seeded synthetic contacts of a box, with gross errors planted at known features.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from safeplan.cli import EXIT_INCONSISTENT, main
from safeplan.errors import InconsistentDataError, SolverError
from safeplan.pose import Feature, compute_pose_bounds
from safeplan.pose.synthetic import box_features, random_pose

SIZE = np.array([0.2, 0.15, 0.1])
L = float(np.linalg.norm(SIZE) / 2)


def _specs(seed: int, n: int, kind: str = "face", fill: float = 0.95) -> tuple[list[dict], object]:
    rng = np.random.default_rng(seed)
    pose = random_pose(rng)
    return box_features(rng, SIZE, pose, [kind] * n, 1e-3, np.radians(0.5), fill), pose


def _typo(specs: list[dict], i: int, metres: float = 0.5, axis: int = 0) -> None:
    specs[i]["point"][axis] += metres


def _features(specs: list[dict]) -> list[Feature]:
    return [Feature.from_dict(s, i) for i, s in enumerate(specs)]


def _diagnose(specs: list[dict], method: str = "rigorous") -> InconsistentDataError:
    pb = compute_pose_bounds(_features(specs), length_scale=L, method=method)
    with pytest.raises(InconsistentDataError) as info:
        _ = pb.polytope
    return info.value


def _consistent_without(specs: list[dict], removed, method: str = "rigorous") -> bool:
    keep = [f for f in _features(specs) if f.index not in set(removed)]
    pb = compute_pose_bounds(keep, length_scale=L, method=method)
    try:
        _ = pb.polytope
    except InconsistentDataError:
        return False
    return True


@pytest.mark.parametrize("n", [10, 100, 1000])
def test_a_half_metre_typo_is_named_alone(n):
    specs, _ = _specs(1, n)
    _typo(specs, 7)
    err = _diagnose(specs)
    assert err.conflicting == (7,)
    msg = str(err)
    assert msg.startswith("the sensed data are inconsistent: removing feature 7 makes the rest")
    assert "its bound" in msg
    assert _consistent_without(specs, (7,))


def test_the_first_order_method_names_the_same_culprit():
    specs, _ = _specs(2, 100)
    _typo(specs, 42, 5.0, axis=2)
    err = _diagnose(specs, "first_order")
    assert err.conflicting == (42,)
    assert _consistent_without(specs, (42,), "first_order")


def test_a_five_metre_typo_is_named_alone():
    specs, _ = _specs(3, 40)
    _typo(specs, 7, 5.0)
    assert _diagnose(specs).conflicting == (7,)


def test_two_outliers_among_fifty_are_both_named_and_only_they():
    specs, _ = _specs(4, 50)
    _typo(specs, 3)
    _typo(specs, 20, -0.5, axis=1)
    err = _diagnose(specs)
    assert set(err.conflicting) == {3, 20}
    assert "removing features" in str(err) and "3" in str(err) and "20" in str(err)
    assert _consistent_without(specs, (3, 20))


def test_a_flipped_normal_is_named():
    specs, _ = _specs(5, 30)
    specs[11]["normal"] = [-v for v in specs[11]["normal"]]
    assert _diagnose(specs).conflicting == (11,)


def test_a_contact_matched_to_the_wrong_model_face_is_named():
    specs, _ = _specs(6, 30)
    m = specs[9]["model"]["normal"]
    specs[9]["model"]["normal"] = [m[1], m[2], m[0]]  # another face of the box
    assert _diagnose(specs).conflicting == (9,)


def test_two_contradicting_contacts_give_one_of_them():
    # a second contact on the face of feature 0, 5 cm further along its normal (1 mm bounds)
    specs, pose = _specs(7, 10)
    extra = copy.deepcopy(specs[0])
    n = pose.rotation @ np.array(extra["model"]["normal"])
    extra["point"] = (np.array(extra["point"]) + 0.05 * n).tolist()
    specs.append(extra)
    err = _diagnose(specs)
    assert len(err.conflicting) == 1 and err.conflicting[0] in (0, 10)
    assert _consistent_without(specs, err.conflicting)


def test_one_outlier_among_hundreds_names_one_feature():
    specs, _ = _specs(8, 400)
    _typo(specs, 123)
    err = _diagnose(specs)
    assert err.conflicting == (123,)
    assert len(str(err)) < 250


def test_more_culprits_than_allowed_are_counted_not_listed():
    # 8 gross errors among 100 features: more than max(5, 5 %) may be removed
    specs, _ = _specs(9, 100)
    for i in (1, 10, 30, 50, 70, 71, 72, 73):
        _typo(specs, i)
    err = _diagnose(specs)
    msg = str(err)
    assert "no set of at most 5 features was found" in msg
    assert "features involved" in msg and " more" in msg
    assert len(msg) < 300 and msg.count(",") <= 6


def test_a_long_set_is_shortened_in_the_message():
    # 7 gross errors among 200 features (up to 10 may be removed): 5 named, "and 2 more"
    specs, _ = _specs(10, 200)
    bad = (5, 25, 45, 65, 85, 105, 125)
    for k, i in enumerate(bad):
        _typo(specs, i, 0.5 + 0.1 * k, axis=k % 3)
    err = _diagnose(specs)
    assert set(err.conflicting) == set(bad)
    msg = str(err)
    assert "removing 7 features" in msg and "and 2 more" in msg
    assert len(msg) < 300


def test_a_nominal_that_fits_every_datum_is_never_called_inconsistent(monkeypatch):
    # failure injection: the enclosure says "empty" for data its nominal pose fits exactly
    import safeplan.pose.estimate as estimate

    specs, _ = _specs(11, 12, fill=0.3)
    pb = compute_pose_bounds(_features(specs), length_scale=L)
    assert pb.is_consistent(pb.nominal)

    def empty(*args, **kwargs):
        raise InconsistentDataError("no pose within the trust region")

    monkeypatch.setattr(estimate, "guaranteed_polytope", empty)
    with pytest.raises(SolverError, match="nominal pose satisfies every datum"):
        _ = pb.polytope


def test_the_cli_prints_one_line_and_exits_3(tmp_path, capsys):
    specs, _ = _specs(12, 60)
    _typo(specs, 7)
    path = tmp_path / "typo.json"
    path.write_text(json.dumps({"object": {"box": {"size": SIZE.tolist()}}, "features": specs}))
    scene = tmp_path / "scene.yaml"
    scene.write_text(
        "obstacles:\n  - name: far\n    box: {size: [1, 1, 0.1]}\n    position: [0, 0, -3]\n"
    )
    for argv in (
        ["bounds", str(path)],
        ["bounds", str(path), "--method", "first-order", "--json"],
        ["margin", str(path)],
        ["check", str(path), "--scene", str(scene)],
    ):
        assert main(argv) == EXIT_INCONSISTENT, argv
        out, err = capsys.readouterr()
        assert out == ""
        assert err.count("\n") == 1
        assert err.startswith(
            "error: inconsistent data: the sensed data are inconsistent: removing feature 7 "
            "makes the rest consistent"
        )


# --- LP statuses that prove nothing (issue 9 s.5, item 2) --------------------------------


def _unknown_for_pose_lps(monkeypatch):
    """Failure injection: every HiGHS run over 6 pose unknowns (and its retries) ends
    without a proof; the phase-one LPs (one more column) still answer."""
    from safeplan.adapters.highs_ import LPAnswer, ReusableLP

    real = ReusableLP.maximize

    def maximize(self, c):
        if self.n == 6:
            return LPAnswer("unknown", np.nan, np.full(self.n, np.nan))
        return real(self, c)

    monkeypatch.setattr(ReusableLP, "maximize", maximize)


def test_the_reach_lp_answers_or_proves_emptiness_or_says_it_does_not_know(monkeypatch):
    from safeplan.pose.enclosure import _reach_full

    box = np.vstack([np.eye(6), -np.eye(6)])
    none = np.zeros((0, 6))
    args = (np.zeros(6), np.eye(6), none, 4.0, np.arange(6))
    reach = _reach_full(box, np.full(12, 0.5), *args)
    assert reach == pytest.approx(np.full(6, 0.5), abs=1e-9)
    _unknown_for_pose_lps(monkeypatch)
    empty = np.concatenate([np.full(6, -1.0), np.full(6, 0.5)])  # x_k <= -1 and x_k >= -0.5
    assert _reach_full(box, empty, *args) is None  # phase one proves it empty
    # no answer is inf (the box is not accepted), never a number made up from a status
    assert np.all(np.isinf(_reach_full(box, np.full(12, 0.5), *args)))


def test_an_unknown_reach_is_a_solver_failure_not_bounds_that_do_not_close(monkeypatch):
    import safeplan.pose.enclosure as enclosure

    specs, _ = _specs(13, 12)
    pb = compute_pose_bounds(_features(specs), length_scale=L)

    def no_certificates(A, b, bound, n_always=0, hints=None):
        n = A.shape[1]
        return np.full(2 * n, np.nan), np.full((2 * n, n), np.nan)

    monkeypatch.setattr(enclosure, "_axis_maxima", no_certificates)
    _unknown_for_pose_lps(monkeypatch)
    with pytest.raises(SolverError, match="no verdict"):
        _ = pb.polytope


def test_named_features_are_named_in_messages(tmp_path, capsys):
    """A feature's ``name`` is kept and shown next to its index (diagnosis and loading)."""
    from pathlib import Path

    from safeplan.errors import InvalidInputError
    from safeplan.io.scenario import load_scenario

    demo = Path(__file__).resolve().parents[1] / "safeplan" / "data" / "demo" / "contacts.json"
    doc = json.loads(demo.read_text())
    for i, f in enumerate(doc["features"]):
        f["name"] = f"contact {i}"
    doc["features"][2]["point"] = [p + 0.5 for p in doc["features"][2]["point"]]
    path = tmp_path / "named.json"
    path.write_text(json.dumps(doc))
    assert main(["bounds", str(path)]) == EXIT_INCONSISTENT
    assert 'removing feature 2 ("contact 2") makes the rest' in capsys.readouterr().err
    doc["features"][2]["name"] = ""
    path.write_text(json.dumps(doc))
    assert main(["bounds", str(path)]) == 2
    doc["features"][2]["name"] = "x" * 201
    path.write_text(json.dumps(doc))
    with pytest.raises(InvalidInputError, match=r'field "name": a name of 201 characters'):
        load_scenario(path)
    doc["features"][2]["name"] = "thumb"
    doc["features"][2]["point"] = True
    path.write_text(json.dumps(doc))
    with pytest.raises(InvalidInputError, match=r'feature 2 \("thumb"\), field "point"'):
        load_scenario(path)
