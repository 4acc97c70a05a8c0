"""Pose functions of the sensed feature kinds, vectorised over features of one kind.

Theory sections "Pose functions" and "Pose Jacobians" (report sections 2-4 and
Appendices I-II). Every feature kind is described the same way: about a pose
``y = (R_y, t_y)`` that is exactly consistent with the nominal datum, each of
the n sense and symmetry variables ``z_k`` moves the object rigidly, by a
rotation ``omega_k`` about the sensed point ``p`` and a translation ``tau_k``:

    Q(z) = exp([sum_k z_k omega_k]x),   R(z) = Q(z) R_y,
    t(z) = p + Q(z) (t_y - p + sum_{k symmetric} z_k tau_k) + sum_{k sense} z_k tau_k.

With every sense variable at zero, ``f(0, psi)`` traces the feature's exact
hypersurface of consistent poses. Its derivative at ``z = 0`` is the world twist
``(v_k, omega_k)`` with origin velocity ``v_k = tau_k + omega_k x (t_y - p)``;
a chart turns those twists into the columns of the pose Jacobian.

Each kind also gives ``residual(R, t)``: the values the sense variables would
need for the pose ``(R, t)`` to agree with the datum exactly (zero at the
nominal datum, first-order equal to ``z_sense`` along ``f``). A pose is
exactly consistent with the datum when every bound holds: ``|residual_j| <= eps_j``
for a box, ``|residual_group| <= eps`` for a norm (cone, disk, ball) bound
(:mod:`safeplan.pose.bound_shapes`). Groups of sense variables are expressed in
bases the batch carries (``e1``, ``e2`` tilts; ``f1``, ``f2`` edge offsets; ``B``
vertex axes), so a norm bound's residual norm does not depend on them.

Space ``se3`` uses 3-D vectors; space ``se2`` (the report's section 2) uses 2-D
points and a scalar rotation.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from safeplan.pose.rotations import cross3, exp_so3, tilt_axes
from safeplan.pose.taylor import Box, Scalar, Vector
from safeplan.tolerances import TOL

__all__ = ["KINDS", "KindModel", "Motion"]

_E3 = np.eye(3)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Minimal rotations taking unit vectors ``a`` (k, 3) onto ``b`` (k, 3)."""
    axis = cross3(a, b)
    s = np.linalg.norm(axis, axis=-1)
    c = np.sum(a * b, -1)
    ang = np.arctan2(s, c)
    # antiparallel: any perpendicular axis will do
    perp, _ = tilt_axes(a)
    axis = np.where((s < TOL.zero)[:, None], perp, axis / np.maximum(s, TOL.tiny)[:, None])
    return exp_so3(axis * ang[:, None])


def _rotvec_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation vectors (k, 3) of the minimal rotations taking ``a`` onto ``b``.

    Exactly opposite vectors are half a turn apart about any axis normal to ``a``
    (one is chosen): the angle is pi, the largest, never 0.
    """
    axis = cross3(a, b)
    s = np.linalg.norm(axis, axis=-1)
    c = np.sum(a * b, -1)
    ang = np.arctan2(s, c)
    out = axis * (ang / np.maximum(s, TOL.tiny))[..., None]
    degenerate = s < TOL.tiny
    if np.any(degenerate):
        # a normal to a: crossed with the basis vector least aligned with it
        pick = np.argmin(np.abs(a), axis=-1)
        normal = cross3(a, np.eye(3)[pick])
        normal = normal / np.linalg.norm(normal, axis=-1, keepdims=True)
        turn = np.where((c < 0.0)[..., None], np.pi * normal, 0.0)
        out = np.where(degenerate[..., None], turn, out)
    return out


def _rt(R: np.ndarray) -> np.ndarray:
    """Transposes of one (d, d) or a stack (..., d, d) of rotation matrices."""
    return np.swapaxes(R, -1, -2)


def _polar(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Polar angles (alpha from +z, beta azimuth) of unit vectors (k, 3)."""
    return np.arccos(np.clip(n[..., 2], -1.0, 1.0)), np.arctan2(n[..., 1], n[..., 0])


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


# ---------------------------------------------------------------- enclosure helpers
def _sin_bound(eps: np.ndarray) -> np.ndarray:
    """``max |sin(a)|`` over ``|a| <= eps``."""
    return np.sin(np.minimum(eps, 0.5 * np.pi))


def _rotated_model(data: dict, key: str, R_nom: np.ndarray, box: Box) -> Vector:
    """Model of the model vector ``data[key]`` (k, d) turned by the pose's rotation."""
    return Vector.rotated(data[key] @ R_nom.T, box)


def _point_gap(
    data: dict, R_nom: np.ndarray, t_nom: np.ndarray, box: Box, line: bool = False
) -> Vector:
    """Model of ``t + R u - p``: the predicted model point minus the sensed point.

    For a line (``line=True``) ``u`` is first slid along the model direction to the
    point nearest the sensed point at the nominal pose: the same line, but a short
    gap keeps the products in the offset surrogates (and their remainders) small.
    """
    k = data["p"].shape[0]
    u = data["u"]
    if line:
        p_obj = (data["p"] - t_nom) @ R_nom  # sensed points in the object frame
        u = u + np.sum((p_obj - u) * data["m"], -1)[:, None] * data["m"]
    q = Vector.translation(k, box) + Vector.rotated(u @ R_nom.T, box)
    return q.shift(t_nom - data["p"])


