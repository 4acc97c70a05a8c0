"""MotionBenchMaker problems for the Panda with a held object (evaluation issue, sections 2-3).

One module per step of the campaign, each using only the ones before it:

* :mod:`~safeplan.evaluation.mbm.dataset`: download, cache and unpack the problems
  (the vamp-planner source distribution);
* :mod:`~safeplan.evaluation.mbm.held`: the held object and its seeded sensing;
* :mod:`~safeplan.evaluation.mbm.problems`: the problems of an unpacked folder, read
  as placements, and the parameters of their trials;
* :mod:`~safeplan.evaluation.mbm.trial`: one trial (planning through
  :func:`safeplan.planning.planner.plan` in every mode) and its re-checks;
* :mod:`~safeplan.evaluation.mbm.summary`: statistics, the report's tables and figure.

``bench/mbm.py`` is the command line.
"""

from __future__ import annotations

from safeplan.evaluation.mbm.dataset import VAMP_VERSION, fetch_problems
from safeplan.evaluation.mbm.held import (
    HELD_LINK,
    OBJECTS,
    SENSOR_POSITION_ERROR_M,
    SENSOR_TILT_ERROR_RAD,
    TOUCHING,
    HeldObject,
    held_object,
)
from safeplan.evaluation.mbm.problems import (
    FAMILIES,
    MODES,
    Problem,
    discover_problems,
    placement_scene,
    problem_seed,
    trial_params,
)
from safeplan.evaluation.mbm.summary import markdown_report, plot_summary, summarise
from safeplan.evaluation.mbm.trial import SIMPLIFY_TIME_S, PlacementTask, mbm_trial, placement_task

__all__ = [
    "FAMILIES",
    "HELD_LINK",
    "MODES",
    "OBJECTS",
    "SENSOR_POSITION_ERROR_M",
    "SENSOR_TILT_ERROR_RAD",
    "SIMPLIFY_TIME_S",
    "TOUCHING",
    "VAMP_VERSION",
    "HeldObject",
    "PlacementTask",
    "Problem",
    "discover_problems",
    "fetch_problems",
    "held_object",
    "markdown_report",
    "mbm_trial",
    "placement_scene",
    "placement_task",
    "plot_summary",
    "problem_seed",
    "summarise",
    "trial_params",
]
