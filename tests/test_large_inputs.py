"""The paths taken only by large inputs (issue 13 §3) keep every guarantee.

- LPs over more than ``TOL.lp_full_rows`` rows are solved by row generation: each
  answer must equal the full LP's (never lower: a support that is too low would cut a
  pose out), and infeasible / unbounded systems must be reported as such.
- Objects with more than ``TOL.max_swept_object_vertices`` hull vertices are replaced
  by a containing polytope for margins and swept hulls, and meshes with more than
  ``TOL.max_grown_vertices`` for padding: the limits are lowered here so that a
  mesh of a few thousand vertices takes those paths, and the results must still
  contain the object at exactly sampled poses.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from safeplan.adapters import highs_
from safeplan.geometry import Mesh
from safeplan.margins import MarginModel, swept_hull
from safeplan.tolerances import TOL
from tests.margins_support import exact_pose, pose_samples, random_polytope


def _many_rows(rng, m: int, n: int = 6):
    """``A x <= b`` with ``m`` rows: a random polytope about the origin (bounded)."""
    A = rng.normal(size=(m, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    b = rng.uniform(0.5, 1.5, size=m)
    return A, b


@pytest.mark.parametrize("seed", [0, 1])
def test_row_generation_gives_the_full_lp_answer(seed):
    rng = np.random.default_rng(seed)
    A, b = _many_rows(rng, 2 * TOL.lp_full_rows)
    gen = highs_.new_lp(A, b)
    assert isinstance(gen, highs_.RowGenerationLP)
    full = highs_.ReusableLP(A, b)
    tol = TOL.lp_solver_feasibility  # what HiGHS itself allows a row to be violated by
    for c in rng.normal(size=(12, 6)):
        g, f = gen.maximize(c), full.maximize(c)
        assert g.status == f.status == "optimal"
        # the same support as the full LP, to the solvers' own feasibility slack (a
        # support too low would cut poses out)
        assert g.value == pytest.approx(f.value, abs=10 * tol * np.linalg.norm(c))
        assert np.max(A @ g.x - b) <= tol
    assert gen.rounds < 12 * 10  # the working set is reused across queries


def test_row_generation_reports_infeasible_and_unbounded_systems():
    rng = np.random.default_rng(3)
    A, b = _many_rows(rng, 2 * TOL.lp_full_rows)
    # infeasible: x0 <= -1 and x0 >= 1 added among the rows
    extra = np.zeros((2, 6))
    extra[0, 0], extra[1, 0] = 1.0, -1.0
    A2, b2 = np.vstack([A, extra]), np.concatenate([b, [-1.0, -1.0]])
    assert highs_.new_lp(A2, b2).maximize(np.ones(6)).status == "infeasible"
    # unbounded: only rows with a negative first coefficient, so +x0 is free
    A3 = A.copy()
    A3[:, 0] = -np.abs(A3[:, 0])
    ans = highs_.new_lp(A3, b).maximize(np.eye(6)[0])
    assert ans.status == "unbounded"


def _blob(n: int, seed: int = 0) -> Mesh:
    """A convex cloud of ``n`` points on a bumpy ellipsoid (every point on the hull)."""
    rng = np.random.default_rng(seed)
    U = rng.normal(size=(n, 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    return Mesh.from_points(U * np.array([0.06, 0.04, 0.03]), source="blob")


@pytest.fixture
def small_limits(monkeypatch):
    """Vertex limits low enough that a few-thousand-vertex mesh takes the large paths."""
    low = dataclasses.replace(TOL, max_swept_object_vertices=60, max_grown_vertices=100)
    import safeplan.geometry.meshes as meshes
    import safeplan.margins.directional as directional
    import safeplan.margins.inflation as inflation

    for mod in (meshes, directional, inflation):
        monkeypatch.setattr(mod, "TOL", low)
    return low


def test_large_object_margins_and_swept_hull_contain_every_sampled_pose(small_limits):
    mesh = _blob(400)
    assert mesh.hull_vertices().shape[0] > small_limits.max_swept_object_vertices
    rng = np.random.default_rng(4)
    P = random_polytope(rng, 20, scale=1.0)
    for method in ("vertices", "lp"):
        model = MarginModel.build(P, mesh, np.eye(3), method=method)
        sw = swept_hull(model)
        V = mesh.hull_vertices()
        D = rng.normal(size=(30, 3))
        D /= np.linalg.norm(D, axis=1, keepdims=True)
        bound = model.nominal_support(D) + model.margin(D).margin_m
        for x in pose_samples(P, 25, rng):
            R, t = exact_pose(x, np.eye(3), np.zeros(3))
            W = V @ R.T + t
            assert np.all(np.max(W @ D.T, axis=0) <= bound + 1e-12), method
            assert np.all(sw.contains(W)), method


def test_large_mesh_grown_contains_the_pad_ball_around_every_vertex(small_limits):
    mesh = _blob(800, seed=5)
    pad = 0.004
    grown = mesh.grown(pad)
    rng = np.random.default_rng(6)
    U = rng.normal(size=(mesh.hull_vertices().shape[0], 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    pts = mesh.hull_vertices() + pad * U
    assert grown.hull_vertices().shape[0] < 42 * mesh.hull_vertices().shape[0]
    assert np.all(grown.distance_to_points(pts) <= 1e-12)
