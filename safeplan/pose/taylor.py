"""First-order Taylor models over a box: value = affine part + bounded remainder.

Theory section "Guaranteed enclosure" (docs/theory.md). A quantity ``f(xi)`` of the
chart deviation ``xi`` (n,) from the nominal pose is described over a box ``B``
(a parallelepiped about the nominal, see :class:`Box`) by ``(c, g, M)``:

    f(xi) = c + g . xi + e(xi),   |e(xi)| <= M   for every xi in B.

``c`` and ``g`` are the value and the exact gradient at the nominal pose; ``M`` is
a rigorous bound of what the linearisation leaves out. Sums, products and dot
products of models give models again (the usual Taylor-model arithmetic), and the
one non-polynomial primitive, the rotation of a fixed vector by the chart
rotation, has the closed-form remainder (``v_perp`` the part of v orthogonal to w)

    |exp([w]x) v - v - w x v| <= |w|^2 |v_perp| / 2 = |w| |w x v| / 2 <= |w|^2 |v| / 2

(planar: ``|R(a) v - v - a Jv| <= a^2 |v| / 2``).

Vector models carry one Euclidean bound ``M`` on the norm of their remainder.
Every bound is invariant under a rotation of the reference frame (norms are taken
of whole vectors, maxima over the box's corners), so data moved rigidly to another
frame get the same remainders.
Everything is vectorised over k features: ``c`` is (k,) or (k, d), ``g`` (k, n) or
(k, d, n), ``M`` (k,).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from itertools import product

import numpy as np

__all__ = ["Box", "Scalar", "Vector"]


@dataclass(frozen=True, eq=False)
class Box:
    """The trust region: the parallelepiped ``{xi = T u : |u_k| <= 1}`` in the chart.

    An axis-aligned box of half-widths h is ``T = diag(h)``; a box turned to the
    shape of the pose polytope keeps the remainder bounds tight.

    Attributes:
        T: (n, n) invertible matrix whose columns span the box (metres for
            translation rows, radians for rotation rows).
        space: ``"se3"`` (xi = (dt, w)) or ``"se2"`` (xi = (dx, dy, dtheta)).
    """

    T: np.ndarray
    space: str = "se3"

    @classmethod
    def axes(cls, h: np.ndarray, space: str = "se3") -> Box:
        """The axis-aligned box ``|xi_k| <= h_k``."""
        return cls(np.diag(np.asarray(h, dtype=float)), space)

    @property
    def n(self) -> int:
        """Dimension of the chart."""
        return int(self.T.shape[0])

    @property
    def half_widths(self) -> np.ndarray:
        """(n,) ``max |xi_k|`` over the box (its axis-aligned bounding box)."""
        return np.sum(np.abs(self.T), axis=1)

    @cached_property
    def corners(self) -> np.ndarray:
        """(2^(n-1), n) box coordinates ``u`` of one corner of each opposite pair."""
        return np.array([(1.0, *c) for c in product((-1.0, 1.0), repeat=self.n - 1)])

    @cached_property
    def rot_max(self) -> float:
        """Largest rotation angle ``|w|`` over the box (radians), exact: a corner attains it."""
        rows = self.T[3:] if self.space == "se3" else self.T[2:]
        return float(np.max(np.linalg.norm(self.corners @ rows.T, axis=1)))

    def sup_norm(self, G: np.ndarray) -> np.ndarray:
        """``max |G xi|`` over the box for matrices G (k, d, n), exact (a corner attains it)."""
        vals = (G @ self.T) @ self.corners.T  # (k, d, corners), batched matrix products
        return np.sqrt(np.max(np.einsum("kdc,kdc->kc", vals, vals), axis=-1))

    def sup_linear(self, g: np.ndarray) -> np.ndarray:
        """``max |g . xi|`` over the box for gradients g (..., n)."""
        return np.sum(np.abs(g @ self.T), axis=-1)

    def sup_quadratic(self, Q: np.ndarray) -> np.ndarray:
        """Bound of ``|xi^T Q xi|`` over the box for matrices Q (..., n, n)."""
        return np.sum(np.abs(self.T.T @ Q @ self.T), axis=(-1, -2))


@dataclass(frozen=True, eq=False)
class Scalar:
    """Scalar Taylor models of k features: ``c`` (k,), ``g`` (k, n), remainder bound ``M`` (k,)."""

    c: np.ndarray
    g: np.ndarray
    M: np.ndarray
    box: Box

    def sup_affine(self) -> np.ndarray:
        """(k,) bound of ``|c + g . xi|`` over the box."""
        return np.abs(self.c) + self.box.sup_linear(self.g)

    def __add__(self, other: Scalar) -> Scalar:
        return Scalar(self.c + other.c, self.g + other.g, self.M + other.M, self.box)

    def __sub__(self, other: Scalar) -> Scalar:
        return Scalar(self.c - other.c, self.g - other.g, self.M + other.M, self.box)

    def __neg__(self) -> Scalar:
        return Scalar(-self.c, -self.g, self.M, self.box)

    def scale(self, s: float | np.ndarray) -> Scalar:
        """The model times constants ``s`` (scalar or (k,))."""
        s = np.asarray(s, dtype=float)
        return Scalar(self.c * s, self.g * s[..., None], self.M * np.abs(s), self.box)

    def shift(self, a: float | np.ndarray) -> Scalar:
        """The model plus constants ``a``."""
        return Scalar(self.c + a, self.g, self.M, self.box)

    def __mul__(self, other: Scalar) -> Scalar:
        box = self.box
        c = self.c * other.c
        g = self.c[:, None] * other.g + other.c[:, None] * self.g
        quad = box.sup_quadratic(self.g[:, :, None] * other.g[:, None, :])
        M = quad + self.sup_affine() * other.M + other.sup_affine() * self.M + self.M * other.M
        return Scalar(c, g, M, box)


@dataclass(frozen=True, eq=False)
class Vector:
    """Vector Taylor models: ``c`` (k, d), ``G`` (k, d, n); ``M`` (k,) bounds the remainder norm."""

    c: np.ndarray
    G: np.ndarray
    M: np.ndarray
    box: Box

    # ------------------------------------------------------------------ primitives
    @classmethod
    def constant(cls, v: np.ndarray, box: Box) -> Vector:
        """Constant vectors (k, d)."""
        v = np.asarray(v, dtype=float)
        k, d = v.shape
        return cls(v, np.zeros((k, d, box.n)), np.zeros(k), box)

    @classmethod
    def translation(cls, k: int, box: Box) -> Vector:
        """The chart translation ``dt`` (the first d coordinates of xi)."""
        d = 3 if box.space == "se3" else 2
        G = np.zeros((k, d, box.n))
        G[:, :, :d] = np.eye(d)
        return cls(np.zeros((k, d)), G, np.zeros(k), box)

    @classmethod
    def rotated(cls, v: np.ndarray, box: Box) -> Vector:
        """The chart rotation applied to fixed vectors ``v`` (k, d) (reference frame).

        se3: ``exp([w]x) v`` has gradient ``w -> w x v = -[v]x w`` and remainder
        ``|w|^2 |v| / 2``; se2: ``R(a) v`` has gradient ``a -> a J v`` and remainder
        ``a^2 |v| / 2``.
        """
        v = np.asarray(v, dtype=float)
        k, d = v.shape
        G = np.zeros((k, d, box.n))
        if box.space == "se3":
            x, y, z = v[:, 0], v[:, 1], v[:, 2]
            zero = np.zeros(k)
            # w x v = -[v]x w
            G[:, :, 3:] = -np.stack(
                [
                    np.stack([zero, -z, y], -1),
                    np.stack([z, zero, -x], -1),
                    np.stack([-y, x, zero], -1),
                ],
                1,
            )
        else:
            G[:, :, 2] = np.stack([-v[:, 1], v[:, 0]], -1)
        # |exp([w]x) v - v - w x v| <= |w|^2 |v_perp| / 2 = |w| |w x v| / 2
        out = cls(v.copy(), G, np.zeros(k), box)
        rho = box.rot_max
        M = 0.5 * rho * np.minimum(rho * np.linalg.norm(v, axis=1), out.sup_linear_norm())
        return cls(out.c, G, M, box)

    # ------------------------------------------------------------------ arithmetic
    def sup_linear_norm(self) -> np.ndarray:
        """(k,) ``max |G xi|`` over the box (exact, at a corner; frame invariant)."""
        return self.box.sup_norm(self.G)

    def sup_affine_norm(self) -> np.ndarray:
        """(k,) bound of ``|c + G xi|`` over the box."""
        return np.linalg.norm(self.c, axis=1) + self.sup_linear_norm()

    def __add__(self, other: Vector) -> Vector:
        return Vector(self.c + other.c, self.G + other.G, self.M + other.M, self.box)

    def __sub__(self, other: Vector) -> Vector:
        return Vector(self.c - other.c, self.G - other.G, self.M + other.M, self.box)

    def shift(self, a: np.ndarray) -> Vector:
        """The model plus constant vectors ``a`` (k, d)."""
        return Vector(self.c + a, self.G, self.M, self.box)

    def dot_const(self, a: np.ndarray) -> Scalar:
        """Dot products with constant vectors ``a`` (k, d)."""
        a = np.asarray(a, dtype=float)
        return Scalar(
            np.sum(self.c * a, -1),
            np.einsum("kdn,kd->kn", self.G, a),
            self.M * np.linalg.norm(a, axis=1),
            self.box,
        )

    def dot(self, other: Vector) -> Scalar:
        """Dot products of two vector models."""
        box = self.box
        c = np.sum(self.c * other.c, -1)
        g = np.einsum("kdn,kd->kn", self.G, other.c) + np.einsum("kdn,kd->kn", other.G, self.c)
        quad = box.sup_quadratic(np.einsum("kdn,kdm->knm", self.G, other.G))
        M = (
            quad
            + self.sup_affine_norm() * other.M
            + other.sup_affine_norm() * self.M
            + self.M * other.M
        )
        return Scalar(c, g, M, box)

    def times(self, s: Scalar) -> Vector:
        """The vectors times scalar models ``s``."""
        box = self.box
        c = self.c * s.c[:, None]
        G = self.G * s.c[:, None, None] + self.c[:, :, None] * s.g[:, None, :]
        quad = self.sup_linear_norm() * box.sup_linear(s.g)
        M = quad + self.sup_affine_norm() * s.M + s.sup_affine() * self.M + self.M * s.M
        return Vector(c, G, M, box)

    def perp(self) -> Vector:
        """Planar vectors turned by +90 degrees: ``(x, y) -> (-y, x)`` (se2 only)."""
        c = np.stack([-self.c[:, 1], self.c[:, 0]], -1)
        G = np.stack([-self.G[:, 1], self.G[:, 0]], 1)
        return Vector(c, G, self.M, self.box)
