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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from safeplan.errors import EnclosureError, InconsistentDataError, SafeplanError
from safeplan.pose.charts import Chart
from safeplan.pose.constraints import batch_rows
from safeplan.pose.features import FeatureBatch
from safeplan.pose.polytope import PosePolytope, RowTable
from safeplan.pose.taylor import Box
from safeplan.tolerances import TOL

__all__ = ["RowStack", "describe_trust_region", "guaranteed_polytope", "stack_rows"]


@dataclass(frozen=True, eq=False)
class RowStack:
    """The first-order walls of every feature, in feature order, with what made them.

    Attributes:
        A: (m, n) unit normals (before the free-direction projection).
        b: (m,) right-hand sides of the first-order polytope.
        rows: row origins.
        reach_unit: (m,) ``n_j . J_j``: row units per unit of the sense variable.
        eps: (m,) the sense variable's bound.
        y_xi: (m, n) chart deviation of the row's projected pose from the nominal.
        batch: (m,) index of the row's batch; ``member`` (m,) its feature within the
            batch; ``var`` (m,) its sense variable; ``side`` (m,) +1 upper, -1 lower wall.
    """

    A: np.ndarray
    b: np.ndarray
    rows: RowTable
    reach_unit: np.ndarray
    eps: np.ndarray
    y_xi: np.ndarray
    batch: np.ndarray
    member: np.ndarray
    var: np.ndarray
    side: np.ndarray


def stack_rows(batches: Sequence[FeatureBatch], projected, chart: Chart) -> RowStack:
    """Stack the first-order walls of every batch (upper walls of a feature, then lower)."""
    parts: dict[str, list] = {k: [] for k in ("A", "b", "reach", "eps", "y", "bi", "i", "j", "s")}
    tables = []
    x_nom = chart.x_nominal
    for bi, (batch, (R_y, t_y)) in enumerate(zip(batches, projected, strict=True)):
        N, reach_unit, x_y = batch_rows(batch, chart, R_y, t_y)
        k, m, n = N.shape
        centre = np.einsum("kmn,kn->km", N, x_y)
        reach = reach_unit * batch.eps
        parts["A"].append(np.concatenate([N, -N], axis=1).reshape(-1, n))
        parts["b"].append(np.concatenate([centre + reach, reach - centre], axis=1).reshape(-1))
        parts["reach"].append(np.tile(reach_unit, (1, 2)).reshape(-1))
        parts["eps"].append(np.tile(batch.eps, (1, 2)).reshape(-1))
        parts["y"].append(np.repeat(x_y - x_nom, 2 * m, axis=0))
        parts["bi"].append(np.full(2 * m * k, bi))
        parts["i"].append(np.repeat(np.arange(k), 2 * m))
        parts["j"].append(np.tile(np.concatenate([np.arange(m)] * 2), k))
        parts["s"].append(np.tile(np.repeat([1, -1], m), k))
        tables.append(
            RowTable(
                np.repeat(batch.indices, 2 * m),
                np.tile(np.array(batch.model.sense), 2 * k),
                np.tile(np.repeat([1, -1], m), k),
            )
        )
    rows = RowTable.concatenate(tables)
    order = np.argsort(rows.feature, kind="stable")  # rows in feature order

    def cat(key: str) -> np.ndarray:
        return np.concatenate(parts[key])[order]

    return RowStack(
        np.vstack(parts["A"])[order],
        cat("b"),
        rows.take(order),
        cat("reach"),
        cat("eps"),
        np.vstack(parts["y"])[order],
        cat("bi"),
        cat("i"),
        cat("j"),
        cat("s"),
    )


