"""The pose stage end to end: features -> nominal pose -> projections -> polytope.

Theory section "The pose uncertainty algorithm" (report section 6).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, cast

import numpy as np

from safeplan.errors import InconsistentDataError, InvalidInputError, SolverError
from safeplan.pose.charts import Chart, Pose, make_chart
from safeplan.pose.diagnosis import diagnose_conflict, linear_conflict, listed
from safeplan.pose.enclosure import RowStack, guaranteed_polytope, stack_rows
from safeplan.pose.features import Feature, FeatureBatch, anchor_batches, group_features
from safeplan.pose.nominal import NominalResult, estimate_nominal
from safeplan.pose.polytope import PosePolytope, frozen
from safeplan.pose.projection import project_nominal
from safeplan.tolerances import TOL

__all__ = ["METHODS", "PoseBounds", "build_polytope", "compute_pose_bounds"]

#: pose-bound methods: the guaranteed enclosure (default) or the report's first-order polytope
METHODS = ("rigorous", "first_order")


@dataclass(frozen=True, eq=False)
class PoseBounds:
    """Everything the pose stage knows about the object's pose.

    Attributes:
        nominal: nominal pose (object frame -> reference frame).
        chart_name: the chart asked for (``polytope_in_chart`` lives there).
        features: the validated features.
        nominal_result: how the nominal pose was found (method, free directions).
        length_scale_m: length scale ``L`` of the projection metric.
        projected: per batch, the projected poses ``(R_y, t_y)`` (Appendix IV).
        warnings: human-readable warnings (e.g. Euler singularity).
        method: ``"rigorous"`` (guaranteed enclosure, docs/theory.md) or ``"first_order"``.
        diagnose_conflicts: when the data are inconsistent, name the features to blame
            (:mod:`safeplan.pose.diagnosis`); False raises the bare error (the
            diagnosis itself re-runs the pose stage this way).
    """

    nominal: Pose
    chart_name: str
    features: tuple[Feature, ...]
    nominal_result: NominalResult
    length_scale_m: float
    batches: tuple[FeatureBatch, ...] = field(repr=False)
    projected: tuple[tuple[np.ndarray, np.ndarray], ...] = field(repr=False)
    warnings: tuple[str, ...] = ()
    method: str = "rigorous"
    diagnose_conflicts: bool = field(default=True, repr=False)

    @property
    def space(self) -> str:
        """``"se3"`` or ``"se2"``."""
        return self.features[0].space

    def chart(self, name: str | None = None) -> Chart:
        """A chart anchored at the nominal pose (the requested one by default)."""
        return make_chart(name or self.chart_name, self.nominal)

    @property
    def _local_name(self) -> str:
        return "se2" if self.space == "se2" else "local"

    @cached_property
    def polytope(self) -> PosePolytope:
        """The pose polytope of :attr:`method` in the local chart (se2: the planar chart)."""
        return self.polytope_in(self._local_name)

    @cached_property
    def polytope_in_chart(self) -> PosePolytope:
        """The pose polytope in the requested chart."""
        if self.chart_name == self._local_name:
            return self.polytope
        return self.polytope_in(self.chart_name)

    @cached_property
    def first_order_polytope(self) -> PosePolytope:
        """The report's first-order polytope in the local chart, whatever :attr:`method` is."""
        if self.method == "first_order":
            return self.polytope
        return self.polytope_in(self._local_name, method="first_order")

    def polytope_in(self, chart_name: str, method: str | None = None) -> PosePolytope:
        """The pose polytope ``A x <= b`` in chart ``chart_name``.

        Args:
            chart_name: ``"local"``, ``"euler_zyz"`` or ``"se2"``.
            method: ``"rigorous"`` or ``"first_order"`` (default: :attr:`method`).

        Raises:
            InconsistentDataError: the constraints admit no pose.
            EnclosureError: the guaranteed bounds do not close.
            InvalidInputError: guaranteed bounds asked for in the Euler chart.
        """
        method = method or self.method
        free = self.nominal_result.free_directions
        chart = self.chart(chart_name)
        stack = stack_rows(self.batches, self.projected, chart)
        P, F = _first_order(stack, chart, free)
        if method == "first_order":
            _check_feasible(P, self, stack, chart_name)
            return P
        if chart_name == "euler_zyz":
            raise InvalidInputError(
                "guaranteed pose bounds are computed in the local chart; the euler_zyz chart "
                "is available with the first-order method only (--method first-order)",
                where='field "chart"',
            )
        try:
            return guaranteed_polytope(self.batches, chart, self.length_scale_m, P, stack, F)
        except InconsistentDataError:
            if not self.diagnose_conflicts:
                raise
            if self.is_consistent(self.nominal, TOL.contains):
                # the nominal pose lies in the trust region and fits every datum, so it
                # satisfies every guaranteed wall: an "empty" answer is a numerical failure
                raise SolverError(
                    "the LP solver found no pose within the trust region although the "
                    "nominal pose satisfies every datum: no verdict is given"
                ) from None
            raise diagnose_conflict(self, chart_name, method).error() from None

    @property
    def free_directions(self) -> np.ndarray:
        """(k, n) pose directions (local chart) the data leave free."""
        return self.polytope.free_directions

    @property
    def bounded(self) -> bool:
        """True when the data bound every pose direction."""
        return self.polytope.bounded

    def residuals(self, pose: Pose | None = None) -> list[np.ndarray]:
        """Per feature, its sense residuals divided by their bounds (|r| <= 1: consistent)."""
        pose = pose or self.nominal
        out: list[np.ndarray] = [np.empty(0)] * len(self.features)
        slot = self._slots()
        for b in self.batches:
            r = b.model.residual(b.data, pose.rotation, pose.position) / b.eps
            for i, fi in enumerate(b.indices):
                out[slot[int(fi)]] = r[i]
        return out

    def _slots(self) -> dict[int, int]:
        """Feature index (its place in the scenario) -> its position in :attr:`features`.

        The two differ when the bounds were computed from a subset of a scenario's
        features (the conflict diagnosis does that).
        """
        return {int(f.index): k for k, f in enumerate(self.features)}

    def bound_ratios(self, pose: Pose | None = None) -> list[np.ndarray]:
        """Per feature, its residuals against its bounds (<= 1: consistent).

        The norm over the bound for a cone / disk / ball, ``|r| / eps`` per variable
        for a box.
        """
        pose = pose or self.nominal
        out: list[np.ndarray] = [np.empty(0)] * len(self.features)
        slot = self._slots()
        for b in self.batches:
            r = b.bound_ratios(b.model.residual(b.data, pose.rotation, pose.position))
            for i, fi in enumerate(b.indices):
                out[slot[int(fi)]] = r[i]
        return out

    def is_consistent(self, pose: Pose, slack: float = 0.0) -> bool:
        """Exact (non-linearised) check: every datum within its bounds at ``pose``."""
        return all(np.all(r <= 1.0 + slack) for r in self.bound_ratios(pose))

    def deviation_extents(self) -> np.ndarray:
        """(n, 2) extents of each chart axis as deviations from the nominal (+-inf free)."""
        P = self.polytope_in_chart
        return P.extents() - P.x_nominal[:, None]

    def as_dict(self) -> dict:
        """The ``safeplan bounds --json`` document (SI units: metres, radians; None: free)."""
        P = self.polytope_in_chart
        ext = self.deviation_extents()
        return {
            "nominal": {
                "position": self.nominal.position.tolist(),
                "rotation": self.nominal.rotation.tolist(),
                "x": P.x_nominal.tolist(),
            },
            "chart": P.chart,
            "axes": list(P.axis_names),
            "extents": [[_finite_or_none(lo), _finite_or_none(hi)] for lo, hi in ext],
            "bounded": bool(P.bounded),
            "free_directions": P.free_directions.tolist(),
            "polytope": {
                "A": P.A.tolist(),
                "b": P.b.tolist(),
                "rows": [
                    {"feature": r.feature, "variable": r.variable, "side": r.side} for r in P.rows
                ],
            },
            "residuals": [
                {"feature": i, "weighted": r.tolist(), "max_abs": float(np.max(np.abs(r)))}
                for i, r in enumerate(self.residuals())
            ],
            **P.guarantee_dict(),
            "nominal_method": self.nominal_result.method,
            "length_scale_m": self.length_scale_m,
            "warnings": list(self.warnings),
        }


