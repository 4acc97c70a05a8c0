"""The pose-constraint polytope ``{x : A x <= b}`` and LP queries on it.

Theory sections "The polytope" / report sections 5-6: extents along pose-space
directions are the report's linear programs. Boundedness is decided from the
null space and recession cone of ``A``, never from an LP status alone (HiGHS
may answer "not set" on unbounded rank-deficient systems).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from itertools import pairwise

import numpy as np
from numpy.typing import ArrayLike

from safeplan.errors import (
    InconsistentDataError,
    InvalidInputError,
    SafeplanError,
    SolverError,
    UnboundedError,
)
from safeplan.io.values import direction_rows
from safeplan.tolerances import TOL

__all__ = ["GUARANTEES", "PosePolytope", "RowOrigin", "RowTable"]

#: what a polytope claims: every exactly consistent pose (near the nominal), or first order
GUARANTEES = ("rigorous", "first_order")


def row_blocks(m: int, block: int | None = None) -> list[slice]:
    """Slices of ``range(m)`` in blocks of about ``block`` rows (default ``TOL.row_block``).

    No block has a single row unless ``m == 1``: a one-row matrix product takes
    another BLAS path (a dot product instead of a matrix product) whose rounding can
    differ in the last bit, and blocked passes must give the unblocked numbers.
    """
    size = max(int(block if block is not None else TOL.row_block), 2)
    cuts = [*range(0, m, size), m]
    if len(cuts) > 2 and cuts[-1] - cuts[-2] == 1:
        del cuts[-2]  # the last block would hold one row: merge it into the one before
    return [slice(a, e) for a, e in pairwise(cuts)]


def row_norms(A: np.ndarray) -> np.ndarray:
    """(m,) ``np.linalg.norm(A, axis=1)`` in row blocks: the same numbers, no (m, n) temporary."""
    out = np.empty(A.shape[0])
    for r in row_blocks(A.shape[0]):
        out[r] = np.linalg.norm(A[r], axis=1)
    return out


def _immutable(a) -> np.ndarray:
    """``a`` as a float array nobody can write: itself when it already is one, else a copy.

    An array counts as immutable when it and every array it views are read-only and
    the last of them owns its memory; anything else (a caller's writable array, a list,
    another dtype) is copied, so a polytope never changes under its owner's feet.
    """
    if isinstance(a, np.ndarray) and a.dtype == np.float64:
        root = a
        while isinstance(root, np.ndarray) and not root.flags.writeable:
            if root.base is None:
                return a
            root = root.base
    return np.array(a, dtype=float)


def _all_finite(A: np.ndarray) -> bool:
    """``np.all(np.isfinite(A))`` in row blocks (no (m, n) temporary for large tables)."""
    if A.ndim != 2:
        return bool(np.all(np.isfinite(A)))
    return all(bool(np.all(np.isfinite(A[s]))) for s in row_blocks(A.shape[0]))


def frozen(a: np.ndarray) -> np.ndarray:
    """``a`` (an array the caller owns and hands over) made read-only, without a copy.

    A polytope built from it keeps it instead of copying (:func:`_immutable`).
    """
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class RowOrigin:
    """Where a row of ``A x <= b`` came from.

    Attributes:
        feature: index of the feature in the scenario.
        variable: name of the sense variable (e.g. ``"offset"``, ``"tilt1"``).
        side: ``+1`` for the upper wall, ``-1`` for the lower wall.
    """

    feature: int
    variable: str
    side: int


@dataclass(frozen=True, eq=False)
class RowTable(Sequence):
    """Row origins stored as arrays; indexing gives :class:`RowOrigin` values.

    Attributes:
        feature: (m,) feature index of each row.
        variable: (m,) sense-variable name of each row.
        side: (m,) +1 upper wall, -1 lower wall.
    """

    feature: np.ndarray
    variable: np.ndarray
    side: np.ndarray

    def __len__(self) -> int:
        return int(self.feature.shape[0])

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        return RowOrigin(int(self.feature[i]), str(self.variable[i]), int(self.side[i]))

    def take(self, index: np.ndarray) -> RowTable:
        """The rows at ``index`` (an integer or boolean array)."""
        return RowTable(self.feature[index], self.variable[index], self.side[index])

    @classmethod
    def concatenate(cls, tables: Sequence[RowTable]) -> RowTable:
        """Rows of several tables, in order."""
        if not tables:
            return cls(np.zeros(0, int), np.zeros(0, str), np.zeros(0, int))
        return cls(
            np.concatenate([t.feature for t in tables]),
            np.concatenate([t.variable for t in tables]),
            np.concatenate([t.side for t in tables]),
        )


@dataclass(frozen=True, eq=False)
class PosePolytope:
    """Convex polytope of poses ``{x : A x <= b}`` in a pose chart.

    Attributes:
        A: (m, n) constraint normals (unit rows for the report's construction).
        b: (m,) right-hand side.
        x_nominal: (n,) chart coordinates of the nominal pose (zeros in the local chart).
        chart: name of the chart the coordinates live in (``"local"``, ``"euler_zyz"``,
            ``"se2"``).
        rows: per-row origin (feature index, sense variable); may be empty.
        axis_names: names of the n pose axes.
        guarantee: ``"rigorous"`` (contains every exactly consistent pose connected to
            the trust region, docs/theory.md) or ``"first_order"`` (the report's
            linearisation; also any polytope built by hand).
        trust_region: (n,) half-widths of the trust region about the nominal pose
            (rigorous polytopes only).
        widening: (m,) amount added to each first-order ``b`` (rigorous polytopes only).
    """

    A: np.ndarray
    b: np.ndarray
    x_nominal: np.ndarray
    chart: str = "local"
    rows: Sequence[RowOrigin] = ()
    axis_names: tuple[str, ...] = field(default=())
    guarantee: str = "first_order"
    trust_region: np.ndarray | None = field(default=None, repr=False)
    widening: np.ndarray | None = field(default=None, repr=False)
    # set by free_directions: whether the free directions are two-sided (a null space)
    _two_sided_free: bool = field(init=False, repr=False, compare=False, default=False)

    def __post_init__(self) -> None:
        A = _immutable(self.A)
        b = _immutable(self.b).reshape(-1)
        x = _immutable(self.x_nominal).reshape(-1)
        if A.ndim != 2 or A.shape[0] != b.shape[0] or A.shape[1] != x.shape[0]:
            raise InvalidInputError(
                f"shapes do not match: A {A.shape}, b {b.shape}, x_nominal {x.shape}",
                where="polytope",
            )
        if not (_all_finite(A) and np.all(np.isfinite(b)) and np.all(np.isfinite(x))):
            raise InvalidInputError("A, b and x_nominal must be finite", where="polytope")
        for name, arr in (("A", A), ("b", b), ("x_nominal", x)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not self.axis_names:
            object.__setattr__(self, "axis_names", tuple(f"x{i}" for i in range(x.shape[0])))
        if self.guarantee not in GUARANTEES:
            raise InvalidInputError(
                f"unknown guarantee {self.guarantee!r}; accepted: {list(GUARANTEES)}",
                where="polytope",
            )

    def guarantee_dict(self) -> dict:
        """What the polytope guarantees, for JSON documents (trust region, per-row widening)."""
        doc: dict = {"guarantee": self.guarantee}
        if self.trust_region is not None:
            doc["trust_region"] = {
                "basis": self.trust_region.tolist(),
                "half_widths": np.sum(np.abs(self.trust_region), axis=1).tolist(),
            }
            # a hand-built polytope may give a trust region without widening
            doc["widening"] = None if self.widening is None else self.widening.tolist()
        return doc

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_box(
        cls, lo: ArrayLike, hi: ArrayLike, x_nominal: ArrayLike | None = None, chart: str = "local"
    ) -> PosePolytope:
        """Axis-aligned box ``lo <= x <= hi``."""
        lo = np.asarray(lo, dtype=float)
        hi = np.asarray(hi, dtype=float)
        n = lo.shape[0]
        A = np.vstack([np.eye(n), -np.eye(n)])
        b = np.concatenate([hi, -lo])
        x0 = np.zeros(n) if x_nominal is None else np.asarray(x_nominal, float)
        return cls(A, b, x0, chart)

    def with_free_slab(self, half_width: float) -> PosePolytope:
        """This polytope cut to ``|F (x - x_nom)| <= half_width`` along its free directions.

        Rows ``F`` and ``-F`` are appended (F: :attr:`free_directions`); the trust
        region is kept and the widening extended by zeros. Unchanged when bounded.
        """
        F = self.free_directions
        if not F.shape[0]:
            return self
        x0 = self.x_nominal
        widening = self.widening
        if widening is not None:
            widening = np.concatenate([widening, np.zeros(2 * F.shape[0])])
        return PosePolytope(
            np.vstack([self.A, F, -F]),
            np.concatenate([self.b, F @ x0 + half_width, half_width - F @ x0]),
            x0,
            self.chart,
            (),
            self.axis_names,
            guarantee=self.guarantee,
            trust_region=self.trust_region,
            widening=widening,
        )

    # ------------------------------------------------------------------ structure
    @property
    def n(self) -> int:
        """Dimension of the pose space."""
        return int(self.A.shape[1])

    @property
    def m(self) -> int:
        """Number of inequalities."""
        return int(self.A.shape[0])

    @cached_property
    def free_directions(self) -> np.ndarray:
        """(k, n) orthonormal basis of directions the constraints leave free.

        The null space of ``A`` (both signs free); if ``A`` has full column rank but
        the recession cone ``{d : A d <= 0}`` is not ``{0}``, its generators found by
        LP are returned instead (one side free).
        """
        if self.m == 0:
            object.__setattr__(self, "_two_sided_free", True)
            return np.eye(self.n)
        # full V is needed for the null space, U is not: a tall A is first reduced to
        # the (n, n) factor R of A = QR (same singular values and right vectors), so
        # memory stays one copy of A however many rows there are
        M = np.linalg.qr(self.A, mode="r") if self.m > self.n else self.A
        _, s, Vt = np.linalg.svd(M, full_matrices=self.m < self.n)
        smax = s[0] if s.size else 0.0
        rank = int(np.sum(s > TOL.null_space * max(smax, 1.0)))
        if rank < self.n:
            object.__setattr__(self, "_two_sided_free", True)
            return Vt[rank:].copy()
        object.__setattr__(self, "_two_sided_free", False)
        if self._paired_rows:
            return np.zeros((0, self.n))  # every wall has its opposite: full rank is bounded
        rays = []
        lp = self._recession_lp
        for c in np.vstack([np.eye(self.n), -np.eye(self.n)]):
            ans = lp.maximize(c)
            if ans.status == "optimal" and ans.value > TOL.null_space:
                rays.append(ans.x / np.linalg.norm(ans.x))
        if not rays:
            return np.zeros((0, self.n))
        return np.unique(np.round(np.array(rays), 9), axis=0)

    @cached_property
    def _paired_rows(self) -> bool:
        """True when every row ``a`` has a row ``-a`` (so the recession cone is the null space).

        Rows are compared by their unit normals rounded to 9 decimals (``-0.0`` made
        ``0.0``), exactly. Each is first looked up by a 64-bit hash of its bytes
        among the sorted hashes of all rows (numbers, not 48-byte strings: sorting and
        searching stay fast at millions of rows); a row whose opposite's hash is
        absent has no opposite, and a hash that is found is confirmed by comparing
        the rows themselves (every row sharing that hash, on a collision).
        """
        m = self.m
        if m == 0:
            return True
        h = np.empty(m, dtype=np.uint64)  # hashes of the rows
        hn = np.empty(m, dtype=np.uint64)  # hashes of their opposites
        for r in row_blocks(m):
            key = self._row_key(r)
            h[r], hn[r] = _row_hash(key), _row_hash(_neg_key(key))
        order, order_n = np.argsort(h), np.argsort(hn)
        h, hn = h[order], hn[order_n]
        # the opposites in hash order: the search walks the sorted hashes once
        at = np.minimum(np.searchsorted(h, hn), m - 1)
        if not np.array_equal(h[at], hn):
            return False  # some opposite's hash is absent: so is the opposite
        for r in row_blocks(m):
            neg = _neg_key(self._row_key(order_n[r]))
            same = _same_bytes(self._row_key(order[at[r]]), neg)
            for i in np.nonzero(~same)[0]:  # a hash collision: every row of that hash
                lo = int(np.searchsorted(h, hn[r.start + i], side="left"))
                hi = int(np.searchsorted(h, hn[r.start + i], side="right"))
                if not np.any(_same_bytes(self._row_key(order[lo:hi]), neg[i : i + 1])):
                    return False
        return True

    def _row_key(self, index) -> np.ndarray:
        """Unit normals of the rows at ``index`` rounded to 9 decimals, ``-0.0`` made ``0.0``."""
        A = self.A[index]
        key = A / np.linalg.norm(A, axis=1, keepdims=True)
        np.round(key, 9, out=key)
        key += 0.0
        return key

    @property
    def bounded(self) -> bool:
        """True when every pose direction is bounded on both sides."""
        return self.free_directions.shape[0] == 0

    @cached_property
    def _lp(self):
        from safeplan.adapters.highs_ import new_lp

        return new_lp(self.A, self.b)

    @cached_property
    def _recession_lp(self):
        from safeplan.adapters.highs_ import new_lp

        return new_lp(self.A, np.zeros(self.m), -np.ones(self.n), np.ones(self.n))

    @cached_property
    def chebyshev(self) -> tuple[np.ndarray, float]:
        """Centre and radius of the largest ball inside the polytope.

        Raises:
            InconsistentDataError: the polytope is empty.
        """
        from safeplan.adapters.highs_ import new_lp

        norms = row_norms(self.A)
        scale = max(float(np.max(np.abs(self.b))) if self.m else 1.0, TOL.tiny)
        A = np.hstack([self.A, norms[:, None]])
        # the radius is capped: one-sided (unbounded) polytopes keep a finite optimum
        upper = np.full(self.n + 1, np.inf)
        upper[-1] = 1e3 * scale
        lower = np.full(self.n + 1, -np.inf)
        lp = new_lp(A, self.b, lower, upper)
        c = np.zeros(self.n + 1)
        c[-1] = 1.0
        ans = lp.maximize(c)
        if ans.status == "infeasible" or (
            ans.status == "optimal" and ans.value < -TOL.lp_feasibility * (1.0 + scale)
        ):
            raise InconsistentDataError(
                "the pose constraints are contradictory: no pose satisfies all sensed data"
            )
        if ans.status != "optimal":
            raise SolverError(
                "the LP solver could not establish whether the pose constraints are "
                f"feasible (status {ans.status}, after retries): no verdict is given"
            )
        return ans.x[:-1], max(float(ans.x[-1]), 0.0)

    @property
    def is_empty(self) -> bool:
        """True when no pose satisfies the constraints."""
        try:
            _ = self.chebyshev
        except InconsistentDataError:
            return True
        return False

    # ------------------------------------------------------------------ queries
    def contains(self, x: ArrayLike, tol: float | None = None) -> bool | np.ndarray:
        """Whether ``x`` (n,) or each row of (k, n) satisfies ``A x <= b`` (+ tolerance)."""
        x = np.asarray(x, dtype=float)
        t = TOL.contains if tol is None else float(tol)
        slack = (x @ self.A.T) - self.b
        ok = np.all(slack <= t * (1.0 + np.abs(self.b)), axis=-1)
        return bool(ok) if x.ndim == 1 else ok

    def _max_one(self, c: np.ndarray) -> float:
        """Largest ``c . x`` over the polytope (``inf`` when unbounded)."""
        fd = self.free_directions
        if fd.shape[0] and np.any(
            np.abs(fd @ c) > TOL.null_space * max(float(np.linalg.norm(c)), 1.0)
        ):
            # along a null direction both signs are free; along a recession ray only one
            if self._two_sided_free or np.any(fd @ c > TOL.null_space):
                return np.inf
        ans = self._lp.maximize(c)
        if ans.status == "optimal":
            return ans.value
        if ans.status == "unbounded":
            return np.inf
        if ans.status == "infeasible":
            raise InconsistentDataError("the pose constraints are contradictory (empty polytope)")
        # "not set"/unknown: decide from the recession cone
        rec = self._recession_lp.maximize(c)
        if rec.status == "optimal" and rec.value > TOL.null_space:
            return np.inf
        _ = self.chebyshev  # raises if empty
        raise SolverError(
            f"the LP solver gave no answer for direction {c.tolist()} (after retries): "
            "no verdict is given"
        )

    def extent(self, c: ArrayLike) -> tuple[float, float]:
        """Min and max of ``c . x`` over the polytope (``-inf`` / ``inf`` when unbounded)."""
        c = np.asarray(c, dtype=float).reshape(-1)
        if c.shape[0] != self.n:
            raise InvalidInputError(f"expected a direction of length {self.n}, got {c.shape[0]}")
        _ = self.chebyshev
        return -self._max_one(-c), self._max_one(c)

    def extents(self) -> np.ndarray:
        """(n, 2) min and max of each chart coordinate (absolute, not deviations)."""
        return self._extents.copy()

    @cached_property
    def _extents(self) -> np.ndarray:
        # 2n LPs, asked for by the table, the JSON and the warnings alike: solved once
        return np.array([self.extent(e) for e in np.eye(self.n)])

    @cached_property
    def vertex_set(self) -> np.ndarray | None:
        """Every vertex of the polytope (qhull), or None when it cannot be enumerated.

        Flat polytopes (rows that hold with equality everywhere) are enumerated in
        their affine hull. The set is checked against LP supports along the axes and
        seeded random directions, so it is never a silent subset: a subset would
        under-estimate supports and margins.
        """
        if not self.bounded or self.m > TOL.max_vertex_rows:
            return None
        A, b = self.A, self.b
        tol = TOL.lp_feasibility * (1.0 + float(np.max(np.abs(b))))
        centre, radius = self.chebyshev
        if radius > tol:
            V = _qhull_vertices(A, b, centre)
        else:
            V = self._flat_vertices(centre, tol)
        if V is None or not self._vertices_complete(V):
            return None
        V.setflags(write=False)
        return V

    def _flat_vertices(self, centre: np.ndarray, tol: float) -> np.ndarray | None:
        A, b = self.A, self.b
        lows = -self.support(-A, method="lp")
        eq = lows >= b - tol  # implicit equalities
        _, sv, Vt = np.linalg.svd(A[eq])
        rank = int(np.sum(sv > TOL.null_space * max(float(sv[0]), 1.0))) if sv.size else 0
        N = Vt[rank:].T
        x0 = np.asarray(centre, dtype=float)
        if N.shape[1] == 0:
            return x0[None, :]
        Ar, br = A[~eq] @ N, b[~eq] - A[~eq] @ x0
        Y: np.ndarray | None
        if N.shape[1] == 1:
            a = Ar[:, 0]
            Y = np.array([[np.max(br[a < 0] / a[a < 0])], [np.min(br[a > 0] / a[a > 0])]])
        else:
            sub = PosePolytope(Ar, br, np.zeros(N.shape[1]), chart="affine hull")
            c, r = sub.chebyshev
            if r <= tol:
                return None
            Y = _qhull_vertices(Ar, br, c)
            if Y is None:
                return None
        return x0 + Y @ N.T

    def _vertices_complete(self, V: np.ndarray) -> bool:
        rng = np.random.default_rng(7)
        C = np.vstack([np.eye(self.n), -np.eye(self.n), rng.normal(size=(4 * self.n, self.n))])
        by_vertices = np.max(C @ V.T, axis=1)
        by_lp = self.support(C, method="lp")
        scale = 1.0 + float(np.max(np.abs(V)))
        return bool(np.all(by_vertices >= by_lp - TOL.lp_feasibility * scale))

    def unchecked_vertices(self) -> np.ndarray | None:
        """Vertices qhull finds about the Chebyshev centre, NOT checked to be complete.

        For heuristics only (choosing axes, say): a missed vertex would under-estimate
        supports. None when the polytope is flat, unbounded, too large or qhull fails.
        """
        if not self.bounded or self.m > TOL.max_vertex_rows:
            return None
        centre, radius = self.chebyshev
        if not radius > TOL.lp_feasibility * (1.0 + float(np.max(np.abs(self.b)))):
            return None
        return _qhull_vertices(self.A, self.b, centre)

    def vertices(self) -> np.ndarray:
        """(nv, n) every vertex of the polytope.

        Raises:
            UnboundedError: the polytope is unbounded (no finite vertex set).
            SafeplanError: qhull could not enumerate it (use ``support(method="lp")``).
        """
        if not self.bounded:
            raise UnboundedError(
                "the pose polytope is unbounded: it has no finite vertex set",
                self.free_directions,
            )
        V = self.vertex_set
        if V is None:
            raise SafeplanError(
                f"could not enumerate the vertices of this polytope ({self.m} rows); "
                "LP support queries (method='lp') still work"
            )
        return V

    def support(self, C: ArrayLike, method: str = "auto") -> np.ndarray:
        """Largest ``c . x`` over the polytope for every row ``c`` of ``C`` (k, n).

        Args:
            C: (k, n) directions (not necessarily unit).
            method: ``"auto"`` (vertices when cheap, else LP), ``"vertices"`` or ``"lp"``.

        Returns:
            (k,) support values.

        Raises:
            UnboundedError: some direction is unbounded (the message names it).
        """
        C = direction_rows(C, self.n, "support", allow_empty=True)
        _ = self.chebyshev
        fd = self.free_directions
        if fd.shape[0]:
            bad = np.any(
                np.abs(C @ fd.T)
                > TOL.null_space * np.maximum(1.0, np.linalg.norm(C, axis=1))[:, None],
                axis=1,
            )
            if np.any(bad):
                k = int(np.argmax(bad))
                raise UnboundedError(
                    f"support is unbounded along direction {k} ({C[k].tolist()}): "
                    f"the data leave {fd.shape[0]} pose direction(s) free",
                    fd,
                )
        V = None if method == "lp" else self.vertex_set
        if method == "vertices" and V is None:
            V = self.vertices()
        if V is not None:
            out = np.empty(C.shape[0])
            step = max(1, 2_000_000 // max(V.shape[0], 1))
            for i in range(0, C.shape[0], step):
                out[i : i + step] = np.max(C[i : i + step] @ V.T, axis=1)
            return out
        out = np.empty(C.shape[0])
        for i, c in enumerate(C):
            out[i] = self._max_one(c)
        return out

    def argmax(self, c: ArrayLike) -> np.ndarray:
        """A point of the polytope maximising ``c . x`` (LP)."""
        c = np.asarray(c, dtype=float)
        if not np.isfinite(self._max_one(c)):
            raise UnboundedError(f"unbounded along {c.tolist()}", self.free_directions)
        return self._lp.maximize(c).x


#: odd multipliers of the row hash (splitmix64's constants)
_HASH_MUL = (0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9, 0x94D049BB133111EB)


def _neg_key(key: np.ndarray) -> np.ndarray:
    """The opposite rows of a key table, ``-0.0`` made ``0.0`` (as :meth:`_row_key`)."""
    neg = -key
    neg += 0.0
    return neg


def _same_bytes(K: np.ndarray, L: np.ndarray) -> np.ndarray:
    """(m,) whether the rows of ``K`` and ``L`` (or of one row ``L``) are equal byte for byte."""
    K_bits = np.ascontiguousarray(K).view(np.uint64)
    return np.all(K_bits == np.ascontiguousarray(L).view(np.uint64), axis=1)


def _row_hash(K: np.ndarray) -> np.ndarray:
    """(m,) a 64-bit hash of each row's bytes (equal rows, equal hashes; a filter only)."""
    U = np.ascontiguousarray(K).view(np.uint64)
    h = np.zeros(U.shape[0], dtype=np.uint64)
    m1, m2, m3 = (np.uint64(c) for c in _HASH_MUL)
    for j in range(U.shape[1]):
        h ^= U[:, j] + m1 + (h << np.uint64(6)) + (h >> np.uint64(2))
        h *= m2
        h ^= h >> np.uint64(31)
    h *= m3
    h ^= h >> np.uint64(29)
    return h


def _qhull_vertices(A: np.ndarray, b: np.ndarray, interior: np.ndarray) -> np.ndarray | None:
    """Vertices of ``A x <= b`` about an interior point by qhull, deduplicated; None on failure."""
    from scipy.spatial import HalfspaceIntersection, QhullError

    try:
        hs = HalfspaceIntersection(np.hstack([A, -b[:, None]]), interior)
    except (QhullError, ValueError):
        return None
    V = hs.intersections
    if not np.all(np.isfinite(V)):
        return None
    scale = max(float(np.max(np.abs(V))), TOL.zero)
    _, idx = np.unique(np.round(V / scale, TOL.vertex_round), axis=0, return_index=True)
    return V[np.sort(idx)].copy()
