"""Projection of the nominal pose onto each feature's hypersurface (report Appendix IV).

The set of poses consistent with feature i's nominal datum is the hypersurface
``y = f(0, psi)`` over its symmetry variables. The polytope prism of the
feature is centred on the point ``y_i`` of that hypersurface closest to the
nominal pose ``x_bar``. As in Appendix IV we iterate: project ``x_bar`` onto the
tangent plane at the current ``y`` (spanned by ``df/dpsi``), move along the
hypersurface to the symmetry values of that projection, repeat.

Metric (the report leaves it open): in the local chart about the nominal,
``|dx|^2 = |dt|^2 + L^2 |w|^2`` with ``L`` a length scale of the object (its
radius), so that a rotation counts as the displacement it causes at the object's
extremities. In the plane the same with ``theta``.
"""

from __future__ import annotations

import numpy as np

from safeplan.pose.charts import Chart
from safeplan.pose.features import FeatureBatch
from safeplan.tolerances import TOL

__all__ = ["project_nominal"]


def project_nominal(
    batch: FeatureBatch, local: Chart, length_scale: float
) -> tuple[np.ndarray, np.ndarray, int]:
    """Closest consistent poses ``y_i`` to the nominal for every feature of ``batch``.

    Args:
        batch: features of one kind.
        local: the local (or se2) chart anchored at the nominal pose.
        length_scale: ``L`` of the metric, metres.

    Returns:
        ``(R_y, t_y, iterations)`` with R_y (k, d, d), t_y (k, d).
    """
    model = batch.model
    nom = local.nominal
    R_y, t_y = model.seed(batch.data, nom.rotation, nom.position)
    m = len(model.sense)
    nvar = model.n_vars
    w = np.ones(local.dim)
    w[list(local.angular_axes)] = length_scale
    x_nom = local.x_nominal
    it = 0
    mo = None
    while it < TOL.projection_iters:
        it += 1
        if mo is None or not model.fixed_motion:
            mo = model.motion(batch.data, R_y, t_y)
        v, omega = model.twists(batch.data, R_y, t_y, mo)
        x_y = local.coords(R_y, t_y)  # (k, n)
        w_y = x_y[:, 3:] if local.name == "local" else None
        # df/dpsi in the chart: the symmetry columns only
        J = local.columns(R_y, v[:, m:], omega[:, m:], w_y)  # (k, n, s)
        diff = x_nom - x_y
        WJ = w[None, :, None] * J
        Wd = w[None, :] * diff
        # HPROJ: least-squares step onto the tangent plane (normal equations; the
        # symmetry columns of a valid feature are independent)
        G = np.einsum("kns,knt->kst", WJ, WJ)
        G += TOL.zero * np.eye(G.shape[-1])
        step = np.linalg.solve(G, np.einsum("kns,kn->ks", WJ, Wd)[..., None])[..., 0]
        z = np.zeros((batch.k, nvar))
        z[:, m:] = step
        R_y, t_y = model.apply(batch.data, R_y, t_y, z, mo)
        moved = np.linalg.norm(np.einsum("kns,ks->kn", WJ, step), axis=1)
        if np.all(moved <= TOL.projection * length_scale):
            break
    return R_y, t_y, it
