"""Thin adapter around HiGHS (highspy): one reusable LP over ``A x <= b``.

The model is built once; each query changes only the objective, so HiGHS
warm-starts the simplex from the previous basis. All options are set before
the first ``run()`` (setting them later makes later runs fail silently).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from typing import Any

import highspy
import numpy as np

from safeplan.errors import SolverError
from safeplan.tolerances import TOL

__all__ = ["LPAnswer", "ReusableLP", "RowGenerationLP", "new_lp"]

_banner_shown = False


def _new_highs() -> highspy.Highs:
    """A silent ``Highs`` instance.

    The first instance in a process prints a banner on fd 1 from its constructor,
    before any option can be set (``output_flag`` is switched off by
    :meth:`ReusableLP._solver` right after, before any model or run). That one
    construction runs with fd 1 on ``/dev/null``, and the C streams are flushed
    before fd 1 is given back, so the banner never reaches the real stdout, even
    when it is a pipe or a file. A closed fd 1 (``safeplan ... >&-``) is closed
    again afterwards, so the caller still sees its stdout closed.
    """
    global _banner_shown
    if _banner_shown:
        return highspy.Highs()
    _flush_python_stdout()
    try:
        saved = os.dup(1)
    except OSError:  # fd 1 is closed
        saved = None
    null = os.open(os.devnull, os.O_WRONLY)  # fd 1 itself when fd 1 was closed
    try:
        if null != 1:
            os.dup2(null, 1)
        h = highspy.Highs()
        _flush_c_streams()
    finally:
        if saved is not None:
            os.dup2(saved, 1)
            os.close(saved)
        else:
            os.close(1)
        if null != 1:
            os.close(null)
    _banner_shown = True
    return h


def _flush_python_stdout() -> None:
    """Flush Python's stdout, if there is one (``None`` when fd 1 was closed at start)."""
    stream = sys.stdout
    if stream is None:
        return
    try:
        stream.flush()
    except (OSError, ValueError):
        pass  # a broken or closed stdout is the caller's to report when it writes


def _flush_c_streams() -> None:
    """``fflush(NULL)``: C-level output buffered so far goes to the current fd 1."""
    import ctypes

    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):
        pass  # no C library handle on this platform: HiGHS flushes its own lines


#: option sets of the fresh solvers tried when a run ends without a proof
_FALLBACKS = ({"presolve": "on"}, {"simplex_strategy": 4}, {"solver": "ipm"})


@dataclass(frozen=True)
class LPAnswer:
    """Result of one LP maximisation.

    Attributes:
        status: ``"optimal"``, ``"unbounded"``, ``"infeasible"`` or ``"unknown"``.
        value: the optimum (only meaningful when optimal).
        x: (n,) an optimal point (only meaningful when optimal).
    """

    status: str
    value: float
    x: np.ndarray


