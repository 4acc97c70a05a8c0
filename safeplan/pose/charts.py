"""Pose charts: coordinates ``x`` of pose space and the Jacobian columns they induce.

Theory section "Pose charts":

* ``local`` (default, se3): ``x = (dt, w)`` about the nominal pose,
  ``R = expm([w]x) R_nom``, ``t = t_nom + dt`` (reference frame). No singularity
  near the nominal; a world rotation ``omega`` at pose ``w`` maps to
  ``dw = Jl^-1(w) omega``.
* ``euler_zyz`` (se3, the report's): ``x = (x, y, z, phi, theta, psi)`` with
  ``R = rot(k, phi) rot(j, theta) rot(k, psi)``; ``omega = E(phi, theta) dangles``
  and ``det E = -sin(theta)``: singular at theta = 0 (the identity!) and pi.
* ``se2`` (planar): ``x = (x, y, theta)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from safeplan.errors import InvalidInputError, SingularChartError
from safeplan.pose.rotations import (
    euler_zyz_from_matrix,
    euler_zyz_rate_matrix,
    exp_so3,
    left_jacobian_inv,
    log_so3,
    matrix_from_euler_zyz,
)
from safeplan.tolerances import TOL

__all__ = ["CHARTS", "Chart", "Pose", "make_chart"]

CHARTS = ("local", "euler_zyz", "se2")


@dataclass(frozen=True, eq=False)
class Pose:
    """A rigid pose: object frame -> reference frame, ``q_ref = R q_obj + t``.

    Attributes:
        rotation: (3, 3) or (2, 2) rotation matrix.
        position: (3,) or (2,) position of the object origin.
    """

    rotation: np.ndarray
    position: np.ndarray

    def homogeneous(self) -> np.ndarray:
        """(4, 4) (or (3, 3) in the plane) homogeneous transform."""
        d = self.position.shape[0]
        T = np.eye(d + 1)
        T[:d, :d] = self.rotation
        T[:d, d] = self.position
        return T

    def transform_points(self, points) -> np.ndarray:
        """Points (k, d) of the object frame expressed in the reference frame."""
        return np.asarray(points, float) @ self.rotation.T + self.position


@dataclass(frozen=True, eq=False)
class Chart:
    """A pose chart anchored at a nominal pose.

    Attributes:
        name: one of :data:`CHARTS`.
        nominal: the nominal pose.
    """

    name: str
    nominal: Pose

    @property
    def dim(self) -> int:
        """Pose-space dimension."""
        return 3 if self.name == "se2" else 6

    @property
    def axis_names(self) -> tuple[str, ...]:
        """Names of the chart coordinates."""
        return {
            "local": ("dx", "dy", "dz", "wx", "wy", "wz"),
            "euler_zyz": ("x", "y", "z", "phi", "theta", "psi"),
            "se2": ("x", "y", "theta"),
        }[self.name]

    @property
    def angular_axes(self) -> tuple[int, ...]:
        """Indices of the coordinates measured in radians."""
        return (2,) if self.name == "se2" else (3, 4, 5)

    @property
    def x_nominal(self) -> np.ndarray:
        """Chart coordinates of the nominal pose."""
        R, t = self.nominal.rotation, self.nominal.position
        return self.coords(R[None], t[None])[0]

    def coords(self, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Chart coordinates (k, n) of poses (k, d, d), (k, d)."""
        Rn, tn = self.nominal.rotation, self.nominal.position
        if self.name == "local":
            return np.hstack([t - tn, log_so3(R @ Rn.T)])
        if self.name == "se2":
            return np.column_stack([t, np.arctan2(R[:, 1, 0], R[:, 0, 0])])
        ref = euler_zyz_from_matrix(Rn)
        out = []
        for Ri, ti in zip(R, t, strict=True):
            ang = euler_zyz_from_matrix(Ri)
            # keep phi, psi on the nominal's branch
            for j in (0, 2):
                ang[j] = ref[j] + (ang[j] - ref[j] + np.pi) % (2 * np.pi) - np.pi
            out.append(np.concatenate([ti, ang]))
        return np.array(out)

    def pose(self, x) -> Pose:
        """The pose at chart coordinates ``x`` (n,)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.dim,):
            raise InvalidInputError(f"expected {self.dim} chart coordinates, got shape {x.shape}")
        if self.name == "local":
            return Pose(exp_so3(x[3:]) @ self.nominal.rotation, self.nominal.position + x[:3])
        if self.name == "se2":
            c, s = np.cos(x[2]), np.sin(x[2])
            return Pose(np.array([[c, -s], [s, c]]), x[:2].copy())
        return Pose(matrix_from_euler_zyz(x[3:]), x[:3].copy())

    def poses(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Rotations (k, d, d) and positions (k, d) at chart coordinates (k, n)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if self.name == "local":
            return exp_so3(X[:, 3:]) @ self.nominal.rotation, self.nominal.position + X[:, :3]
        if self.name == "se2":
            c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
            return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2), X[:, :2].copy()
        return matrix_from_euler_zyz(X[:, 3:]), X[:, :3].copy()

    def columns(
        self, R_y: np.ndarray, v: np.ndarray, omega: np.ndarray, w: np.ndarray | None = None
    ) -> np.ndarray:
        """Pose-Jacobian columns (k, n, nvar) from world twists at poses ``R_y``.

        Args:
            R_y: (k, d, d) rotations where the twists act.
            v: (k, nvar, d) origin velocities.
            omega: (k, nvar, r) angular velocities (world frame).
            w: (k, 3) local-chart rotation coordinates of ``R_y``, if already known.

        Raises:
            SingularChartError: the Euler chart is singular at some ``R_y``.
        """
        if self.name == "se2":
            return np.concatenate([v, omega], axis=-1).transpose(0, 2, 1)
        M: Any  # an array, built as a list in the Euler chart
        if self.name == "local":
            if w is None:
                w = log_so3(R_y @ self.nominal.rotation.T)
            M = left_jacobian_inv(w)
        else:
            M = []
            for Ri in R_y:
                ang = euler_zyz_from_matrix(Ri)
                if abs(np.sin(ang[1])) < TOL.euler_singular:
                    raise SingularChartError(
                        "the euler_zyz chart is singular at theta = 0 or pi (here the "
                        f"orientation has theta = {np.degrees(ang[1]):.3g} deg); use chart 'local'"
                    )
                M.append(np.linalg.inv(euler_zyz_rate_matrix(ang)))
            M = np.array(M)
        dang = np.einsum("kij,kvj->kvi", M, omega)
        return np.concatenate([v, dang], axis=-1).transpose(0, 2, 1)

    def singularity_warning(self) -> str | None:
        """A warning when the chart is ill-conditioned at the nominal pose, else None."""
        if self.name != "euler_zyz":
            return None
        theta = euler_zyz_from_matrix(self.nominal.rotation)[1]
        if abs(np.sin(theta)) < TOL.euler_warn:
            return (
                f"euler_zyz chart is near its singularity (theta = {np.degrees(theta):.2f} deg, "
                "singular at 0 and 180 deg): phi and psi extents are unreliable; "
                "use chart 'local'"
            )
        return None


def make_chart(name: str, nominal: Pose) -> Chart:
    """Chart ``name`` anchored at ``nominal``.

    Raises:
        InvalidInputError: unknown chart name.
    """
    if name not in CHARTS:
        raise InvalidInputError(
            f"unknown chart {name!r}; accepted: {list(CHARTS)}", where='field "chart"'
        )
    return Chart(name, nominal)