# ---------------------------------------------------------------------- widening
def surrogates(
    stack: RowStack, batches: Sequence[FeatureBatch], chart: Chart, box: Box
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per row: the Taylor model ``(c, g, M)`` of its sense variable's surrogate, ``lo``, ``hi``."""
    nom = chart.nominal
    m_rows, n = stack.A.shape
    c = np.empty(m_rows)
    g = np.empty((m_rows, n))
    M = np.empty(m_rows)
    lo = np.empty(m_rows)
    hi = np.empty(m_rows)
    for bi, batch in enumerate(batches):
        models, lo_b, hi_b = batch.model.enclosure(
            batch.data, batch.eps, nom.rotation, nom.position, box
        )
        sel = np.nonzero(stack.batch == bi)[0]
        i, j = stack.member[sel], stack.var[sel]
        cb = np.stack([s.c for s in models], 1)
        gb = np.stack([s.g for s in models], 1)
        Mb = np.stack([s.M for s in models], 1)
        c[sel], g[sel], M[sel] = cb[i, j], gb[i, j], Mb[i, j]
        lo[sel], hi[sel] = lo_b[i, j], hi_b[i, j]
    return c, g, M, lo, hi


def row_intervals(
    stack: RowStack, batches: Sequence[FeatureBatch], chart: Chart, box: Box, sur=None
) -> tuple[np.ndarray, np.ndarray]:
    """Guaranteed range ``[L, U]`` of ``a . (x - y)`` (sense units) per row over ``box``.

    Every exactly consistent pose in ``box`` has ``L <= a . (x - y) <= U`` for each
    row's sense-unit gradient ``a`` (row j of ``J^-1`` at the feature's ``y``).
    """
    c, g, M, lo, hi = sur if sur is not None else surrogates(stack, batches, chart, box)
    a = stack.A / stack.reach_unit[:, None]  # sense-unit gradient, signed by the wall
    a = a * stack.side[:, None]
    gg = np.sum(g * g, axis=1)
    lam = np.where(gg > 0.0, np.sum(a * g, axis=1) / np.where(gg > 0.0, gg, 1.0), 0.0)
    mismatch = box.sup_linear(a - lam[:, None] * g)
    C = -np.sum(a * stack.y_xi, axis=1) - lam * c
    spread = np.abs(lam) * M + mismatch
    U = np.maximum(lam * lo, lam * hi) + C + spread
    L = np.minimum(lam * lo, lam * hi) + C - spread
    # floating-point rounding of the few operations above
    pad = TOL.enclosure_round * (np.abs(U) + np.abs(L) + stack.eps)
    return L - pad, U + pad


def nominal_rows(
    stack: RowStack, sur, x_nom: np.ndarray, F: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Walls of the surrogates linearised at the nominal: ``lo - M <= c + g . xi <= hi + M``.

    One unit row per first-order row (upper walls bound from above, lower from
    below), projected orthogonal to the free directions like the first-order rows.
    Returns the rows, their right-hand sides and the first-order rows they belong to.
    """
    c, g, M, lo, hi = sur
    G = g * stack.side[:, None]
    rhs = np.where(stack.side > 0, hi + M - c, c + M - lo)
    rhs = rhs + TOL.enclosure_round * (np.abs(rhs) + np.abs(c) + stack.eps)
    norm = np.linalg.norm(G, axis=1)
    keep = norm > TOL.zero
    G, rhs = G[keep] / norm[keep, None], rhs[keep] / norm[keep]
    b = rhs + G @ x_nom
    if F.shape[0]:
        b = b - (G @ F.T) @ (F @ x_nom)
        G = G - (G @ F.T) @ F
    return G, b, np.nonzero(keep)[0]


def widening(
    stack: RowStack, batches: Sequence[FeatureBatch], chart: Chart, box: Box, sur=None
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


def _slice_rows(A, b, x_nom, F):
    """Append ``F x = F x_nom`` (the slice orthogonal to the free directions) as two rows each."""
    if not F.shape[0]:
        return A, b
    return np.vstack([A, F, -F]), np.concatenate([b, F @ x_nom, -(F @ x_nom)])


def _reach_in_box(
    A: np.ndarray, b: np.ndarray, x_nom: np.ndarray, T: np.ndarray, F: np.ndarray, clip: float
) -> np.ndarray | None:
    """(n,) ``max |u_k|`` over ``{A x <= b, x = x_nom + T u, |u| <= clip, F x = F x_nom}``.

    ``clip >= 1`` keeps the LPs bounded while showing how far past the box
    ``|u| <= 1`` the polytope reaches. Returns None when that set is empty: an
    "infeasible" status is only believed after a phase-one LP finds a positive
    least violation.
    """
    from safeplan.adapters.highs_ import ReusableLP

    Ti = np.linalg.inv(T)
    n = A.shape[1]
    Ab, bb = _slice_rows(A, b, x_nom, F)
    Ab = np.vstack([Ab, Ti, -Ti])
    bb = np.concatenate([bb, clip + Ti @ x_nom, clip - Ti @ x_nom])
    lp = ReusableLP(Ab, bb)
    reach = np.empty(n)
    for k in range(n):
        best = 0.0
        for sign in (1.0, -1.0):
            ans = lp.maximize(sign * Ti[k])
            if ans.status == "infeasible" and _least_violation(Ab, bb) > 0.0:
                return None
            if ans.status != "optimal":
                best = clip  # no answer: treat as reaching the clip
                continue
            best = max(best, ans.value - sign * float(Ti[k] @ x_nom))
        reach[k] = best
    return reach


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
) -> np.ndarray:
    """A first trust region hugging the first-order polytope, else one from the bounds.

    Rotations are taken about the centroid ``c`` of the sensed points rather than
    the object origin: with ``u_t = dt + w x (c - t_nom)`` (the displacement of the
    material point at ``c``) translation and rotation decouple, so a box in
    ``(u_t, w)`` fits the polytope far better than one in ``(dt, w)``.
    """
    n = chart.dim
    rot = list(chart.angular_axes)
    c = np.mean(np.vstack([b.data["p"] for b in batches]), axis=0) - chart.nominal.position
    Ti = np.eye(n)  # u = Ti xi
    if chart.name == "se2":
        Ti[:2, 2] = [-c[1], c[0]]
    else:
        Ti[:3, 3:] = -np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
    T0 = np.linalg.inv(Ti)
    try:
        if not P1.is_empty:
            C = np.vstack([Ti, -Ti])
            if F.shape[0]:
                C = C - (C @ F.T) @ F  # extents in the slice orthogonal to the free directions
            s = P1.support(C, method="lp") - C @ P1.x_nominal
            reach = np.maximum(s[:n], s[n:])
            if np.all(np.isfinite(reach)):
                reach = reach + TOL.enclosure_floor * (1.0 + np.max(reach))
                return T0 * (1.25 * reach)[None, :]
    except SafeplanError:  # empty or unbounded first-order polytope: start from the bounds
        pass
    lin, ang = [], []
    for b in batches:
        for name, e in zip(b.model.sense, b.eps.T, strict=True):
            (ang if name.startswith(("tilt", "alpha", "beta")) else lin).append(float(np.max(e)))
    lin_m = max(lin, default=0.0)
    ang_rad = max(max(ang, default=0.0), lin_m / max(length_scale, TOL.zero))
    h = np.full(n, 4.0 * lin_m)
    h[rot] = 4.0 * ang_rad
    return T0 * h[None, :]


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
    """
    A = first_order.A
    x_nom = chart.x_nominal
    space = "se2" if chart.name == "se2" else "se3"
    # on the slice F (x - x_nom) = 0 the projected rows differ from the linearised ones
    # by a constant (zero in the local chart, where x_nom = 0)
    b0 = stack.b - (stack.A @ F.T) @ (F @ x_nom) if F.shape[0] else stack.b
    T = _initial_box(first_order, batches, chart, length_scale, F)
    best: _Try | None = None
    last: _Try | None = None
    # Fixed-point search: B <- (1 + fit) bbox(P(B)). Larger boxes only loosen the
    # walls, so from a box hugging the first-order polytope the sequence climbs to
    # the smallest box that holds its own widened polytope, then shrinks onto it.
    for _ in range(TOL.enclosure_iters):
        box = Box(T, space)
        if box.rot_max > TOL.enclosure_max_rotation:
            break
        sur = surrogates(stack, batches, chart, box)
        W = widening(stack, batches, chart, box, sur)
        G, b_nom, kept = nominal_rows(stack, sur, x_nom, F)
        reach = _reach_in_box(
            np.vstack([A, G]), np.concatenate([b0 + W, b_nom]), x_nom, T, F, TOL.enclosure_clip
        )
        last = _Try(T, W, reach, G, b_nom, kept)
        if reach is None:
            # no consistent pose in B; a larger box would only loosen the walls
            break
        inside = bool(np.all(reach <= 1.0 - TOL.enclosure_strict))
        if inside:
            best = last
            if np.all(reach >= 1.0 - TOL.enclosure_converged):
                break
        elif best is not None:
            break  # the last shrink went too far: keep the box before it
        fit = TOL.enclosure_shrink if inside else TOL.enclosure_fit
        scale = reach * (1.0 + fit) + TOL.enclosure_floor
        if not inside:
            # past the clip the reach is unknown: grow those axes by the clip
            scale = np.where(reach >= TOL.enclosure_clip, TOL.enclosure_clip, scale)
        T = T * scale[None, :]
    if best is None:
        if last is not None and last.reach is None:
            raise _inconsistent(last.T, chart)
        raise _not_closing(stack, batches, chart, last.T if last is not None else T)
    return PosePolytope(
        np.vstack([A, best.G]),
        np.concatenate([b0 + best.W, best.b_nom]),
        first_order.x_nominal,
        chart.name,
        RowTable.concatenate([stack.rows, stack.rows.take(best.kept)]),
        chart.axis_names,
        guarantee="rigorous",
        trust_region=best.T.copy(),
        widening=best.W.copy(),
    )


def describe_trust_region(T: np.ndarray, chart_name: str) -> str:
    """``+-X mm / +-Y deg``: the largest translation and rotation half-widths of a trust region."""
    h = np.sum(np.abs(T), axis=1)
    rot = [2] if chart_name == "se2" else [3, 4, 5]
    lin = [k for k in range(h.shape[0]) if k not in rot]
    return f"+-{1e3 * float(np.max(h[lin])):.3g} mm / +-{float(np.degrees(np.max(h[rot]))):.3g} deg"


def _describe_box(T: np.ndarray, chart: Chart) -> str:
    return f"{describe_trust_region(T, chart.name)} about the nominal pose"


def _not_closing(stack: RowStack, batches, chart: Chart, T: np.ndarray) -> EnclosureError:
    space = "se2" if chart.name == "se2" else "se3"
    box = Box(T, space)
    if box.rot_max > TOL.enclosure_max_rotation:
        box = Box(T * (TOL.enclosure_max_rotation / box.rot_max), space)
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
