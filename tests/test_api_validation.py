"""The Python API names the bad argument with the project's own exceptions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safeplan.collision import check_clearance, load_scene
from safeplan.errors import InvalidInputError
from safeplan.io.scenario import load_scenario
from safeplan.margins import MarginModel
from safeplan.planning.hook import SafetyChecker
from safeplan.pose import compute_pose_bounds

DATA = Path(__file__).parent / "data" / "margins"


@pytest.fixture(scope="module")
def model():
    scen = load_scenario(DATA / "box_scenario.json")
    pb = compute_pose_bounds(scen)
    return MarginModel.build(pb.polytope, scen.object_shape, pb.nominal.rotation), pb


@pytest.mark.parametrize(
    ("arg", "match"),
    [(None, "NoneType"), (3.0, "float"), ("face", "str"), (["x"], "item 0 is a str")],
)
def test_compute_pose_bounds_names_a_bad_argument(arg, match):
    with pytest.raises(InvalidInputError, match=rf"compute_pose_bounds\(features\).*{match}"):
        compute_pose_bounds(arg)


def test_margin_model_names_a_bad_shape_or_polytope(model):
    _, pb = model
    with pytest.raises(InvalidInputError, match=r"MarginModel.build\(shape\).*got str"):
        MarginModel.build(pb.polytope, "box")
    with pytest.raises(InvalidInputError, match=r"MarginModel.build\(polytope\)"):
        MarginModel.build(None, "box")


def test_check_clearance_names_a_bad_scene_or_transform(model):
    m, pb = model
    scene = load_scene(DATA / "scene_safe.json")
    with pytest.raises(InvalidInputError, match=r"check_clearance\(scene\).*NoneType"):
        check_clearance(m, np.eye(4), None)
    with pytest.raises(InvalidInputError, match=r"check_clearance\(model\)"):
        check_clearance(None, np.eye(4), scene)
    T = pb.nominal.homogeneous()
    T[3, 0] = 1.0
    with pytest.raises(InvalidInputError, match="last row must be 0 0 0 1"):
        check_clearance(m, T, scene)


def test_safety_checker_names_a_bad_robot():
    with pytest.raises(InvalidInputError, match=r"SafetyChecker\(robot\).*NoneType"):
        SafetyChecker(None)


@pytest.mark.parametrize("method", ["vertices", "lp", "auto"])
@pytest.mark.parametrize(
    ("C", "match"),
    [
        ([[np.nan, 0, 0, 0, 0, 0]], "direction 0 is not finite"),
        ([[1, 0, 0, 0, 0, 0], [np.inf, 0, 0, 0, 0, 0]], "direction 1 is not finite"),
        ([[1, 0, 0]], r"must be \(6,\) or \(k, 6\)"),
        ([["x", 0, 0, 0, 0, 0]], "must be numbers"),
    ],
)
def test_polytope_support_refuses_bad_directions(model, method, C, match):
    _, pb = model
    with pytest.raises(InvalidInputError, match=match):
        pb.polytope.support(C, method=method)


def test_nominal_support_refuses_bad_directions(model):
    m, _ = model
    with pytest.raises(InvalidInputError, match="direction 0 is not finite"):
        m.nominal_support([[np.nan, 0, 1]])
    with pytest.raises(InvalidInputError, match=r"\(3,\) or \(k, 3\)"):
        m.nominal_support([[1, 0]])
    assert np.isfinite(m.nominal_support([0.0, 0.0, 1.0])).all()
