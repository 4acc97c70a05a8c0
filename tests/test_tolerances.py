"""The one tolerance table (safeplan.tolerances): documented, and no stray literals elsewhere."""

from __future__ import annotations

import dataclasses
import re
import tokenize
from pathlib import Path

import safeplan
from safeplan.tolerances import TOL, Tolerances

ROOT = Path(safeplan.__file__).parent

#: a float literal with a negative exponent: ``1e-9``, ``2.5E-12``
_SMALL = re.compile(r"\d(\.\d*)?[eE]-\d+")

#: (file under safeplan/, literal) -> why it is not a TOL entry
ALLOWED = {
    ("planning/motion.py", "1e-9"): "MotionSettings.distance_slack_m default (a named setting)",
    ("planning/motion.py", "1e-6"): "MotionSettings.min_motion_m default (a named setting)",
    ("planning/motion.py", "1e-5"): "MotionSettings.clearance_tol_m default (a named setting)",
    ("pose/synthetic.py", "1e-3"): "synthetic test data: error defaults (mm) and feature picking",
    ("pose/synthetic.py", "1e-9"): "synthetic test data: degenerate mesh edges are skipped",
    ("evaluation/mbm/held.py", "1e-3"): "the benchmark's sensor error (a physical setting)",
    ("evaluation/mbm/trial.py", "1e-3"): "millimetres to metres",
    ("evaluation/error_study.py", "1e-3"): "millimetres to metres",
    ("evaluation/error_study.py", "1e-6"): "error study: a sampled spread counts as non-zero",
    ("evaluation/error_study.py", "1e-9"): "error study: the first-order coverage rule (docstring)",
    ("evaluation/error_study.py", "1e-12"): "error study: the exact coverage rule (docstring)",
    ("evaluation/error_study.py", "1e-15"): "error study: floor of a ratio's denominator",
}


def _small_literals() -> list[tuple[str, int, str]]:
    """(file, line, literal) of every small float literal in code (not comments or docstrings)."""
    found = []
    for path in sorted(ROOT.rglob("*.py")):
        if path.name == "tolerances.py":
            continue
        with path.open("rb") as f:
            for tok in tokenize.tokenize(f.readline):
                if tok.type == tokenize.NUMBER and _SMALL.search(tok.string):
                    found.append((path.relative_to(ROOT).as_posix(), tok.start[0], tok.string))
    return found


def test_no_stray_small_literals():
    stray = [f"{f}:{line}: {lit}" for f, line, lit in _small_literals() if (f, lit) not in ALLOWED]
    assert not stray, "tolerance literals outside safeplan/tolerances.py (add a TOL entry):\n" + (
        "\n".join(stray)
    )


def test_allow_list_is_not_stale():
    used = {(f, lit) for f, _, lit in _small_literals()}
    assert not set(ALLOWED) - used, sorted(set(ALLOWED) - used)


def test_every_tolerance_is_documented():
    doc = Tolerances.__doc__ or ""
    for f in dataclasses.fields(Tolerances):
        assert re.search(rf"^\s+{f.name}:", doc, re.MULTILINE), f.name


def test_solver_runs_inside_the_accepted_slack():
    # HiGHS must be tighter than the slack safeplan accepts when it reads an answer
    assert TOL.lp_solver_feasibility < TOL.lp_feasibility
    assert 0.0 < TOL.tiny < TOL.zero
    assert TOL.series_angle < TOL.jacobian_series_angle < TOL.log_near_pi
