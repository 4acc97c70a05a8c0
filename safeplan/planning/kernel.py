"""Compiled kernels of the planning stage: FK, bounding volumes, distance bounds, certified edges.

The numpy path (:mod:`.validity`, :mod:`.motion`) spends most of its time in Python
and numpy call overhead: a configuration costs tens of microseconds whatever its
arithmetic. These functions do the same work compiled (:mod:`safeplan.adapters.numba_`),
on the same data, under the same rules, so that a certified edge costs about what a
few discrete state checks cost.

What they compute, and why it is sound:

- :func:`forward_kinematics`: ``T_j = T_parent(j) @ T_parent_joint(j) @ X_j(q_j)``
  (Rodrigues for revolute joints), as Pinocchio does (checked against it in the tests).
- :func:`_broadphase`: the broadphase lower bounds of the pairs, as
  ``ValidityChecker._place_bounds``: a moving body's bounding sphere against an
  obstacle's oriented box, or two spheres; ``<= 0`` says nothing.
- :func:`pair_lower_bound`: a lower bound on the distance between the two convex
  polytopes of a pair (body vertices in their joint frames, obstacle vertices in the
  world), by GJK on their vertex sets. For ANY direction ``v != 0``, with ``w`` the
  point of the Minkowski difference ``Z = A - B`` that minimises ``v . z`` (exact
  support functions over the vertices), every point of ``Z`` satisfies ``v . z >= v .
  w``, so the distance (the length of the shortest ``z``) is at least ``v . w / |v|``.
  GJK only steers ``v`` towards the closest point of ``Z``; the bound's validity does
  not depend on its simplex arithmetic, only on the supports. When the origin lies
  in ``Z`` (the pair overlaps) every such bound is ``<= 0``. Pads (bodies given as
  grown hulls) are subtracted.
- :func:`certify_edge`: the certified motion check of :class:`.motion.MotionCertifier`
  with the same bounds: a pair with distance lower bounds ``d0``, ``d1`` at an
  interval's ends and motion bound ``m`` over it is free on the whole interval when
  ``d0 + d1 > m``; ``m`` is the reach-radius bound ``W @ |dq|`` or, for body-vs-scene
  pairs of a revolute chain, the smaller midpoint bound of
  :meth:`.motion.MotionCertifier._local_motion` (same formula, :func:`_body_motion`).
  A body-vs-scene pair is also settled on a half interval when its gaps ``g0``, ``g1``
  along one unit direction ``n`` (its last GJK direction; ``g = min n . a - max n . b``,
  which is positive only when the plane normal to ``n`` separates the pair, and never
  more than the distance) exceed the pair's motion bound along ``n``
  (:func:`_directional_half`: only the velocity's component along ``n`` and the
  rotation about axes across ``n`` move the gap); for any fixed ``n`` the gap stays
  positive on the interval when ``g0 + g1`` exceeds that bound, by the same argument
  as for distances. Intervals are bisected breadth first; every midpoint is
  collision-checked on the pairs still open; the edge is rejected on a collision,
  when a motion bound falls below ``min_motion`` with a pair still open, or when the
  evaluation budget is spent. Nothing is accepted on a sample.

Every distance bound is used minus ``slack`` (as in the numpy path), and a pair whose
bound minus slack is ``<= 0`` at a configuration counts as a collision there.
"""

from __future__ import annotations

import math

import numpy as np

from safeplan.adapters.numba_ import borrow, jit
from safeplan.tolerances import TOL

__all__ = [
    "FLOAT_LAYOUT",
    "INT_LAYOUT",
    "certify_edge",
    "compiled",
    "end_size",
    "forward_kinematics",
    "gjk_lower_bound",
    "is_free",
    "node_eval",
    "node_free",
    "pack",
    "packed",
    "pair_bounds",
    "pair_lower_bound",
]

#: a pair is also tested along its last GJK direction when the motion bound along that
#: direction is below this fraction of the isotropic one (below that the saving in
#: bisection outweighs the supports the test takes)
_DIRECTIONAL_FROM = 0.7
#: GJK iterations at most (polytopes converge in far fewer; the bound holds at any stop).
_GJK_ITERATIONS = 64
#: GJK stops once the gap between its upper and lower bound is below this fraction of
#: the upper bound (``TOL.kernel_gjk_gap``).
_GJK_REL_GAP = TOL.kernel_gjk_gap


# ---------------------------------------------------------------------- kinematics
@jit
def forward_kinematics(q, base, parent, T_pj, axes, prismatic, J):
    """Joint placements at ``q`` into ``J`` ((dof + 1, 4, 4); ``J[0]`` = ``base``)."""
    dof = q.shape[0]
    for a in range(4):
        for b in range(4):
            J[0, a, b] = base[a, b]
    M = np.empty((4, 4))
    for j in range(1, dof + 1):
        P = J[parent[j - 1]]
        T = T_pj[j - 1]
        for a in range(4):
            for b in range(4):
                s = 0.0
                for k in range(4):
                    s += P[a, k] * T[k, b]
                M[a, b] = s
        x = q[j - 1]
        ax, ay, az = axes[j - 1, 0], axes[j - 1, 1], axes[j - 1, 2]
        out = J[j]
        if prismatic[j - 1]:
            for a in range(4):
                for b in range(4):
                    out[a, b] = M[a, b]
            for a in range(3):
                out[a, 3] += x * (M[a, 0] * ax + M[a, 1] * ay + M[a, 2] * az)
            continue
        c, s_ = math.cos(x), math.sin(x)
        t = 1.0 - c
        R00, R01, R02 = c + t * ax * ax, t * ax * ay - s_ * az, t * ax * az + s_ * ay
        R10, R11, R12 = t * ax * ay + s_ * az, c + t * ay * ay, t * ay * az - s_ * ax
        R20, R21, R22 = t * ax * az - s_ * ay, t * ay * az + s_ * ax, c + t * az * az
        for a in range(3):
            m0, m1, m2 = M[a, 0], M[a, 1], M[a, 2]
            out[a, 0] = m0 * R00 + m1 * R10 + m2 * R20
            out[a, 1] = m0 * R01 + m1 * R11 + m2 * R21
            out[a, 2] = m0 * R02 + m1 * R12 + m2 * R22
            out[a, 3] = M[a, 3]
        out[3, 0] = 0.0
        out[3, 1] = 0.0
        out[3, 2] = 0.0
        out[3, 3] = 1.0


@jit(inline=True)
def _centres(J, body_joint, centre, C):
    """World centres of the bodies' bounding spheres into ``C`` ((nm, 3))."""
    for b in range(body_joint.shape[0]):
        T = J[body_joint[b]]
        for a in range(3):
            C[b, a] = T[a, 0] * centre[b, 0] + T[a, 1] * centre[b, 1] + T[a, 2] * centre[b, 2]
            C[b, a] += T[a, 3]