class ReusableLP:
    """Maximise ``c . x`` subject to ``A x <= b`` (and optional box bounds) many times.

    Args:
        A: (m, n) constraint matrix, dense or a ``scipy.sparse`` matrix.
        b: (m,) right-hand side.
        lower: (n,) variable lower bounds (default -inf).
        upper: (n,) variable upper bounds (default +inf).
        options: HiGHS options of every solver instance (e.g. ``simplex_strategy``,
            ``time_limit``); the retries add theirs on top.
    """

    def __init__(self, A, b: np.ndarray, lower=None, upper=None, options=None) -> None:
        sparse = hasattr(A, "tocsc")  # a scipy.sparse matrix: passed to HiGHS as it is
        self._A = A.tocsc() if sparse else np.asarray(A, dtype=float)
        self._b = np.asarray(b, dtype=float)
        n = self._A.shape[1]
        self.n = n
        inf = highspy.kHighsInf
        self._lower = np.full(n, -inf) if lower is None else np.asarray(lower, float)
        self._upper = np.full(n, inf) if upper is None else np.asarray(upper, float)
        self._options = dict(options or {})
        self._h = self._solver({})
        self._idx = np.arange(n, dtype=np.int32)

    def _columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Column-wise sparse storage of ``A``: ``(start, index, value)`` arrays.

        Built column by column with numpy (never Python lists: at 3 million rows those
        took 1.3 GB); HiGHS copies them, so they are rebuilt for every solver instance
        instead of being kept.
        """
        A: Any = self._A
        if hasattr(A, "indptr"):
            A.sum_duplicates()
            return (
                A.indptr.astype(np.int32),
                A.indices.astype(np.int32),
                A.data.astype(float),
            )
        index, value = [], []
        start = np.zeros(A.shape[1] + 1, dtype=np.int32)
        for j in range(A.shape[1]):
            nz = np.flatnonzero(A[:, j])
            index.append(nz.astype(np.int32))
            value.append(A[nz, j])
            start[j + 1] = start[j] + nz.size
        return start, np.concatenate(index), np.concatenate(value)

    def _solver(self, options: dict) -> highspy.Highs:
        """A HiGHS instance holding the model, every option set before its first run."""
        h = _new_highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("threads", 1)
        h.setOptionValue("presolve", "off")
        # pose-space numbers are ~1e-3 (m, rad): the default 1e-7 feasibility slack is too loose
        h.setOptionValue("primal_feasibility_tolerance", TOL.lp_solver_feasibility)
        h.setOptionValue("dual_feasibility_tolerance", TOL.lp_solver_feasibility)
        for key, value in {**self._options, **options}.items():
            h.setOptionValue(key, value)
        m, n = self._A.shape
        start, index, value = self._columns()
        status = h.passModel(
            n,
            m,
            int(index.size),
            int(highspy.MatrixFormat.kColwise),
            int(highspy.ObjSense.kMaximize),
            0.0,
            np.zeros(n),
            self._lower,
            self._upper,
            np.full(m, -highspy.kHighsInf),
            self._b,
            start,
            index,
            value,
            np.zeros(n, dtype=np.int32),  # every column continuous
        )
        if status == highspy.HighsStatus.kError:
            raise SolverError(f"HiGHS refused the LP model ({m} rows, {n} columns)")
        return h

    def maximize(self, c: np.ndarray) -> LPAnswer:
        """Maximise ``c . x``; the status says whether the value means anything.

        A run that ends without a proof (HiGHS' "not set" after a solver error, seen
        on some well-posed pose LPs with the default dual simplex) is solved again by
        fresh instances with other strategies (presolve, primal simplex, interior
        point); only if all of them fail is "unknown" returned.
        """
        c = np.asarray(c, dtype=float)
        h = self._h
        h.changeColsCost(self.n, self._idx, c)
        h.run()
        answer = self._answer(h)
        for options in _FALLBACKS:
            if answer.status != "unknown":
                break
            spare = self._solver(options)
            spare.changeColsCost(self.n, self._idx, c)
            spare.run()
            answer = self._answer(spare)
        return answer

    def _answer(self, h: highspy.Highs) -> LPAnswer:
        st = h.getModelStatus()
        M = highspy.HighsModelStatus
        if st == M.kOptimal:
            sol = np.array(h.getSolution().col_value, dtype=float)
            return LPAnswer("optimal", float(h.getInfo().objective_function_value), sol)
        if st == M.kUnbounded:
            return LPAnswer("unbounded", np.inf, np.full(self.n, np.nan))
        if st in (M.kInfeasible, M.kUnboundedOrInfeasible):
            return LPAnswer(
                "infeasible" if st == M.kInfeasible else "unknown",
                np.nan,
                np.full(self.n, np.nan),
            )
        return LPAnswer("unknown", np.nan, np.full(self.n, np.nan))


class RowGenerationLP:
    """:class:`ReusableLP` for ``A x <= b`` with very many rows, solved on a few of them.

    Row (constraint) generation: each query is solved on a working set of rows ``S``;
    the answer is checked against every row with one matrix product, the most violated
    rows join ``S`` and the query is solved again, until no row is violated by more
    than ``TOL.lp_solver_feasibility`` (the slack HiGHS itself allows). The working set
    is kept across queries, so later ones rarely need a second round. Since
    ``{A_S x <= b_S}`` contains ``{A x <= b}``, a working-set optimum is never below
    the true one, and it is the true one (to that slack) once it satisfies every row:
    an infeasible working set proves the full system infeasible. HiGHS then holds
    ``|S|`` rows instead of millions (its simplex keeps tens of vectors per row: 4.4
    GB for 3 million rows).

    Unbounded working sets are avoided by a box ``|x_j| <= box`` on top of the given
    bounds; an answer on that box is not trusted: the query is solved on all rows.

    Args:
        A: (m, n) dense constraint matrix.
        b: (m,) right-hand side.
        lower, upper, options: as for :class:`ReusableLP`.
        box: half-width of the artificial box (default ``1e6 (1 + max |b|)``).

    The working set starts with the tightest wall facing each of ``4 n`` directions
    (the axes both ways and seeded random ones).
    """

    #: rows added per round: the most violated ones
    BATCH = 64
    #: rows scanned for the starting working set
    SEED_SAMPLE = 4_000
    #: rows per block of the row norms
    NORM_BLOCK = 16384

    def __init__(self, A, b, lower=None, upper=None, options=None, box=None) -> None:
        self.A = np.asarray(A, dtype=float)
        self.b = np.asarray(b, dtype=float)
        m, n = self.A.shape
        self.n = n
        self._options = options
        inf = np.inf
        self._lower = np.full(n, -inf) if lower is None else np.asarray(lower, float)
        self._upper = np.full(n, inf) if upper is None else np.asarray(upper, float)
        scale = 1.0 + (float(np.max(np.abs(self.b))) if m else 0.0)
        self._box = 1e6 * scale if box is None else float(box)
        self._norms = np.empty(m)
        for i in range(0, m, self.NORM_BLOCK):  # no (m, n) temporary of squares
            self._norms[i : i + self.NORM_BLOCK] = np.linalg.norm(
                self.A[i : i + self.NORM_BLOCK], axis=1
            )
        self._in_set = np.zeros(m, dtype=bool)
        self._in_set[self._seed_rows()] = True
        self._lp: ReusableLP | None = None
        self._full: ReusableLP | None = None
        self.rounds = 0  # working-set LPs solved (for benchmarks)

    def _seed_rows(self) -> np.ndarray:
        """The tightest wall facing each axis direction (both ways) and seeded random ones.

        Found among at most ``SEED_SAMPLE`` evenly spaced rows: the seed only saves
        rounds, the rounds find whatever it misses.
        """
        m, n = self.A.shape
        if m == 0:
            return np.zeros(0, dtype=int)
        rows = np.arange(0, m, max(1, m // self.SEED_SAMPLE))
        rng = np.random.default_rng(0)
        U = np.vstack([np.eye(n), -np.eye(n), rng.normal(size=(2 * n, n))])
        U /= np.linalg.norm(U, axis=1, keepdims=True)
        cos = (self.A[rows] @ U.T) / np.maximum(self._norms[rows, None], TOL.tiny)
        # offset of each wall along u, for the walls facing u (cos > 1/2)
        dist = np.where(cos > 0.5, self.b[rows, None] / np.maximum(cos, 0.5), np.inf)
        k = np.argmin(dist, axis=0)
        return np.unique(rows[k[np.isfinite(dist[k, np.arange(len(U))])]])

    def _working_lp(self) -> ReusableLP:
        if self._lp is None:
            S = np.flatnonzero(self._in_set)
            lo = np.maximum(self._lower, -self._box)
            hi = np.minimum(self._upper, self._box)
            self._lp = ReusableLP(self.A[S], self.b[S], lo, hi, self._options)
        return self._lp

    def maximize(self, c: np.ndarray) -> LPAnswer:
        """Maximise ``c . x`` subject to every row (see the class docstring)."""
        c = np.asarray(c, dtype=float)
        while True:
            answer = self._working_lp().maximize(c)
            self.rounds += 1
            if answer.status != "optimal":
                if answer.status == "infeasible":
                    return answer  # a subset of the rows is infeasible: so is the whole
                return self._full_lp().maximize(c)
            x = answer.x
            on_box = ((x >= self._box * (1.0 - TOL.lp_feasibility)) & ~np.isfinite(self._upper)) | (
                (x <= -self._box * (1.0 - TOL.lp_feasibility)) & ~np.isfinite(self._lower)
            )
            if np.any(on_box):
                return self._full_lp().maximize(c)  # held by the artificial box only
            excess = self.A @ x - self.b
            bad = np.flatnonzero((excess > TOL.lp_solver_feasibility) & ~self._in_set)
            if bad.size == 0:
                return answer
            if bad.size > self.BATCH:
                score = -excess[bad] / self._norms[bad]
                bad = bad[np.argpartition(score, self.BATCH)[: self.BATCH]]
            self._in_set[bad] = True
            self._lp = None

    def _full_lp(self) -> ReusableLP:
        if self._full is None:
            self._full = ReusableLP(self.A, self.b, self._lower, self._upper, self._options)
        return self._full


def new_lp(A, b, lower=None, upper=None) -> ReusableLP | RowGenerationLP:
    """A reusable LP over dense ``A x <= b``: by row generation above ``TOL.lp_full_rows`` rows."""
    if np.shape(A)[0] > TOL.lp_full_rows:
        return RowGenerationLP(A, b, lower, upper)
    return ReusableLP(A, b, lower, upper)