def _plane_gap(data: dict, R_nom: np.ndarray, t_nom: np.ndarray, box: Box) -> Scalar:
    """Model of ``d - (R m) . (p - t)``: signed gap from the sensed point to the predicted plane."""
    k = data["p"].shape[0]
    v = _rotated_model(data, "m", R_nom, box)
    lever = -v.dot_const(data["p"] - t_nom)
    return (lever + v.dot(Vector.translation(k, box))).shift(data["d"])


def _line_offsets(v: Vector, gap: Vector, n: np.ndarray, axes: list[np.ndarray]) -> list[Scalar]:
    """Models of ``(n . v) e . (q' - p)`` for a line sensed with direction ``n``.

    ``q'`` is where the predicted line (through ``gap + p`` along ``v``) crosses the
    plane through ``p`` normal to ``n``: ``(n . v) e . (q' - p) = (n . v) e . gap -
    (n . gap) e . v``. Since ``|n . v| <= 1`` the offset bound carries over.
    """
    D = v.dot_const(n)
    along = gap.dot_const(n)
    return [D * gap.dot_const(e) - along * v.dot_const(e) for e in axes]


def _tilt_models(v: Vector, data: dict, eps: np.ndarray) -> tuple[list[Scalar], np.ndarray]:
    """Tilt surrogates of a sensed unit vector ``n`` against the predicted ``v``.

    The tilt residuals are ``T1 = -(theta / sin theta) v . e2`` and
    ``T2 = (theta / sin theta) v . e1`` (theta the angle between n and v). As
    ``|Tj| <= theta``, ``|v . e2| <= sin |T1|`` and ``|v . e1| <= sin |T2|`` (a box).
    For a cone ``theta <= eps``: ``(-v . e2, v . e1)`` has norm ``sin theta``, so every
    unit combination ``w1 (-v . e2) + w2 (v . e1)`` lies within ``+-sin eps``, the bound
    returned for each (the caller combines the models by its directions).
    """
    return [-v.dot_const(data["e2"]), v.dot_const(data["e1"])], _sin_bound(eps)


@dataclass(frozen=True)
class Motion:
    """Rigid motions of the variables of k features about their reference poses.

    Attributes:
        omega: (k, n, r) rotation axis per variable (r = 3 in se3, 1 in se2).
        tau: (k, n, d) translation of the sensed point per variable (d = 3 or 2).
    """

    omega: np.ndarray
    tau: np.ndarray