@jit
def _broadphase(
    J, body_joint, centre, pair_a, pair_b, rho, obb_o, obb_R, obb_h, slack,
    pairs, count, subset, out,
):  # fmt: skip
    """Broadphase lower bounds minus ``slack`` into ``out[p]``, at joint placements ``J``.

    For ``p = pairs[i]`` (``subset``) or ``p = i`` (every pair), ``i < count``: a
    moving body's bounding sphere against an obstacle's oriented box, or two spheres.
    """
    nm = body_joint.shape[0]
    C = np.empty((nm, 3))
    _centres(J, body_joint, centre, C)
    for i in range(count):
        p = pairs[i] if subset else i
        a, b = pair_a[p], pair_b[p]
        if b < nm:
            dx, dy, dz = C[a, 0] - C[b, 0], C[a, 1] - C[b, 1], C[a, 2] - C[b, 2]
            out[p] = math.sqrt(dx * dx + dy * dy + dz * dz) - rho[p] - slack
            continue
        k = b - nm
        dx, dy, dz = C[a, 0] - obb_o[k, 0], C[a, 1] - obb_o[k, 1], C[a, 2] - obb_o[k, 2]
        s = 0.0
        for r in range(3):
            e = abs(dx * obb_R[k, 0, r] + dy * obb_R[k, 1, r] + dz * obb_R[k, 2, r]) - obb_h[k, r]
            if e > 0.0:
                s += e * e
        out[p] = math.sqrt(s) - rho[p] - slack


# ---------------------------------------------------------------------- distances
@jit(inline=True)
def _support(V, lo, hi, Ts, t, ux, uy, uz, aoff, adj, climb, at):
    """Vertex of ``V[lo:hi]`` (frame ``Ts[t]``) farthest along world ``u``.

    Returns its index and its world coordinates (scalars: no array is allocated).
    With ``climb`` the search walks the hull's edge graph (the neighbours of vertex
    ``i`` are ``adj[aoff[i]:aoff[i + 1]]``) from vertex ``at`` to a vertex none of
    whose neighbours is farther along ``u``: on a convex polytope's edge graph (or any
    graph containing it) that local maximum of a linear function is the global one.
    Otherwise every vertex is scanned.
    """
    # direction in the vertices' frame: R^T u
    lx = Ts[t, 0, 0] * ux + Ts[t, 1, 0] * uy + Ts[t, 2, 0] * uz
    ly = Ts[t, 0, 1] * ux + Ts[t, 1, 1] * uy + Ts[t, 2, 1] * uz
    lz = Ts[t, 0, 2] * ux + Ts[t, 1, 2] * uy + Ts[t, 2, 2] * uz
    if climb:
        arg = at if lo <= at < hi else lo
        best = V[arg, 0] * lx + V[arg, 1] * ly + V[arg, 2] * lz
        moved = True
        while moved:
            moved = False
            for e in range(aoff[arg], aoff[arg + 1]):
                i = adj[e]
                d = V[i, 0] * lx + V[i, 1] * ly + V[i, 2] * lz
                if d > best:
                    best, arg, moved = d, i, True
    else:
        best, arg = -np.inf, lo
        for i in range(lo, hi):
            d = V[i, 0] * lx + V[i, 1] * ly + V[i, 2] * lz
            if d > best:
                best, arg = d, i
    x, y, z = V[arg, 0], V[arg, 1], V[arg, 2]
    return (
        arg,
        Ts[t, 0, 0] * x + Ts[t, 0, 1] * y + Ts[t, 0, 2] * z + Ts[t, 0, 3],
        Ts[t, 1, 0] * x + Ts[t, 1, 1] * y + Ts[t, 1, 2] * z + Ts[t, 1, 3],
        Ts[t, 2, 0] * x + Ts[t, 2, 1] * y + Ts[t, 2, 2] * z + Ts[t, 2, 3],
    )


@jit(inline=True)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@jit(inline=True)
def _closest_triangle(a, b, c, v):
    """Closest point of triangle abc to the origin into ``v``; mask of the vertices used."""
    ab0, ab1, ab2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    ac0, ac1, ac2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    d1 = -(ab0 * a[0] + ab1 * a[1] + ab2 * a[2])
    d2 = -(ac0 * a[0] + ac1 * a[1] + ac2 * a[2])
    if d1 <= 0.0 and d2 <= 0.0:
        v[0], v[1], v[2] = a[0], a[1], a[2]
        return 1
    d3 = -(ab0 * b[0] + ab1 * b[1] + ab2 * b[2])
    d4 = -(ac0 * b[0] + ac1 * b[1] + ac2 * b[2])
    if d3 >= 0.0 and d4 <= d3:
        v[0], v[1], v[2] = b[0], b[1], b[2]
        return 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        t = d1 / (d1 - d3)
        v[0], v[1], v[2] = a[0] + t * ab0, a[1] + t * ab1, a[2] + t * ab2
        return 3
    d5 = -(ab0 * c[0] + ab1 * c[1] + ab2 * c[2])
    d6 = -(ac0 * c[0] + ac1 * c[1] + ac2 * c[2])
    if d6 >= 0.0 and d5 <= d6:
        v[0], v[1], v[2] = c[0], c[1], c[2]
        return 4
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        t = d2 / (d2 - d6)
        v[0], v[1], v[2] = a[0] + t * ac0, a[1] + t * ac1, a[2] + t * ac2
        return 5
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        v[0] = b[0] + t * (c[0] - b[0])
        v[1] = b[1] + t * (c[1] - b[1])
        v[2] = b[2] + t * (c[2] - b[2])
        return 6
    den = va + vb + vc
    if den == 0.0:  # degenerate triangle: keep its first edge
        v[0], v[1], v[2] = a[0], a[1], a[2]
        return 1
    s, t = vb / den, vc / den
    v[0] = a[0] + s * ab0 + t * ac0
    v[1] = a[1] + s * ab1 + t * ac1
    v[2] = a[2] + s * ab2 + t * ac2
    return 7


