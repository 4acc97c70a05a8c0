"""The pose polytope: extents, boundedness from the null space, emptiness, support."""

from __future__ import annotations

import numpy as np
import pytest

from safeplan.errors import InconsistentDataError, UnboundedError
from safeplan.pose import PosePolytope
from tests.helpers import FEATURE_SETS, bounds_for


def test_box_extents_support_vertices_contains():
    lo, hi = -np.arange(1, 7) * 1e-3, np.arange(1, 7) * 2e-3
    P = PosePolytope.from_box(lo, hi)
    np.testing.assert_allclose(P.extents(), np.column_stack([lo, hi]), atol=1e-12)
    assert P.bounded
    assert P.vertices().shape == (64, 6)
    C = np.random.default_rng(0).normal(size=(50, 6))
    expected = np.sum(np.where(C > 0, C * hi, C * lo), axis=1)
    np.testing.assert_allclose(P.support(C), expected, atol=1e-12)
    np.testing.assert_allclose(P.support(C, method="lp"), expected, atol=1e-9)
    assert P.contains(np.zeros(6)) and not P.contains(hi * 1.01)


@pytest.mark.parametrize("kinds", list(FEATURE_SETS))
def test_batch_support_vertices_equal_lp(kinds):
    _, pb = bounds_for(11, FEATURE_SETS[kinds])
    P = pb.polytope
    C = np.random.default_rng(1).normal(size=(200, 6))
    v = P.support(C, method="vertices")
    lp = P.support(C, method="lp")
    np.testing.assert_allclose(v, lp, atol=1e-9, rtol=0)
    # every vertex satisfies the constraints and the extents bracket the vertices
    V = P.vertices()
    assert np.all(P.contains(V, tol=1e-7))
    ext = P.extents()
    assert np.all(V >= ext[:, 0] - 1e-9) and np.all(V <= ext[:, 1] + 1e-9)


def test_rank_deficient_polytope_reports_free_directions():
    # constraints on x and y only, in 3-D: z is free both ways (null space of A)
    A = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])
    P = PosePolytope(A, np.ones(4), np.zeros(3))
    assert not P.bounded
    fd = P.free_directions
    assert fd.shape == (1, 3) and abs(abs(fd[0, 2]) - 1) < 1e-12
    assert P.extent([0, 0, 1]) == (-np.inf, np.inf)
    assert P.extent([1, 0, 0]) == (-1.0, 1.0)
    with pytest.raises(UnboundedError, match="unbounded along direction 0"):
        P.support([[0.0, 0.3, 1.0]])
    with pytest.raises(UnboundedError, match="unbounded"):
        P.vertices()


def test_one_sided_recession_cone_is_unbounded_on_one_side_only():
    A = np.array([[1.0, 0], [-1, 0], [0, 1]])
    P = PosePolytope(A, np.ones(3), np.zeros(2))
    assert not P.bounded
    assert P.extent([0, 1]) == (-np.inf, 1.0)


def test_empty_polytope_is_inconsistent_not_a_number():
    A = np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]])
    P = PosePolytope(A, np.array([-1.0, -1.0, 1, 1]), np.zeros(2))
    assert P.is_empty
    with pytest.raises(InconsistentDataError, match="contradictory"):
        P.extent([1, 0])
    with pytest.raises(InconsistentDataError):
        P.support(np.eye(2))


def test_an_lp_that_highs_dual_simplex_fails_is_solved_by_a_fallback():
    # a well-posed pose LP on which HiGHS' default run ends in "not set" (a solver
    # error, no proof of anything): it must be answered, never taken as unbounded
    import json
    from pathlib import Path

    from scipy.optimize import linprog

    from safeplan.adapters.highs_ import ReusableLP

    doc = json.loads((Path(__file__).parent / "data" / "pose" / "highs_not_set.json").read_text())
    A, b = np.array(doc["A"]), np.array(doc["b"])
    c = -np.eye(6)[0]
    ans = ReusableLP(A, b).maximize(c)
    ref = linprog(-c, A_ub=A, b_ub=b, bounds=[(None, None)] * 6, method="highs")
    assert ans.status == "optimal"
    assert ans.value == pytest.approx(-ref.fun, rel=1e-9)
    P = PosePolytope(A, b, np.zeros(6), "local")
    assert np.all(np.isfinite(P.extents()))


def test_an_lp_without_a_proof_is_a_solver_failure_never_unbounded(monkeypatch, capsys):
    # failure injection: every HiGHS run (and every retry) ends without a proof
    from pathlib import Path

    from safeplan.adapters.highs_ import LPAnswer, ReusableLP
    from safeplan.cli import EXIT_INTERNAL, main
    from safeplan.errors import SolverError

    P = bounds_for(1, FEATURE_SETS["faces"])[1].first_order_polytope
    _ = P.chebyshev
    monkeypatch.setattr(
        ReusableLP, "maximize", lambda self, c: LPAnswer("unknown", np.nan, np.full(self.n, np.nan))
    )
    with pytest.raises(SolverError, match="no verdict"):
        P.extents()
    demo = Path(__file__).resolve().parents[1] / "safeplan" / "data" / "demo" / "contacts.json"
    assert main(["bounds", str(demo), "--method", "first-order"]) == EXIT_INTERNAL
    err = capsys.readouterr().err
    assert err.startswith("error: solver failure:") and "unbounded" not in err
