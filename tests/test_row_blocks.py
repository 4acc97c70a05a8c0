"""Row-blocked passes over large row tables (issue 13 s.3): the numbers of the unblocked pass.

The guaranteed polytope is built in blocks of ``TOL.row_block`` rows so that its
temporaries stay small; these tests build the same small scenarios with blocks of a
few rows and with one block, and ask for the same polytope bit for bit. The
opposite-row test (``PosePolytope._paired_rows``, by row hashes) is checked against
a direct comparison of the rows, with hash collisions forced.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import safeplan.pose.polytope as poly
from safeplan.io.scenario import load_scenario
from safeplan.pose import PosePolytope, compute_pose_bounds
from safeplan.pose.polytope import row_blocks
from safeplan.tolerances import TOL
from tests.helpers import FEATURE_SETS, bounds_for

DATA = Path(__file__).resolve().parent / "data"
SCENARIOS = {
    "box": DATA / "pose" / "box_faces_edges.json",
    "planar": DATA / "pose" / "planar.json",
    "can (a free spin)": DATA / "curved" / "can_scenario.json",
}


def _polytope(source, method: str = "rigorous") -> PosePolytope:
    if isinstance(source, Path):
        return compute_pose_bounds(load_scenario(source), method=method).polytope
    _, pb = bounds_for(5, FEATURE_SETS[source])
    return pb.polytope_in("local", method=method)


def _same(P: PosePolytope, Q: PosePolytope) -> None:
    assert np.array_equal(P.A, Q.A) and np.array_equal(P.b, Q.b)
    assert np.array_equal(P.rows.feature, Q.rows.feature)
    assert np.array_equal(P.rows.side, Q.rows.side)
    assert [str(v) for v in P.rows.variable] == [str(v) for v in Q.rows.variable]
    for name in ("widening", "trust_region"):
        a, b = getattr(P, name), getattr(Q, name)
        assert (a is None) == (b is None) and (a is None or np.array_equal(a, b))
    assert np.array_equal(P.extents(), Q.extents())


@pytest.mark.parametrize("source", [*SCENARIOS.values(), "mixed", "faces+edges"])
@pytest.mark.parametrize("block", [2, 5, 7])
def test_blocked_build_equals_the_unblocked_one(monkeypatch, source, block):
    whole = _polytope(source)  # every table here is far below TOL.row_block: one block
    assert whole.m < TOL.row_block
    monkeypatch.setattr(poly, "TOL", dataclasses.replace(TOL, row_block=block))
    _same(_polytope(source), whole)


def test_row_blocks_cover_the_rows_once_and_never_leave_one_row_alone():
    for m in range(0, 40):
        for block in (1, 2, 3, 7, 50):
            cuts = row_blocks(m, block)
            covered = np.concatenate([np.arange(m)[s] for s in cuts]) if cuts else np.zeros(0)
            assert np.array_equal(covered, np.arange(m))
            assert all(s.stop - s.start >= 2 for s in cuts) or m == 1


def _paired_by_bytes(A: np.ndarray) -> bool:
    """Every row's rounded unit normal has its exact opposite, compared as bytes."""
    key = np.round(A / np.linalg.norm(A, axis=1, keepdims=True), 9) + 0.0
    rows = {k.tobytes() for k in key}
    return all(((-k) + 0.0).tobytes() in rows for k in key)


def _row_sets(rng: np.random.Generator) -> list[np.ndarray]:
    out = []
    for _ in range(120):
        N = rng.normal(size=(int(rng.integers(1, 25)), 6))
        if rng.random() < 0.3:
            N[:, rng.integers(6)] = 0.0  # zeros, whose opposites are -0.0
        A = np.vstack([N, -N])[rng.permutation(2 * N.shape[0])]
        if rng.random() < 0.4:
            A = A[: rng.integers(1, A.shape[0] + 1)]  # some opposites missing
        if rng.random() < 0.3:
            A = A * rng.uniform(0.5, 2.0, (A.shape[0], 1))  # the same walls, scaled
        if rng.random() < 0.2:
            A = np.vstack([A, A[:3] * (1.0 + 1e-13)])  # equal after rounding
        out.append(A)
    return out


@pytest.mark.parametrize("weak_hash", [False, True])
def test_opposite_rows_by_hash_equal_a_direct_comparison(monkeypatch, weak_hash):
    if weak_hash:  # two bits of hash: nearly every lookup is a collision to resolve
        strong = poly._row_hash
        monkeypatch.setattr(poly, "_row_hash", lambda K: strong(K) & np.uint64(3))
    monkeypatch.setattr(poly, "TOL", dataclasses.replace(TOL, row_block=4))
    sets = _row_sets(np.random.default_rng(7))
    got = [PosePolytope(A, np.ones(A.shape[0]), np.zeros(6))._paired_rows for A in sets]
    want = [_paired_by_bytes(A) for A in sets]
    assert got == want
    assert 0 < sum(want) < len(want)  # both answers occur


def test_a_polytope_keeps_frozen_arrays_and_copies_writable_ones():
    A = np.vstack([np.eye(6), -np.eye(6)])
    b = np.ones(12)
    P = PosePolytope(A, b, np.zeros(6))
    A[0, 0] = 5.0  # the caller's array is the caller's: the polytope kept a copy
    assert P.A[0, 0] == 1.0 and A.flags.writeable
    F = poly.frozen(np.vstack([np.eye(6), -np.eye(6)]))
    Q = PosePolytope(F, b, np.zeros(6))
    assert Q.A is F and not Q.A.flags.writeable
    view = np.vstack([np.eye(6), -np.eye(6)])[:]  # read-only view of a writable array
    view.setflags(write=False)
    assert PosePolytope(view, b, np.zeros(6)).A is not view
