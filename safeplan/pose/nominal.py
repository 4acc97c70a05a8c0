"""Nominal pose from all features together (report Appendix III, and a sturdier default).

Methods:
* ``"wahba"`` (default): orientation from the matched normals, edge directions
  and vertex sets by weighted SVD (Wahba's problem / Kabsch), translation by
  least squares over the plane, line and point equations, then a
  Gauss-Newton refinement of all residuals weighted by their error bounds.
  Directions the data cannot fix keep their minimum-norm value (minimal rotation,
  minimum-norm translation, minimum-norm steps) and are reported as free.
* ``"appendix3"``: the report's method: rotation axis ``k = (m1 - n1) x (m2 - n2)``
  per pair of normals/directions, rotation angle between the projections of
  ``m`` and ``n`` on the plane normal to ``k`` (the report's formula is not an
  angle), rotations averaged; translation by least squares. No refinement. It
  fails, as in the report, when a normal is unrotated or the differences are
  parallel.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from safeplan.errors import InvalidInputError
from safeplan.pose.charts import Pose
from safeplan.pose.features import Feature, FeatureBatch
from safeplan.pose.rotations import exp_so3, log_so3, rot_axis
from safeplan.tolerances import TOL

__all__ = ["NOMINAL_METHODS", "NominalResult", "estimate_nominal", "weighted_residuals"]

NOMINAL_METHODS = ("wahba", "appendix3")


@dataclass(frozen=True, eq=False)
class NominalResult:
    """The nominal pose and how well it fits.

    Attributes:
        pose: the nominal pose (reference frame).
        method: ``"wahba"`` or ``"appendix3"``.
        free_directions: (k, n) unit directions of the local chart left free by the data.
        iterations: Gauss-Newton iterations used (0 for appendix3).
    """

    pose: Pose
    method: str
    free_directions: np.ndarray
    iterations: int


def weighted_residuals(batches: Sequence[FeatureBatch], R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Stacked residuals ``g_ij(R, t) / eps_ij`` of all features, batch by batch.

    One pose (``R`` (d, d), ``t`` (d,)) gives (M,); a stack of poses (P, d, d), (P, d)
    gives (P, M).
    """
    lead = np.shape(t)[:-1]
    return np.concatenate(
        [(b.model.residual(b.data, R, t) / b.eps).reshape(*lead, -1) for b in batches], axis=-1
    )


#: kinds sensed on curved surfaces (their normals pair with no fixed model vector)
_CURVED = ("cylinder", "cylinder_point", "sphere", "sphere_point")