def _finite_or_none(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def build_polytope(
    batches: Sequence[FeatureBatch], projected, chart: Chart, free: np.ndarray | None = None
) -> PosePolytope:
    """Stack every feature's prism walls into one polytope in ``chart``.

    Args:
        batches: the features, by kind.
        projected: per batch, the projected poses (Appendix IV).
        chart: the chart of the result.
        free: (k, n) local-chart directions the data leave free (found at the nominal
            pose). Each feature is linearised at its own pose, so its walls can be
            tilted by rounding-level amounts against an exact symmetry of all the data,
            which would bound a free direction at a spurious, enormous extent. The
            rows are made exactly orthogonal to the free directions instead, so the
            polytope is unbounded along them, as the data are.
    """
    return _first_order(stack_rows(batches, projected, chart), chart, free)[0]


def _first_order(
    stack: RowStack, chart: Chart, free: np.ndarray | None
) -> tuple[PosePolytope, np.ndarray]:
    """The first-order polytope of ``stack`` and the chart basis of the free directions."""
    A = stack.A
    F = np.zeros((0, chart.dim))
    if free is not None and free.shape[0]:
        F = chart_directions(chart, free)
        A = frozen(A - (A @ F.T) @ F)
    P = PosePolytope(A, stack.b, chart.x_nominal, chart.name, stack.rows, chart.axis_names)
    return P, F


def chart_directions(chart: Chart, local_dirs: np.ndarray) -> np.ndarray:
    """Orthonormal chart-coordinate basis of local-chart directions at the nominal pose."""
    D = np.atleast_2d(np.asarray(local_dirs, float))
    if chart.name == "euler_zyz":
        from safeplan.pose.rotations import euler_zyz_from_matrix, euler_zyz_rate_matrix

        E = euler_zyz_rate_matrix(euler_zyz_from_matrix(chart.nominal.rotation))
        D = np.hstack([D[:, :3], np.linalg.solve(E, D[:, 3:].T).T])
    q, _ = np.linalg.qr(D.T)
    return q.T


def _check_feasible(P: PosePolytope, bounds: PoseBounds, stack: RowStack, chart_name: str) -> None:
    """Raise InconsistentDataError (naming the features to blame) if ``P`` is empty.

    When the nominal pose satisfies every datum exactly, the linearisation, not the
    data, is at fault: the message says so and names the walls that do not meet.
    Otherwise :func:`~safeplan.pose.diagnosis.diagnose_conflict` finds a short set of
    features whose removal makes the rest consistent.
    """
    if P.contains(P.x_nominal, tol=0.0) or not P.is_empty:
        return  # the nominal pose is a witness: no LP needed
    if not bounds.diagnose_conflicts:
        raise InconsistentDataError(
            "the sensed data are inconsistent: no pose satisfies all bounds (first order)"
        )
    if bounds.is_consistent(bounds.nominal, TOL.contains):
        conflict = _conflicting_features(P, bounds, stack)
        raise InconsistentDataError(
            "the linearised pose constraints do not intersect although the nominal pose fits "
            "every datum: the errors are too large for the first-order method (walls of "
            f"features {listed(conflict)}); use the guaranteed method (--method rigorous), "
            "reduce the bounds or sense more features",
            tuple(conflict),
        )
    raise diagnose_conflict(bounds, chart_name, "first_order").error()


def _conflicting_features(P: PosePolytope, bounds: PoseBounds, stack: RowStack) -> list[int]:
    """Features whose first-order walls an elastic fit of the empty ``P`` violates, worst first."""
    return linear_conflict(bounds.features, stack, P.A, P.b, P.x_nominal)


def _length_scale(features: Sequence[Feature], object_radius: float | None) -> float:
    if object_radius is not None and object_radius > 0:
        return float(object_radius)
    pts: list = []
    for f in features:
        if "u" in f.model:
            pts.append(np.linalg.norm(f.model["u"]))
        if "d" in f.model:
            pts.append(abs(float(f.model["d"])))
    return max(max(pts, default=0.0), 0.01)


def compute_pose_bounds(
    features: Sequence[Feature] | object,
    chart: str | None = None,
    nominal: str | None = None,
    length_scale: float | None = None,
    method: str | None = None,
) -> PoseBounds:
    """Run the pose stage on sensed features or a loaded scenario.

    Args:
        features: a sequence of :class:`Feature` or a ``Scenario``
            (:func:`safeplan.io.scenario.load_scenario`).
        chart: chart of :attr:`PoseBounds.polytope_in_chart` (default: the
            scenario's, else ``"local"``; ``"se2"`` for planar scenarios).
        nominal: nominal-pose method, ``"wahba"`` (default) or ``"appendix3"``.
        length_scale: ``L`` of the projection metric (default: the object's radius,
            else the largest model-point distance from the object origin).
        method: ``"rigorous"`` (default: the guaranteed enclosure, docs/theory.md) or
            ``"first_order"`` (the report's polytope); default: the scenario's, else
            ``"rigorous"``.

    Returns:
        The nominal pose, the polytope (lazily) and diagnostics.

    Raises:
        InvalidInputError: bad input (no features, mixed spaces, unknown chart).
        InconsistentDataError: the data contradict each other.
    """
    radius = None
    if hasattr(features, "features"):
        # a Scenario (safeplan.io, a later stage: not imported here), duck-typed
        scen = cast(Any, features)
        features = scen.features
        chart = chart or scen.chart
        nominal = nominal or scen.nominal
        radius = scen.object_radius_m
        method = method or getattr(scen, "method", None)
    if isinstance(features, (str, bytes, Feature)) or not hasattr(features, "__iter__"):
        raise InvalidInputError(
            f"expected a sequence of Feature or a Scenario, got {type(features).__name__}",
            where="compute_pose_bounds(features)",
        )
    features = tuple(features)
    bad = [i for i, f in enumerate(features) if not isinstance(f, Feature)]
    if bad:
        raise InvalidInputError(
            f"item {bad[0]} is a {type(features[bad[0]]).__name__}, not a Feature "
            "(build them with Feature.from_dict)",
            where="compute_pose_bounds(features)",
        )
    method = method or "rigorous"
    if method not in METHODS:
        raise InvalidInputError(
            f"unknown pose-bound method {method!r}; accepted: {list(METHODS)}",
            where='field "method"',
        )
    if not features:
        raise InvalidInputError(
            "no features: at least one sensed feature is needed", where='field "features"'
        )
    spaces = {f.space for f in features}
    if len(spaces) != 1:
        raise InvalidInputError(f"features mix spaces {sorted(spaces)}", where='field "features"')
    space = spaces.pop()
    chart = chart or ("se2" if space == "se2" else "local")
    if (space == "se2") != (chart == "se2"):
        raise InvalidInputError(
            f"chart {chart!r} does not fit space {space!r} (se2 uses chart 'se2'; se3 uses "
            "'local' or 'euler_zyz')",
            where='field "chart"',
        )
    L = float(length_scale) if length_scale is not None else _length_scale(features, radius)
    batches = tuple(group_features(features))
    nom = estimate_nominal(features, batches, nominal or "wahba", L)
    # cone / disk / ball polygons anchored to the object: frame invariant polytopes
    batches = anchor_batches(batches, nom.pose.rotation)
    local = make_chart("se2" if space == "se2" else "local", nom.pose)
    projected = tuple(project_nominal(b, local, L)[:2] for b in batches)
    warnings = []
    w = make_chart(chart, nom.pose).singularity_warning()
    if w:
        warnings.append(w)
    worst = max(
        (
            float(
                np.max(
                    b.bound_ratios(b.model.residual(b.data, nom.pose.rotation, nom.pose.position))
                )
            )
            for b in batches
        ),
        default=0.0,
    )
    if worst > 1.0 + TOL.contains:
        warnings.append(
            f"the nominal pose misses some datum by {worst:.2f} times its bound: "
            "the data are barely consistent or mismatched"
        )
    return PoseBounds(
        nom.pose, chart, features, nom, L, batches, projected, tuple(warnings), method
    )