class KindModel(ABC):
    """Base of a feature kind. Subclasses fill the class attributes and four methods.

    Array arguments of the methods are stacked over the k features of the kind:
    ``data`` is a dict of arrays (``p`` sensed points, ``n`` sensed unit vectors
    with their tilt axes ``e1``, ``e2`` and, for edges, offset axes ``f1``, ``f2``,
    ``m`` model unit vectors, ``u`` model points, ``d`` model plane offsets, ``B``
    (k, d, d) vertex axes as rows, ``g`` / ``a1``, ``a2`` a point-only edge's offset
    axis (box) or object-frame axes (disk)).
    """

    name: str = ""
    space: str = "se3"
    sense: tuple[str, ...] = ()
    symmetry: tuple[str, ...] = ()
    bounds: tuple[tuple[str, int], ...] = ()  # (bound field, how many sense variables)
    #: True when ``motion`` does not depend on the reference pose (axes from the datum)
    fixed_motion: bool = False

    @property
    def n_vars(self) -> int:
        """Number of variables (the pose-space dimension)."""
        return len(self.sense) + len(self.symmetry)

    @abstractmethod
    def motion(self, data: dict, R_y: np.ndarray, t_y: np.ndarray) -> Motion:
        """Per-variable rotation axes and point translations at reference poses."""

    @abstractmethod
    def residual(self, data: dict, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Sense-variable values that pose ``(R, t)`` requires of each datum.

        ``R`` (d, d) and ``t`` (d,) give (k, m); stacks ``R`` (..., d, d) and
        ``t`` (..., d) give (..., k, m), one row block per pose.
        """

    @abstractmethod
    def seed(self, data: dict, R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exactly consistent poses (k, ...) near the single pose ``(R, t)``."""

    @abstractmethod
    def enclosure(
        self, data: dict, eps: np.ndarray, R_nom: np.ndarray, t_nom: np.ndarray, box: Box
    ) -> tuple[list[Scalar], np.ndarray, np.ndarray]:
        """Surrogates of the sense variables with rigorous remainders over ``box``.

        For sense variable j, a Taylor model ``s_j`` of a quantity that every exactly
        consistent pose keeps within ``[lo_j, hi_j]``: the residual itself where it is
        polynomial in the rotated model vectors, otherwise a polynomial quantity the
        bound ``|residual_j| <= eps_j`` implies (docs/theory.md lists each one). For a
        norm-bounded group (``batch.rows``), ``hi_j`` bounds ``|w . s_group|`` for every
        unit ``w``, the same for each variable of the group.

        Args:
            data: the batch's stacked arrays.
            eps: (k, m) error bounds.
            R_nom: nominal rotation (the box's centre).
            t_nom: nominal position (the box's centre).
            box: the trust region in the local (se2: planar) chart.

        Returns:
            ``(models, lo, hi)``: m scalar models over the k features, and (k, m) bounds.
        """

    # ------------------------------------------------------------------ shared
    def apply(
        self, data: dict, R_y: np.ndarray, t_y: np.ndarray, z: np.ndarray, mo: Motion | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The pose function ``f``: poses (k, ...) after variables ``z`` (k, n) from ``y``.

        ``mo`` is ``motion(data, R_y, t_y)`` when the caller already has it.
        """
        mo = mo if mo is not None else self.motion(data, R_y, t_y)
        m = len(self.sense)
        p = data["p"]
        rot = np.einsum("kn,knr->kr", z, mo.omega)
        trans_sense = np.einsum("kn,knd->kd", z[:, :m], mo.tau[:, :m])
        trans_sym = np.einsum("kn,knd->kd", z[:, m:], mo.tau[:, m:])
        if self.space == "se3":
            Q = exp_so3(rot)
            R = Q @ R_y
            t = p + np.einsum("kij,kj->ki", Q, t_y - p + trans_sym) + trans_sense
        else:
            th = rot[:, 0]
            Q = _rot2(th)
            R = Q @ R_y
            t = p + np.einsum("kij,kj->ki", Q, t_y - p + trans_sym) + trans_sense
        return R, t

    def twists(
        self, data: dict, R_y: np.ndarray, t_y: np.ndarray, mo: Motion | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """World twists of every variable: origin velocities (k, n, d), rotations (k, n, r)."""
        mo = mo if mo is not None else self.motion(data, R_y, t_y)
        lever = (t_y - data["p"])[:, None, :]
        if self.space == "se3":
            v = mo.tau + cross3(mo.omega, lever)
        else:
            w = mo.omega[..., 0]
            v = mo.tau + w[..., None] * np.stack([-lever[..., 1], lever[..., 0]], -1)
        return v, mo.omega


def _rot2(th: np.ndarray) -> np.ndarray:
    c, s = np.cos(th), np.sin(th)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def _stack_axes(k: int, *cols: np.ndarray) -> np.ndarray:
    """Stack per-variable vectors ((k, d) arrays or (d,) constants) into (k, n, d)."""
    out = []
    for c in cols:
        c = np.asarray(c, dtype=float)
        out.append(np.broadcast_to(c, (k, c.shape[-1])) if c.ndim == 1 else c)
    return np.stack(out, axis=1)


def _zeros3(k: int) -> np.ndarray:
    return np.zeros((k, 3))


# ====================================================================== se3 kinds
class FacePointNormal(KindModel):
    """Face sensed by a point and its normal. Model plane ``m . q = d`` (object frame).

    Sense: offset of the point along the sensed normal, two tilts of the normal
    (about ``e1``, ``e2``, or the polar angles alpha, beta). Symmetry: two slides
    in the plane and the spin about the normal.
    """

    name = "face"
    sense = ("offset", "tilt1", "tilt2")
    symmetry = ("slide1", "slide2", "spin")
    bounds = (("offset", 1), ("tilt", 2))
    fixed_motion = True

    def __init__(self, polar: bool = False) -> None:
        self.polar = polar
        if polar:
            self.sense = ("offset", "alpha", "beta")

    def _tilt_axes(self, data: dict) -> tuple[np.ndarray, np.ndarray]:
        n = data["n"]
        if not self.polar:
            return data["e1"], data["e2"]
        _, beta = _polar(n)
        a1 = np.stack([-np.sin(beta), np.cos(beta), np.zeros_like(beta)], -1)
        return a1, np.broadcast_to(np.array([0.0, 0.0, 1.0]), n.shape)

    def motion(self, data, R_y, t_y):
        n = data["n"]
        k = n.shape[0]
        e1, e2 = data["e1"], data["e2"]
        a1, a2 = self._tilt_axes(data)
        z = _zeros3(k)
        omega = _stack_axes(k, z, a1, a2, z, z, n)
        tau = _stack_axes(k, n, z, z, e1, e2, z)
        return Motion(omega, tau)

    def residual(self, data, R, t):
        t = np.asarray(t)[..., None, :]  # broadcast over leading pose axes
        n, p = data["n"], data["p"]
        n_pred = data["m"] @ _rt(R)
        if self.polar:
            a0, b0 = _polar(n)
            a1, b1 = _polar(n_pred)
            tilts = np.stack([a1 - a0, _wrap(b1 - b0)], -1)
        else:
            a = _rotvec_between(n, n_pred)
            tilts = np.stack([np.sum(a * data["e1"], -1), np.sum(a * data["e2"], -1)], -1)
        offset = (data["d"] - np.sum(n_pred * (p - t), -1)) / np.sum(n_pred * n, -1)
        return np.concatenate([offset[..., None], tilts], -1)

    def seed(self, data, R, t):
        n, p = data["n"], data["p"]
        k = n.shape[0]
        Rk = _align(data["m"] @ R.T, n) @ R
        tk = t + (np.sum(n * (p - t), -1) - data["d"])[:, None] * n
        return Rk, np.broadcast_to(tk, (k, 3)).copy()

    def enclosure(self, data, eps, R_nom, t_nom, box):
        # |offset| = |gap| / |n . v| <= eps implies |gap| <= eps
        v = _rotated_model(data, "m", R_nom, box)
        models = [_plane_gap(data, R_nom, t_nom, box)]
        lo, hi = [-eps[:, 0]], [eps[:, 0]]
        if not self.polar:
            tilts, s = _tilt_models(v, data, eps[:, 1:])
            lo_all = np.column_stack([*lo, -s[:, 0], -s[:, 1]])
            return [*models, *tilts], lo_all, -lo_all
        # polar angles: alpha = arccos(v_z) is monotone, so v_z lies between cosines;
        # |sin(beta - beta0)| |v_xy| = |v . (-sin beta0, cos beta0, 0)|
        a0, b0 = _polar(data["n"])
        ea, eb = eps[:, 1], eps[:, 2]
        k = a0.shape[0]
        ez = np.broadcast_to(np.array([0.0, 0.0, 1.0]), (k, 3))
        side = np.stack([-np.sin(b0), np.cos(b0), np.zeros(k)], -1)
        a_lo, a_hi = np.maximum(a0 - ea, 0.0), np.minimum(a0 + ea, np.pi)
        sin_max = np.where(
            (a_lo <= 0.5 * np.pi) & (a_hi >= 0.5 * np.pi),
            1.0,
            np.maximum(np.sin(a_lo), np.sin(a_hi)),
        )
        s_b = sin_max * _sin_bound(eb)
        models += [v.dot_const(ez), v.dot_const(side)]
        lo += [np.cos(a_hi), -s_b]
        hi += [np.cos(a_lo), s_b]
        return models, np.column_stack(lo), np.column_stack(hi)


class FacePoint(KindModel):
    """Face sensed by a point only (no normal). Sense: offset. Symmetry: five."""

    name = "face_point"
    sense = ("offset",)
    symmetry = ("slide1", "slide2", "rot_x", "rot_y", "rot_z")
    bounds = (("offset", 1),)

    def motion(self, data, R_y, t_y):
        n = np.einsum("kij,kj->ki", R_y, data["m"])
        k = n.shape[0]
        e1, e2 = tilt_axes(n)
        z = _zeros3(k)
        omega = _stack_axes(k, z, z, z, _E3[0], _E3[1], _E3[2])
        tau = _stack_axes(k, n, e1, e2, z, z, z)
        return Motion(omega, tau)

    def residual(self, data, R, t):
        t = np.asarray(t)[..., None, :]  # broadcast over leading pose axes
        n_pred = data["m"] @ _rt(R)
        return (data["d"] - np.sum(n_pred * (data["p"] - t), -1))[..., None]

    def seed(self, data, R, t):
        n_pred = data["m"] @ R.T
        k = n_pred.shape[0]
        tk = t + (np.sum(n_pred * (data["p"] - t), -1) - data["d"])[:, None] * n_pred
        return np.broadcast_to(R, (k, 3, 3)).copy(), tk

    def enclosure(self, data, eps, R_nom, t_nom, box):
        return [_plane_gap(data, R_nom, t_nom, box)], -eps, eps.copy()


class EdgePointDirection(KindModel):
    """Edge sensed by a point and its direction. Model line through ``u`` along ``m``.

    Sense: two offsets of the point perpendicular to the sensed direction, two
    tilts of the direction. Symmetry: slide along and spin about the edge.
    """

    name = "edge"
    sense = ("offset1", "offset2", "tilt1", "tilt2")
    symmetry = ("slide", "spin")
    bounds = (("position", 2), ("tilt", 2))
    fixed_motion = True

    def motion(self, data, R_y, t_y):
        n = data["n"]
        k = n.shape[0]
        e1, e2 = data["e1"], data["e2"]
        z = _zeros3(k)
        omega = _stack_axes(k, z, z, e1, e2, z, n)
        tau = _stack_axes(k, data["f1"], data["f2"], z, z, n, z)
        return Motion(omega, tau)

    def residual(self, data, R, t):
        t = np.asarray(t)[..., None, :]  # broadcast over leading pose axes
        n, p = data["n"], data["p"]
        n_pred = data["m"] @ _rt(R)
        base = t + data["u"] @ _rt(R)
        lam = np.sum(n * (p - base), -1) / np.sum(n * n_pred, -1)
        q = base + lam[..., None] * n_pred
        a = _rotvec_between(n, n_pred)
        return np.stack(
            [
                np.sum(data["f1"] * (q - p), -1),
                np.sum(data["f2"] * (q - p), -1),
                np.sum(a * data["e1"], -1),
                np.sum(a * data["e2"], -1),
            ],
            -1,
        )

    def seed(self, data, R, t):
        n, p = data["n"], data["p"]
        Rk = _align(data["m"] @ R.T, n) @ R
        gap = p - t - np.einsum("kij,kj->ki", Rk, data["u"])
        tk = t + gap - np.sum(gap * n, -1)[:, None] * n
        return Rk, tk

    def enclosure(self, data, eps, R_nom, t_nom, box):
        v = _rotated_model(data, "m", R_nom, box)
        gap = _point_gap(data, R_nom, t_nom, box, line=True)
        # |(n . v) (q' - p)| <= |q' - p|: each offset (box) or their norm (disk) carries over
        offsets = _line_offsets(v, gap, data["n"], [data["f1"], data["f2"]])
        tilts, s = _tilt_models(v, data, eps[:, 2:])
        lo = np.column_stack([-eps[:, :2], -s])
        return offsets + tilts, lo, -lo


class EdgePoint(KindModel):
    """Edge sensed by a point only. Sense: two perpendicular offsets. Symmetry: four.

    The offsets are the perpendicular gap from the sensed point to the predicted line,
    in axes perpendicular to the predicted direction ``v = R m``: for a disk bound the
    object's own axes ``R a1``, ``R a2`` (``a = tilt_axes(m)``, object frame), for a box
    ``e1 = unit(g perp v)``, ``e2 = unit(v x g)`` about the file's ``offset_axis`` g.
    """

    name = "edge_point"
    sense = ("offset1", "offset2")
    symmetry = ("slide", "rot_x", "rot_y", "rot_z")
    bounds = (("position", 2),)

    @staticmethod
    def _axes(data: dict, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Offset axes (..., k, 3) at rotations ``R`` (d, d) or (..., d, d)."""
        if "g" not in data:
            return data["a1"] @ _rt(R), data["a2"] @ _rt(R)
        v = data["m"] @ _rt(R)
        e2 = _unit(cross3(v, data["g"]))
        return cross3(e2, v), e2

    def motion(self, data, R_y, t_y):
        n = np.einsum("kij,kj->ki", R_y, data["m"])
        k = n.shape[0]
        if "g" in data:
            e2 = _unit(cross3(n, data["g"]))
            e1 = cross3(e2, n)
        else:
            e1 = np.einsum("kij,kj->ki", R_y, data["a1"])
            e2 = np.einsum("kij,kj->ki", R_y, data["a2"])
        z = _zeros3(k)
        omega = _stack_axes(k, z, z, z, _E3[0], _E3[1], _E3[2])
        tau = _stack_axes(k, e1, e2, n, z, z, z)
        return Motion(omega, tau)

    def residual(self, data, R, t):
        t = np.asarray(t)[..., None, :]  # broadcast over leading pose axes
        p = data["p"]
        n_pred = data["m"] @ _rt(R)
        base = t + data["u"] @ _rt(R)
        foot = base + np.sum((p - base) * n_pred, -1)[..., None] * n_pred
        e1, e2 = self._axes(data, R)
        return np.stack([np.sum(e1 * (foot - p), -1), np.sum(e2 * (foot - p), -1)], -1)

    def seed(self, data, R, t):
        n_pred = data["m"] @ R.T
        k = n_pred.shape[0]
        gap = data["p"] - t - data["u"] @ R.T
        tk = t + gap - np.sum(gap * n_pred, -1)[:, None] * n_pred
        return np.broadcast_to(R, (k, 3, 3)).copy(), tk

    def enclosure(self, data, eps, R_nom, t_nom, box):
        # the residual is the perpendicular gap delta = gap - (gap . v) v in axes
        # perpendicular to the predicted direction v; the surrogates are its
        # components along the nominal axes (fixed vectors)
        v = _rotated_model(data, "m", R_nom, box)
        gap = _point_gap(data, R_nom, t_nom, box, line=True)
        delta = gap - v.times(gap.dot(v))
        e1, e2 = self._axes(data, R_nom)
        models = [delta.dot_const(e1), delta.dot_const(e2)]
        circle = np.linalg.norm(eps, axis=1)
        if "g" not in data:
            # disk: |delta| <= eps, so |delta . w| <= eps for every unit w (and the
            # components along any fixed unit vectors)
            hi = np.column_stack([eps[:, 0], eps[:, 0]])
            return models, -hi, hi
        # box about g: the moving axes differ from the nominal ones by at most
        # |e2(v) - e2(v0)| <= 2 rho / |v0 x g| and |e1(v) - e1(v0)| <= that + rho
        # (|v - v0| <= rho); |delta| <= |eps|
        m0 = data["m"] @ R_nom.T
        rho = min(box.rot_max, 2.0)
        arm = np.linalg.norm(cross3(m0, data["g"]), axis=1)
        turn2 = np.minimum(2.0, 2.0 * rho / np.maximum(arm, TOL.zero))
        turn1 = np.minimum(turn2 + rho, 2.0)
        s1 = np.minimum(eps[:, 0] + circle * turn1, circle)
        s2 = np.minimum(eps[:, 1] + circle * turn2, circle)
        hi = np.column_stack([s1, s2])
        return models, -hi, hi


class Vertex(KindModel):
    """Vertex sensed by a point. Sense: three coordinates. Symmetry: three rotations."""

    name = "vertex"
    sense = ("x", "y", "z")
    symmetry = ("rot_x", "rot_y", "rot_z")
    bounds = (("position", 3),)
    fixed_motion = True

    def motion(self, data, R_y, t_y):
        k = data["p"].shape[0]
        z = _zeros3(k)
        B = data["B"]
        omega = _stack_axes(k, z, z, z, _E3[0], _E3[1], _E3[2])
        tau = _stack_axes(k, B[:, 0], B[:, 1], B[:, 2], z, z, z)
        return Motion(omega, tau)

    def residual(self, data, R, t):
        t = np.asarray(t)[..., None, :]  # broadcast over leading pose axes
        return np.einsum("kij,...kj->...ki", data["B"], t + data["u"] @ _rt(R) - data["p"])

    def seed(self, data, R, t):
        k = data["p"].shape[0]
        return np.broadcast_to(R, (k, 3, 3)).copy(), data["p"] - data["u"] @ R.T

    def enclosure(self, data, eps, R_nom, t_nom, box):
        # exact: the residual is linear in the gap; a ball's |gap| <= eps bounds every
        # unit combination of its components by eps too
        gap = _point_gap(data, R_nom, t_nom, box)
        B = data["B"]
        return [gap.dot_const(B[:, j]) for j in range(3)], -eps, eps.copy()


# ====================================================================== se2 kinds
def _perp(v: np.ndarray) -> np.ndarray:
    return np.stack([-v[..., 1], v[..., 0]], -1)


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


class Vertex2(KindModel):
    """Planar vertex sensed by a point (report section 2). Sense x, y; symmetry theta."""

    name = "vertex"
    space = "se2"
    sense = ("x", "y")
    symmetry = ("rot",)
    bounds = (("position", 2),)
    fixed_motion = True

    def motion(self, data, R_y, t_y):
        k = data["p"].shape[0]
        z2, one, zero = np.zeros((k, 2)), np.ones((k, 1)), np.zeros((k, 1))
        B = data["B"]
        return Motion(_stack_axes(k, zero, zero, one), _stack_axes(k, B[:, 0], B[:, 1], z2))

    def residual(self, data, R, t):
        t = np.asarray(t)[..., None, :]  # broadcast over leading pose axes
        return np.einsum("kij,...kj->...ki", data["B"], t + data["u"] @ _rt(R) - data["p"])

    def seed(self, data, R, t):
        k = data["p"].shape[0]
        return np.broadcast_to(R, (k, 2, 2)).copy(), data["p"] - data["u"] @ R.T

    def enclosure(self, data, eps, R_nom, t_nom, box):
        gap = _point_gap(data, R_nom, t_nom, box)
        B = data["B"]
        return [gap.dot_const(B[:, j]) for j in range(2)], -eps, eps.copy()


class Edge2PointDirection(KindModel):
    """Planar edge sensed by a point and direction. Sense offset, tilt; symmetry slide."""

    name = "edge"
    space = "se2"
    sense = ("offset", "tilt")
    symmetry = ("slide",)
    bounds = (("position", 1), ("tilt", 1))
    fixed_motion = True

    def motion(self, data, R_y, t_y):
        n = data["n"]
        k = n.shape[0]
        one, zero, z2 = np.ones((k, 1)), np.zeros((k, 1)), np.zeros((k, 2))
        return Motion(_stack_axes(k, zero, one, zero), _stack_axes(k, _perp(n), z2, n))

    def residual(self, data, R, t):
        t = np.asarray(t)[..., None, :]  # broadcast over leading pose axes
        n, p = data["n"], data["p"]
        n_pred = data["m"] @ _rt(R)
        base = t + data["u"] @ _rt(R)
        lam = np.sum(n * (p - base), -1) / np.sum(n * n_pred, -1)
        q = base + lam[..., None] * n_pred
        tilt = np.arctan2(_cross2(n, n_pred), np.sum(n * n_pred, -1))
        return np.stack([np.sum(_perp(n) * (q - p), -1), tilt], -1)

    def seed(self, data, R, t):
        n, p = data["n"], data["p"]
        n_pred = data["m"] @ R.T
        ang = np.arctan2(_cross2(n_pred, n), np.sum(n * n_pred, -1))
        Rk = _rot2(ang) @ R
        gap = p - t - np.einsum("kij,kj->ki", Rk, data["u"])
        tk = t + gap - np.sum(gap * n, -1)[:, None] * n
        return Rk, tk

    def enclosure(self, data, eps, R_nom, t_nom, box):
        v = _rotated_model(data, "m", R_nom, box)
        gap = _point_gap(data, R_nom, t_nom, box, line=True)
        side = _perp(data["n"])
        (offset,) = _line_offsets(v, gap, data["n"], [side])
        # |tilt| <= eps implies |sin tilt| = |perp(n) . v| <= sin eps
        s = _sin_bound(eps[:, 1])
        lo = np.column_stack([-eps[:, 0], -s])
        return [offset, v.dot_const(side)], lo, -lo


class Edge2Point(KindModel):
    """Planar edge sensed by a point only. Sense offset; symmetry slide and rotation."""

    name = "edge_point"
    space = "se2"
    sense = ("offset",)
    symmetry = ("slide", "rot")
    bounds = (("position", 1),)

    def motion(self, data, R_y, t_y):
        n = np.einsum("kij,kj->ki", R_y, data["m"])
        k = n.shape[0]
        one, zero, z2 = np.ones((k, 1)), np.zeros((k, 1)), np.zeros((k, 2))
        return Motion(_stack_axes(k, zero, zero, one), _stack_axes(k, _perp(n), n, z2))

    def residual(self, data, R, t):
        t = np.asarray(t)[..., None, :]  # broadcast over leading pose axes
        p = data["p"]
        n_pred = data["m"] @ _rt(R)
        base = t + data["u"] @ _rt(R)
        foot = base + np.sum((p - base) * n_pred, -1)[..., None] * n_pred
        return np.sum(_perp(n_pred) * (foot - p), -1)[..., None]

    def seed(self, data, R, t):
        n_pred = data["m"] @ R.T
        k = n_pred.shape[0]
        gap = data["p"] - t - data["u"] @ R.T
        tk = t + gap - np.sum(gap * n_pred, -1)[:, None] * n_pred
        return np.broadcast_to(R, (k, 2, 2)).copy(), tk

    def enclosure(self, data, eps, R_nom, t_nom, box):
        v = _rotated_model(data, "m", R_nom, box)
        gap = _point_gap(data, R_nom, t_nom, box, line=True)
        return [v.perp().dot(gap)], -eps, eps.copy()


# ---------------------------------------------------------------- curved surfaces
class _Curved(KindModel):
    """A point (and normal) sensed on a cylinder's side or a sphere: shared machinery.

    Model arrays: ``u`` a point on the axis (cylinder) or the centre (sphere), ``m``
    the unit axis (cylinder), ``r`` the radius. The residuals are the radial offset
    ``r - dist(p, axis or centre)`` (positive when the object must move along the
    surface normal to meet the point) and, with a sensed normal, the tilts of the
    sensed normal against the surface normal at the sensed point (the unit radial
    direction), as for faces. Some symmetries are rotations about lines that miss
    the sensed point (the cylinder's axis, the sphere's centre): :meth:`apply`
    performs every symmetry exactly, so that the projected poses stay on the
    datum's hypersurface of consistent poses.
    """

    cylinder: bool = True
    with_normal: bool = True

    def _axis_point(self, data: dict, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Axis point / centre (..., k, 3) at poses ``R`` (..., 3, 3), ``t`` (..., 3)."""
        return np.asarray(t)[..., None, :] + data["u"] @ _rt(R)

    def _radial(self, data: dict, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """``p`` minus its foot on the axis (or the centre): (..., k, 3)."""
        w = data["p"] - self._axis_point(data, R, t)
        if self.cylinder:
            v = data["m"] @ _rt(R)
            w = w - np.sum(w * v, -1)[..., None] * v
        return w

    def residual(self, data, R, t):
        w = self._radial(data, R, t)
        dist = np.linalg.norm(w, axis=-1)
        offset = data["r"] - dist
        if not self.with_normal:
            return offset[..., None]
        n_pred = w / np.maximum(dist, TOL.tiny)[..., None]
        a = _rotvec_between(np.broadcast_to(data["n"], n_pred.shape), n_pred)
        tilts = np.stack([np.sum(a * data["e1"], -1), np.sum(a * data["e2"], -1)], -1)
        return np.concatenate([offset[..., None], tilts], -1)

    def seed(self, data, R, t):
        p, r = data["p"], data["r"]
        k = p.shape[0]
        Rk = np.broadcast_to(R, (k, 3, 3)).copy()
        if self.cylinder and self.with_normal:
            # turn the axis perpendicular to the sensed normal (the least turn)
            n = data["n"]
            v0 = data["m"] @ R.T
            v1 = v0 - np.sum(v0 * n, -1)[:, None] * n
            short = np.linalg.norm(v1, axis=-1) < TOL.zero
            v1 = np.where(short[:, None], tilt_axes(n)[0], v1)
            Rk = _align(v0, _unit(v1)) @ R
        c = np.broadcast_to(t, (k, 3)) + np.einsum("kij,kj->ki", Rk, data["u"])
        if self.with_normal:
            gap = p - data["r"][:, None] * data["n"] - c  # the axis / centre through p - r n
        else:
            w = p - c
            side = np.broadcast_to(_E3[0], w.shape)  # any direction off the axis
            if self.cylinder:
                v = np.einsum("kij,kj->ki", Rk, data["m"])
                w = w - np.sum(w * v, -1)[:, None] * v
                side = tilt_axes(v)[0]
            dist = np.linalg.norm(w, axis=-1)
            away = np.where((dist < TOL.zero)[:, None], side, w)  # p on the axis / centre
            gap = (dist - r)[:, None] * _unit(away)
        if self.cylinder:
            v = np.einsum("kij,kj->ki", Rk, data["m"])
            gap = gap - np.sum(gap * v, -1)[:, None] * v  # the least move of the axis
        return Rk, np.broadcast_to(t, (k, 3)) + gap

    def apply(self, data, R_y, t_y, z, mo=None):
        """Poses after variables ``z`` from ``y``: each symmetry exactly, then the sense moves.

        The symmetries are applied one after another in their order, each a rotation
        about the line through its pivot (``p + omega x tau / |omega|^2``, where its
        twist has ``tau = omega x (p - pivot)``) or a translation; the sense variables
        then move the object about the sensed point as in :meth:`KindModel.apply`.
        Both agree with :meth:`twists` to first order.
        """
        mo = mo if mo is not None else self.motion(data, R_y, t_y)
        p = data["p"]
        m = len(self.sense)
        R, t = np.array(R_y, dtype=float), np.array(t_y, dtype=float)
        for j in range(m, self.n_vars):
            w, tau, zj = mo.omega[:, j], mo.tau[:, j], z[:, j]
            ww = np.sum(w * w, -1)
            turn = ww > 0.0
            pivot = p + cross3(w, tau) / np.where(turn, ww, 1.0)[:, None]
            Q = exp_so3(w * zj[:, None])
            moved = pivot + np.einsum("kij,kj->ki", Q, t - pivot)
            t = np.where(turn[:, None], moved, t + zj[:, None] * tau)
            R = np.where(turn[:, None, None], Q @ R, R)
        Q = exp_so3(np.einsum("kn,knd->kd", z[:, :m], mo.omega[:, :m]))
        t = p + np.einsum("kij,kj->ki", Q, t - p) + np.einsum("kn,knd->kd", z[:, :m], mo.tau[:, :m])
        return Q @ R, t

    def _frame(self, data: dict, R_y: np.ndarray, t_y: np.ndarray):
        """Axis direction (cylinder), axis point / centre and unit radial direction at ``y``."""
        c = t_y + np.einsum("kij,kj->ki", R_y, data["u"])
        v = np.einsum("kij,kj->ki", R_y, data["m"]) if self.cylinder else None
        w = data["p"] - c
        if v is not None:
            w = w - np.sum(w * v, -1)[:, None] * v
        radial = data["n"] if self.with_normal else _unit(w)
        return v, c, radial

    def enclosure(self, data, eps, R_nom, t_nom, box):
        # gap = c - p with c the axis point nearest p at the nominal pose (or the centre)
        gap = _point_gap(data, R_nom, t_nom, box, line=self.cylinder)
        if self.cylinder:
            v = _rotated_model(data, "m", R_nom, box)
            rho = gap - v.times(gap.dot(v))  # from p to its foot on the axis
        else:
            rho = gap
        # offset: s = n0 . w with w = -rho (from the axis / centre to p) and n0 its unit
        # direction at the nominal pose. s <= |w| = dist <= r + e; and s = dist cos(phi)
        # >= (r - e) cos(phi), where sin(phi) = |w_t| / dist <= D / (r - e) with D a
        # bound of the part w_t of w perpendicular to n0 over the box
        r, e0 = data["r"], eps[:, 0]
        n0 = _unit(-rho.c)
        off = rho.dot_const(-n0)
        P0 = np.eye(3)[None] - n0[:, :, None] * n0[:, None, :]
        tang = Vector(
            np.einsum("kij,kj->ki", P0, rho.c), np.einsum("kij,kjn->kin", P0, rho.G), rho.M, box
        )
        near = r - e0
        D = tang.sup_affine_norm()
        cos_min = np.sqrt(np.maximum(1.0 - (D / np.maximum(near, TOL.tiny)) ** 2, 0.0))
        low = np.where((near > 0.0) & (D < near), near * cos_min, -(r + e0))
        models = [off]
        lo, hi = [low], [r + e0]
        if self.with_normal:
            # the unit radial direction is -rho / dist, dist <= r + e: the face's tilt
            # surrogates times dist, within (r + e) times the face's bounds
            tilts, s = _tilt_models(rho, data, eps[:, 1:])
            scale = (r + e0)[:, None] * s
            models += [-tilts[0], -tilts[1]]
            lo += [-scale[:, 0], -scale[:, 1]]
            hi += [scale[:, 0], scale[:, 1]]
        return models, np.column_stack(lo), np.column_stack(hi)


class CylinderPointNormal(_Curved):
    """Point and normal on a cylinder's side. Model: axis through ``u`` along ``m``, radius ``r``.

    Sense: radial offset along the sensed normal, two tilts of the normal. Symmetry:
    the spin about the cylinder's axis, the slide along it, and the turn about the
    sensed normal (the axis stays perpendicular to it).
    """

    name = "cylinder"
    sense = ("offset", "tilt1", "tilt2")
    symmetry = ("spin", "slide", "turn")
    bounds = (("offset", 1), ("tilt", 2))

    def motion(self, data, R_y, t_y):
        n, e1, e2 = data["n"], data["e1"], data["e2"]
        k = n.shape[0]
        v, c, _ = self._frame(data, R_y, t_y)
        z = _zeros3(k)
        spin = cross3(v, data["p"] - c)  # the spin about the axis, seen at p
        omega = _stack_axes(k, z, e1, e2, v, z, n)
        tau = _stack_axes(k, n, z, z, spin, v, z)
        return Motion(omega, tau)


class CylinderPoint(_Curved):
    """Point on a cylinder's side, no normal. Sense: radial offset. Symmetry: five.

    The spin about the axis, the slide along it, and the three rotations about the
    sensed point (each keeps its distance to the axis).
    """

    name = "cylinder_point"
    sense = ("offset",)
    symmetry = ("spin", "slide", "rot_x", "rot_y", "rot_z")
    bounds = (("offset", 1),)
    with_normal = False

    def motion(self, data, R_y, t_y):
        k = data["p"].shape[0]
        v, c, radial = self._frame(data, R_y, t_y)
        z = _zeros3(k)
        spin = cross3(v, data["p"] - c)
        omega = _stack_axes(k, z, v, z, _E3[0], _E3[1], _E3[2])
        tau = _stack_axes(k, radial, spin, v, z, z, z)
        return Motion(omega, tau)


class SpherePointNormal(_Curved):
    """Point and normal on a sphere. Model: centre ``u``, radius ``r``.

    Sense: radial offset along the sensed normal, two tilts of the normal. Symmetry:
    the three rotations about the centre.
    """

    name = "sphere"
    sense = ("offset", "tilt1", "tilt2")
    symmetry = ("turn1", "turn2", "spin")
    bounds = (("offset", 1), ("tilt", 2))
    cylinder = False

    def motion(self, data, R_y, t_y):
        n, e1, e2 = data["n"], data["e1"], data["e2"]
        k = n.shape[0]
        _, c, _ = self._frame(data, R_y, t_y)
        lever = data["p"] - c
        z = _zeros3(k)
        omega = _stack_axes(k, z, e1, e2, e1, e2, n)
        tau = _stack_axes(k, n, z, z, cross3(e1, lever), cross3(e2, lever), cross3(n, lever))
        return Motion(omega, tau)


class SpherePoint(_Curved):
    """Point on a sphere, no normal. Sense: radial offset. Symmetry: five.

    Two rotations about the centre (about axes perpendicular to the radial
    direction: the point slides over the sphere) and the three rotations about the
    sensed point.
    """

    name = "sphere_point"
    sense = ("offset",)
    symmetry = ("turn1", "turn2", "rot_x", "rot_y", "rot_z")
    bounds = (("offset", 1),)
    cylinder = False
    with_normal = False

    def motion(self, data, R_y, t_y):
        k = data["p"].shape[0]
        _, c, radial = self._frame(data, R_y, t_y)
        a1, a2 = tilt_axes(radial)
        lever = data["p"] - c
        z = _zeros3(k)
        omega = _stack_axes(k, z, a1, a2, _E3[0], _E3[1], _E3[2])
        tau = _stack_axes(k, radial, cross3(a1, lever), cross3(a2, lever), z, z, z)
        return Motion(omega, tau)


#: (space, kind name, has direction, polar) -> model
KINDS: dict[tuple[str, str, bool], KindModel] = {
    ("se3", "face", True): FacePointNormal(),
    ("se3", "face", False): FacePoint(),
    ("se3", "edge", True): EdgePointDirection(),
    ("se3", "edge", False): EdgePoint(),
    ("se3", "vertex", False): Vertex(),
    ("se3", "cylinder", True): CylinderPointNormal(),
    ("se3", "cylinder", False): CylinderPoint(),
    ("se3", "sphere", True): SpherePointNormal(),
    ("se3", "sphere", False): SpherePoint(),
    ("se2", "vertex", False): Vertex2(),
    ("se2", "edge", True): Edge2PointDirection(),
    ("se2", "edge", False): Edge2Point(),
}
FACE_POLAR = FacePointNormal(polar=True)