@jit(inline=True)
def _reduce(S, n, v):
    """Closest point of the simplex ``S[:n]`` to the origin into ``v``.

    The simplex is reduced in place to the vertices that support that point. Returns
    the new size (0: the origin lies in the simplex).
    """
    if n == 1:
        v[0], v[1], v[2] = S[0, 0], S[0, 1], S[0, 2]
        return 1
    if n == 2:
        a, b = S[0], S[1]
        e0, e1, e2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        ee = e0 * e0 + e1 * e1 + e2 * e2
        t = -(a[0] * e0 + a[1] * e1 + a[2] * e2) / ee if ee > 0.0 else 0.0
        if t <= 0.0:
            v[0], v[1], v[2] = a[0], a[1], a[2]
            return 1
        if t >= 1.0:
            v[0], v[1], v[2] = b[0], b[1], b[2]
            S[0, 0], S[0, 1], S[0, 2] = b[0], b[1], b[2]
            return 1
        v[0], v[1], v[2] = a[0] + t * e0, a[1] + t * e1, a[2] + t * e2
        return 2
    if n == 3:
        return _keep_triangle(S, 0, 1, 2, _closest_triangle(S[0], S[1], S[2], v))
    # tetrahedron: the origin inside, or the closest of the faces it lies outside of
    faces = ((0, 1, 2, 3), (0, 1, 3, 2), (0, 2, 3, 1), (1, 2, 3, 0))
    best = np.inf
    bi = -1
    bmask = 0
    tmp = np.empty(3)
    bv = np.empty(3)
    for f in range(4):
        i, j, k, o = faces[f]
        a, b, c, d = S[i], S[j], S[k], S[o]
        n0 = (b[1] - a[1]) * (c[2] - a[2]) - (b[2] - a[2]) * (c[1] - a[1])
        n1 = (b[2] - a[2]) * (c[0] - a[0]) - (b[0] - a[0]) * (c[2] - a[2])
        n2 = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        sp = -(a[0] * n0 + a[1] * n1 + a[2] * n2)
        sd = (d[0] - a[0]) * n0 + (d[1] - a[1]) * n1 + (d[2] - a[2]) * n2
        if sd != 0.0 and sp * sd >= 0.0:
            continue  # the origin is on the fourth vertex's side of this face
        mask = _closest_triangle(a, b, c, tmp)
        dd = tmp[0] * tmp[0] + tmp[1] * tmp[1] + tmp[2] * tmp[2]
        if dd < best:
            best, bi, bmask = dd, f, mask
            bv[0], bv[1], bv[2] = tmp[0], tmp[1], tmp[2]
    if bi < 0:
        v[0], v[1], v[2] = 0.0, 0.0, 0.0
        return 0
    v[0], v[1], v[2] = bv[0], bv[1], bv[2]
    i, j, k, _ = faces[bi]
    return _keep_triangle(S, i, j, k, bmask)


@jit(inline=True)
def _keep_triangle(S, i, j, k, mask):
    """Keep the vertices of triangle (i, j, k) of ``S`` that ``mask`` names, at the front."""
    a0, a1, a2 = S[i, 0], S[i, 1], S[i, 2]
    b0, b1, b2 = S[j, 0], S[j, 1], S[j, 2]
    c0, c1, c2 = S[k, 0], S[k, 1], S[k, 2]
    if mask == 1:
        S[0, 0], S[0, 1], S[0, 2] = a0, a1, a2
        return 1
    if mask == 2:
        S[0, 0], S[0, 1], S[0, 2] = b0, b1, b2
        return 1
    if mask == 4:
        S[0, 0], S[0, 1], S[0, 2] = c0, c1, c2
        return 1
    if mask == 3:
        S[0, 0], S[0, 1], S[0, 2] = a0, a1, a2
        S[1, 0], S[1, 1], S[1, 2] = b0, b1, b2
        return 2
    if mask == 5:
        S[0, 0], S[0, 1], S[0, 2] = a0, a1, a2
        S[1, 0], S[1, 1], S[1, 2] = c0, c1, c2
        return 2
    if mask == 6:
        S[0, 0], S[0, 1], S[0, 2] = b0, b1, b2
        S[1, 0], S[1, 1], S[1, 2] = c0, c1, c2
        return 2
    S[0, 0], S[0, 1], S[0, 2] = a0, a1, a2
    S[1, 0], S[1, 1], S[1, 2] = b0, b1, b2
    S[2, 0], S[2, 1], S[2, 2] = c0, c1, c2
    return 3


@jit
def gjk_lower_bound(
    VA, la, ha, aa, ja, ca, TA, ta, VB, lb_, hb, ab, jb, cb, TB, tb, dirs, p, enough
):  # fmt: skip
    """Lower bound on the distance between two convex vertex sets, by GJK.

    The sets are the vertices ``VA[la:ha]`` (frame ``TA[ta]``, hull edge graph ``aa``,
    ``ja``, walked when ``ca``: see :func:`_support`) and ``VB[lb_:hb]`` (``TB[tb]``,
    ``ab``, ``jb``, ``cb``). ``dirs[p]`` is the search state: ``dirs[p, :3]``, any
    nonzero vector from B towards A to start from, is overwritten with the last search
    direction (a good start for the same pair at a nearby configuration);
    ``dirs[p, 3:5]``, the vertices the support walks start from (indices, as floats;
    out of range: the first vertex), with the last support vertices. The search stops
    early once the bound exceeds ``enough`` (pass ``inf`` for the tightest bound): a
    caller that only needs to know that the distance is above some value saves the
    iterations that would tighten it further.
    """
    S = np.empty((4, 3))
    v = dirs[p]
    if v[0] == 0.0 and v[1] == 0.0 and v[2] == 0.0:
        v[0] = 1.0
    ia, ib = int(v[3]), int(v[4])
    n = 0
    lower = -np.inf
    for _ in range(_GJK_ITERATIONS):
        ia, ax, ay, az = _support(VA, la, ha, TA, ta, -v[0], -v[1], -v[2], aa, ja, ca, ia)
        ib, bx, by, bz = _support(VB, lb_, hb, TB, tb, v[0], v[1], v[2], ab, jb, cb, ib)
        w0, w1, w2 = ax - bx, ay - by, az - bz
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        vw = v[0] * w0 + v[1] * w1 + v[2] * w2
        bound = vw / math.sqrt(vv)
        if bound > lower:
            lower = bound
            if lower > enough:
                break
        if vv - vw <= _GJK_REL_GAP * vv:
            break
        S[n, 0], S[n, 1], S[n, 2] = w0, w1, w2
        k0, k1, k2 = v[0], v[1], v[2]
        n = _reduce(S, n + 1, v)
        if n == 0 or (v[0] == 0.0 and v[1] == 0.0 and v[2] == 0.0):
            # the origin is in the Minkowski difference (the pair overlaps): keep the
            # last direction as the next start
            v[0], v[1], v[2] = k0, k1, k2
            break
    v[3], v[4] = ia, ib
    return lower


_I4 = np.eye(4).reshape(1, 4, 4)
_NO_PAIRS = np.zeros(0, dtype=np.int64)


