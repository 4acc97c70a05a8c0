"""Which sensed features to blame when the data are inconsistent.

Theory section "The polytope" (docs/theory.md, "Diagnosing a conflict"). When
no pose satisfies every datum, the useful answer is a short set of features whose
removal makes the rest consistent: a mistyped point, a flipped normal, a contact
matched to the wrong model face. The least-squares nominal pose is pulled by such
an outlier, so the features that miss it most are not always the culprits; a fit
that tolerates a few gross misses is needed.

* **Rank** by an elastic (L1) fit of the linearised walls: every wall ``a . x <= b``
  of feature ``f`` may be violated by ``s_f`` of its own half-width ``w``,
  ``a . x - w s_f <= b``, ``s_f >= 0``, and ``sum_f s_f`` is minimised. The optimum
  is sparse (a vertex): a gross outlier takes the whole violation, the consistent
  features none. The LP has one column per feature and is solved sparse.
* **Grow** a removal set ``S``: the features violated by more than
  ``TOL.diagnosis_gross`` bounds (else the worst one) are added, and the pose stage
  is run again on the rest exactly as the estimator runs it (nominal pose,
  projections, first-order or guaranteed polytope). If the rest is still
  inconsistent, the walls are linearised again about the rest's nominal pose (no
  longer pulled by ``S``), the fit is repeated over the rest, and so on.
* **Shrink** a verified ``S``: members are put back, least violated first, when the
  re-run shows the rest still consistent.

``S`` is only ever reported after a re-run has shown the rest consistent. It is
greedy: short, and minimal against putting back one member at a time among those
tried, but not necessarily of minimum cardinality. The work is bounded
(``TOL.diagnosis_*``: set size, pipeline re-runs, wall-clock time); when no short
set is found the message says so and counts the features involved instead of
listing them.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import numpy as np

from safeplan.errors import EnclosureError, InconsistentDataError, SafeplanError
from safeplan.pose.charts import Pose, make_chart
from safeplan.pose.enclosure import stack_rows
from safeplan.pose.features import group_features
from safeplan.pose.projection import project_nominal
from safeplan.tolerances import TOL

if TYPE_CHECKING:
    from safeplan.pose.estimate import PoseBounds

__all__ = ["Diagnosis", "diagnose_conflict", "linear_conflict", "listed"]

PREFIX = "the sensed data are inconsistent"


@dataclass(frozen=True)
class Diagnosis:
    """What :func:`diagnose_conflict` found.

    Attributes:
        removed: scenario indices of features whose removal makes the rest consistent
            (shown by re-running the pose stage), worst first; empty when no short
            set was found.
        ratios: per removed feature, its largest residual divided by its bound at the
            nominal pose of the rest.
        involved: scenario indices of every feature the elastic fits found violated,
            worst first (the set to look at when ``removed`` is empty).
        limit: the largest removal set that was allowed.
        probes: re-runs of the pose stage spent.
    """

    removed: tuple[int, ...]
    ratios: tuple[float, ...]
    involved: tuple[int, ...]
    limit: int
    probes: int
    names: Mapping[int, str] = field(default_factory=dict)

    def _label(self, i: int) -> str:
        name = self.names.get(i)
        return f'{i} ("{name}")' if name else str(i)

    @property
    def found(self) -> bool:
        """True when a verified removal set was found."""
        return bool(self.removed)

    def message(self) -> str:
        """One line for the user: the features to check, or that no short set exists."""
        if self.found:
            k = len(self.removed)
            if k == 1:
                return (
                    f"{PREFIX}: removing feature {self._label(self.removed[0])} makes the rest "
                    "consistent "
                    f"(its residual is {_times(self.ratios[0])} its bound at the pose that "
                    "fits the rest); check its matching to the model and its bounds"
                )
            if k <= TOL.diagnosis_named:
                names = _and([self._label(i) for i in self.removed])
                res = _and([_times(r) for r in self.ratios])
                return (
                    f"{PREFIX}: removing features {names} makes the rest consistent "
                    f"(residuals {res} their bounds at the pose that fits the rest); check "
                    "their matching to the model and their bounds"
                )
            return (
                f"{PREFIX}: removing {k} features ({listed(self.removed)}) makes the rest "
                f"consistent (residuals up to {_times(max(self.ratios))} their bounds at the "
                "pose that fits the rest); check their matching to the model and their bounds"
            )
        n = len(self.involved)
        what = f"; {n} features involved, worst first: {listed(self.involved)}" if n else ""
        return (
            f"{PREFIX}: no set of at most {self.limit} features was found whose removal "
            f"makes the rest consistent{what} (check the features' matching to the model "
            "and their bounds)"
        )

    def error(self) -> InconsistentDataError:
        """The :class:`InconsistentDataError` to raise (``conflicting``: removed, else involved)."""
        return InconsistentDataError(self.message(), self.removed or self.involved)


def _times(r: float) -> str:
    return f"{r:.3g}x" if np.isfinite(r) and r < 1e15 else "far more than"


def _and(items: Sequence[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def listed(indices: Sequence[int]) -> str:
    """``7, 3, 12, 15, 20 and 280 more``."""
    shown = [str(i) for i in indices[: TOL.diagnosis_named]]
    rest = len(indices) - len(shown)
    return ", ".join(shown) + (f" and {rest} more" if rest else "")


# ---------------------------------------------------------------------- elastic fit
@dataclass(frozen=True, eq=False)
class _Rows:
    """First-order walls of every feature about one pose, in the local (or se2) chart.

    Attributes:
        A: (m, n) wall normals, orthogonal to the free directions.
        d: (m,) ``b - A x_nom``: the wall's distance from the linearisation pose.
        w: (m,) the wall's half-width (its bound, in row units).
        pos: (m,) position of the row's feature in the feature sequence.
    """

    A: np.ndarray
    d: np.ndarray
    w: np.ndarray
    pos: np.ndarray


def _row_positions(features, stack) -> np.ndarray:
    """Position in ``features`` of each row's feature.

    By scenario index when those are distinct (always, for loaded scenarios), else by
    batch and member in group_features' order (features built without an index).
    """
    index = np.array([f.index for f in features])
    if np.unique(index).shape[0] == index.shape[0]:
        at = np.argsort(index)
        return at[np.searchsorted(index, stack.rows.feature, sorter=at)]
    groups: dict[tuple, list[int]] = {}
    for p, f in enumerate(features):
        groups.setdefault(f.key, []).append(p)
    lookup = [np.asarray(g) for g in groups.values()]
    pos = np.empty(stack.batch.shape[0], dtype=int)
    for bi, members in enumerate(lookup):
        sel = stack.batch == bi
        pos[sel] = members[stack.member[sel]]
    return pos


def _elastic(
    rows: _Rows, keep: np.ndarray, elastic: np.ndarray, objectives, time_limit_s: float
) -> list:
    """Least violations ``s`` (bounds) of the ``elastic`` features, the other ``keep`` ones hard.

    Rows of features outside ``keep`` are dropped. Each objective (an (N,) weight
    vector over features) is minimised in turn, ``sum_f weight_f s_f``; returns per
    objective the (N,) violations (nan outside ``elastic``), or None when the LP gave
    no optimum (within ``time_limit_s`` per run).
    """
    import scipy.sparse as sp

    from safeplan.adapters.highs_ import ReusableLP

    sel = keep[rows.pos]
    A, d, w, pos = rows.A[sel], rows.d[sel], rows.w[sel], rows.pos[sel]
    m, n = A.shape
    cols = np.nonzero(elastic)[0]
    col_of = np.full(elastic.shape[0], -1)
    col_of[cols] = np.arange(cols.shape[0])
    h = float(np.median(w))  # x = h v keeps the pose unknowns of order one
    Ah = A * (h / w)[:, None]
    soft = col_of[pos] >= 0
    r = np.arange(m)
    M = sp.csc_matrix(
        (
            np.concatenate([Ah.ravel(), -np.ones(np.count_nonzero(soft))]),
            (
                np.concatenate([np.repeat(r, n), r[soft]]),
                np.concatenate([np.tile(np.arange(n), m), n + col_of[pos[soft]]]),
            ),
        ),
        shape=(m, n + cols.shape[0]),
    )
    lower = np.concatenate([np.full(n, -np.inf), np.zeros(cols.shape[0])])
    # the primal simplex: many times faster than the dual here (one column per feature)
    options = {"simplex_strategy": 4, "time_limit": max(time_limit_s, 0.1)}
    lp = ReusableLP(M, d / w, lower, None, options)
    out: list[np.ndarray | None] = []
    for weight in objectives:
        ans = lp.maximize(np.concatenate([np.zeros(n), -weight[cols]]))
        if ans.status != "optimal":
            out.append(None)
            continue
        s = np.full(elastic.shape[0], np.nan)
        s[cols] = np.maximum(ans.x[n:], 0.0)
        out.append(s)
    return out


def linear_conflict(features, stack, A: np.ndarray, b: np.ndarray, x_nom: np.ndarray) -> list:
    """Scenario indices of the features an elastic fit of ``A x <= b`` violates, worst first.

    For an empty first-order polytope whose nominal pose fits every datum (the
    linearisation, not the data, is at fault): the walls that do not meet.

    Args:
        features: the features, in order.
        stack: their :class:`~safeplan.pose.enclosure.RowStack`.
        A: (m, n) the polytope's rows (stack order).
        b: (m,) right-hand sides.
        x_nom: (n,) chart coordinates of the nominal pose.
    """
    rows = _Rows(A, b - A @ x_nom, stack.reach_unit * stack.eps, _row_positions(features, stack))
    every = np.ones(len(features), dtype=bool)
    (s,) = _elastic(rows, every, every, [np.ones(len(features))], TOL.diagnosis_time_s)
    if s is None:
        return [f.index for f in features]
    order = [int(p) for p in np.argsort(-s, kind="stable") if s[p] > TOL.diagnosis_violation]
    return [features[p].index for p in order]


# ---------------------------------------------------------------------- the search
class _Search:
    """State of one diagnosis: the features, the pipeline settings and the budget."""

    def __init__(self, bounds: PoseBounds, chart_name: str, method: str) -> None:
        self.bounds = bounds
        self.features = bounds.features
        self.N = len(self.features)
        self.chart_name = chart_name
        self.method = method
        self.local = "se2" if bounds.space == "se2" else "local"
        self.probes = 0
        self.deadline = time.monotonic() + TOL.diagnosis_time_s

    @property
    def time_left(self) -> float:
        return self.deadline - time.monotonic()

    @property
    def budget_left(self) -> bool:
        return self.probes < TOL.diagnosis_probes and self.time_left > 0.0

    def rows(self, pose: Pose, projected=None) -> _Rows:
        """Every feature's first-order walls linearised about ``pose``."""
        from safeplan.pose.estimate import chart_directions

        pb = self.bounds
        chart = make_chart(self.local, pose)
        if projected is None:
            projected = tuple(project_nominal(b, chart, pb.length_scale_m)[:2] for b in pb.batches)
        stack = stack_rows(pb.batches, projected, chart)
        A = stack.A
        free = pb.nominal_result.free_directions
        if free.shape[0]:  # as the estimator does (the directions of the full data)
            F = chart_directions(chart, free)
            A = A - (A @ F.T) @ F
        return _Rows(
            A,
            stack.b - A @ chart.x_nominal,
            stack.reach_unit * stack.eps,
            _row_positions(self.features, stack),
        )

    def probe(self, removed: Sequence[int]) -> tuple[bool, PoseBounds | None]:
        """Run the pose stage without ``removed``: (rest shown consistent, its bounds)."""
        from safeplan.pose.estimate import compute_pose_bounds

        self.probes += 1
        gone = set(removed)
        pb = self.bounds
        keep = [f for p, f in enumerate(self.features) if p not in gone]
        try:
            sub = compute_pose_bounds(
                keep,
                chart=pb.chart_name,
                nominal=pb.nominal_result.method,
                length_scale=pb.length_scale_m,
                method=self.method,
            )
        except SafeplanError:
            return False, None  # the rest does not even give a nominal pose
        sub = dataclasses.replace(sub, diagnose_conflicts=False)
        try:
            sub.polytope_in(self.chart_name, self.method)
        except InconsistentDataError:
            return False, sub
        except EnclosureError:
            # not bounded rigorously, but a pose that fits every remaining datum exactly
            # is a witness of consistency
            rest = [p for p in range(self.N) if p not in gone]
            fits = bool(np.all(self.ratios(rest, sub.nominal) <= 1.0 + TOL.contains))
            return fits, sub
        except SafeplanError:
            return False, sub  # no verdict (solver failure): not shown consistent
        return True, sub

    def ratios(self, removed: Sequence[int], pose: Pose) -> np.ndarray:
        """Largest residual / bound of each removed feature at ``pose``."""
        feats = [self.features[p] for p in removed]
        groups: dict[tuple, list[int]] = {}
        for k, f in enumerate(feats):
            groups.setdefault(f.key, []).append(k)
        out = np.empty(len(feats))
        with np.errstate(all="ignore"):
            for batch, ks in zip(group_features(feats), groups.values(), strict=True):
                r = batch.model.residual(batch.data, pose.rotation, pose.position)
                out[ks] = np.max(batch.bound_ratios(r), axis=1)
        return np.where(np.isnan(out), np.inf, out)

    def grow(self, limit: int) -> tuple[list[int], PoseBounds | None, list[int]]:
        """Greedy growth: (removal set, the rest's bounds when shown consistent, involved)."""
        removed: list[int] = []
        involved: list[int] = []
        projected: tuple[tuple[np.ndarray, np.ndarray], ...] | None
        pose, projected = self.bounds.nominal, self.bounds.projected
        while len(removed) < limit and self.budget_left:
            keep = np.ones(self.N, dtype=bool)
            keep[removed] = False
            rows = self.rows(pose, projected)
            (s,) = _elastic(rows, keep, keep, [keep.astype(float)], self.time_left)
            if s is None:  # no optimum: rank by the residuals at the linearisation pose
                s = np.where(keep, self.ratios(range(self.N), pose) - 1.0, np.nan)
            ranked = [
                int(p)
                for p in np.argsort(-np.where(keep, s, -np.inf), kind="stable")
                if keep[p] and s[p] > TOL.diagnosis_violation
            ]
            involved += [p for p in ranked if p not in involved]
            if not ranked:
                break  # the linearised rest is consistent, the pose stage says not
            add = [p for p in ranked if s[p] >= TOL.diagnosis_gross] or ranked[:1]
            removed += add[: limit - len(removed)]
            ok, sub = self.probe(removed)
            if ok:
                return removed, sub, involved
            if sub is None:
                break
            pose, projected = sub.nominal, None
        return removed, None, involved

    def shrink(self, removed: list[int], sub: PoseBounds) -> tuple[list[int], PoseBounds]:
        """Put members back, least violated first, while the rest stays consistent."""
        if len(removed) < 2 or not self.budget_left:
            return removed, sub
        elastic = np.zeros(self.N, dtype=bool)
        elastic[removed] = True
        every = np.ones(self.N, dtype=bool)
        weights = [np.eye(1, self.N, p)[0] for p in removed]
        fits = _elastic(self.rows(sub.nominal), every, elastic, weights, self.time_left)
        exact = self.ratios(removed, sub.nominal) - 1.0
        # each member's least violation against the rest's walls (the other members free)
        cost = {
            p: float(fit[p]) if fit is not None else float(exact[k])
            for k, (p, fit) in enumerate(zip(removed, fits, strict=True))
        }
        for p in sorted(removed, key=lambda q: cost[q]):
            if len(removed) < 2 or not self.budget_left or cost[p] > TOL.diagnosis_gross:
                break  # sorted: the members after p are further still
            trial = [q for q in removed if q != p]
            ok, trial_sub = self.probe(trial)
            if ok:
                assert trial_sub is not None  # probe gives the bounds when consistent
                removed, sub = trial, trial_sub
        return removed, sub