def _cylinder_axes(
    batches: Sequence[FeatureBatch], R0: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs (model axis, sensed axis) of cylinders whose sensed normals fix their axis.

    The axis is perpendicular to every normal sensed on the side: the direction of
    least spread of the normals, when they span a plane. Its sign is the one closest
    to ``R0 m`` (the rotation from the other vectors), else any.
    """
    a, b, w = [], [], []
    for bt in batches:
        if bt.model.name != "cylinder":
            continue
        m = bt.data["m"]
        for axis in np.unique(m, axis=0):  # one cylinder per model axis
            sel = np.all(m == axis, axis=1)
            n = bt.data["n"][sel]
            ev, V = np.linalg.eigh(n.T @ n)
            if n.shape[0] < 2 or ev[1] <= TOL.unit * max(ev[2], TOL.zero):
                continue  # parallel normals: the axis is not fixed
            v = V[:, 0]
            if R0 is not None and float(v @ (R0 @ axis)) < 0.0:
                v = -v
            a.append(axis / np.linalg.norm(axis))
            b.append(v)
            w.append(float(np.sum(1.0 / np.mean(bt.eps[sel, 1:], axis=1) ** 2)))
    if not a:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    return np.array(a), np.array(b), np.array(w)


def _vector_pairs(batches: Sequence[FeatureBatch]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Model vectors a (object frame), sensed vectors b and weights for Wahba."""
    a, b, w = [], [], []
    for bt in batches:
        if bt.model.name in _CURVED:
            continue  # a surface normal of a curved surface is no fixed model vector
        if "n" in bt.data:
            tilt = bt.eps[:, -2:] if bt.model.space == "se3" else bt.eps[:, -1:]
            a.append(bt.data["m"])
            b.append(bt.data["n"])
            w.append(1.0 / np.mean(tilt, axis=1) ** 2)
    verts = [bt for bt in batches if bt.model.name == "vertex"]
    if verts and sum(bt.k for bt in verts) >= 2:
        U = np.vstack([bt.data["u"] for bt in verts])
        P = np.vstack([bt.data["p"] for bt in verts])
        ws = np.concatenate([1.0 / np.mean(bt.eps, axis=1) ** 2 for bt in verts])
        du = U - np.average(U, axis=0, weights=ws)
        dp = P - np.average(P, axis=0, weights=ws)
        lu = np.linalg.norm(du, axis=1)
        lp = np.maximum(np.linalg.norm(dp, axis=1), TOL.zero)
        keep = lu > TOL.zero
        # a vertex offset of length l fixes direction to about eps / l radians
        a.append(du[keep] / lu[keep, None])
        b.append(dp[keep] / lp[keep, None])
        w.append(ws[keep] * lu[keep] ** 2)
    d = batches[0].data["p"].shape[1]
    if not a:
        return np.zeros((0, d)), np.zeros((0, d)), np.zeros(0)
    return np.vstack(a), np.vstack(b), np.concatenate(w)


def _wahba(batches: Sequence[FeatureBatch]) -> np.ndarray:
    """Orientation from vector pairs; minimal rotation where they leave freedom.

    Cylinders sensed with normals add their axes (:func:`_cylinder_axes`), signed by
    the rotation the other pairs give.
    """
    a, b, w = _vector_pairs(batches)
    if any(bt.model.name == "cylinder" for bt in batches):
        R0 = _wahba_pairs(a, b, w, batches) if a.shape[0] else None
        ca, cb, cw = _cylinder_axes(batches, R0)
        a, b, w = np.vstack([a, ca]), np.vstack([b, cb]), np.concatenate([w, cw])
    return _wahba_pairs(a, b, w, batches)


def _wahba_pairs(a, b, w, batches: Sequence[FeatureBatch]) -> np.ndarray:
    d = batches[0].data["p"].shape[1]
    if a.shape[0] == 0:
        return np.eye(d)
    B = (b * w[:, None]).T @ a
    if d == 2:
        ang = np.arctan2(B[1, 0] - B[0, 1], B[0, 0] + B[1, 1])
        return np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    U, s, Vt = np.linalg.svd(B)
    if s[1] <= TOL.unit * max(s[0], TOL.zero):
        # every pair parallel: the minimal rotation taking the heaviest model vector
        # onto its sensed vector (the rotation about it stays free)
        i = int(np.argmax(w))
        am, bm = a[i], b[i]
        axis = np.cross(am, bm)
        sa = np.linalg.norm(axis)
        if sa < TOL.zero:
            return np.eye(3) if am @ bm > 0 else rot_axis(_any_perp(am), np.array(np.pi))
        return rot_axis(axis / sa, np.array(np.arctan2(sa, am @ bm)))
    D = np.diag([1.0, 1.0, np.linalg.det(U @ Vt)])
    return U @ D @ Vt


def _any_perp(v: np.ndarray) -> np.ndarray:
    p = np.cross(v, [1.0, 0.0, 0.0])
    if np.linalg.norm(p) < TOL.axis_pole:
        p = np.cross(v, [0.0, 1.0, 0.0])
    return p / np.linalg.norm(p)


def _appendix3_rotation(features: Sequence[Feature]) -> np.ndarray:
    """The report's pairwise rotation-axis construction, averaged over pairs.

    Pairs whose differences ``m - n`` are (nearly) parallel give no axis and are
    skipped (relative threshold); the pair rotations are averaged as matrices,
    weighted by ``|k|``, and projected back onto SO(3) (a chordal mean, which has
    no wrap-around at pi unlike averaging rotation vectors).
    """
    if features[0].space != "se3":
        raise InvalidInputError(
            "the appendix3 method is defined for se3 only", where='field "nominal"'
        )
    pairs = [(f.model["m"], f.direction) for f in features if f.direction is not None]
    acc = np.zeros((3, 3))
    total = 0.0
    for i in range(len(pairs)):
        for j in range(i + 1, len(pairs)):
            (m1, n1), (m2, n2) = pairs[i], pairs[j]
            d1, d2 = m1 - n1, m2 - n2
            k = np.cross(d1, d2)
            nk = float(np.linalg.norm(k))
            pair_scale = max(float(np.linalg.norm(d1) * np.linalg.norm(d2)), TOL.zero)
            if nk < TOL.appendix3_parallel * pair_scale or nk < TOL.zero:
                continue
            k = k / nk
            mp = m1 - (m1 @ k) * k
            npp = n1 - (n1 @ k) * k
            if np.linalg.norm(mp) < TOL.appendix3_on_axis:
                mp, npp = m2 - (m2 @ k) * k, n2 - (n2 @ k) * k
            ang = np.arctan2(k @ np.cross(mp, npp), mp @ npp)
            acc += nk * exp_so3(k * ang)
            total += nk
    if total == 0.0:
        raise InvalidInputError(
            "the appendix3 method needs two sensed normals/directions whose differences "
            "m - n are non-zero and not parallel (it fails when a normal is unrotated); "
            "use nominal method 'wahba'",
            where='field "nominal"',
        )
    U, _, Vt = np.linalg.svd(acc / total)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def _translation(batches: Sequence[FeatureBatch], R: np.ndarray) -> np.ndarray:
    """Weighted least-squares translation from plane, line and point equations (min-norm).

    Faces: ``n . t = n . p - d``; edges: ``(I - n n^T) t = (I - n n^T)(p - R u)``;
    vertices: ``t = p - R u``. Sensed vectors are used where given, else ``R m``.
    """
    d = R.shape[0]
    rows, rhs, wts = [], [], []
    for bt in batches:
        data, name = bt.data, bt.model.name
        p = data["p"]
        if name in ("face", "face_point"):
            n = data["n"] if "n" in data else data["m"] @ R.T
            rows.append(n)
            rhs.append(np.sum(n * p, 1) - data["d"])
            wts.append(1.0 / bt.eps[:, 0])
        elif name in ("edge", "edge_point"):
            n = data["n"] if "n" in data else data["m"] @ R.T
            P = np.eye(d)[None] - n[:, :, None] * n[:, None, :]  # (k, d, d)
            rows.append(P.reshape(-1, d))
            rhs.append(np.einsum("kij,kj->ki", P, p - data["u"] @ R.T).reshape(-1))
            wts.append(np.repeat(1.0 / np.mean(bt.eps[:, : d - 1], axis=1), d))
        elif name == "sphere":  # the centre lies at p - r n
            rows.append(np.tile(np.eye(d), (bt.k, 1)))
            c = p - data["r"][:, None] * data["n"]
            rhs.append((c - data["u"] @ R.T).reshape(-1))
            wts.append(np.repeat(1.0 / bt.eps[:, 0], d))
        elif name == "cylinder":  # the axis passes through p - r n
            v = data["m"] @ R.T
            P = np.eye(d)[None] - v[:, :, None] * v[:, None, :]
            c = p - data["r"][:, None] * data["n"]
            rows.append(P.reshape(-1, d))
            rhs.append(np.einsum("kij,kj->ki", P, c - data["u"] @ R.T).reshape(-1))
            wts.append(np.repeat(1.0 / bt.eps[:, 0], d))
        elif name in _CURVED:
            continue  # a point alone on a curved surface gives no linear equation
        else:
            rows.append(np.tile(np.eye(d), (bt.k, 1)))
            rhs.append((p - data["u"] @ R.T).reshape(-1))
            wts.append((1.0 / bt.eps[:, :d]).reshape(-1))
    if not rows:  # points on curved surfaces only: start at their centroid
        return np.mean(np.vstack([bt.data["p"] - bt.data["u"] @ R.T for bt in batches]), axis=0)
    A = np.vstack(rows)
    y = np.concatenate(rhs)
    w = np.concatenate(wts)
    sol, *_ = np.linalg.lstsq(A * w[:, None], y * w, rcond=None)
    return sol


def _increment(R: np.ndarray, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Apply a local-chart increment ``x`` to ``(R, t)``."""
    d = t.shape[0]
    if d == 3:
        return exp_so3(x[3:]) @ R, t + x[:3]
    c, s = np.cos(x[2]), np.sin(x[2])
    return np.array([[c, -s], [s, c]]) @ R, t + x[:2]


def _residual_jacobian(batches, R, t, r0=None, h: float = TOL.nominal_fd_step) -> np.ndarray:
    """Jacobian of the weighted residuals in the local chart by finite differences.

    Forward differences from ``r0`` when it is given (Gauss-Newton steps), central
    differences otherwise (the final Jacobian whose null space names free directions).
    All perturbed poses are evaluated in one vectorised call.
    """
    d = t.shape[0]
    n = 6 if d == 3 else 3
    steps = [h * e for e in np.eye(n)]
    if r0 is None:
        steps += [-h * e for e in np.eye(n)]
    poses = [_increment(R, t, x) for x in steps]
    r = weighted_residuals(
        batches, np.array([q[0] for q in poses]), np.array([q[1] for q in poses])
    )
    if r0 is not None:
        return ((r - r0) / h).T
    return ((r[:n] - r[n:]) / (2 * h)).T


def _free_directions(Jr: np.ndarray, length_scale: float, n: int) -> np.ndarray:
    """Null space of the residual Jacobian, in chart units (metres, radians)."""
    if Jr.shape[0] == 0:
        return np.eye(n)
    scale = np.ones(n)
    scale[3 if n == 6 else 2 :] = 1.0 / length_scale  # compare rotations as L * rad
    # full V is needed for the null space; a full U (M x M) is not
    M = Jr * scale[None, :]
    _, s, Vt = np.linalg.svd(M, full_matrices=M.shape[0] < M.shape[1])
    smax = s[0] if s.size else 0.0
    rank = int(np.sum(s > TOL.nominal_rank * max(smax, TOL.zero)))
    V = Vt[rank:] * scale[None, :]
    if V.shape[0] == 0:
        return np.zeros((0, n))
    q, _ = np.linalg.qr(V.T)
    return q.T


def estimate_nominal(
    features: Sequence[Feature],
    batches: Sequence[FeatureBatch],
    method: str = "wahba",
    length_scale: float = 0.1,
) -> NominalResult:
    """Nominal pose of the object from all features.

    Raises:
        InvalidInputError: unknown method, no features, or appendix3 cannot fix a rotation.
    """
    if method not in NOMINAL_METHODS:
        raise InvalidInputError(
            f"unknown nominal method {method!r}; accepted: {list(NOMINAL_METHODS)}",
            where='field "nominal"',
        )
    if not features:
        raise InvalidInputError(
            "no features: at least one sensed feature is needed", where='field "features"'
        )
    d = features[0].point.shape[0]
    n = 6 if d == 3 else 3
    if method == "appendix3":
        R = _appendix3_rotation(features)
        t = _translation(batches, R)
        Jr = _residual_jacobian(batches, R, t)
        return NominalResult(Pose(R, t), method, _free_directions(Jr, length_scale, n), 0)

    R = _wahba(batches)
    t = _translation(batches, R)
    r = weighted_residuals(batches, R, t)
    cost = float(r @ r)
    it = 0
    # steps in units that compare rotations as length_scale * rad; directions the data
    # leave free (singular values below the free-direction test's) take no step, so
    # that rounding in the differences cannot push the pose far along them
    scale = np.ones(n)
    scale[3 if n == 6 else 2 :] = 1.0 / length_scale
    while it < TOL.nominal_iters:
        it += 1
        Jr = _residual_jacobian(batches, R, t, r)
        step, *_ = np.linalg.lstsq(Jr * scale[None, :], -r, rcond=TOL.nominal_rcond)
        step = step * scale
        lam = 1.0
        improved = False
        while lam > TOL.nominal_min_step:
            R2, t2 = _increment(R, t, lam * step)
            r2 = weighted_residuals(batches, R2, t2)
            c2 = float(r2 @ r2)
            if c2 < cost or not np.isfinite(cost):
                improved = True
                break
            lam /= 2.0
        if not improved:
            break
        R, t, r = R2, t2, r2
        gain = cost - c2
        cost = c2
        small_step = float(np.max(np.abs(lam * step))) < TOL.nominal_step
        if gain <= TOL.nominal_gain * max(cost, 1.0) or small_step:
            break
    Jr = _residual_jacobian(batches, R, t)
    # re-orthonormalise R (accumulated products drift at 1e-16 per step)
    if d == 3:
        R = exp_so3(log_so3(R))
    return NominalResult(Pose(R, t), method, _free_directions(Jr, length_scale, n), it)
