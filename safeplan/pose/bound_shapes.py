"""Shapes of error bounds: per-variable boxes, and cones, disks and balls as polytopes.

Theory section "Cone, disk and ball bounds" (docs/theory.md). A bound field of a
feature covers a group of sense variables (a face's two tilts, an edge's two
perpendicular offsets, a vertex's three coordinates). Given as one number it bounds
the group's Euclidean norm: a cone about the sensed vector (tilts), a disk
perpendicular to the edge (offsets) or a ball (vertex coordinates), the same in
every frame. Given as one value per variable it is a box about axes the file names.

A norm bound ``|s| <= eps`` enters the polytope as slabs ``|w_j . s| <= eps`` over a
fixed set of unit directions ``w_j``, whose intersection circumscribes the disk or
ball: a regular ``TOL.cone_sides``-gon in 2-D (over-approximation factor
``1 / cos(pi / K)`` in radius), and in 3-D the 13 symmetry axes of the cube (3 face
normals, 6 edge midpoints, 4 diagonals), factor :data:`BALL_FACTOR`. The directions
are coordinates in the group's own basis, which the feature anchors to the object
(``anchor_batches`` in :mod:`safeplan.pose.features`), so the polytope turns with
the data, not with the data frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from safeplan.tolerances import TOL

__all__ = ["BALL_DIRECTIONS", "BALL_FACTOR", "Design", "disk_directions", "disk_factor"]


def disk_directions(sides: int | None = None) -> np.ndarray:
    """(K/2, 2) unit directions whose slabs bound the regular K-gon about the unit disk.

    The first direction is the group's first basis axis; the others follow at
    ``2 pi / K`` (K = ``sides``, default ``TOL.cone_sides``, even).
    """
    k = int(TOL.cone_sides if sides is None else sides)
    ang = np.arange(k // 2) * (2.0 * np.pi / k)
    return np.column_stack([np.cos(ang), np.sin(ang)])


def disk_factor(sides: int | None = None) -> float:
    """Circumradius of the K-gon of :func:`disk_directions` about the unit disk: ``1/cos(pi/K)``."""
    k = int(TOL.cone_sides if sides is None else sides)
    return float(1.0 / np.cos(np.pi / k))


def _ball_directions() -> np.ndarray:
    axes = [np.eye(3)[i] for i in range(3)]
    edges = [
        np.array(v) / np.sqrt(2.0)
        for v in ((1, 1, 0), (1, -1, 0), (1, 0, 1), (1, 0, -1), (0, 1, 1), (0, 1, -1))
    ]
    diagonals = [np.array((1.0, a, b)) / np.sqrt(3.0) for a, b in product((1, -1), repeat=2)]
    return np.array(axes + edges + diagonals)


#: (13, 3) the cube's symmetry axes: 3 face normals, 6 edge midpoints, 4 diagonals
BALL_DIRECTIONS = _ball_directions()

#: circumradius of ``{|w_j . s| <= 1}`` over :data:`BALL_DIRECTIONS` about the unit ball,
#: 1.128: all 48 of its vertices lie at it, e.g. ``(1, sqrt 3 - sqrt 2, sqrt 2 - 1)``
#: (``tests/test_frames.py`` checks it by vertex enumeration)
BALL_FACTOR = float(np.sqrt(9.0 - 2.0 * np.sqrt(6.0) - 2.0 * np.sqrt(2.0)))


@dataclass(frozen=True, eq=False)
class Design:
    """The rows a batch's bounds put into the polytope, as combinations of sense variables.

    Row r bounds ``|W[r] . s| <= eps`` where ``s`` are the feature's sense variables
    (residuals) and ``eps`` is the bound of variable ``var[r]`` (for a norm bound,
    every variable of the group carries the group's radius).

    Attributes:
        W: (r, m) coefficients of each row over the m sense variables (unit rows).
        var: (r,) a sense variable of the row's group (its own variable for a box row).
        ball: (r,) True for the rows of a norm (cone / disk / ball) bound.
        names: (r,) row names: the sense variable for a box row, ``"tilt@45deg"`` (2-D) or
            ``"position@7"`` (3-D, index into :data:`BALL_DIRECTIONS`) for a norm bound.
        groups: per bound field, ``(variable indices, is a norm bound)``.
    """

    W: np.ndarray
    var: np.ndarray
    ball: np.ndarray
    names: tuple[str, ...]
    groups: tuple[tuple[np.ndarray, bool], ...]

    @property
    def identity(self) -> bool:
        """True when every row is one sense variable (no norm bound)."""
        return not bool(np.any(self.ball))

    @classmethod
    def build(cls, fields: tuple[tuple[str, int], ...], sense: tuple[str, ...], ball) -> Design:
        """The design of bound ``fields`` ((name, count), sense order); ``ball``: norm flags."""
        m = len(sense)
        rows, var, is_ball, names, groups = [], [], [], [], []
        start = 0
        for (name, count), nb in zip(fields, ball, strict=True):
            idx = np.arange(start, start + count)
            groups.append((idx, bool(nb)))
            if nb and count > 1:
                D = disk_directions() if count == 2 else BALL_DIRECTIONS
                for j, w in enumerate(D):
                    row = np.zeros(m)
                    row[idx] = w
                    rows.append(row)
                    var.append(idx[0])
                    is_ball.append(True)
                    if count == 2:
                        deg = np.degrees(np.arctan2(w[1], w[0]))
                        names.append(f"{name}@{deg:.4g}deg")
                    else:
                        names.append(f"{name}@{j}")
            else:
                for i in idx:
                    row = np.zeros(m)
                    row[i] = 1.0
                    rows.append(row)
                    var.append(i)
                    is_ball.append(False)
                    names.append(sense[i])
            start += count
        return cls(
            np.array(rows).reshape(-1, m),
            np.array(var, dtype=int),
            np.array(is_ball, dtype=bool),
            tuple(names),
            tuple(groups),
        )

    def ratios(self, r: np.ndarray) -> np.ndarray:
        """Bound ratios (..., q) of residuals divided by their bounds ``r`` (..., m).

        One value per norm-bounded group (its Euclidean norm) and per box variable
        (its absolute value): the data are met exactly when every ratio is <= 1.
        """
        out = []
        for idx, nb in self.groups:
            part = r[..., idx]
            if nb and idx.shape[0] > 1:
                out.append(np.sqrt(np.sum(part * part, axis=-1, keepdims=True)))
            else:
                out.append(np.abs(part))
        return np.concatenate(out, axis=-1)

    def smooth_margins(self, r: np.ndarray) -> np.ndarray:
        """Differentiable constraint values (>= 0 when met) of residual ratios ``r`` (..., m).

        ``1 - |r_g|^2`` per norm-bounded group, ``1 - r_j`` and ``1 + r_j`` per box variable.
        """
        out = []
        for idx, nb in self.groups:
            part = r[..., idx]
            if nb and idx.shape[0] > 1:
                out.append(1.0 - np.sum(part * part, axis=-1, keepdims=True))
            else:
                out += [1.0 - part, 1.0 + part]
        return np.concatenate(out, axis=-1)