@jit
def pair_lower_bound(p, J, m, dirs, enough):
    """:func:`gjk_lower_bound` of pair ``p`` at joint placements ``J``, pads subtracted.

    The search may stop once the bound (pads subtracted) exceeds ``enough``.

    ``m`` is the model tuple an entry point unpacks (:func:`_model`); ``dirs`` ((P, 5))
    keeps each pair's GJK search state: its last direction (zeros: start from the
    centres) and its last support vertices (see :func:`gjk_lower_bound`).
    """
    body_joint, centre, pair_a, pair_b = m[0], m[1], m[2], m[3]
    verts, voff, pad, overts, ooff, ocentre = m[8], m[9], m[10], m[11], m[12], m[13]
    vadj_off, vadj, vclimb, oadj_off, oadj, oclimb = m[15], m[16], m[17], m[18], m[19], m[20]
    nm = body_joint.shape[0]
    a, b = pair_a[p], pair_b[p]
    # no array views here (each costs reference counting): index J and dirs directly
    ta = body_joint[a]
    if dirs[p, 0] == 0.0 and dirs[p, 1] == 0.0 and dirs[p, 2] == 0.0:
        for i in range(3):
            c = J[ta, i, 0] * centre[a, 0] + J[ta, i, 1] * centre[a, 1]
            dirs[p, i] = c + J[ta, i, 2] * centre[a, 2] + J[ta, i, 3]
        if b < nm:
            tb = body_joint[b]
            for i in range(3):
                c = J[tb, i, 0] * centre[b, 0] + J[tb, i, 1] * centre[b, 1]
                dirs[p, i] -= c + J[tb, i, 2] * centre[b, 2] + J[tb, i, 3]
        else:
            for i in range(3):
                dirs[p, i] -= ocentre[b - nm, i]
    la, ha, ca = voff[a], voff[a + 1], vclimb[a]
    if b < nm:
        d = gjk_lower_bound(
            verts, la, ha, vadj_off, vadj, ca, J, ta,
            verts, voff[b], voff[b + 1], vadj_off, vadj, vclimb[b], J, body_joint[b],
            dirs, p, enough + pad[a] + pad[b],
        )  # fmt: skip
        return d - pad[a] - pad[b]
    k = b - nm
    d = gjk_lower_bound(
        verts, la, ha, vadj_off, vadj, ca, J, ta,
        overts, ooff[k], ooff[k + 1], oadj_off, oadj, oclimb[k], _I4, 0, dirs, p, enough + pad[a],
    )  # fmt: skip
    return d - pad[a]


@jit
def _pair_bounds(Jn, at, pairs, m, stop_at, out):
    """:func:`pair_lower_bound` of ``pairs[e]`` at placements ``Jn[at[e]]`` into ``out[e]``.

    Stops at the first bound ``<= stop_at`` and returns how many were computed.
    """
    dirs = np.zeros((m[2].shape[0], 5))
    for e in range(pairs.shape[0]):
        p = pairs[e]
        dirs[p, 0] = dirs[p, 1] = dirs[p, 2] = 0.0
        out[e] = pair_lower_bound(p, Jn[at[e]], m, dirs, np.inf)
        if out[e] <= stop_at:
            return e + 1
    return pairs.shape[0]


@jit
def _node_eval(q, m, kin, slack, J, bound):
    """FK and broadphase bounds (minus ``slack``) at ``q`` into ``J`` and ``bound``."""
    forward_kinematics(q, kin[0], kin[1], kin[2], kin[3], kin[4], J)
    P = m[2].shape[0]
    _broadphase(
        J, m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], slack, _NO_PAIRS, P, False, bound
    )  # fmt: skip


@jit
def _node_free(J, m, slack, bound, exact, pairs, need, dirs):
    """-1 when a pair of ``pairs`` overlaps at ``J``, else the number of GJK bounds computed.

    Pairs whose bound is ``<= 0`` and not exact yet get their GJK bound (minus
    ``slack``); the node is in collision when one of those is still ``<= 0``. The
    search for ``pairs[i]`` may stop once its bound exceeds ``max(need[i], 0)`` (what
    the caller needs to know); a bound found that way is not marked exact, so a later
    request for more runs the search again.
    """
    n = 0
    for i in range(pairs.shape[0]):
        p = pairs[i]
        if bound[p] > 0.0 or exact[p]:
            if bound[p] <= 0.0:
                return -1
            continue
        target = max(need[i], 0.0)
        bound[p] = pair_lower_bound(p, J, m, dirs, target + slack) - slack
        exact[p] = not bound[p] > target
        n += 1
        if bound[p] <= 0.0:
            return -1
    return n


@jit
def _is_free(q, m, kin, slack):
    """State validity at ``q``: no pair's distance bound (minus ``slack``) is ``<= 0``."""
    P = m[2].shape[0]
    J = np.empty((q.shape[0] + 1, 4, 4))
    bound = np.empty(P)
    _node_eval(q, m, kin, slack, J, bound)
    dirs = np.zeros((P, 5))
    for p in range(P):
        if bound[p] <= 0.0:
            # only the sign matters here: GJK may stop once the bound is above 0
            if pair_lower_bound(p, J, m, dirs, slack) - slack <= 0.0:
                return False
    return True


# ---------------------------------------------------------------------- certified edges
@jit
def _body_motion(J, D, loc, body_joint, centre, radius, bodies, n_bodies, out, parts):
    """Half-interval motion bound of moving bodies from the midpoint placements ``J``.

    The formula of :meth:`safeplan.planning.motion.MotionCertifier._local_motion`
    (``loc`` = (joint axes, ancestor mask, G, H)), for the bodies
    ``bodies[:n_bodies]`` (into ``out[body]``; other entries are left as they are).
    ``parts[body]`` gets the terms: the centre's velocity (3), the angular velocity (3)
    and the remainder ``(rate bounds) / 2`` (see :func:`_directional_half`).
    """
    axes, anc, G, H = loc[0], loc[1], loc[2], loc[3]
    dof = D.shape[0]
    U = np.empty((dof, 3))
    UP = np.empty((dof, 3))
    for j in range(dof):
        T = J[j + 1]
        a0 = T[0, 0] * axes[j, 0] + T[0, 1] * axes[j, 1] + T[0, 2] * axes[j, 2]
        a1 = T[1, 0] * axes[j, 0] + T[1, 1] * axes[j, 1] + T[1, 2] * axes[j, 2]
        a2 = T[2, 0] * axes[j, 0] + T[2, 1] * axes[j, 1] + T[2, 2] * axes[j, 2]
        u0, u1, u2 = D[j] * a0, D[j] * a1, D[j] * a2
        p0, p1, p2 = T[0, 3], T[1, 3], T[2, 3]
        U[j, 0], U[j, 1], U[j, 2] = u0, u1, u2
        UP[j, 0] = u1 * p2 - u2 * p1
        UP[j, 1] = u2 * p0 - u0 * p2
        UP[j, 2] = u0 * p1 - u1 * p0
    A = np.abs(D)
    for ib in range(n_bodies):
        b = bodies[ib]
        w0 = w1 = w2 = s0 = s1 = s2 = 0.0
        for j in range(dof):
            if anc[b, j]:
                w0 += U[j, 0]
                w1 += U[j, 1]
                w2 += U[j, 2]
                s0 += UP[j, 0]
                s1 += UP[j, 1]
                s2 += UP[j, 2]
        T = J[body_joint[b]]
        c0 = T[0, 0] * centre[b, 0] + T[0, 1] * centre[b, 1] + T[0, 2] * centre[b, 2] + T[0, 3]
        c1 = T[1, 0] * centre[b, 0] + T[1, 1] * centre[b, 1] + T[1, 2] * centre[b, 2] + T[1, 3]
        c2 = T[2, 0] * centre[b, 0] + T[2, 1] * centre[b, 1] + T[2, 2] * centre[b, 2] + T[2, 3]
        v0 = w1 * c2 - w2 * c1 - s0
        v1 = w2 * c0 - w0 * c2 - s1
        v2 = w0 * c1 - w1 * c0 - s2
        dv = 0.0
        dw = 0.0
        for j in range(dof):
            if A[j] == 0.0:
                continue
            for k in range(dof):
                dv += A[j] * A[k] * G[b, j, k]
                dw += A[j] * A[k] * H[b, j, k]
        r = radius[b]
        speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        speed += r * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        speed += 0.5 * (dv + r * dw)
        out[b] = 0.5 * speed
        parts[b, 0], parts[b, 1], parts[b, 2] = v0, v1, v2
        parts[b, 3], parts[b, 4], parts[b, 5] = w0, w1, w2
        parts[b, 6] = 0.5 * (dv + r * dw)


