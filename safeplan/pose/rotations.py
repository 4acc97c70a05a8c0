"""Rotation helpers for the pose core: SO(3) exponential/log, Jacobians, Euler ZYZ.

Implements the orientation parts of the pose charts (theory, "Pose charts").
"""

from __future__ import annotations

import numpy as np

from safeplan.tolerances import TOL

__all__ = [
    "cross3",
    "euler_zyz_from_matrix",
    "euler_zyz_rate_matrix",
    "exp_so3",
    "left_jacobian_inv",
    "log_so3",
    "matrix_from_euler_zyz",
    "rot_axis",
    "skew",
    "tilt_axes",
]


def skew(w: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[w]x`` of (..., 3) vectors, shape (..., 3, 3)."""
    w = np.asarray(w, dtype=float)
    z = np.zeros(w.shape[:-1])
    return np.stack(
        [
            np.stack([z, -w[..., 2], w[..., 1]], -1),
            np.stack([w[..., 2], z, -w[..., 0]], -1),
            np.stack([-w[..., 1], w[..., 0], z], -1),
        ],
        -2,
    )


def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rotation matrices ``expm([w]x)`` (Rodrigues) for (..., 3) rotation vectors."""
    w = np.asarray(w, dtype=float)
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    K = skew(w)
    small = th < TOL.series_angle
    ths = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th**2 / 6.0, np.sin(ths) / ths)
    b = np.where(small, 0.5 - th**2 / 24.0, (1.0 - np.cos(ths)) / ths**2)
    return np.eye(3) + a * K + b * (K @ K)


def log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector ``w`` with ``exp_so3(w) == R`` (|w| <= pi), for (..., 3, 3)."""
    R = np.asarray(R, dtype=float)
    cos = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    th = np.arccos(cos)
    v = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1
    )
    small = th < TOL.series_angle
    s = np.where(small, 1.0, np.sin(th))
    w = np.where(small[..., None], 0.5 * v, (th / (2.0 * s))[..., None] * v)
    # near pi the antisymmetric part vanishes: take the axis from the symmetric part
    near_pi = th > np.pi - TOL.log_near_pi
    if np.any(near_pi):
        B = (R + np.swapaxes(R, -1, -2)) / 2.0 - np.cos(th)[..., None, None] * np.eye(3)
        idx = np.argmax(np.diagonal(B, axis1=-2, axis2=-1), axis=-1)
        col = np.take_along_axis(B, idx[..., None, None].repeat(3, -1), axis=-2)[..., 0, :]
        axis = col / np.linalg.norm(col, axis=-1, keepdims=True)
        sign = np.where(np.sum(axis * v, -1) < 0, -1.0, 1.0)
        w = np.where(near_pi[..., None], (th * sign)[..., None] * axis, w)
    return w


def left_jacobian_inv(w: np.ndarray) -> np.ndarray:
    """Inverse left Jacobian of SO(3) at (..., 3) ``w``.

    If ``R = exp(w)`` is perturbed on the left by a small world rotation ``d``,
    ``exp(d) exp(w) = exp(w + Jl^-1(w) d + O(d^2))``.
    """
    w = np.asarray(w, dtype=float)
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    K = skew(w)
    small = th < TOL.jacobian_series_angle
    ths = np.where(small, 1.0, th)
    c = np.where(small, 1.0 / 12.0, 1.0 / ths**2 - (1.0 + np.cos(ths)) / (2.0 * ths * np.sin(ths)))
    return np.eye(3) - 0.5 * K + c * (K @ K)


def rot_axis(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` (...,) about unit ``axis`` (..., 3)."""
    return exp_so3(np.asarray(axis, float) * np.asarray(angle, float)[..., None])


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of broadcastable (..., 3) arrays (faster than ``np.cross`` on small ones)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def tilt_axes(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tilt/offset axes of sensed unit vectors ``n`` (..., 3).

    ``e1 = unit(n x z)`` (``unit(n x x)`` when ``|n x z| < TOL.axis_pole``), ``e2 = n x e1``.
    """
    n = np.asarray(n, dtype=float)
    zero = np.zeros(n.shape[:-1])
    a = np.stack([n[..., 1], -n[..., 0], zero], axis=-1)  # n x z
    alt = np.stack([zero, n[..., 2], -n[..., 1]], axis=-1)  # n x x
    na = np.sqrt(a[..., 0] ** 2 + a[..., 1] ** 2)[..., None]
    a = np.where(na < TOL.axis_pole, alt, a)
    e1 = a / np.sqrt(np.sum(a * a, axis=-1, keepdims=True))
    return e1, cross3(n, e1)


def matrix_from_euler_zyz(ang: np.ndarray) -> np.ndarray:
    """``rot(k, phi) rot(j, theta) rot(k, psi)`` for (..., 3) angles (phi, theta, psi)."""
    ang = np.asarray(ang, dtype=float)
    z = np.array([0.0, 0.0, 1.0])
    y = np.array([0.0, 1.0, 0.0])
    return rot_axis(z, ang[..., 0]) @ rot_axis(y, ang[..., 1]) @ rot_axis(z, ang[..., 2])


def euler_zyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """ZYZ angles (phi, theta, psi), theta in [0, pi], of a rotation matrix (3, 3).

    At theta = 0 or pi only phi +- psi is defined; psi is then set to 0.
    """
    R = np.asarray(R, dtype=float)
    theta = float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))
    if np.sin(theta) > TOL.euler_singular:
        phi = float(np.arctan2(R[1, 2], R[0, 2]))
        psi = float(np.arctan2(R[2, 1], -R[2, 0]))
    else:
        psi = 0.0
        phi = (
            float(np.arctan2(R[1, 0], R[0, 0]))
            if R[2, 2] > 0
            else float(np.arctan2(-R[1, 0], -R[0, 0]))
        )
    return np.array([phi, theta, psi])


def euler_zyz_rate_matrix(ang: np.ndarray) -> np.ndarray:
    """Matrix ``E`` with world angular velocity ``omega = E @ (dphi, dtheta, dpsi)``.

    ``det E = -sin(theta)``: singular at theta = 0 and pi.
    """
    phi, theta, _ = (float(v) for v in ang)
    z = np.array([0.0, 0.0, 1.0])
    Rz = rot_axis(z, np.array(phi))
    Ry = rot_axis(np.array([0.0, 1.0, 0.0]), np.array(theta))
    return np.column_stack([z, Rz @ np.array([0.0, 1.0, 0.0]), Rz @ Ry @ z])
