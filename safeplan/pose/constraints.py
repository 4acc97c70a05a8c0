"""Pose Jacobians and the linear pose constraints ``A x <= b`` (report sections 4-6).

For feature i linearised at its projected pose ``y_i``, the Jacobian
``J = [df/dsigma, df/dpsi]`` (n x n, chart coordinates) has one column per sense
and symmetry variable. For sense variable j the prism walls are hyperplanes
whose unit normal ``n_j`` is orthogonal to every other column (modified
Gram-Schmidt), signed so that ``n_j . J_j > 0``:

    n_j . x <= n_j . (y_i + eps_j J_j),     -n_j . x <= -n_j . (y_i - eps_j J_j).

(The report's section 6 pseudo-code writes ``J_i`` for ``J_j``.) Equivalently
``n_j`` is row j of ``J^-1``, normalised, and the pair says
``|row_j(J^-1) (x - y_i)| <= eps_j``.
"""

from __future__ import annotations

import numpy as np

from safeplan.errors import InvalidInputError
from safeplan.pose.charts import Chart
from safeplan.pose.features import FeatureBatch
from safeplan.tolerances import TOL

__all__ = ["batch_rows", "gram_schmidt_normals", "pose_jacobians"]


def pose_jacobians(
    batch: FeatureBatch, chart: Chart, R_y: np.ndarray, t_y: np.ndarray
) -> np.ndarray:
    """Pose Jacobians (k, n, n) of the batch's features at poses ``y`` in ``chart``.

    Columns are ordered sense variables first, then symmetry variables.
    """
    v, omega = batch.model.twists(batch.data, R_y, t_y)
    return chart.columns(R_y, v, omega)


def gram_schmidt_normals(J: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit hyperplane normals of the first ``m`` columns of each Jacobian.

    Args:
        J: (k, n, n) Jacobians.
        m: number of sense variables (leading columns).

    Returns:
        ``(N, g)``: N (k, m, n) unit normals with ``N[:, j] . J[:, :, j] > 0``, and
        g (k, m) the normal components ``|J_j - proj(J_j)| / |J_j|`` (0 = singular).
    """
    k, n, _ = J.shape
    N = np.empty((k, m, n))
    g = np.empty((k, m))
    scale = np.linalg.norm(J, axis=1)  # (k, n) column norms
    for j in range(m):
        others = [i for i in range(n) if i != j]
        Q: list[np.ndarray] = []
        for i in others:  # modified Gram-Schmidt on the other columns
            q = J[:, :, i] / np.maximum(scale[:, i], TOL.zero)[:, None]
            for qq in Q:
                q = q - np.sum(qq * q, -1)[:, None] * qq
            nq = np.linalg.norm(q, axis=1)
            Q.append(np.where(nq[:, None] > TOL.unit, q / np.maximum(nq, TOL.zero)[:, None], 0.0))
        r = J[:, :, j] / np.maximum(scale[:, j], TOL.zero)[:, None]
        for qq in Q:
            r = r - np.sum(qq * r, -1)[:, None] * qq
        nr = np.linalg.norm(r, axis=1)
        g[:, j] = nr
        N[:, j] = r / np.maximum(nr, TOL.zero)[:, None]
    return N, g


def batch_rows(
    batch: FeatureBatch, chart: Chart, R_y: np.ndarray, t_y: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Prism walls of the batch's features at their projected poses ``y``.

    Returns:
        ``(N, reach_unit, x_y)``: N (k, m, n) unit normals, reach_unit (k, m) the
        normal component ``n_j . J_j`` of one unit of sense variable j (so
        ``N[:, j] / reach_unit[:, j]`` is row j of ``J^-1``), and x_y (k, n) the chart
        coordinates of the projected poses.

    Raises:
        InvalidInputError: a feature's Jacobian is singular (e.g. polar angles at the pole).
    """
    J = pose_jacobians(batch, chart, R_y, t_y)
    m = len(batch.model.sense)
    N, g = gram_schmidt_normals(J, m)
    bad = np.nonzero(np.min(g, axis=1) < np.sqrt(TOL.unit))[0]
    if bad.size:
        i = int(batch.indices[bad[0]])
        j = int(np.argmin(g[bad[0]]))
        hint = (
            " (polar angles are singular at the poles: use tilt_param 'axes')"
            if "alpha" in batch.model.sense
            else ""
        )
        raise InvalidInputError(
            f"pose Jacobian is singular for sense variable {batch.model.sense[j]!r}{hint}",
            where=f"feature {i}",
        )
    x_y = chart.coords(R_y, t_y)  # (k, n)
    Jj = np.stack([J[:, :, j] for j in range(m)], axis=1)  # (k, m, n)
    return N, np.sum(N * Jj, -1), x_y