@jit(inline=True)
def _separation(p, J, m, nx, ny, nz, dirs):
    """Gap between body and obstacle of pair ``p`` along the unit ``n``, pad subtracted.

    ``min_{a in A} n . a - pad - max_{b in B} n . b`` at placements ``J``: positive when
    the plane normal to ``n`` separates them, and never more than their distance. The
    support walks start at the pair's last support vertices (``dirs[p, 3:5]``).
    """
    body_joint, pair_a, pair_b = m[0], m[2], m[3]
    verts, voff, pad, overts, ooff = m[8], m[9], m[10], m[11], m[12]
    vadj_off, vadj, vclimb, oadj_off, oadj, oclimb = m[15], m[16], m[17], m[18], m[19], m[20]
    nm = body_joint.shape[0]
    a, k = pair_a[p], pair_b[p] - nm
    ta = body_joint[a]
    sa, sb = int(dirs[p, 3]), int(dirs[p, 4])
    _, ax, ay, az = _support(
        verts, voff[a], voff[a + 1], J, ta, -nx, -ny, -nz, vadj_off, vadj, vclimb[a], sa
    )  # fmt: skip
    _, bx, by, bz = _support(
        overts, ooff[k], ooff[k + 1], _I4, 0, nx, ny, nz, oadj_off, oadj, oclimb[k], sb
    )  # fmt: skip
    return (nx * ax + ny * ay + nz * az) - pad[a] - (nx * bx + ny * by + nz * bz)


@jit(inline=True)
def _directional_half(parts, b, r, nx, ny, nz):
    """Bound on the change of a body's gap along the unit ``n`` over either half interval.

    Every point ``x`` of the body (bounding sphere ``(c, r)``) has ``n . dx/dt = n . v_c
    + (x - c) . (n x w)``, so ``|n . dx/dt| <= |n . v_c| + r |n x w|``; ``v_c`` and ``w``
    (exact at the midpoint) change over half the interval by at most the remainder
    terms of :func:`_body_motion`, which bound the change of their components along
    ``n`` too. So the gap ``min n . x - max n . y`` (obstacle fixed) changes at most at
    ``|n . v_c| + r |n x w| + remainder``; over a half interval (length 1/2), at most
    half of that.
    """
    v0, v1, v2 = parts[b, 0], parts[b, 1], parts[b, 2]
    w0, w1, w2 = parts[b, 3], parts[b, 4], parts[b, 5]
    c0 = ny * w2 - nz * w1
    c1 = nz * w0 - nx * w2
    c2 = nx * w1 - ny * w0
    rate = abs(nx * v0 + ny * v1 + nz * v2) + r * math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    return 0.5 * (rate + parts[b, 6])


