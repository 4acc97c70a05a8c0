"""Thin adapter around HiGHS (highspy): one reusable LP over ``A x <= b``.

The model is built once; each query changes only the objective, so HiGHS
warm-starts the simplex from the previous basis. All options are set before
the first ``run()`` (setting them later makes later runs fail silently).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass

import highspy
import numpy as np

from safeplan.tolerances import TOL

__all__ = ["LPAnswer", "ReusableLP"]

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
        A = A.tocsc() if sparse else np.asarray(A, dtype=float)
        b = np.asarray(b, dtype=float)
        m, n = A.shape
        self.n = n
        inf = highspy.kHighsInf
        lo = np.full(n, -inf) if lower is None else np.asarray(lower, float)
        hi = np.full(n, inf) if upper is None else np.asarray(upper, float)
        lp = highspy.HighsLp()
        lp.num_col_ = n
        lp.num_row_ = m
        lp.col_cost_ = np.zeros(n)
        lp.col_lower_ = lo
        lp.col_upper_ = hi
        lp.row_lower_ = np.full(m, -inf)
        lp.row_upper_ = b
        # column-wise sparse storage of A
        if sparse:
            A.sum_duplicates()
            start, index, value = A.indptr, A.indices, A.data.astype(float)
        else:
            start, index, value = [0], [], []
            for j in range(n):
                nz = np.nonzero(A[:, j])[0]
                index.extend(nz.tolist())
                value.extend(A[nz, j].tolist())
                start.append(len(index))
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = np.asarray(start, dtype=np.int32)
        lp.a_matrix_.index_ = np.asarray(index, dtype=np.int32)
        lp.a_matrix_.value_ = np.asarray(value, dtype=float)
        lp.sense_ = highspy.ObjSense.kMaximize
        self._lp = lp
        self._options = dict(options or {})
        self._h = self._solver({})
        self._idx = np.arange(n, dtype=np.int32)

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
        h.passModel(self._lp)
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