def diagnose_conflict(bounds: PoseBounds, chart_name: str, method: str) -> Diagnosis:
    """The features to blame for an empty pose polytope (see the module docstring).

    Args:
        bounds: the pose stage of the inconsistent data.
        chart_name: the chart the polytope was asked in.
        method: ``"rigorous"`` or ``"first_order"``: how the rest is checked.

    Returns:
        The verified removal set (worst first) with each member's residual at the
        rest's nominal pose, or an empty set and the features involved.
    """
    search = _Search(bounds, chart_name, method)
    N = search.N
    limit = min(N - 1, max(TOL.diagnosis_min_set, math.ceil(TOL.diagnosis_fraction * N)))
    removed, sub, involved = search.grow(limit) if limit > 0 else ([], None, [])
    index = [f.index for f in search.features]
    names = {f.index: cast(str, f.name) for f in search.features if getattr(f, "name", None)}
    if sub is None:
        return Diagnosis((), (), tuple(index[p] for p in involved), limit, search.probes, names)
    removed, sub = search.shrink(removed, sub)
    r = search.ratios(removed, sub.nominal)
    order = np.argsort(-r, kind="stable")
    return Diagnosis(
        tuple(index[removed[k]] for k in order),
        tuple(float(r[k]) for k in order),
        tuple(index[p] for p in involved),
        limit,
        search.probes,
        names,
    )