@jit(inline=True)
def _certify_edge(q0, J0, b0, x0, q1, J1, b1, x1, m, kin, loc, WT, static, params, dirs, stats):
    """Certified check of the segment ``q0 -> q1`` whose ends are known free.

    ``J*``, ``b*``, ``x*``: the ends' joint placements, bounds (minus slack) and
    exact flags (updated in place: exact distances found at the ends are kept by the
    caller's cache). ``params`` = (slack, min_motion, max_evaluations, few_pairs,
    local_from_m, use_local). ``stats`` ((3,) int64) counts GJK bounds, nodes and
    intervals. Returns ``(verdict, evaluations)``.
    """
    slack, min_motion = params[0], params[1]
    budget = int(params[2])
    few = int(params[3])
    local_from, use_local = params[4], params[5] > 0.0
    body_joint, centre, pair_a, radius = m[0], m[1], m[2], m[14]
    P = pair_a.shape[0]
    dof = q0.shape[0]
    nm = body_joint.shape[0]
    # nodes: q, placements, bounds, exact flags (grown by doubling)
    cap = 16
    NQ = np.empty((cap, dof))
    NJ = np.empty((cap, dof + 1, 4, 4))
    NB = np.empty((cap, P))
    NX = np.zeros((cap, P), dtype=np.bool_)
    NQ[0], NJ[0], NB[0] = q0, J0, b0
    NQ[1], NJ[1], NB[1] = q1, J1, b1
    for p in range(P):  # the ends' exact flags are stored as 0.0 / 1.0
        NX[0, p] = x0[p] != 0.0
        NX[1, p] = x1[p] != 0.0
    nodes = 2
    # open entries (pair, motion bound) of every interval, in one pool
    D = q1 - q0
    Aabs = np.abs(D)
    ecap = P + 64
    EP = np.empty(ecap, dtype=np.int64)
    EM = np.empty(ecap)
    ne = 0
    # motion bounds of every pair: W is stored transposed ((dof, P)) so that this
    # runs over contiguous rows
    Mp = np.zeros(P)
    for j in range(dof):
        a = Aabs[j]
        Wj = WT[j]
        for p in range(P):
            Mp[p] += Wj[p] * a
    for p in range(P):
        if b0[p] + b1[p] <= Mp[p]:
            EP[ne] = p
            EM[ne] = Mp[p]
            ne += 1
    if ne == 0:
        return True, 0
    # intervals: end nodes, entries [start, start + count)
    icap = 64
    I0 = np.empty(icap, dtype=np.int64)
    I1 = np.empty(icap, dtype=np.int64)
    IS = np.empty(icap, dtype=np.int64)
    IC = np.empty(icap, dtype=np.int64)
    I0[0], I1[0], IS[0], IC[0] = 0, 1, 0, ne
    head, tail = 0, 1
    evaluations = 0
    keep = np.empty(P, dtype=np.int64)
    keepm = np.empty(P)
    speed = np.empty(nm)
    parts = np.empty((nm, 7))
    need = np.empty(P)
    iso = np.empty(P)
    gmid = np.empty(P)
    halfn = np.empty(P)
    nvec = np.empty((P, 3))
    bodies = np.empty(nm, dtype=np.int64)
    marked = np.zeros(nm, dtype=np.bool_)
    ok = True
    while head < tail:
        n0, n1, st, cnt = I0[head], I1[head], IS[head], IC[head]
        head += 1
        stats[2] += 1
        B0, B1 = NB[n0], NB[n1]
        k = 0
        mmax = 0.0
        for e in range(st, st + cnt):
            p = EP[e]
            if B0[p] + B1[p] <= EM[e]:
                keep[k] = p
                keepm[k] = EM[e]
                k += 1
        if k == 0:
            continue
        mmin = np.inf
        for i in range(k):
            mmin = min(mmin, keepm[i])
        if k <= few or 0.5 * mmin < min_motion:
            # exact bounds at both ends for the open pairs, then test again; a search
            # may stop once the pair is settled (the two bounds exceed its motion)
            for i in range(k):
                p = keep[i]
                for side in range(2):
                    nd, other = (n0, n1) if side == 0 else (n1, n0)
                    if NX[nd, p] or NB[n0, p] + NB[n1, p] > keepm[i]:
                        continue
                    target = keepm[i] - NB[other, p]
                    NB[nd, p] = pair_lower_bound(p, NJ[nd], m, dirs, target + slack) - slack
                    NX[nd, p] = not NB[nd, p] > target
                    stats[0] += 1
            k2 = 0
            for i in range(k):
                p = keep[i]
                if NB[n0, p] + NB[n1, p] <= keepm[i]:
                    keep[k2] = p
                    keepm[k2] = keepm[i]
                    k2 += 1
            k = k2
            if k == 0:
                continue
            mmin = np.inf
            for i in range(k):
                mmin = min(mmin, keepm[i])
            if 0.5 * mmin < min_motion:
                ok = False
                break
        evaluations += 1
        if evaluations > budget:
            ok = False
            break
        # the midpoint
        if nodes == cap:
            cap *= 2
            NQ2 = np.empty((cap, dof))
            NJ2 = np.empty((cap, dof + 1, 4, 4))
            NB2 = np.empty((cap, P))
            NX2 = np.zeros((cap, P), dtype=np.bool_)
            NQ2[:nodes], NJ2[:nodes], NB2[:nodes], NX2[:nodes] = NQ, NJ, NB, NX
            NQ, NJ, NB, NX = NQ2, NJ2, NB2, NX2
        nmid = nodes
        nodes += 1
        for j in range(dof):
            NQ[nmid, j] = 0.5 * (NQ[n0, j] + NQ[n1, j])
        # only the open pairs: the children's intervals ask about no other
        forward_kinematics(NQ[nmid], kin[0], kin[1], kin[2], kin[3], kin[4], NJ[nmid])
        _broadphase(
            NJ[nmid], body_joint, centre, pair_a, m[3], m[4], m[5], m[6], m[7], slack,
            keep, k, True, NB[nmid],
        )  # fmt: skip
        NX[nmid, :] = False
        # a pair is settled on both halves once its bound here exceeds half its motion
        # bound minus the smaller end bound: GJK may stop there
        for i in range(k):
            p = keep[i]
            need[i] = 0.5 * keepm[i] - min(NB[n0, p], NB[n1, p])
        found = _node_free(NJ[nmid], m, slack, NB[nmid], NX[nmid], keep[:k], need, dirs)
        stats[1] += 1
        if found < 0:
            ok = False
            break
        stats[0] += found
        for i in range(k):
            mmax = max(mmax, keepm[i])
        local = use_local and 0.5 * mmax <= local_from
        if local:
            # only the bodies of the open body-vs-scene pairs
            nb = 0
            for i in range(k):
                p = keep[i]
                if static[p] and not marked[pair_a[p]]:
                    marked[pair_a[p]] = True
                    bodies[nb] = pair_a[p]
                    nb += 1
            for i in range(nb):
                marked[bodies[i]] = False
            Dm = NQ[n1] - NQ[n0]
            _body_motion(NJ[nmid], Dm, loc, body_joint, centre, radius, bodies, nb, speed, parts)
        # each child gets its own entries: a pair may be settled on one half only
        if ne + 2 * k > ecap:
            ecap = 2 * (ne + 2 * k)
            EP2 = np.empty(ecap, dtype=np.int64)
            EM2 = np.empty(ecap)
            EP2[:ne], EM2[:ne] = EP[:ne], EM[:ne]
            EP, EM = EP2, EM2
        for i in range(k):
            p = keep[i]
            half = 0.5 * keepm[i]
            halfn[i] = np.inf
            if local and static[p]:
                half = min(half, speed[pair_a[p]])
                # the gap along one direction (the pair's last GJK direction): its
                # change is bounded by the motion along that direction only
                nx, ny, nz = dirs[p, 0], dirs[p, 1], dirs[p, 2]
                nn = math.sqrt(nx * nx + ny * ny + nz * nz)
                if nn > 0.0 and NB[nmid, p] < half:
                    nx, ny, nz = nx / nn, ny / nn, nz / nn
                    b = pair_a[p]
                    hn = _directional_half(parts, b, radius[b], nx, ny, nz)
                    if hn < _DIRECTIONAL_FROM * half:
                        nvec[i, 0], nvec[i, 1], nvec[i, 2] = nx, ny, nz
                        gmid[i] = _separation(p, NJ[nmid], m, nx, ny, nz, dirs) - slack
                        halfn[i] = hn
            iso[i] = half
        if tail + 2 > icap:
            icap *= 2
            I02 = np.empty(icap, dtype=np.int64)
            I12 = np.empty(icap, dtype=np.int64)
            IS2 = np.empty(icap, dtype=np.int64)
            IC2 = np.empty(icap, dtype=np.int64)
            I02[:tail], I12[:tail] = I0[:tail], I1[:tail]
            IS2[:tail], IC2[:tail] = IS[:tail], IC[:tail]
            I0, I1, IS, IC = I02, I12, IS2, IC2
        for side in range(2):
            nend = n0 if side == 0 else n1
            start = ne
            for i in range(k):
                p = keep[i]
                if NB[nend, p] + NB[nmid, p] > iso[i]:
                    continue  # settled by the distance bounds
                if halfn[i] < np.inf:
                    g = _separation(p, NJ[nend], m, nvec[i, 0], nvec[i, 1], nvec[i, 2], dirs)
                    if g - slack + gmid[i] > halfn[i]:
                        continue  # settled along the direction
                EP[ne] = p
                EM[ne] = iso[i]
                ne += 1
            if ne > start:
                if side == 0:
                    I0[tail], I1[tail] = n0, nmid
                else:
                    I0[tail], I1[tail] = nmid, n1
                IS[tail], IC[tail] = start, ne - start
                tail += 1
    # keep what was learnt at the ends
    b0[:] = NB[0]
    b1[:] = NB[1]
    for p in range(P):
        x0[p] = 1.0 if NX[0, p] else 0.0
        x1[p] = 1.0 if NX[1, p] else 0.0
    return ok, evaluations


# ---------------------------------------------------------------------- entry points
# Every array a kernel needs travels in two flat arrays (float64 and int64) with a
# layout table each (rows: offset, three dimensions): passing a few arrays from Python
# costs a few microseconds less per call than passing forty. Inside, the model's arrays
# are borrowed views of those two (``borrow``: the Python caller holds the pack for the
# whole call), so the helpers they are passed to count no references (a fifth of a
# certified edge's time otherwise).

