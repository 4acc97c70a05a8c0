"""The guaranteed pose polytope: first-order walls widened by rigorous remainders.

Theory section "Guaranteed enclosure" (docs/theory.md). The report's polytope
linearises each sense variable at its feature's projected pose ``y_i``:
``|a_ij . (x - y_i)| <= eps_ij`` with ``a_ij`` row j of ``J_i^-1``. Over a trust
region ``B = {|x - x_nom|_k <= h_k}`` every sense variable has a Taylor model
``s_ij`` (a quantity that every exactly consistent pose keeps within
``[lo_ij, hi_ij]``, see ``KindModel.enclosure``) with value ``c``, gradient ``g`` at
the nominal and a rigorous remainder bound ``M``. Writing
``a . (x - y) = lam s(x) + (a - lam g) . xi - a . y_xi - lam c - lam e(xi)`` gives,
for every exactly consistent pose in ``B``,

    a . (x - y) in lam [lo, hi] + C +- (|lam| M + sup_B |(a - lam g) . xi|),

with ``C = -a . y_xi - lam c`` and ``lam = a.g / g.g`` (any ``lam`` is valid; this one
makes the affine mismatch smallest). The interval, widened to contain
``[-eps, eps]``, gives the guaranteed walls: the first-order polytope always lies
inside. ``B`` is grown or shrunk until the widened polytope ``P(B)`` lies strictly
inside ``B``; then no consistent pose lies on the boundary of ``B``, so every
connected set of consistent poses that meets ``B`` lies inside ``P(B)``.

The extents the search needs (``max +-u_k`` over ``P(B)`` in box coordinates) are
optima of LPs over thousands of rows of which a few dozen matter. Each is the
optimum over every row, found the cheapest way that proves it: from the constraints
active in the previous iteration when they still carry an optimality proof (a
feasible vertex with nonnegative multipliers), else by row generation (an LP over
a subset of the rows, grown until its maximiser satisfies every row), else by the
LP over every row. An empty set is only ever declared by the LP over every row and
its phase-one proof.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from safeplan.errors import EnclosureError, InconsistentDataError, SafeplanError, SolverError
from safeplan.pose.charts import Chart
from safeplan.pose.constraints import batch_rows
from safeplan.pose.features import FeatureBatch
from safeplan.pose.polytope import PosePolytope, RowTable, frozen, row_blocks
from safeplan.pose.taylor import Box
from safeplan.tolerances import TOL

__all__ = ["RowStack", "describe_trust_region", "guaranteed_polytope", "stack_rows"]


@dataclass(frozen=True, eq=False)
class RowStack:
    """The first-order walls of every feature, in feature order, with what made them.

    Each row bounds one combination ``W_r . s`` of a feature's sense variables (its
    batch's :class:`~safeplan.pose.bound_shapes.Design`: one variable for a box
    bound, a polygon or polyhedron direction for a norm bound), linearised at the
    feature's projected pose: its sense-unit gradient is ``W_r . (rows of J^-1)``.

    Attributes:
        A: (m, n) unit normals (before the free-direction projection).
        b: (m,) right-hand sides of the first-order polytope.
        rows: row origins.
        reach_unit: (m,) row units per unit of the row's sense combination.
        eps: (m,) the combination's bound.
        y_feature: (k, n) chart deviation of each feature's projected pose from the
            nominal (batch by batch); ``y_index`` (m,) the row's entry in it (see
            :attr:`y_xi`).
        batch: (m,) index of the row's batch; ``member`` (m,) its feature within the
            batch; ``var`` (m,) its design row; ``side`` (m,) +1 upper, -1 lower wall.
        slot: (m,) the row's (batch, member, design row), numbered batch by batch:
            the two walls of a sense combination share it (:class:`Surrogates`).
    """

    A: np.ndarray
    b: np.ndarray
    rows: RowTable
    reach_unit: np.ndarray
    eps: np.ndarray
    y_feature: np.ndarray
    y_index: np.ndarray
    batch: np.ndarray
    member: np.ndarray
    var: np.ndarray
    side: np.ndarray
    slot: np.ndarray

    @property
    def y_xi(self) -> np.ndarray:
        """(m, n) chart deviation of each row's projected pose from the nominal."""
        return self.y_feature[self.y_index]


def stack_rows(batches: Sequence[FeatureBatch], projected, chart: Chart) -> RowStack:
    """Stack the first-order walls of every batch (upper walls of a feature, then lower).

    The rows are put in feature order (stable) as they are made: each batch's arrays
    go straight to their places in the stacked tables, never concatenated first.
    """
    # the order first, from the feature indices alone: batch b has 2 m_b rows a feature
    widths = [len(batch.rows.names) for batch in batches]
    feature = np.concatenate(
        [np.repeat(batch.indices, 2 * m) for batch, m in zip(batches, widths, strict=True)]
        or [np.zeros(0, dtype=np.int64)]
    )
    order = np.argsort(feature, kind="stable")  # rows in feature order
    feature = feature[order]
    dest = np.empty(order.shape[0], dtype=np.int64)  # where each batch row goes
    dest[order] = np.arange(order.shape[0])
    del order
    total, n = feature.shape[0], chart.dim
    A = np.empty((total, n))
    out = {k: np.empty(total) for k in ("b", "reach", "eps")}
    out.update({k: np.empty(total, dtype=np.int32) for k in ("y", "bi", "i", "j", "slot")})
    side = np.empty(total, dtype=np.int8)
    variable = np.empty(total, dtype=object)
    x_nom = chart.x_nominal
    y_feature = []
    at = offset = slots = 0
    for bi, (batch, (R_y, t_y)) in enumerate(zip(batches, projected, strict=True)):
        N, reach_unit, x_y = batch_rows(batch, chart, R_y, t_y)
        design = batch.rows
        eps = batch.eps[:, design.var]
        if not design.identity:
            # sense-unit gradients of the combinations W_r . s: W_r . (rows of J^-1)
            grad = np.einsum("rm,kmn->krn", design.W, N / reach_unit[..., None])
            norm = np.linalg.norm(grad, axis=-1)
            N, reach_unit = grad / norm[..., None], 1.0 / norm
        k, m, _ = N.shape
        to = dest[at : at + 2 * m * k]
        at += 2 * m * k
        centre = np.einsum("kmn,kn->km", N, x_y)
        reach = reach_unit * eps
        A[to] = np.concatenate([N, -N], axis=1).reshape(-1, n)
        out["b"][to] = np.concatenate([centre + reach, reach - centre], axis=1).reshape(-1)
        out["reach"][to] = np.tile(reach_unit, (1, 2)).reshape(-1)
        out["eps"][to] = np.tile(eps, (1, 2)).reshape(-1)
        # one deviation per feature (the rows index it): an (m, n) copy would weigh as A
        y_feature.append(x_y - x_nom)
        out["y"][to] = np.repeat(np.arange(offset, offset + k, dtype=np.int32), 2 * m)
        offset += k
        out["bi"][to] = bi
        member = np.repeat(np.arange(k, dtype=np.int32), 2 * m)
        var = np.tile(np.concatenate([np.arange(m, dtype=np.int32)] * 2), k)
        out["i"][to], out["j"][to] = member, var
        out["slot"][to] = slots + member * np.int32(m) + var
        slots += k * m
        side[to] = np.tile(np.repeat(np.array([1, -1], dtype=np.int8), m), k)
        # the names as one shared str object per variable (8 bytes a row, not a
        # fixed-width unicode cell of the longest name)
        names = np.empty(m, dtype=object)
        names[:] = list(design.names)
        variable[to] = np.tile(names, 2 * k)
    del dest
    side = frozen(side)
    return RowStack(
        frozen(A),
        frozen(out["b"]),
        RowTable(feature, variable, side),
        frozen(out["reach"]),
        frozen(out["eps"]),
        frozen(np.vstack(y_feature) if y_feature else np.zeros((0, n))),
        frozen(out["y"]),
        frozen(out["bi"]),
        frozen(out["i"]),
        frozen(out["j"]),
        side,
        frozen(out["slot"]),
    )