#: Float arrays of a pack, in order (the certifier's extra ones last: its model, then its
#: state: the GJK search state per pair and the remembered free segments).
FLOAT_LAYOUT = (
    "centre", "rho", "obb_o", "obb_R", "obb_h", "verts", "pad", "overts", "ocentre",
    "radius", "base", "T_pj", "axes", "G", "H", "W", "params", "dirs", "seg",
)  # fmt: skip
#: Integer (and boolean) arrays of a pack, in order (the certifier's last: its counters
#: and the segments' keys).
INT_LAYOUT = (
    "body_joint", "pair_a", "pair_b", "voff", "ooff", "vadj_off", "vadj", "vclimb",
    "oadj_off", "oadj", "oclimb", "parent", "prismatic", "anc", "static", "stats",
    "seg_keys",
)  # fmt: skip


def pack(arrays: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(F, LF, N, LN)``: the named arrays of :data:`FLOAT_LAYOUT` and :data:`INT_LAYOUT`.

    Missing names get empty arrays (a checker's pack lacks the certifier's ones).
    """
    out = []
    for names, dtype in ((FLOAT_LAYOUT, np.float64), (INT_LAYOUT, np.int64)):
        parts, layout, offset = [], np.zeros((len(names), 4), dtype=np.int64), 0
        for k, name in enumerate(names):
            a = np.ascontiguousarray(arrays.get(name, np.zeros(0)), dtype=dtype)
            dims = [*a.shape, 1, 1, 1][:3]
            layout[k] = (offset, *dims)
            parts.append(a.reshape(-1))
            offset += a.size
        out += [np.concatenate(parts) if parts else np.zeros(0, dtype=dtype), layout]
    return out[0], out[1], out[2], out[3]


def packed(pack: tuple, name: str) -> np.ndarray:
    """The array ``name`` of a pack, flat, as a view (writes reach the kernels, theirs it)."""
    F, LF, N, LN = pack
    if name in FLOAT_LAYOUT:
        A, L, k = F, LF, FLOAT_LAYOUT.index(name)
    else:
        A, L, k = N, LN, INT_LAYOUT.index(name)
    o, d0, d1, d2 = (int(v) for v in L[k])
    return A[o : o + d0 * d1 * d2]


@jit(inline=True)
def _a1(F, L, k):
    o = L[k, 0]
    return borrow(F[o : o + L[k, 1]])


@jit(inline=True)
def _a2(F, L, k):
    o = L[k, 0]
    return borrow(F[o : o + L[k, 1] * L[k, 2]].reshape((L[k, 1], L[k, 2])))


@jit(inline=True)
def _a3(F, L, k):
    o = L[k, 0]
    return borrow(F[o : o + L[k, 1] * L[k, 2] * L[k, 3]].reshape((L[k, 1], L[k, 2], L[k, 3])))


@jit(inline=True)
def _model(F, LF, N, LN):
    return (
        _a1(N, LN, 0), _a2(F, LF, 0), _a1(N, LN, 1), _a1(N, LN, 2), _a1(F, LF, 1),
        _a2(F, LF, 2), _a3(F, LF, 3), _a2(F, LF, 4), _a2(F, LF, 5), _a1(N, LN, 3),
        _a1(F, LF, 6), _a2(F, LF, 7), _a1(N, LN, 4), _a2(F, LF, 8), _a1(F, LF, 9),
        _a1(N, LN, 5), _a1(N, LN, 6), _a1(N, LN, 7), _a1(N, LN, 8), _a1(N, LN, 9),
        _a1(N, LN, 10),
    )  # fmt: skip


@jit(inline=True)
def _kin(F, LF, N, LN):
    return (_a2(F, LF, 10), _a1(N, LN, 11), _a3(F, LF, 11), _a2(F, LF, 12), _a1(N, LN, 12))


@jit
def node_eval(q, F, LF, N, LN, slack, J, bound):
    """FK and broadphase bounds (minus ``slack``) at ``q`` into ``J`` and ``bound``."""
    J, bound = borrow(J), borrow(bound)
    _node_eval(q, _model(F, LF, N, LN), _kin(F, LF, N, LN), slack, J, bound)


@jit
def node_free(J, F, LF, N, LN, slack, bound, exact, pairs, dirs):
    """:func:`_node_free` on a pack: -1 on a collision, else the GJK bounds computed."""
    need = np.full(pairs.shape[0], np.inf)
    J, bound, exact, dirs = borrow(J), borrow(bound), borrow(exact), borrow(dirs)
    pairs = borrow(pairs)
    return _node_free(J, _model(F, LF, N, LN), slack, bound, exact, pairs, need, dirs)


@jit
def is_free(q, F, LF, N, LN, slack):
    """State validity at ``q``: no pair's distance bound (minus ``slack``) is ``<= 0``."""
    return _is_free(q, _model(F, LF, N, LN), _kin(F, LF, N, LN), slack)


@jit
def pair_bounds(Jn, at, pairs, F, LF, N, LN, stop_at, out):
    """GJK lower bounds of ``pairs[e]`` at ``Jn[at[e]]`` into ``out``; the count computed.

    Stops at the first bound ``<= stop_at``.
    """
    Jn, at, pairs, out = borrow(Jn), borrow(at), borrow(pairs), borrow(out)
    return _pair_bounds(Jn, at, pairs, _model(F, LF, N, LN), stop_at, out)


#: remembered free segments per bucket of the table (a segment's bucket: its line)
SEGMENT_WAYS = 4


@jit(inline=True)
def _line_key(q0, q1):
    """A hash of the direction of ``q0 -> q1`` (up to sign), or -1 for a point.

    The unit direction, its largest component made positive, rounded to 1e-6 per
    joint: a piece of a segment has the same key unless rounding lands next to a
    rounding boundary (then it is only not found).
    """
    dof = q0.shape[0]
    nn = 0.0
    big = 0.0
    sign = 1.0
    for j in range(dof):
        u = q1[j] - q0[j]
        nn += u * u
        if abs(u) > big:
            big = abs(u)
            sign = 1.0 if u > 0.0 else -1.0
    if nn == 0.0:
        return -1
    inv = 1e6 * sign / math.sqrt(nn)
    h = 1469598103934665603
    for j in range(dof):
        h = (h ^ math.floor((q1[j] - q0[j]) * inv + 0.5)) * 1099511628211
    return h & 0x7FFFFFFFFFFFFFFF


@jit(inline=True)
def _on_free_segment(q0, q1, R, Rk, tol):
    """True when ``q0 -> q1`` lies on a remembered certified-free segment, within ``tol``.

    ``R`` holds the segments (rows: box low, box high, start ``a``, direction ``u``,
    ``u . u``), ``Rk`` their line keys (then each bucket's next row): see
    :func:`_remember`; only the segments of the query's bucket with its key are
    tried. Both ends must lie within ``tol / 2`` (per joint, rounding included) of
    points of one segment; every configuration of ``q0 -> q1`` is then within
    ``tol`` of a configuration of that segment (the same combination of the two
    nearby points).
    """
    rows = R.shape[0]
    if rows == 0:
        return False
    key = _line_key(q0, q1)
    if key < 0:
        return False
    dof = q0.shape[0]
    h = 0.5 * tol
    first = (key % (rows // SEGMENT_WAYS)) * SEGMENT_WAYS
    for i in range(first, first + SEGMENT_WAYS):
        if Rk[i] != key:
            continue
        inside = True
        for j in range(dof):
            lo, hi = R[i, j] - h, R[i, dof + j] + h
            if q0[j] < lo or q0[j] > hi or q1[j] < lo or q1[j] > hi:
                inside = False
                break
        if not inside:
            continue
        on = True
        for side in range(2):
            x = q0 if side == 0 else q1
            s = 0.0
            for j in range(dof):
                s += (x[j] - R[i, 2 * dof + j]) * R[i, 3 * dof + j]
            s = min(max(s / R[i, 4 * dof], 0.0), 1.0)
            for j in range(dof):
                if abs(R[i, 2 * dof + j] + s * R[i, 3 * dof + j] - x[j]) > h:
                    on = False
                    break
            if not on:
                break
        if on:
            return True
    return False


@jit(inline=True)
def _remember(q0, q1, R, Rk):
    """Keep the certified-free segment ``q0 -> q1`` in its bucket (oldest replaced)."""
    rows = R.shape[0]
    key = _line_key(q0, q1)
    if rows == 0 or key < 0:
        return
    dof = q0.shape[0]
    bucket = key % (rows // SEGMENT_WAYS)
    i = bucket * SEGMENT_WAYS + Rk[rows + bucket]
    Rk[rows + bucket] = (Rk[rows + bucket] + 1) % SEGMENT_WAYS
    uu = 0.0
    for j in range(dof):
        R[i, j] = min(q0[j], q1[j])
        R[i, dof + j] = max(q0[j], q1[j])
        R[i, 2 * dof + j] = q0[j]
        u = q1[j] - q0[j]
        R[i, 3 * dof + j] = u
        uu += u * u
    R[i, 4 * dof] = uu
    Rk[i] = key


@jit
def _end_eval(q, m, kin, slack, J, b, x, dirs, stats):
    """Evaluate an edge end into ``J``, ``b``, ``x``: 1 when it is free, 0 when not.

    The sign first, as a state check finds it (each search may stop once its pair is
    clear), so that an end in collision costs no more than a state check; then, on a
    free end, exact bounds for the pairs whose search stopped early (every edge from
    this end uses them).
    """
    P = b.shape[0]
    _node_eval(q, m, kin, slack, J, b)
    x[:] = False
    near = np.empty(P, dtype=np.int64)
    n = 0
    for p in range(P):
        if b[p] <= 0.0:
            near[n] = p
            n += 1
            # the pair's last search direction is from another configuration: start
            # from the centres here (any start gives a valid bound)
            dirs[p, 0] = dirs[p, 1] = dirs[p, 2] = 0.0
    found = _node_free(J, m, slack, b, x, near[:n], np.zeros(n), dirs)
    if found < 0:
        return 0
    stats[0] += found
    for i in range(n):
        p = near[i]
        if not x[p]:
            b[p] = pair_lower_bound(p, J, m, dirs, np.inf) - slack
            x[p] = True
            stats[0] += 1
    return 1


def end_size(dof: int, n_pairs: int) -> int:
    """Length of an edge end's buffer for :func:`certify_edge` (see :func:`_end_views`)."""
    return 16 * (dof + 1) + 2 * n_pairs + 1


@jit(inline=True)
def _end_views(E, dof, P):
    """An edge end's buffer as (placements, bounds, exact flags as 0.0 / 1.0, state).

    One array per end (:func:`end_size`): each array argument costs the call from
    Python about 0.13 us, so an end travels as one, not four.
    """
    n = 16 * (dof + 1)
    J = E[:n].reshape((dof + 1, 4, 4))
    return J, E[n : n + P], E[n + P : n + 2 * P], E[n + 2 * P : n + 2 * P + 1]


@jit
def certify_edge(q0, E0, q1, E1, F, LF, N, LN):
    """The certified check of ``q0 -> q1`` on a certifier's pack (its W, G, H, params, ...).

    ``E0``, ``E1``: the ends' buffers (:func:`_end_views`: placements ``J``, bounds
    minus slack ``b``, exact flags ``x``, state ``f``). An end whose state is -1 (not
    evaluated yet) is evaluated first into its buffer, and its state becomes 1 (free) or
    0 (in collision): the caller keeps the buffer for the next edges from that end.
    The pack also holds the certifier's state, updated here: ``dirs`` ((P, 5)), the GJK
    search state of every pair (see :func:`pair_lower_bound`), kept from edge to edge
    (neighbouring edges start each pair's search where the last one ended; any start
    gives a valid bound); ``seg`` and ``seg_keys``, the table of certified-free
    segments (:func:`_remember`: an edge within ``params[6]`` rad per joint of one of
    them is free without a check, see :class:`.motion.CertificationSettings`, and an
    edge certified here joins them); ``stats``, the counters (GJK bounds, midpoints,
    intervals). Returns ``(verdict, evaluations)``.
    """
    m = _model(F, LF, N, LN)
    kin = _kin(F, LF, N, LN)
    params = _a1(F, LF, 16)
    # the caller holds every argument for the whole call: borrowed views of them are safe
    dirs, R = _a2(F, LF, 17), _a2(F, LF, 18)
    stats, Rk = _a1(N, LN, 15), _a1(N, LN, 16)
    J0, b0, x0, f0 = _end_views(borrow(E0), q0.shape[0], m[2].shape[0])
    J1, b1, x1, f1 = _end_views(borrow(E1), q0.shape[0], m[2].shape[0])
    slack = params[0]
    if _on_free_segment(q0, q1, R, Rk, params[6]):
        return True, 0
    for side in range(2):
        q, J, b, x, f = (q0, J0, b0, x0, f0) if side == 0 else (q1, J1, b1, x1, f1)
        if f[0] < 0:
            f[0] = _end_eval(q, m, kin, slack, J, b, x, dirs, stats)
        if f[0] == 0:
            return False, 0
    loc = (_a2(F, LF, 12), _a2(N, LN, 13), _a3(F, LF, 13), _a3(F, LF, 14))
    ok, evaluations = _certify_edge(
        q0, J0, b0, x0, q1, J1, b1, x1, m, kin, loc,
        _a2(F, LF, 15), _a1(N, LN, 14), params, dirs, stats,
    )  # fmt: skip
    if ok:
        _remember(q0, q1, R, Rk)
    return ok, evaluations


def compiled() -> bool:
    """True when the entry points' compiled code is in numba's disk cache (see ``cached``)."""
    from safeplan.adapters import numba_

    return all(numba_.cached(f) for f in (certify_edge, is_free, pair_bounds))