# ---------------------------------------------------------------------- widening
@dataclass(frozen=True, eq=False)
class Surrogates:
    """Per sense combination (a :attr:`RowStack.slot`): its surrogate's Taylor model and range.

    Attributes:
        c: (S,) value, ``g`` (S, n) gradient at the nominal and ``M`` (S,) rigorous
            remainder bound of the combination's surrogate over the box.
        lo, hi: (S,) the range every exactly consistent pose keeps it in.

    Both walls of a combination read the same slot (``stack.slot``), so these tables
    hold half as many entries as there are rows.
    """

    c: np.ndarray
    g: np.ndarray
    M: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    def rows(self, slot: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(c, g, M, lo, hi)`` of the rows whose slots are ``slot``."""
        return self.c[slot], self.g[slot], self.M[slot], self.lo[slot], self.hi[slot]


def surrogates(
    stack: RowStack, batches: Sequence[FeatureBatch], chart: Chart, box: Box
) -> Surrogates:
    """Per sense combination: the Taylor model ``(c, g, M)`` of its surrogate, ``lo``, ``hi``.

    A norm-bounded row combines its group's surrogates by its direction ``w`` (unit):
    ``c = w . c_j``, ``g = w . g_j``, ``M = |w| . M_j``, within the group's radius.
    """
    nom = chart.nominal
    parts: dict[str, list] = {k: [] for k in ("c", "g", "M", "lo", "hi")}
    n = stack.A.shape[1]
    for batch in batches:
        models, lo_b, hi_b = batch.model.enclosure(
            batch.data, batch.eps, nom.rotation, nom.position, box
        )
        design = batch.rows
        W = design.W
        cb = np.stack([s.c for s in models], 1) @ W.T
        gb = np.einsum("rm,kmn->krn", W, np.stack([s.g for s in models], 1))
        Mb = np.stack([s.M for s in models], 1) @ np.abs(W).T
        j = design.var
        hi_r = hi_b[:, j]
        lo_r = np.where(design.ball[None, :], -hi_r, lo_b[:, j])
        # slot (member i, design row r) of this batch is entry i * R + r: row-major (k, R)
        parts["c"].append(cb.reshape(-1))
        parts["g"].append(gb.reshape(-1, n))
        parts["M"].append(Mb.reshape(-1))
        parts["lo"].append(lo_r.reshape(-1))
        parts["hi"].append(hi_r.reshape(-1))
    return Surrogates(
        np.concatenate(parts["c"]),
        np.vstack(parts["g"]),
        np.concatenate(parts["M"]),
        np.concatenate(parts["lo"]),
        np.concatenate(parts["hi"]),
    )


def row_intervals(
    stack: RowStack,
    batches: Sequence[FeatureBatch],
    chart: Chart,
    box: Box,
    sur: Surrogates | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Guaranteed range ``[L, U]`` of ``a . (x - y)`` (sense units) per row over ``box``.

    Every exactly consistent pose in ``box`` has ``L <= a . (x - y) <= U`` for each
    row's sense-unit gradient ``a`` (row j of ``J^-1`` at the feature's ``y``).
    """
    sur = sur if sur is not None else surrogates(stack, batches, chart, box)
    m = stack.A.shape[0]
    L_out, U_out = np.empty(m), np.empty(m)
    for r in row_blocks(m):  # row by row: blocks bound the (m, n) temporaries
        c, g_r, M, lo, hi = sur.rows(stack.slot[r])
        a = stack.A[r] / stack.reach_unit[r, None]  # sense-unit gradient, signed by the wall
        a = a * stack.side[r, None]
        gg = np.sum(g_r * g_r, axis=1)
        lam = np.where(gg > 0.0, np.sum(a * g_r, axis=1) / np.where(gg > 0.0, gg, 1.0), 0.0)
        mismatch = box.sup_linear(a - lam[:, None] * g_r)
        C = -np.sum(a * stack.y_feature[stack.y_index[r]], axis=1) - lam * c
        spread = np.abs(lam) * M + mismatch
        U = np.maximum(lam * lo, lam * hi) + C + spread
        L = np.minimum(lam * lo, lam * hi) + C - spread
        # floating-point rounding of the few operations above
        pad = TOL.enclosure_round * (np.abs(U) + np.abs(L) + stack.eps[r])
        L_out[r], U_out[r] = L - pad, U + pad
    return L_out, U_out


def nominal_rows(
    stack: RowStack, sur: Surrogates, x_nom: np.ndarray, F: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Walls of the surrogates linearised at the nominal: ``lo - M <= c + g . xi <= hi + M``.

    One unit row per first-order row (upper walls bound from above, lower from
    below), projected orthogonal to the free directions like the first-order rows.
    Returns the rows, their right-hand sides and the first-order rows they belong to.
    """
    m, n = stack.A.shape
    g = sur.g
    rhs = np.empty(m)
    norm = np.empty(m)
    for r in row_blocks(m):
        c, g_r, M, lo, hi = sur.rows(stack.slot[r])
        side = stack.side[r]
        rhs_r = np.where(side > 0, hi + M - c, c + M - lo)
        rhs[r] = rhs_r + TOL.enclosure_round * (np.abs(rhs_r) + np.abs(c) + stack.eps[r])
        norm[r] = np.linalg.norm(g_r * side[:, None], axis=1)
    keep = norm > TOL.zero
    kept = np.nonzero(keep)[0]
    G = np.empty((kept.shape[0], n))
    for r in row_blocks(kept.shape[0]):  # in blocks of kept rows: no (m, n) temporaries
        k = kept[r]
        G[r] = (g[stack.slot[k]] * stack.side[k, None]) / norm[k, None]
        if F.shape[0]:
            G[r] = G[r] - (G[r] @ F.T) @ F
    rhs = rhs[keep] / norm[keep]
    if F.shape[0]:
        # b from the rows before their projection (as G @ x_nom of the unprojected G)
        b = np.empty(kept.shape[0])
        for r in row_blocks(kept.shape[0]):
            k = kept[r]
            G0 = (g[stack.slot[k]] * stack.side[k, None]) / norm[k, None]
            b[r] = rhs[r] + G0 @ x_nom
            b[r] = b[r] - (G0 @ F.T) @ (F @ x_nom)
    else:
        b = rhs + G @ x_nom
    return G, b, kept


def widening(
    stack: RowStack,
    batches: Sequence[FeatureBatch],
    chart: Chart,
    box: Box,
    sur: Surrogates | None = None,
) -> np.ndarray:
    """(m,) amounts added to each first-order ``b`` (row units, >= 0) over ``box``."""
    L, U = row_intervals(stack, batches, chart, box, sur)
    # upper walls bound a . (x - y) from above by U, lower walls from below by L
    grow = np.where(stack.side > 0, U - stack.eps, -L - stack.eps)
    return np.maximum(grow, 0.0) * stack.reach_unit


# ---------------------------------------------------------------------- trust region
@dataclass(frozen=True)
class _Try:
    T: np.ndarray
    W: np.ndarray
    reach: np.ndarray | None  # max |u_k| over P(B) n B; None when that set is empty
    G: np.ndarray | None = None
    b_nom: np.ndarray | None = None
    kept: np.ndarray | None = None


#: wall pairs up to which the slab basis measures the polytope's extent along each
_SLAB_EXACT_ROWS = 100
#: first trust region: the first-order polytope's extents times this (a few per cent
#: above them: at millimetre errors the widening is about 1 %)
_FIRST_BOX = 1.06
#: rows of the first subset per direction (the first walls its ray meets)
_ROWGEN_SEED = 6
#: violated rows added to the subset per unverified direction and round
_ROWGEN_ADD = 6
#: rounds of row generation before the full LP is asked instead
_ROWGEN_ROUNDS = 25
#: artificial bounds of the first-order extents (units of the typical wall distance)
_ROWGEN_FREE_BOUND = 1e6
#: smallest singular value of the first-order rows, relative to max(largest, 1), for
#: which they are clearly of full rank (PosePolytope.free_directions: TOL.null_space)
_FULL_RANK = 1e3 * TOL.null_space


def _reach_in_box(
    A_parts: Sequence[np.ndarray],
    b_parts: Sequence[np.ndarray],
    x_nom: np.ndarray,
    T: np.ndarray,
    F: np.ndarray,
    clip: float,
    hints: list | None = None,
) -> np.ndarray | None:
    """(n,) ``max |u_k|`` over ``{A x <= b, x = x_nom + T u, |u| <= clip, F x = F x_nom}``.

    ``A`` and ``b`` are given as parts stacked in order (``A_parts``, ``b_parts``): the
    rows in ``u`` are made from them block by block, never stacked in ``x``.
    ``clip >= 1`` keeps the LPs bounded while showing how far past the box
    ``|u| <= 1`` the polytope reaches. Returns None when that set is empty: an
    "infeasible" status is only believed after a phase-one LP finds a positive
    least violation.

    The LPs are solved in ``u`` (:func:`_axis_maxima`; ``hints``: its active sets,
    rows numbered from the ``2k`` slice rows, then ``A``); a direction whose answer
    does not verify is solved over every row (:func:`_reach_full`).
    """
    n = A_parts[0].shape[1]
    FT = F @ T  # the slice F x = F x_nom is F T u = 0
    unit = _UnitRows(np.vstack([FT, -FT]), np.zeros(2 * F.shape[0]), A_parts, b_parts, T, x_nom)
    if not unit.ok:  # a row of (almost) no extent in u: leave it to the full LP
        A, b = np.vstack(A_parts), np.concatenate(b_parts)
        return _reach_full(A, b, x_nom, T, F, clip, np.arange(n))
    inside = _reach_inside_unit_box(unit, 2 * F.shape[0], hints)
    if inside is not None:
        return inside
    rows = unit.table()
    values, _ = _axis_maxima(rows[0], rows[1], clip, 2 * F.shape[0], hints)
    values = np.maximum(values[:n], values[n:])  # nan stays nan
    reach = np.maximum(values, 0.0)
    todo = np.nonzero(np.isnan(values))[0]
    if todo.size:
        del rows, values
        A, b = np.vstack(A_parts), np.concatenate(b_parts)
        rest = _reach_full(A, b, x_nom, T, F, clip, todo)
        if rest is None:
            return None
        reach[todo] = rest[todo]
    return reach


def _reach_inside_unit_box(unit: _UnitRows, n_always: int, hints: list | None) -> np.ndarray | None:
    """``max |u_k|`` over ``{A u <= b}`` when a cheap LP proves that set inside ``|u| < 1``.

    Over the unit box only the rows that reach into it matter (``|a|_1 >= b``; the
    others hold at every point of it), typically a few percent of them. If the
    maxima over ``{A u <= b, |u| <= 1}`` are all below ``1 - TOL.enclosure_strict``,
    the convex set ``{A u <= b}`` cannot leave the box (a segment from a point inside
    to one outside would cross the box's boundary within the set), so these are
    its maxima over any larger box too. Otherwise (or with no verified LP answer)
    None: the caller solves over every row. ``hints`` are translated both ways.

    ``unit``: the rows ``A u <= b`` (unit rows), made block by block: only the rows
    that reach into the box are ever held.
    """
    m, n = unit.m, unit.n
    reach_in = np.empty(m, dtype=bool)
    kept_A, kept_b = [], []
    for r, A_r, b_r in unit.blocks():
        into = np.sum(np.abs(A_r), axis=1) * (1.0 + TOL.enclosure_prune) >= b_r
        into[: max(n_always - r.start, 0)] = True
        reach_in[r] = into
        kept_A.append(A_r[into])
        kept_b.append(b_r[into])
    idx = np.nonzero(reach_in)[0]
    if idx.shape[0] < n or idx.shape[0] == m:
        return None  # nothing to gain, or too few rows to bound the box
    A_in, b_in = np.vstack(kept_A), np.concatenate(kept_b)
    del kept_A, kept_b
    pos = np.full(m, -1)
    pos[idx] = np.arange(idx.shape[0])
    sub = [_renumber(h, pos) for h in hints] if hints is not None else None
    del pos
    values, _ = _axis_maxima(A_in, b_in, 1.0, n_always, sub)
    reach = np.maximum(values[:n], values[n:])
    if np.any(np.isnan(reach)) or not np.all(reach <= 1.0 - TOL.enclosure_strict):
        return None
    if hints is not None and sub is not None:
        hints[:] = [None if h is None else np.concatenate([idx[h[h >= 0]], h[h < 0]]) for h in sub]
    return np.maximum(reach, 0.0)


def _renumber(h, pos: np.ndarray):
    """Hint ``h`` (rows and codes, or a list of such) with its rows renumbered by ``pos``.

    Rows that ``pos`` drops (``-1``) leave the hint; codes (negative) stay.
    """
    if h is None:
        return None
    if isinstance(h, (list, tuple)):
        return [_renumber(x, pos) for x in h]
    rows, codes = h[h >= 0], h[h < 0]
    return np.concatenate([pos[rows[pos[rows] >= 0]], codes])


class _UnitRows:
    """The rows ``[head_A; A T] u <= [head_b; b - A x_nom]`` made unit (:func:`_unit_rows`).

    ``A`` and ``b`` come in parts stacked in order. The row norms are found in one
    pass (``ok``: the test of :func:`_unit_rows`); the unit rows are then made again
    block by block (:meth:`blocks`, the same numbers every time) or as one table
    (:meth:`table`), so the (m, n) table exists only when the caller needs it whole.
    """

    def __init__(
        self,
        head_A: np.ndarray,
        head_b: np.ndarray,
        A_parts: Sequence[np.ndarray],
        b_parts: Sequence[np.ndarray],
        T: np.ndarray,
        x_nom: np.ndarray,
    ) -> None:
        self.head_A, self.head_b = head_A, head_b
        self.parts = list(zip(A_parts, b_parts, strict=True))
        self.T, self.x_nom = T, x_nom
        self.n = T.shape[1]
        self.m = head_A.shape[0] + sum(P.shape[0] for P, _ in self.parts)
        self.norms = np.empty(self.m)
        self.b = np.empty(self.m)
        for r, A_r, b_r in self._raw():
            self.norms[r] = np.sqrt(np.einsum("ij,ij->i", A_r, A_r))
            self.b[r] = b_r
        self.ok = _norms_ok(self.norms, self.b)
        if self.ok:
            self.b /= self.norms

    def _raw(self):
        """(rows, A T block, b - A x_nom block) before scaling, head first."""
        h = self.head_A.shape[0]
        if h:
            yield slice(0, h), self.head_A, self.head_b
        at = h
        for P, q in self.parts:
            for r in row_blocks(P.shape[0]):
                k = r.stop - r.start
                yield slice(at, at + k), P[r] @ self.T, q[r] - P[r] @ self.x_nom
                at += k

    def blocks(self):
        """(rows, unit rows, right-hand sides) block by block."""
        for r, A_r, _ in self._raw():
            yield r, A_r / self.norms[r, None], self.b[r]

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        """All unit rows and right-hand sides: (m, n), (m,)."""
        Au = np.empty((self.m, self.n))
        for r, A_r, _ in self._raw():
            Au[r] = A_r
            Au[r] /= self.norms[r, None]
        return Au, self.b


def _reach_full(
    A: np.ndarray,
    b: np.ndarray,
    x_nom: np.ndarray,
    T: np.ndarray,
    F: np.ndarray,
    clip: float,
    axes: np.ndarray,
) -> np.ndarray | None:
    """:func:`_reach_in_box` on the axes ``axes`` by LPs over every row (others: nan).

    The clip rows bound every LP, so a status other than optimal (after the
    adapter's retries) means an empty set or no answer. Empty is believed only from
    a positive least violation (phase one); no answer is ``inf``, which keeps the box
    from being accepted (never a reach made up from a status), and which the caller
    reports as a solver failure if the search then does not close.
    """
    from safeplan.adapters.highs_ import ReusableLP

    # solved in u (x = x_nom + T u), where the clip is a variable bound: the slice's
    # box may be singular along the free directions, and its inverse would put
    # coefficients of 1e17 into the LP (which HiGHS refuses)
    n = A.shape[1]
    Au, bu = A @ T, b - A @ x_nom
    if F.shape[0]:
        FT = F @ T
        Au = np.vstack([Au, FT, -FT])
        bu = np.concatenate([bu, np.zeros(2 * F.shape[0])])
    lp = ReusableLP(Au, bu, np.full(n, -clip), np.full(n, clip))
    empty = None
    reach = np.full(n, np.nan)
    for k in axes:
        best = 0.0
        for sign in (1.0, -1.0):
            c = np.zeros(n)
            c[k] = sign
            ans = lp.maximize(c)
            if ans.status != "optimal":
                if empty is None:
                    eye = np.eye(n)
                    empty = (
                        _least_violation(
                            np.vstack([Au, eye, -eye]),
                            np.concatenate([bu, np.full(2 * n, clip)]),
                        )
                        > 0.0
                    )
                if empty:
                    return None  # proven: no pose of the box satisfies the walls
                best = np.inf  # no answer (seen on slices of near-singular boxes)
                continue
            best = max(best, ans.value)
        reach[k] = best
    return reach


def _norms_ok(norms: np.ndarray, b: np.ndarray) -> bool:
    """The test of :func:`_unit_rows` on the row norms."""
    if not (norms.size and np.all(np.isfinite(b)) and np.all(np.isfinite(norms))):
        return False
    return bool(np.all(norms > TOL.rowgen_min_norm * float(np.max(norms))))


def _unit_rows(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``A x <= b`` with every row scaled to unit norm.

    None when a row is tiny against the largest (``TOL.rowgen_min_norm``): such a row
    (a rounding residue of the free-direction projection, say) is all but ignored by
    the LP tolerances in its own scale, and made unit it would become a real wall.
    """
    m = A.shape[0]
    norms = np.empty(m)
    for r in row_blocks(m):
        norms[r] = np.sqrt(np.einsum("ij,ij->i", A[r], A[r]))
    if not _norms_ok(norms, b):
        return None
    return A / norms[:, None], b / norms


def _axis_maxima(
    A: np.ndarray,
    b: np.ndarray,
    bound: float,
    n_always: int = 0,
    hints: list | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``max u_k`` and ``max -u_k`` over ``{A u <= b, |u| <= bound}``, by certificates and rows.

    A direction with a hint (the constraints active at an earlier maximiser) is
    first tried by :func:`_certify`: the vertex of those constraints, kept when it
    is feasible and their multipliers are dual feasible (an optimality proof). The
    others are LPs over a subset of the rows: at first, per direction, the rows the
    ray from ``u = 0`` along it meets first, the hinted rows and the ``n_always``
    leading rows; then, while the optimum violates rows outside the subset, the
    most violated of them are added. The subset LP is a relaxation of the full one,
    so its maximum is never below the full maximum; once its maximiser satisfies
    every row (to ``TOL.rowgen_slack``) it is a maximiser of the full LP, and only then
    is the answer kept. Either way the answer is the full LP's (up to tolerances).

    Args:
        A: (m, n) rows of unit norm.
        b: (m,) right-hand sides.
        bound: ``|u_k| <= bound`` (column bounds).
        n_always: the leading rows that every subset holds.
        hints: per direction (2n), the active constraints found before (row indices;
            ``-1 - j`` codes ``u_j <= bound`` and ``-1 - n - j`` codes ``-u_j <= bound``),
            a list of such candidate sets, or None; replaced in place by the sets
            active at the new maximisers.

    Returns:
        (2n,) the maxima of ``u_0 .. u_{n-1}`` then of ``-u_0 .. -u_{n-1}``, nan where
        no verified optimum was found (an LP not optimal, or too many rounds); and the
        (2n, n) maximisers.
    """
    from safeplan.adapters.highs_ import ReusableLP

    m, n = A.shape
    C = np.vstack([np.eye(n), -np.eye(n)])
    slack = TOL.rowgen_slack * (1.0 + np.abs(b))
    values = np.full(2 * n, np.nan)
    X = np.full((2 * n, n), np.nan)
    old: list = list(hints) if hints is not None and len(hints) == 2 * n else [None] * (2 * n)
    old = [[] if h is None else list(h) if isinstance(h, (list, tuple)) else [h] for h in old]
    active: list = [None] * (2 * n)
    for j in range(max((len(h) for h in old), default=0)):  # the j-th candidate of each
        ks = [k for k in range(2 * n) if active[k] is None and len(old[k]) > j]
        square = [k for k in ks if old[k][j].shape == (n,)]
        got = _certify_square(A, b, slack, bound, C[square], [old[k][j] for k in square])
        if got is not None:
            ok, val, U = got
            for i in np.nonzero(ok)[0]:
                k = square[i]
                values[k], X[k], active[k] = val[i], U[i], old[k][j]
            ks = [k for k in ks if active[k] is None and k not in square]
        for k in ks:  # degenerate sets, or a singular one in the batch
            one = _certify(A, b, slack, bound, C[k], old[k][j])
            if one is not None:
                values[k], X[k], active[k] = one
    pending = [k for k in range(2 * n) if active[k] is None]
    if pending:
        chosen = np.zeros(m, dtype=bool)
        chosen[:n_always] = True
        for h in (h for hs in old for h in hs):
            chosen[h[(h >= 0) & (h < m)]] = True
        k_seed = min(_ROWGEN_SEED, m)
        if k_seed:
            chosen[_first_walls(A, b, pending, k_seed)] = True
        lower, upper = np.full(n, -bound), np.full(n, bound)
        for _ in range(_ROWGEN_ROUNDS):
            idx = np.nonzero(chosen)[0]
            lp = ReusableLP(A[idx], b[idx], lower, upper)
            add = np.zeros(m, dtype=bool)
            left = []
            for k in pending:
                ans = lp.maximize(C[k])
                if ans.status != "optimal":
                    continue  # left nan: the full LP decides
                excess = A @ ans.x - b - slack
                bad = np.nonzero((excess > 0.0) & ~chosen)[0]
                if not bad.size:
                    values[k], X[k] = ans.value, ans.x
                    active[k] = _active_set(excess + slack, b, ans.x, bound)
                    continue
                if bad.size > _ROWGEN_ADD:
                    bad = bad[np.argpartition(-excess[bad], _ROWGEN_ADD - 1)[:_ROWGEN_ADD]]
                add[bad] = True
                left.append(k)
            if not left:
                break
            chosen |= add
            pending = left
    if hints is not None:
        hints[:] = active
    return values, X


def _first_walls(A: np.ndarray, b: np.ndarray, pending: list, k_seed: int) -> np.ndarray:
    """Rows the rays ``u = s c`` meet first: the ``k_seed`` smallest ``b_i / (a_i . c)`` each.

    Over the rows with ``a_i . c > 0``, for the directions ``c = +-e_k`` numbered as
    in :func:`_axis_maxima` (``pending``). Row blocks keep only their ``k_seed``
    best candidates per direction, so no (m, directions) table is held.
    """
    n = A.shape[1]
    cols = np.asarray(pending)
    axis, sign = cols % n, np.where(cols < n, 1.0, -1.0)
    best_hit = np.full((0, cols.shape[0]), np.inf)
    best_row = np.zeros((0, cols.shape[0]), dtype=np.int64)
    for r in row_blocks(A.shape[0]):
        AC = A[r][:, axis] * sign  # a_i . c for the directions c = +-e_k
        hit = np.full(AC.shape, np.inf)
        np.divide(b[r, None], AC, out=hit, where=AC > TOL.zero)
        del AC
        rows = _smallest(hit, k_seed) + r.start
        hit = np.take_along_axis(hit, rows - r.start, axis=0)
        hit, rows = np.vstack([best_hit, hit]), np.vstack([best_row, rows])
        first = _smallest(hit, k_seed)
        best_hit = np.take_along_axis(hit, first, axis=0)
        best_row = np.take_along_axis(rows, first, axis=0)
    return best_row[np.isfinite(best_hit)]


def _smallest(X: np.ndarray, k: int) -> np.ndarray:
    """(min(k, rows), cols) row indices of the ``k`` smallest entries of each column of ``X``."""
    if X.shape[0] <= k:
        return np.broadcast_to(np.arange(X.shape[0])[:, None], X.shape).copy()
    return np.argpartition(X, k - 1, axis=0)[:k]


def _active_set(excess: np.ndarray, b: np.ndarray, u: np.ndarray, bound: float) -> np.ndarray:
    """Constraints (coded as in :func:`_axis_maxima`) tight at ``u``: a hint, not a proof."""
    n = u.shape[0]
    tight = 1e3 * TOL.rowgen_slack
    rows = np.nonzero(excess >= -tight * (1.0 + np.abs(b)))[0]
    hi = np.nonzero(u >= bound * (1.0 - tight))[0]
    lo = np.nonzero(u <= -bound * (1.0 - tight))[0]
    return np.concatenate([rows, -1 - hi, -1 - n - lo])


def _certify(
    A: np.ndarray,
    b: np.ndarray,
    slack: np.ndarray,
    bound: float,
    c: np.ndarray,
    act: np.ndarray,
) -> tuple[float, np.ndarray, np.ndarray] | None:
    """``max c . u`` over ``{A u <= b, |u| <= bound}`` when the constraints ``act`` are optimal.

    With ``N u <= r`` the constraints ``act``, ``u`` their vertex (``N u = r``) and
    ``y >= 0`` multipliers with ``N^T y = c``: if ``u`` is feasible then every
    feasible ``u'`` has ``c . u' = y . N u' <= y . r = c . u``, so ``u`` is a
    maximiser (weak duality). Returns ``(c . u, u, act)``, or None when a check fails
    (beyond ``slack`` for the rows, ``TOL.rowgen_slack`` for the multipliers).
    """
    m, n = A.shape
    rows = act[(act >= 0) & (act < m)]
    code = -1 - act[(act < 0) & (act >= -2 * n)]
    E = np.vstack([np.eye(n), -np.eye(n)])
    N = np.vstack([A[rows], E[code]])
    r = np.concatenate([b[rows], np.full(code.shape[0], bound)])
    if N.shape[0] < 1:
        return None
    try:
        if N.shape[0] == n:
            y = np.linalg.solve(N.T, c)
            u = np.linalg.solve(N, r)
        else:  # a degenerate vertex (or a face): multipliers by nonnegative least squares
            from scipy.optimize import nnls

            y = nnls(N.T, c)[0]
            u = np.linalg.lstsq(N, r, rcond=None)[0]
    except (np.linalg.LinAlgError, RuntimeError, ValueError):
        return None
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(u))):
        return None
    tol_y = TOL.rowgen_slack * (1.0 + float(np.max(np.abs(y))))
    if np.any(y < -tol_y) or np.max(np.abs(N.T @ y - c)) > tol_y:
        return None  # not dual feasible
    tight = np.concatenate([slack[rows], np.full(code.shape[0], TOL.rowgen_slack * (1.0 + bound))])
    on = y > tol_y
    if np.any(np.abs(N[on] @ u - r[on]) > tight[on]):
        return None  # not complementary
    if np.any(A @ u - b > slack) or np.any(np.abs(u) > bound + TOL.rowgen_slack * (1.0 + bound)):
        return None  # not feasible
    return float(c @ u), u, act


def _certify_square(
    A: np.ndarray,
    b: np.ndarray,
    slack: np.ndarray,
    bound: float,
    C: np.ndarray,
    acts: list,
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """:func:`_certify` for many directions ``C`` (K, n) at once, each with n constraints.

    Returns which are proven, their maxima and maximisers; None when a set is
    singular (then :func:`_certify` decides one by one).
    """
    m, n = A.shape
    K = C.shape[0]
    if not K:
        return np.zeros(0, dtype=bool), np.zeros(0), np.zeros((0, n))
    H = np.array(acts, dtype=np.int64).reshape(K, n)
    valid = np.all((H < m) & (H >= -2 * n), axis=1)
    H = np.where(valid[:, None], H, 0)
    is_row = H >= 0
    at = np.where(is_row, H, 0)
    code = np.where(is_row, 0, -1 - H)  # -1 - j: u_j <= bound, -1 - n - j: -u_j <= bound
    E = np.vstack([np.eye(n), -np.eye(n)])
    N = np.where(is_row[:, :, None], A[at], E[code])  # (K, n, n): rows of [A; I; -I]
    r = np.where(is_row, b[at], bound)
    tight = np.where(is_row, slack[at], TOL.rowgen_slack * (1.0 + bound))
    try:
        y = np.linalg.solve(np.swapaxes(N, 1, 2), C[:, :, None])[:, :, 0]
        U = np.linalg.solve(N, r[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        return None
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.all(np.isfinite(y), axis=1) & np.all(np.isfinite(U), axis=1)
        tol_y = TOL.rowgen_slack * (1.0 + np.max(np.abs(y), axis=1))
        dual = np.all(y >= -tol_y[:, None], axis=1) & (
            np.max(np.abs(np.einsum("kji,kj->ki", N, y) - C), axis=1) <= tol_y
        )
        on = y > tol_y[:, None]
        resid = np.abs(np.einsum("kij,kj->ki", N, U) - r)
        comp = np.all((resid <= tight) | ~on, axis=1)
        Ut = np.ascontiguousarray(U.T)
        primal = np.all(np.abs(U) <= bound + TOL.rowgen_slack * (1.0 + bound), axis=1)
        for blk in row_blocks(m):  # A u - (b + slack) <= 0 for every row, block by block
            excess = A[blk] @ Ut - (b[blk] + slack[blk])[:, None]
            primal &= np.all(excess <= 0.0, axis=0)
    ok = valid & finite & dual & comp & primal
    return ok, np.einsum("ki,ki->k", C, U), U


def _least_violation(A: np.ndarray, b: np.ndarray) -> float:
    """Phase one: the smallest uniform slack ``s`` with ``A x <= b + s |a|``; 0 if unknown."""
    from safeplan.adapters.highs_ import ReusableLP

    norms = np.linalg.norm(A, axis=1)
    big = 1e3 * (1.0 + float(np.max(np.abs(b))))
    n = A.shape[1]
    lp = ReusableLP(
        np.hstack([A, -norms[:, None]]),
        b,
        np.concatenate([np.full(n, -np.inf), [-big]]),
        np.concatenate([np.full(n, np.inf), [big]]),
    )
    c = np.zeros(n + 1)
    c[-1] = -1.0
    ans = lp.maximize(c)  # maximise -s
    if ans.status != "optimal":
        return 0.0  # not a proof of emptiness
    s = -ans.value
    return s if s > TOL.lp_feasibility * (1.0 + float(np.max(np.abs(b)))) else 0.0


def _initial_box(
    P1: PosePolytope,
    batches: Sequence[FeatureBatch],
    chart: Chart,
    length_scale: float,
    F: np.ndarray,
    side: np.ndarray | None = None,
    hints: list | None = None,
    T0: np.ndarray | None = None,
    within: np.ndarray | None = None,
    unit: bool = False,
) -> tuple[np.ndarray, np.ndarray | None]:
    """A first trust region hugging the first-order polytope, else one from the bounds.

    The box's axes are the columns of ``T0`` (default :func:`_centroid_basis`),
    scaled to the polytope's extents along them. ``unit``: ``T0`` is a slab basis
    whose slabs were measured on the polytope's vertices (:func:`_slab_basis`), so
    its extents are 1 along every axis by construction and need no LP. ``within``:
    a box ``x_nom + within u``, ``|u| <= 1``, known to hold the polytope (only the
    rows that reach into it take part in the LPs).

    Returns:
        The trust region, and a box ``x_nom + T_fo u`` (``|u|_inf <= 1``) proven to
        hold the first-order polytope's slice orthogonal to the free directions
        (None when the extents had no LP answer).

    ``side`` (the rows' +1 upper / -1 lower walls, :class:`RowStack`) lets the
    extents be found by row generation (:func:`_first_order_reach`) when that
    gives the answer of the LPs over every row; ``hints`` then receives its active
    sets (:func:`_axis_maxima`).
    """
    n = chart.dim
    rot = list(chart.angular_axes)
    T0 = _centroid_basis(batches, chart) if T0 is None else T0
    Ti = np.linalg.inv(T0)  # u = Ti xi
    reach = None
    if unit:
        reach = np.full(n, 1.0 + TOL.enclosure_vertex_pad)
    elif side is not None and not F.shape[0]:
        reach = _first_order_reach(P1, T0, side, hints, within)
    if reach is None:
        try:
            if not P1.is_empty:
                C = np.vstack([Ti, -Ti])
                if F.shape[0]:
                    C = C - (C @ F.T) @ F  # extents in the slice orthogonal to the free directions
                s = P1.support(C, method="lp") - C @ P1.x_nominal
                reach = np.maximum(s[:n], s[n:])
        except SafeplanError:  # empty or unbounded first-order polytope: start from the bounds
            reach = None
    if reach is not None and np.all(np.isfinite(reach)):
        reach = reach + TOL.enclosure_floor * (1.0 + np.max(reach))
        return T0 * (_FIRST_BOX * reach)[None, :], T0 * reach[None, :]
    lin: list[float] = []
    ang: list[float] = []
    for b in batches:
        for name, e in zip(b.model.sense, b.eps.T, strict=True):
            (ang if name.startswith(("tilt", "alpha", "beta")) else lin).append(float(np.max(e)))
    lin_m = max(lin, default=0.0)
    ang_rad = max(max(ang, default=0.0), lin_m / max(length_scale, TOL.zero))
    h = np.full(n, 4.0 * lin_m)
    h[rot] = 4.0 * ang_rad
    return T0 * h[None, :], None


def _centroid_basis(batches: Sequence[FeatureBatch], chart: Chart) -> np.ndarray:
    """Box axes with rotations taken about the centroid ``c`` of the sensed points.

    With ``u_t = dt + w x (c - t_nom)`` (the displacement of the material point at
    ``c``) translation and rotation decouple, so a box in ``(u_t, w)`` fits the
    polytope far better than one in ``(dt, w)`` about the object origin.
    """
    n = chart.dim
    c = np.mean(np.vstack([b.data["p"] for b in batches]), axis=0) - chart.nominal.position
    Ti = np.eye(n)  # u = Ti xi
    if chart.name == "se2":
        Ti[:2, 2] = [-c[1], c[0]]
    else:
        Ti[:3, 3:] = -np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
    return np.linalg.inv(Ti)


def _paired(A: np.ndarray, side: np.ndarray) -> bool:
    """Every upper wall of ``A`` has its exact opposite (``side``: +1 upper, -1 lower)."""
    return side.shape[0] == A.shape[0] and np.array_equal(A[side > 0], -A[side < 0])


def _slab_basis(
    P1: PosePolytope, side: np.ndarray, T: np.ndarray | None
) -> tuple[np.ndarray | None, bool]:
    """Box axes cut by the n first-order slabs that enclose the smallest parallelepiped.

    Each pair of opposite walls is a slab ``|a . xi| <= h`` about the nominal, ``h``
    the polytope's extent along ``a``: from its vertices when it has few walls
    (qhull, unchecked: the axes are a heuristic, the search proves the result),
    else bounded by the wall distances and by the box ``T`` that holds it. The n
    slabs of largest ``|det|`` of their rows ``a / h`` (chosen greedily by a
    column-pivoted QR) bound a parallelepiped that holds the polytope and follows
    its shape, whatever the coupling of its axes.

    Returns:
        The axes (None when the walls are not in opposite pairs, do not span the
        space, or neither vertices nor ``T`` are at hand) and whether ``h`` came
        from the vertices.
    """
    A, b, x0 = P1.A, P1.b, P1.x_nominal
    n = A.shape[1]
    if not _paired(A, side):
        return None, False
    N = A[side > 0]
    V = None
    if N.shape[0] <= _SLAB_EXACT_ROWS:
        try:
            V = P1.unchecked_vertices()
        except SafeplanError:
            V = None
    exact = V is not None and V.shape[0] > n
    if exact:
        s = (V - x0) @ N.T
        h = np.maximum(np.abs(s.max(axis=0)), np.abs(s.min(axis=0)))
    elif T is not None:
        d = b - A @ x0
        h = np.minimum(
            np.maximum(np.abs(d[side > 0]), np.abs(d[side < 0])), np.sum(np.abs(N @ T), axis=1)
        )
    else:
        return None, False
    ok = h > 0.0
    if np.count_nonzero(ok) < n:
        return None, exact
    M = N[ok] / h[ok, None]
    piv, diag = _greedy_rows(M, n)
    if not diag[n - 1] > _FULL_RANK * max(float(diag[0]), 1.0):
        return None, exact
    return np.linalg.inv(M[piv]), exact


def _greedy_rows(M: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``n`` rows a column-pivoted QR of ``M.T`` picks first, and its diagonal.

    Each step takes the row of largest norm orthogonal to those taken (Businger and
    Golub's pivoting, which greedily maximises ``|det|`` of the rows taken); for a
    handful of steps over thousands of rows this is far cheaper than LAPACK's
    factorisation of the whole matrix.
    """
    R = np.array(M, dtype=float)
    piv = np.empty(n, dtype=int)
    diag = np.zeros(n)
    for k in range(n):
        norms = np.einsum("ij,ij->i", R, R)
        norms[piv[:k]] = -1.0
        j = int(np.argmax(norms))
        piv[k], diag[k] = j, np.sqrt(max(norms[j], 0.0))
        if diag[k] == 0.0:
            break
        q = R[j] / diag[k]
        R -= np.outer(R @ q, q)
        R -= np.outer(R @ q, q)  # once more, for orthogonality to rounding
    return piv, diag


def _first_order_reach(
    P1: PosePolytope,
    T0: np.ndarray,
    side: np.ndarray,
    hints: list | None = None,
    within: np.ndarray | None = None,
) -> np.ndarray | None:
    """(n,) ``max |u_k|`` over the first-order polytope, ``x = x_nom + T0 u``, by row generation.

    With ``within`` (a box ``x_nom + within v``, ``|v| <= 1``, proven to hold the
    polytope) the LPs take only the rows that reach into that box, plus the box's
    own walls: that set is the polytope itself, the other rows holding all over it.

    The answer of ``P1.support(+-T0^-1)`` (LPs over every row) when that is sure to
    be an LP answer, else None (the caller asks ``P1``): every wall has its exact
    opposite and ``A`` has clearly full rank (``P1`` has no free direction, which
    ``support`` would refuse), every LP verifies (:func:`_axis_maxima`) with its
    artificial bounds ``|v| < _ROWGEN_FREE_BOUND`` inactive (so they cut nothing
    off), and the nominal pose or a maximiser lies in ``P1`` to well within the
    Chebyshev test's slack (so ``P1.is_empty`` is False).
    """
    A, b, x0 = P1.A, P1.b, P1.x_nominal
    n = A.shape[1]
    if not _paired(A, side):
        return None
    # singular values through the Gram matrix: its eigenvalues are good to ~1e-16 of
    # the largest, which resolves s_min far above PosePolytope's TOL.null_space test
    ev = np.linalg.eigvalsh(A.T @ A)
    s_min, s_max = float(np.sqrt(max(ev[0], 0.0))), float(np.sqrt(max(ev[-1], 0.0)))
    if not s_min > _FULL_RANK * max(s_max, 1.0):
        return None
    if within is not None:
        Wi = np.linalg.inv(within) @ T0  # v = Wi u
        into = np.zeros(A.shape[0], dtype=bool)
        for r in row_blocks(A.shape[0]):
            bu_r = b[r] - A[r] @ x0
            into[r] = np.sum(np.abs(A[r] @ within), axis=1) * (1.0 + TOL.enclosure_prune) >= bu_r
        Ak, bk = A[into], b[into]
        Au, bu = np.vstack([Ak @ T0, Wi, -Wi]), np.concatenate([bk - Ak @ x0, np.ones(2 * n)])
        rows = _unit_rows(Au, bu)
    else:
        unit = _UnitRows(np.zeros((0, n)), np.zeros(0), (A,), (b,), T0, x0)
        rows = unit.table() if unit.ok else None
    if rows is None:
        return None
    scale = float(np.median(rows[1]))  # v = u / scale is of order one in the polytope
    if not (np.isfinite(scale) and scale > 0.0):
        return None
    values, X = _axis_maxima(rows[0], rows[1] / scale, _ROWGEN_FREE_BOUND, 0, hints)
    if within is not None and hints is not None:
        # the active sets number the kept rows, then the box's: back to P1's rows (the
        # box's walls, not P1's, are dropped from them)
        keep = np.nonzero(into)[0]
        hints[:] = [
            None
            if h is None
            else np.concatenate([keep[h[(h >= 0) & (h < keep.shape[0])]], h[h < 0]])
            for h in hints
        ]
    if np.any(np.isnan(values)) or np.max(np.abs(X)) >= 0.5 * _ROWGEN_FREE_BOUND:
        return None
    if not P1.contains(x0, tol=0.0):
        # the Chebyshev radius is at least -(largest violation / row norm) of any point
        x = x0 + T0 @ (scale * X[0])
        worst = np.max((A @ x - b) / np.sqrt(np.einsum("ij,ij->i", A, A)))
        if not worst <= 0.5 * TOL.lp_feasibility * (1.0 + float(np.max(np.abs(b)))):
            return None
    return scale * np.maximum(values[:n], values[n:])


def _hold_first_order(
    G: np.ndarray,
    b: np.ndarray,
    A1: np.ndarray,
    b1: np.ndarray,
    kept: np.ndarray,
    x_nom: np.ndarray,
    T_fo: np.ndarray,
) -> np.ndarray:
    """Right-hand sides of the nominal rows ``G x <= b`` moved out to hold the first-order polytope.

    Nominal row j is close to its first-order row ``A1_j x <= b1_j`` (first-order
    row ``kept[j]``: ``A1`` and ``b1`` are the first-order rows, indexed here). On the
    first-order polytope, which lies in ``x_nom + T_fo u`` (``|u|_inf <= 1``),
    ``G_j . x = A1_j . x + d_j . x <= b1_j + d_j . x_nom + sum_k |d_j . T_fo_k|`` with
    ``d_j = G_j - A1_j`` (both orthogonal to the free directions). Moving a wall out
    loses no consistent pose, and the difference ``d_j`` is of second order, so the
    walls hardly move; the trust-region search still proves the moved polytope
    inside its box.
    """
    out = np.empty(G.shape[0])
    for r in row_blocks(G.shape[0]):  # in row blocks: no (m, n) temporaries
        k = kept[r]
        d = G[r] - A1[k]
        reach = b1[k] + d @ x_nom + np.sum(np.abs(d @ T_fo), axis=1)
        reach = reach + TOL.enclosure_round * (np.abs(reach) + np.abs(b1[k]))
        out[r] = np.maximum(b[r], reach)
    return out


def _with_nominal_rows(hints: list, kept: np.ndarray, m_first: int) -> list:
    """Hints of LPs over the first-order rows, for LPs over them and the nominal rows.

    Each active set is offered as it is and with its walls replaced by their nominal
    rows (row ``m_first + j`` of ``[A; G]`` belongs to first-order row ``kept[j]``).
    """
    pos = np.full(m_first, -1)
    pos[kept] = np.arange(kept.shape[0])
    out: list[list | None] = []
    for h in hints:
        if h is None:
            out.append(None)
            continue
        g = pos[h[(h >= 0) & (h < m_first)]]
        out.append([h, np.concatenate([m_first + g[g >= 0], h[h < 0]])])
    return out


def _search(
    stack: RowStack,
    batches: Sequence[FeatureBatch],
    chart: Chart,
    A: np.ndarray,
    b0: np.ndarray,
    F: np.ndarray,
    T: np.ndarray,
    hints: list,
    hold: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[_Try | None, _Try | None, bool]:
    """The trust-region search from box ``T``.

    ``hold`` (the first-order right-hand sides and a box holding the first-order
    polytope, see :func:`_hold_first_order`) moves the nominal rows out so that the
    result holds the first-order polytope.

    Returns:
        The accepted try (or None), the last try, and whether some reach had no LP
        answer (``inf``: that box was not accepted, but nothing was proven either).
    """
    x_nom = chart.x_nominal
    space = "se2" if chart.name == "se2" else "se3"
    best: _Try | None = None
    last: _Try | None = None
    unknown = False
    # Fixed-point search: B <- (1 + fit) bbox(P(B)). Larger boxes only loosen the
    # walls, so from a box hugging the first-order polytope the sequence climbs to
    # the smallest box that holds its own widened polytope, then shrinks onto it.
    for it in range(TOL.enclosure_iters):
        box = _slice_box(T, F, space)
        if box.rot_max > TOL.enclosure_max_rotation:
            break
        sur = surrogates(stack, batches, chart, box)
        W = widening(stack, batches, chart, box, sur)
        G, b_nom, kept = nominal_rows(stack, sur, x_nom, F)
        del sur  # (m, n) gradients: not needed past the walls
        if hold is not None:
            b_nom = _hold_first_order(G, b_nom, A, hold[0], kept, x_nom, hold[1])
        if last is None:  # hints of the first-order LPs: try the nominal rows of their walls
            hints = _with_nominal_rows(hints, kept, A.shape[0])
        reach = _reach_in_box(
            (A, G),
            (b0 + W, b_nom),
            x_nom,
            T,
            F,
            TOL.enclosure_clip,
            hints,
        )
        # only an accepted try keeps its nominal rows (the caller reads them from it)
        last = _Try(T, W, reach)
        unknown = unknown or (reach is not None and bool(np.any(np.isinf(reach))))
        if reach is None:
            # no consistent pose in B; a larger box would only loosen the walls
            break
        inside = bool(np.all(reach <= 1.0 - TOL.enclosure_strict))
        if inside:
            best = last = _Try(T, W, reach, G, b_nom, kept)
        del G, b_nom, kept
        if inside:
            # the first box hugs the first-order polytope (_FIRST_BOX): when it already
            # holds its own widened polytope, shrinking onto it would gain little
            near = TOL.enclosure_first_accept if it == 0 else TOL.enclosure_converged
            flat = reach <= TOL.enclosure_floor  # axes in the free directions
            if np.all((reach >= 1.0 - near) | flat):
                break
        elif best is not None:
            break  # the last shrink went too far: keep the box before it
        fit = TOL.enclosure_shrink if inside else TOL.enclosure_fit
        scale = reach * (1.0 + fit) + TOL.enclosure_floor
        if not inside:
            # past the clip the reach is unknown: grow those axes by the clip
            scale = np.where(reach >= TOL.enclosure_clip, TOL.enclosure_clip, scale)
        # an axis the slice leaves no extent along (it lies in the free directions) keeps
        # its length: scaled to nothing it would make the box singular for the LPs
        scale = np.where(reach > TOL.enclosure_floor, scale, 1.0)
        T = T * scale[None, :]
    return best, last, unknown


def guaranteed_polytope(
    batches: Sequence[FeatureBatch],
    chart: Chart,
    length_scale: float,
    first_order: PosePolytope,
    stack: RowStack,
    F: np.ndarray,
) -> PosePolytope:
    """The guaranteed polytope in ``chart`` (``"local"`` or ``"se2"``); see the module docstring.

    Args:
        batches: the features, by kind.
        chart: the local (or se2) chart at the nominal pose.
        length_scale: object radius (shapes the trust region).
        first_order: the first-order polytope of the same rows (projected orthogonal
            to the free directions).
        stack: the rows (see :func:`stack_rows`).
        F: (k, n) orthonormal chart-coordinate basis of the free directions.

    Raises:
        EnclosureError: the trust-region iteration does not close (errors too large
            for the geometry); names the feature whose remainder grows fastest.
        InconsistentDataError: no pose in the trust region satisfies every datum.
        SolverError: the search did not close and some LP on the way gave no answer.
    """
    A = first_order.A
    x_nom = chart.x_nominal
    # on the slice F (x - x_nom) = 0 the projected rows differ from the linearised ones
    # by a constant (zero in the local chart, where x_nom = 0)
    b0 = stack.b - (stack.A @ F.T) @ (F @ x_nom) if F.shape[0] else stack.b
    # two first boxes: cut by the first-order slabs, and about the sensed points'
    # centroid; the better is searched from first, the other if it cannot close
    side = stack.side
    free = bool(F.shape[0])
    slab, exact = _slab_basis(first_order, side, None) if not free else (None, False)
    T_fo: np.ndarray | None = None  # a box proven to hold the first-order polytope
    if slab is not None:  # extents from the vertices: the slab box is the tighter
        bases: list[np.ndarray | tuple[np.ndarray, list] | None] = [slab, None]
    else:  # many walls: the slabs bounded by the centroid box; the smaller box first
        hints_c: list = []
        T_c, T_fo = _initial_box(first_order, batches, chart, length_scale, F, side, hints_c)
        slab, _ = _slab_basis(first_order, side, T_c) if not free else (None, False)
        bases = [(T_c, hints_c)]
        if slab is not None:
            hints_s: list = []
            T_s, T_fo_s = _initial_box(
                first_order, batches, chart, length_scale, F, side, hints_s, slab, T_fo
            )
            T_fo = T_fo if T_fo is not None else T_fo_s
            smaller = abs(np.linalg.det(T_s)) < abs(np.linalg.det(T_c))
            bases.insert(0 if smaller else 1, (T_s, hints_s))
    no_answer = False
    for k, basis in enumerate(bases):
        if isinstance(basis, tuple):
            T, hints = basis
        else:
            hints = []  # active sets of the last LPs: the next ones start from them
            T, T_fo_b = _initial_box(
                first_order,
                batches,
                chart,
                length_scale,
                F,
                side,
                hints,
                basis,
                T_fo,
                unit=exact and basis is slab,
            )
            T_fo = T_fo if T_fo is not None else T_fo_b
        hold = None if T_fo is None else (first_order.b, T_fo)
        best, last, unknown = _search(stack, batches, chart, A, b0, F, T, hints, hold)
        if best is not None:
            break
        if last is not None and last.reach is None:
            raise _inconsistent(last.T, chart)
        no_answer = no_answer or unknown
        if k + 1 == len(bases):
            if no_answer:  # the search may have failed for want of an LP answer
                raise SolverError(
                    "the LP solver gave no answer for the reach of the guaranteed pose "
                    "polytope in its trust region (after retries), and the trust-region "
                    "search did not close: no verdict is given"
                )
            raise _not_closing(stack, batches, chart, last.T if last is not None else T, F)
    assert best is not None
    assert best.G is not None and best.b_nom is not None and best.kept is not None  # set by _search
    G, b_nom, kept, W, T = best.G, best.b_nom, best.kept, best.W, best.T
    del last, bases, best
    # [A; G] filled in place, and G let go before the row table is made: the peak of
    # this step is one table A of the result over its inputs
    m1 = A.shape[0]
    AG = np.empty((m1 + G.shape[0], A.shape[1]))
    AG[:m1], AG[m1:] = A, G
    del G
    return PosePolytope(
        frozen(AG),
        frozen(np.concatenate([b0 + W, b_nom])),
        first_order.x_nominal,
        chart.name,
        RowTable.concatenate([stack.rows, stack.rows.take(kept)]),
        chart.axis_names,
        guarantee="rigorous",
        trust_region=T.copy(),
        widening=W.copy(),
    )


def describe_trust_region(T: np.ndarray, chart_name: str) -> str:
    """``+-X mm / +-Y deg``: the largest translation and rotation half-widths of a trust region."""
    h = np.sum(np.abs(T), axis=1)
    rot = [2] if chart_name == "se2" else [3, 4, 5]
    lin = [k for k in range(h.shape[0]) if k not in rot]
    return f"+-{1e3 * float(np.max(h[lin])):.3g} mm / +-{float(np.degrees(np.max(h[rot]))):.3g} deg"


def _describe_box(T: np.ndarray, chart: Chart) -> str:
    return f"{describe_trust_region(T, chart.name)} about the nominal pose"


def _slice_box(T: np.ndarray, F: np.ndarray, space: str) -> Box:
    """The box ``x_nom + T u`` as the remainders see it: flattened along the free directions.

    The guarantee covers the slice ``F (x - x_nom) = 0`` (docs/theory.md), so each
    remainder need only hold over the box's part in it, which lies in
    ``{x_nom + (I - F^T F) T u}``: moving along a free direction (a cylinder's spin)
    widens no wall.
    """
    if F.shape[0]:
        T = T - F.T @ (F @ T)
    return Box(T, space)


def _not_closing(
    stack: RowStack, batches, chart: Chart, T: np.ndarray, F: np.ndarray | None = None
) -> EnclosureError:
    space = "se2" if chart.name == "se2" else "se3"
    F = np.zeros((0, T.shape[0])) if F is None else F
    box = _slice_box(T, F, space)
    if box.rot_max > TOL.enclosure_max_rotation:
        box = _slice_box(T * (TOL.enclosure_max_rotation / box.rot_max), F, space)
    _, U = row_intervals(stack, batches, chart, box)
    grow = (U - stack.eps) / stack.eps
    k = int(np.argmax(grow))
    feat = int(stack.rows.feature[k])
    var = str(stack.rows.variable[k])
    return EnclosureError(
        "the guaranteed pose bounds do not close: the sensing errors are too large for "
        f"the object's geometry (over a trust region of {_describe_box(box.T, chart)}, "
        f"feature {feat}'s remainder grows fastest: its {var!r} wall widens by "
        f"{grow[k]:.3g} times its bound). Reduce the error bounds, sense more features, "
        "or ask for the first-order polytope (--method first-order), which is not guaranteed",
        feature=feat,
    )


def _inconsistent(T: np.ndarray, chart: Chart) -> InconsistentDataError:
    """The widened walls and the trust region admit no pose (a proof by phase-one LP)."""
    return InconsistentDataError(
        "the sensed data are inconsistent: no pose within "
        f"{_describe_box(T, chart)} satisfies every datum (guaranteed bounds)"
    )
