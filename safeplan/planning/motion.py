"""Certified motion validation: a joint-space segment is accepted only if all of it is free.

Section 3 of the planning issue ("free bubbles", after Quinlan and Schwarzer,
Saha & Latombe). Along the straight segment ``q(t) = qa + t (qb - qa)``, a point
of body ``b`` moves relative to body ``c`` (or to the fixed scene) by at most

    M_bc = sum_j W[bc, j] |qb_j - qa_j|,

where ``W[bc, j]`` is the reach radius of joint ``j``: the largest distance from
joint ``j``'s axis of any point of ``b`` (1 for a prismatic joint), summed over
both bodies for the joints that move one relative to the other. The radii are
configuration-independent bounds built from the chain's link offsets and the
bodies' polytope vertices (held object included). Since that displacement grows
linearly in ``t``, a pair with lower bounds ``d_a`` at ``qa`` and ``d_b`` at ``qb``
on its distance is free along the whole segment when

    d_a + d_b > M_bc.

A lower bound is the FCL distance minus a slack, or, before FCL has been asked,
the distance between the pair's bounding volumes (broadphase). Pairs not
certified are bisected: each half is tested with half the bound, until every
pair of every piece is certified (accept), a distance at a sample is <= 0, or
the bound falls below ``min_motion_m`` with the pair still open even on exact
distances (reject). Nothing is ever accepted on a sample alone.

The order of the work is what makes it cheap; it never lets a colliding segment
pass (only the evaluation budget and the ``min_motion_m`` cut-off, in near contact,
could tell two orders apart). Every edge is checked from the end whose bytes sort
first (a fixed order of the two ends), so both directions get the same verdict. The work order:

- the ends are tested for collision first (FCL only where bounding volumes
  overlap), and their states and every FCL distance known there are cached:
  planners test many edges from the same tree node;
- while many pairs are open, an interval is split before FCL is asked about
  them: the halves' bounds are halved, so the broadphase alone certifies most
  pairs, and each new midpoint is tested for collision at once (breadth first:
  most edges that collide do so within the first three levels);
- once at most :data:`_FEW_PAIRS` pairs are open, their exact distances at the
  interval's ends are computed and the interval is bisected on those pairs
  alone, in plain Python floats, with FK and FCL on their bodies only;
- the bisection goes one level at a time: the midpoints of a level are placed in
  one vectorised pass (:meth:`ValidityChecker.states`), and a wide level of the
  few-pairs stage (an edge passing close to an obstacle) is bisected as flat
  arrays over its (interval, pair) entries (:meth:`MotionCertifier._bisect_wide`);
- on short intervals, a body-vs-scene pair's motion bound is also taken at the
  interval's midpoint (:meth:`MotionCertifier._local_motion`): the body's velocity
  there, exactly, plus a second-order remainder. Joint motions that cancel (most
  straight joint-space segments) make it several times smaller than ``M`` on
  near-contact intervals, and the smaller of the two bounds is used.

With numba (the default), :func:`.kernel.certify_edge` does all of this in one compiled
call per edge, on the same bounds, with GJK distance bounds instead of FCL's
(:mod:`.kernel`); what is described above is then the fallback path. The compiled
path keeps each pair's GJK search state from edge to edge, so a bound may differ in
its last ~1e-10 relative digits with the history; the verdict cache (an edge's verdict
is kept, in both directions) makes repeated questions get the same answer.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from safeplan.planning.validity import BodyState, ValidityChecker

__all__ = ["CertificationSettings", "MotionCertifier", "reach_radii"]

#: Open pairs at or below which an interval asks FCL for their exact distances at its
#: ends and is bisected on those pairs alone (above it, a split and the broadphase are
#: cheaper than that many FCL calls; below it, numpy's per-call overhead dominates).
_FEW_PAIRS = 8

#: Whether this process has compiled (or loaded) the kernels (:meth:`MotionCertifier._warm_up`).
_WARM = False

#: :data:`_FEW_PAIRS` of the compiled path (kernel.py), where a GJK bound costs about what
#: a new midpoint costs (measured best on MotionBenchMaker edges, among 1 to 64).
_KERNEL_FEW_PAIRS = 4

#: Intervals in one level of the few-pairs bisection from which the level is bisected
#: vectorised (below it, numpy's per-call overhead costs more than it saves).
_WIDE_LEVEL = 16

#: Largest global motion bound (m) of an interval's open pairs from which the bisection
#: also tries the local bounds at its midpoint (:meth:`MotionCertifier._local_motion`):
#: their second-order remainder grows with the square of the step, so on longer
#: intervals they rarely beat the reach radii and only cost numpy time.
_LOCAL_FROM_M = 0.25

#: Intervals in one level of the many-pairs bisection from which its midpoints are
#: placed in one vectorised pass (:meth:`ValidityChecker.states`).
_BATCH_STATES = 4


@dataclass(frozen=True)
class CertificationSettings:
    """Knobs of the certified motion validator.

    Attributes:
        distance_slack_m: subtracted from every distance bound before it is trusted
            (the kernels' GJK bounds are below the true distance by construction, tight to a
            relative 1e-10; this absorbs rounding in the poses).
        min_motion_m: a sub-segment whose motion bound for a pair is below this while
            the pair is still uncertified is rejected (the bodies nearly touch there).
        max_evaluations: configurations evaluated for one edge before giving up (reject).
        cache_size: configurations whose body poses and distance bounds are kept for
            reuse (planners test many edges from the same tree node).
        verdict_cache_size: edges whose verdict is kept (OMPL's path simplifier asks
            for many edges more than once); the verdict of an edge is a function of
            its two ends alone, so a repeated edge costs one dictionary lookup.
        clearance_tol_m: width to which :meth:`MotionCertifier.min_clearance` brackets
            the smallest distance along a segment (a path's ``min_clearance_m``).
        free_segments: certified-free edges the compiled path remembers (0: none). An
            edge that lies on one of them is free without a check (OMPL's simplifier
            asks for pieces of edges it has already had certified). "On" allows a
            deviation per joint small enough that no body moves by more than a
            hundredth of ``distance_slack_m`` (rounding in the interpolated ends), so
            every pair keeps a distance above 0.99 ``distance_slack_m`` there.
    """

    distance_slack_m: float = 1e-9
    min_motion_m: float = 1e-6
    max_evaluations: int = 20_000
    cache_size: int = 256
    verdict_cache_size: int = 4096
    clearance_tol_m: float = 1e-5
    free_segments: int = 4096


class _Node:
    """A configuration under certification: its state and the distance bounds known there.

    ``bound[p]`` is the best known lower bound on pair ``p``'s distance, slack removed:
    from the bounding volumes until FCL has been asked (``exact[p]``), then from FCL.
    A bound <= 0 from the bounding volumes says nothing (they overlap): such pairs are
    made exact before any test uses them. ``free`` is the collision verdict at an edge's
    end (None for midpoints, which are tested only on the pairs still open there).
    """

    __slots__ = ("bound", "exact", "free", "state")

    def __init__(self, state: BodyState, slack: float) -> None:
        self.state = state
        self.bound = state.lower_bounds - slack
        self.exact = np.zeros(self.bound.shape, dtype=bool)
        self.free: bool | None = None


class MotionCertifier:
    """Certified edge checks against a :class:`ValidityChecker`'s bodies and pairs.

    Attributes:
        validity: the state checker whose bodies and pairs are used.
        settings: see :class:`CertificationSettings`.
        weights: (n_pairs, dof) relative-motion bound per unit joint motion (m/rad, m/m).
        motion_checks: edges checked so far.
        evaluations: intermediate configurations evaluated so far.
    """

    def __init__(
        self, validity: ValidityChecker, settings: CertificationSettings | None = None
    ) -> None:
        self.validity = validity
        self.settings = settings or CertificationSettings()
        robot = validity.robot
        radii = reach_radii(robot, validity.body_joint, validity.body_points, validity.body_pad)
        anc = _ancestors(robot, validity.body_joint)
        nm = len(validity.body_names)
        a, b = validity.pair_a, validity.pair_b
        W = np.zeros((validity.n_pairs, robot.dof))
        static = b >= nm
        W[static] = radii[a[static]]
        mov = np.flatnonzero(~static)
        if mov.size:
            aa, bb = a[mov], b[mov]
            W[mov] = radii[aa] * (anc[aa] & ~anc[bb]) + radii[bb] * (anc[bb] & ~anc[aa])
        self.weights = W
        self.weights.flags.writeable = False
        # Local motion bounds (see _local_motion): per pair, its bodies, which joints move
        # each relative to the other, global radii, and the radii of the sphere centres.
        self._radii = radii
        centres = [c[None, :3] for c in validity.sphere_centre]
        pts = [np.vstack([p, c]) for p, c in zip(validity.body_points, centres, strict=True)]
        self._radii_c = reach_radii(robot, validity.body_joint, pts, validity.body_pad)
        self._static = static  # pair of a moving body and an obstacle
        self._pa = a
        self._anc = anc.astype(float)
        desc = _descendants(robot)
        # lower(j, k): the deeper of two joints on one chain (either, if not on one chain:
        # the mask then zeroes the term)
        idx = np.arange(robot.dof)
        lower = np.where(desc, idx[None, :], idx[:, None])
        both = anc[:, :, None] & anc[:, None, :]  # (nm, dof, dof): j and k both move b
        # rate bounds of the centre's velocity and of the angular velocity, per body:
        # |dv_c/dt| <= |D| G[b] |D| and |dw/dt| <= |D| H[b] |D| (see _local_motion)
        G = np.where(both, self._radii_c[:, lower], 0.0)
        H = np.where(both, desc[None].astype(float), 0.0)
        dof = robot.dof
        self._GH = np.concatenate([G.reshape(nm, dof * dof), H.reshape(nm, dof * dof)]).T
        self._local_arrays = (G, H)
        self._axes = np.array([j.axis for j in robot.joints], dtype=float).reshape(-1, 3)
        # the local bounds are derived for revolute joints only
        self._local_ok = not any(j.kind == "prismatic" for j in robot.joints)
        self._all_pairs = np.arange(validity.n_pairs)
        self._cache: OrderedDict[bytes, _Node] = OrderedDict()
        self._verdicts: OrderedDict[bytes, bool] = OrderedDict()
        # the compiled path (kernel.py), when the checker has one
        self._kernel = validity.kernel
        if self._kernel is not None:
            from safeplan.planning import kernel

            s = self.settings
            params = [s.distance_slack_m, s.min_motion_m, float(s.max_evaluations)]
            params += [float(_KERNEL_FEW_PAIRS), np.inf, 1.0 if self._local_ok else 0.0]
            # deviation (rad per joint) from a remembered free segment that moves no
            # pair by more than a hundredth of the slack: W @ |dq| bounds the motion
            reach = float(W.sum(axis=1).max()) if W.size else 0.0
            params += [0.01 * s.distance_slack_m / reach if reach > 0.0 else 0.0]
            # remembered certified-free segments (rows: box, start, direction, squared
            # length), in buckets of kernel.SEGMENT_WAYS by line; their keys (-1: none)
            # and each bucket's next row
            ways = kernel.SEGMENT_WAYS
            rows = max(int(s.free_segments), 0) // ways * ways
            keys = np.full(rows + rows // ways, -1, dtype=np.int64)
            keys[rows:] = 0
            extra = {"G": G, "H": H, "W": W.T, "params": np.array(params), "anc": anc}
            # the kernel's state travels in the pack too (each array argument costs a
            # call from Python about 0.13 us): the GJK search state per pair, the
            # segments, the counters
            extra |= {
                "dirs": np.zeros((validity.n_pairs, 5)),
                "seg": np.zeros((rows, 4 * robot.dof + 1)),
            }
            extra |= {"stats": np.zeros(3, dtype=np.int64), "seg_keys": keys}
            self._kpack = kernel.pack({**self._kernel.arrays, **extra, "static": static})
            self._kcache: OrderedDict[bytes, np.ndarray] = OrderedDict()
            self._kend_size = kernel.end_size(robot.dof, validity.n_pairs)
            self._kcertify = kernel.certify_edge
            #: compiled path: GJK bounds, midpoints and intervals so far (for benchmarks)
            self.kernel_stats = kernel.packed(self._kpack, "stats")
        else:
            self.kernel_stats = np.zeros(3, dtype=np.int64)
        self.motion_checks = 0
        self.evaluations = 0
        if self._kernel is not None:
            self._warm_up()

    def check_motion(self, qa: np.ndarray, qb: np.ndarray) -> bool:
        """True when the whole segment ``qa -> qb`` is collision-free (both ends included).

        Args:
            qa: (dof,) start of the segment, trusted (in limits).
            qb: (dof,) end of the segment, trusted (in limits).
        """
        self.motion_checks += 1
        ka, kb = qa.tobytes(), qb.tobytes()
        if kb < ka:
            # one direction per edge (any fixed order of the ends): the same work, so
            # the same verdict, whichever way the edge is asked for
            qa, qb, ka, kb = qb, qa, kb, ka
        key = ka + kb
        verdicts = self._verdicts
        verdict = verdicts.get(key)
        if verdict is not None:
            verdicts.move_to_end(key)
            return verdict
        if self._kernel is not None:
            verdict = self._certify_compiled(qa, qb, ka, kb)
        else:
            verdict = self._certify(qa, qb)
        verdicts[key] = verdict
        if len(verdicts) > self.settings.verdict_cache_size:
            verdicts.popitem(last=False)
        return verdict

    def _certify(self, qa: np.ndarray, qb: np.ndarray) -> bool:
        """:meth:`check_motion` on the numpy path, ``qa`` before ``qb``, not cached.

        (:meth:`check_motion` sends the edge to :meth:`_certify_compiled` when the
        checker has kernels.)
        """
        na, nb = self._endpoint(qa), self._endpoint(qb)
        if not (na.free and nb.free):
            return False
        M = self.weights @ np.abs(qb - qa)
        idx = np.flatnonzero(na.bound + nb.bound <= M)
        if idx.size == 0:
            return True
        s = self.settings
        min_motion, slack = s.min_motion_m, s.distance_slack_m
        budget = s.max_evaluations
        # Breadth first, one level of intervals (n0, n1, open pairs' motion bounds, open pairs)
        # at a time: the midpoints of a level are placed in one vectorised pass.
        level = [(na, nb, M[idx], idx)]
        few: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
        few = []
        while level:
            split = []
            for n0, n1, Mf, idx in level:
                keep = n0.bound[idx] + n1.bound[idx] <= Mf
                if not keep.all():
                    idx, Mf = idx[keep], Mf[keep]
                    if idx.size == 0:
                        continue
                if idx.size <= _FEW_PAIRS or Mf.min() * 0.5 < min_motion:
                    self._exact(n0, idx)
                    self._exact(n1, idx)
                    keep = n0.bound[idx] + n1.bound[idx] <= Mf
                    idx, Mf = idx[keep], Mf[keep]
                    if idx.size == 0:
                        continue
                    if Mf.min() * 0.5 < min_motion:
                        return False
                    if idx.size <= _FEW_PAIRS:
                        few.append((idx, n0.state.q, n1.state.q, n0.bound[idx], n1.bound[idx], Mf))
                        continue
                split.append((n0, n1, Mf, idx))
            if not split:
                break
            budget -= len(split)
            if budget < 0:
                return False
            self.evaluations += len(split)
            Q = np.array([0.5 * (n0.state.q + n1.state.q) for n0, n1, _, _ in split])
            if len(split) >= _BATCH_STATES:
                states = self.validity.states(Q)
            else:
                states = [self.validity.state(q) for q in Q]
            mids = []
            for (_, _, _, idx), st in zip(split, states, strict=True):
                nm = _Node(st, slack)
                if not self._free(nm, idx):
                    return False
                mids.append(nm)
            # local bounds at the midpoints of short intervals, one batch for the level
            local = {}
            if self._local_ok:
                local = {
                    k: i
                    for i, k in enumerate(
                        k for k, it in enumerate(split) if it[2].max() <= 2.0 * _LOCAL_FROM_M
                    )
                }
            if local:
                J = np.array([mids[k].state.joint_placements for k in local])
                D = np.array([split[k][1].state.q - split[k][0].state.q for k in local])
                S = self._body_motion(J, D)
            level = []
            for k, ((n0, n1, Mf, idx), nm) in enumerate(zip(split, mids, strict=True)):
                half = 0.5 * Mf
                i = local.get(k)
                if i is not None:
                    row = S[i]
                    half = np.minimum(half, np.where(self._static[idx], row[self._pa[idx]], np.inf))
                level.append((n0, nm, half, idx))
                level.append((nm, n1, half, idx))
        return not few or self._bisect_few(few, budget)

    def _certify_compiled(
        self, qa: np.ndarray, qb: np.ndarray, ka: bytes | None = None, kb: bytes | None = None
    ) -> bool:
        """:meth:`_certify` by :func:`.kernel.certify_edge` (same bounds, compiled).

        ``ka``, ``kb``: the ends' bytes when the caller has them (the end cache's keys).
        """
        ea = self._compiled_end(qa, ka)
        eb = self._compiled_end(qb, kb)
        F, LF, N, LN = self._kpack
        ok, n = self._kcertify(qa, ea, qb, eb, F, LF, N, LN)
        self.evaluations += int(n)
        return bool(ok)

    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) every kernel entry point now, once per process.

        Otherwise the first edge check, inside OMPL's timed solve, would pay for the
        compilation (about a minute on the first run after installing) out of the
        planning time budget.
        """
        global _WARM
        if _WARM:
            return
        q = np.clip(
            np.zeros(self.validity.robot.dof), self.validity.robot.lower, self.validity.robot.upper
        )
        saved = self.evaluations
        self._certify_compiled(q, q)
        self.validity.is_valid(q)
        self.validity.state_checks -= 1
        self.validity.pair_distances([0] if self.validity.n_pairs else [], q)
        self.evaluations = saved
        self._kcache.clear()
        self.kernel_stats[:] = 0
        _WARM = True

    def _compiled_end(self, q: np.ndarray, key: bytes | None = None) -> np.ndarray:
        """An edge end's buffer for the kernel (placements, bounds, exact flags, state).

        Cached by configuration: planners test many edges from the same tree node. A new
        end's state (its last entry, see :func:`.kernel.end_size`) is -1 until
        :func:`.kernel.certify_edge` has evaluated it.
        """
        if key is None:
            key = q.tobytes()
        cache = self._kcache
        end = cache.get(key)
        if end is not None:
            cache.move_to_end(key)
            return end
        end = np.zeros(self._kend_size)
        end[-1] = -1.0
        cache[key] = end
        if len(cache) > self.settings.cache_size:
            cache.popitem(last=False)
        return end

    def min_clearance(
        self, qa: np.ndarray, qb: np.ndarray, upper: float = np.inf, budget: int | None = None
    ) -> tuple[float, float, int]:
        """Bracket the smallest signed distance over every checked pair along ``qa -> qb``.

        :meth:`path_min_clearance` on the two-point path ``[qa, qb]``.

        Args:
            qa: (dof,) start of the segment, trusted.
            qb: (dof,) end of the segment, trusted.
            upper: a distance already found elsewhere (e.g. on earlier edges of a path).
            budget: midpoints to evaluate at most (default ``max_evaluations``).

        Returns:
            ``(lower_m, upper_m, pair)``: the smallest distance over the segment lies in
            ``[lower_m, upper_m]`` (``upper_m`` is a distance FCL computed, or ``upper``);
            ``pair`` realises ``upper_m`` (-1 if it came from ``upper``). ``(inf, inf, -1)``
            when nothing is checked.
        """
        return self.path_min_clearance(np.array([qa, qb], dtype=float), upper, budget)

    def path_min_clearance(
        self, P: np.ndarray, upper: float = np.inf, budget: int | None = None
    ) -> tuple[float, float, int]:
        """Bracket the smallest signed distance over every checked pair along a whole path.

        Branch and bound over the path's straight edges, all edges at once. On an
        interval where pair ``p`` has distance lower bounds ``d0``, ``d1`` at the ends and
        its distance changes by at most ``m`` per unit of the interval's parameter
        ``t`` in [0, 1], the distance is at least ``max(d0 - m t, d1 - m (1 - t))`` at
        ``t``, so at least

            lo_p = min(d0, d1, (d0 + d1 - m) / 2).

        Intervals are bisected (FCL at each midpoint on the pairs still open) until every
        pair's ``lo_p`` is within :attr:`CertificationSettings.clearance_tol_m` of the
        smallest distance found, or the evaluation budget is spent (then the bracket is
        wider, and still holds). An edge's ``m`` is the reach-radius bound
        ``weights @ |dq|``; a half's is half its parent's, or, for a body-vs-scene pair,
        the local bound at the parent's midpoint (:meth:`_local_motion`) when smaller.

        The work goes one level of the bisection at a time over flat arrays of (interval,
        pair) entries: one FK pass for a level's midpoints, FCL only on the entries still
        open (:meth:`ValidityChecker.pair_distances_batch`), no broadphase at midpoints.
        The waypoints' states are those cached by :meth:`check_motion` when the path
        was just certified (copied: this search never changes that cache).

        Args:
            P: (m, dof) waypoints, m >= 2, trusted.
            upper: a distance already found elsewhere.
            budget: midpoints to evaluate at most, over the whole path (default
                ``max_evaluations``).

        Returns:
            ``(lower_m, upper_m, pair)`` as for :meth:`min_clearance`, over the whole path.
        """
        n_pairs = self.validity.n_pairs
        if n_pairs == 0:
            return np.inf, min(upper, np.inf), -1
        s = self.settings
        tol, slack = s.clearance_tol_m, s.distance_slack_m
        budget = s.max_evaluations if budget is None else budget
        nodes = self._clearance_nodes(P)
        best, arg = float(upper), -1
        # the exact minimum at every waypoint: FCL on the pairs whose volumes are that close
        for node in nodes:
            bound, exact = node.bound, node.exact
            for p in np.argsort(bound).tolist():
                if bound[p] > 0.0 and bound[p] >= best:
                    break
                if not exact[p]:
                    self._exact(node, np.array([p]))
                d = float(bound[p]) + slack
                if d < best:
                    best, arg = d, p
        # every (edge, pair) entry; a bound from overlapping volumes says nothing
        n_edges = len(P) - 1
        B = np.array([node.bound for node in nodes])
        X = np.array([node.exact for node in nodes])
        known = np.where(X | (B > 0.0), B, -np.inf)
        D = P[1:] - P[:-1]
        m = (np.abs(D) @ self.weights.T).ravel()  # (n_edges * n_pairs,)
        d0, d1 = known[:-1].ravel(), known[1:].ravel()
        lo = np.minimum(np.minimum(d0, d1), 0.5 * (d0 + d1 - m))
        live = lo < best - tol
        floor = float(lo[~live].min()) if not live.all() else np.inf
        item = np.repeat(np.arange(n_edges), n_pairs)[live]
        pairs = np.tile(self._all_pairs, n_edges)[live]
        m = m[live]
        # FCL at the waypoints for the entries the volumes could not settle
        need = np.zeros(B.shape, dtype=bool)
        need[item, pairs] = True
        need[item + 1, pairs] = True
        need &= ~X
        for w in np.flatnonzero(need.any(axis=1)).tolist():
            idx = np.flatnonzero(need[w])
            self._exact(nodes[w], idx)
            dw = nodes[w].bound[idx]
            k = int(np.argmin(dw))
            if dw[k] + slack < best:
                best, arg = float(dw[k]) + slack, int(idx[k])
        B = np.array([node.bound for node in nodes])
        d0, d1 = B[item, pairs], B[item + 1, pairs]
        Q0, Q1 = P[:-1], P[1:]
        robot, validity = self.validity.robot, self.validity
        min_motion2 = 2.0 * s.min_motion_m
        while item.size:
            lo = np.minimum(np.minimum(d0, d1), 0.5 * (d0 + d1 - m))
            # closed: settled within the tolerance, or the bound too small to halve further
            live = (lo < best - tol) & (m >= min_motion2)
            if not live.all():
                floor = min(floor, float(lo[~live].min()))
                item, pairs, d0, d1, m, lo = (x[live] for x in (item, pairs, d0, d1, m, lo))
                if item.size == 0:
                    break
            used, item = np.unique(item, return_inverse=True)
            if used.size > budget:
                # out of budget: the intervals left are bounded by their current lo
                cut = item >= budget
                floor = min(floor, float(lo[cut].min()))
                if budget <= 0:
                    break
                keep = ~cut
                item, pairs, d0, d1, m = (x[keep] for x in (item, pairs, d0, d1, m))
                used = used[:budget]
            budget -= used.size
            self.evaluations += used.size
            Q0, Q1 = Q0[used], Q1[used]
            Qm = 0.5 * (Q0 + Q1)
            J = robot.joint_placements_batch(Qm)
            dm = validity.pair_distances_batch(J, item, pairs)
            assert dm is not None  # no stop_at: every distance is computed
            k = int(np.argmin(dm))
            if dm[k] < best:
                best, arg = float(dm[k]), int(pairs[k])
            dm -= slack
            m = 0.5 * m
            if self._local_ok:
                m = np.minimum(m, self._local_motion(J, Q1 - Q0, item, pairs))
            # the entries of one interval stay adjacent (pair_distances_batch places
            # each body once)
            Q0, Q1, item, pairs, d0, d1, m = _halves(Q0, Qm, Q1, item, pairs, d0, dm, d1, m)
        return min(floor, best), best, arg

    def _clearance_nodes(self, P: np.ndarray) -> list[_Node]:
        """Waypoint nodes: copies of the ends :meth:`check_motion` cached, else new ones."""
        slack = self.settings.distance_slack_m
        cached = [self._cache.get(q.tobytes()) for q in P]
        missing = [i for i, node in enumerate(cached) if node is None]
        fresh = {}
        if missing:
            fresh = dict(zip(missing, self.validity.states(P[missing]), strict=True))
        nodes = []
        for i, node in enumerate(cached):
            if node is None:
                nodes.append(_Node(fresh[i], slack))
                continue
            copy = _Node.__new__(_Node)  # the cache's node keeps its own bounds
            copy.state, copy.free = node.state, node.free
            copy.bound, copy.exact = node.bound.copy(), node.exact.copy()
            nodes.append(copy)
        return nodes

    def _bisect_few(self, few: list, budget: int) -> bool:
        """Breadth-first bisection of intervals with a few open pairs and exact end bounds.

        Items are ``(pairs, q0, q1, d0, d1, m)``: pair indices, the interval's ends, the
        pairs' distance bounds there and their motion bounds over the interval. A narrow
        level is bisected item by item in plain Python floats (FK and FCL on the pairs'
        bodies only); from :data:`_WIDE_LEVEL` items on (an edge that passes close to an
        obstacle), the level's (interval, pair) entries are flattened into arrays and a
        whole level is bisected at once (:meth:`_bisect_wide`).
        """
        pair_distances = self.validity.pair_distances
        slack, min_motion = self.settings.distance_slack_m, self.settings.min_motion_m
        level = [
            (p.tolist(), q0, q1, x.tolist(), y.tolist(), z.tolist()) for p, q0, q1, x, y, z in few
        ]
        while level:
            if len(level) >= _WIDE_LEVEL:
                return self._bisect_wide(level, budget)
            nxt = []
            for pairs, q0, q1, d0, d1, m in level:
                live = [i for i, (x, y, z) in enumerate(zip(d0, d1, m, strict=True)) if x + y <= z]
                if not live:
                    continue
                if len(live) < len(pairs):
                    pairs = [pairs[i] for i in live]
                    d0, d1, m = [d0[i] for i in live], [d1[i] for i in live], [m[i] for i in live]
                m = [0.5 * z for z in m]
                if min(m) < min_motion:
                    return False
                budget -= 1
                if budget < 0:
                    return False
                self.evaluations += 1
                qm = 0.5 * (q0 + q1)
                dm = pair_distances(pairs, qm, slack)
                if dm is None:
                    return False
                dm = [x - slack for x in dm]
                nxt.append((pairs, q0, qm, d0, dm, m))
                nxt.append((pairs, qm, q1, dm, d1, m))
            level = nxt
        return True

    def _bisect_wide(self, level: list, budget: int) -> bool:
        """:meth:`_bisect_few` on a wide level: vectorised over its (interval, pair) entries.

        One FK pass for every midpoint of a level and one product for the poses of every
        entry's bodies (:meth:`ValidityChecker.pair_distances_batch`), then FCL per entry.
        """
        slack, min_motion = self.settings.distance_slack_m, self.settings.min_motion_m
        Q0 = np.array([it[1] for it in level])
        Q1 = np.array([it[2] for it in level])
        item = np.concatenate([np.full(len(it[0]), k) for k, it in enumerate(level)])
        pairs = np.concatenate([np.asarray(it[0], dtype=np.intp) for it in level])
        d0, d1, m = (
            np.concatenate([np.asarray(it[j], dtype=float) for it in level]) for j in (3, 4, 5)
        )
        while True:
            live = d0 + d1 <= m
            if not live.any():
                return True
            item, pairs, d0, d1, m = item[live], pairs[live], d0[live], d1[live], m[live]
            m = 0.5 * m
            if m.min() < min_motion:
                return False
            used, item = np.unique(item, return_inverse=True)
            budget -= used.size
            if budget < 0:
                return False
            self.evaluations += used.size
            Q0, Q1 = Q0[used], Q1[used]
            Qm = 0.5 * (Q0 + Q1)
            J = self.validity.robot.joint_placements_batch(Qm)
            dm = self.validity.pair_distances_batch(J, item, pairs, slack)
            if dm is None:
                return False
            dm -= slack
            m = np.minimum(m, self._local_motion(J, Q1 - Q0, item, pairs))
            Q0, Q1, item, pairs, d0, d1, m = _halves(Q0, Qm, Q1, item, pairs, d0, dm, d1, m)

    def _local_motion(
        self, J: np.ndarray, D: np.ndarray, at: np.ndarray, pairs: np.ndarray
    ) -> np.ndarray:
        """Motion bounds of body-vs-scene pairs over the halves of intervals, from their midpoints.

        Along interval ``i``, ``q(t) = q0 + t D_i`` for ``t`` in [0, 1], midpoint at
        ``t = 1/2`` (``J[i]``: the joint placements there). Let ``(c, r)`` be body ``b``'s
        bounding sphere. Every point ``x`` of ``b`` moves at speed
        ``|dx/dt| <= |v_c| + r |w|``, with the centre's velocity ``v_c = sum_j D_j a_j x
        (c - p_j)`` and the body's angular velocity ``w = sum_j D_j a_j`` (joint axes
        ``a_j`` through ``p_j``, the revolute joints that move ``b``). Both are exact at
        the midpoint; away from it they change at most at the rates
        ``|dv_c/dt| <= sum_jk |D_j| |D_k| Rc[b, lower(j, k)]`` (the second derivative of a
        point about joints ``j`` above ``k`` is ``a_j x (a_k x (c - p_k))``, no longer than
        ``c``'s reach radius ``Rc`` about the lower joint) and
        ``|dw/dt| <= sum_{i above j} |D_i| |D_j|``. Over half the interval the speed is
        then at most ``|v_c| + r |w| + (rate bounds) / 2``, and the pair's motion over
        either half (length 1/2) at most half of that. Unlike :attr:`weights`, the joints'
        contributions may cancel (as along most straight joint-space segments), which the
        sum of reach radii cannot see. Pairs of two moving bodies, and robots with
        prismatic joints, get ``inf`` (the caller keeps the global bound).

        Args:
            J: (n, dof + 1, 4, 4) joint placements at the midpoints.
            D: (n, dof) joint steps of the intervals (signed).
            at: (k,) interval of each entry.
            pairs: (k,) pair of each entry.

        Returns:
            (k,) motion bound (m) of each entry's pair over either half of its interval.
        """
        out = np.full(len(pairs), np.inf)
        static = self._static[pairs]
        if not (self._local_ok and static.any()):
            return out
        e = np.flatnonzero(static)
        out[e] = self._body_motion(J, D)[at[e], self.validity.pair_a[pairs[e]]]
        return out

    def _body_motion(self, J: np.ndarray, D: np.ndarray) -> np.ndarray:
        """:meth:`_local_motion` per (interval, moving body): (n, n_bodies) half-interval bounds.

        The terms are summed per body, not per pair: with ``u_j = D_j a_j``,
        ``w_b = sum_j anc[b, j] u_j`` and ``v_c = w_b x c_b - sum_j anc[b, j] (u_j x p_j)``.
        """
        v = self.validity
        n, dof = D.shape
        axes = np.matmul(J[:, 1:, :3, :3], self._axes[:, :, None])[..., 0]  # (n, dof, 3)
        u = D[:, :, None] * axes
        p = J[:, 1:, :3, 3]
        w = np.empty((dof, n, 6))  # [u_j | u_j x p_j], joints first: one product for all bodies
        w[:, :, :3] = u.transpose(1, 0, 2)
        _cross_into(u, p, w[:, :, 3:].transpose(1, 0, 2))
        s = np.matmul(self._anc, w.reshape(dof, -1)).reshape(-1, n, 6).transpose(1, 0, 2)
        omega = s[..., :3]  # (n, nm, 3)
        c = np.matmul(J[:, v.body_joint], v.sphere_centre[None, :, :, None])[:, :, :3, 0]
        vc = np.empty_like(omega)
        _cross_into(omega, c, vc)
        vc -= s[..., 3:]
        A = np.abs(D)
        rates = np.matmul((A[:, :, None] * A[:, None, :]).reshape(n, -1), self._GH)
        nm = omega.shape[1]
        r = v.sphere_radius
        speed = np.sqrt(np.einsum("nbx,nbx->nb", vc, vc))
        speed += r * np.sqrt(np.einsum("nbx,nbx->nb", omega, omega))
        speed += 0.5 * (rates[:, :nm] + r * rates[:, nm:])
        return 0.5 * speed

    def _exact(self, node: _Node, idx: np.ndarray) -> None:
        """FCL distances at ``node`` for the pairs of ``idx`` not asked yet."""
        todo = idx[~node.exact[idx]]
        if todo.size:
            self.validity.distances_into(node.state, todo.tolist(), node.bound)
            node.bound[todo] -= self.settings.distance_slack_m
            node.exact[todo] = True

    def _free(self, node: _Node, idx: np.ndarray) -> bool:
        """False when a pair of ``idx`` collides at ``node`` (FCL where volumes overlap)."""
        sel = idx[node.bound[idx] <= 0.0]
        sel = sel[~node.exact[sel]]
        if sel.size == 0:
            return True
        slack = self.settings.distance_slack_m
        if not self.validity.distances_into(node.state, sel.tolist(), node.bound, slack):
            return False
        node.bound[sel] -= slack
        node.exact[sel] = True
        return True

    def _endpoint(self, q: np.ndarray) -> _Node:
        key = q.tobytes()
        cache = self._cache
        node = cache.get(key)
        if node is not None:
            cache.move_to_end(key)
            return node
        node = _Node(self.validity.state(q), self.settings.distance_slack_m)
        node.free = self._free(node, self._all_pairs)
        cache[key] = node
        if len(cache) > self.settings.cache_size:
            cache.popitem(last=False)
        return node


def reach_radii(robot, body_joint: np.ndarray, body_points, body_pad: np.ndarray) -> np.ndarray:
    """Reach radius of every joint for every moving body.

    ``R[b, j]`` bounds ``|d x / d q_j|`` for every point ``x`` of body ``b`` at every
    configuration: the distance from joint ``j``'s axis (revolute) or 1 (prismatic),
    zero when joint ``j`` does not move ``b``. For a revolute ancestor ``j`` reached
    through child joint ``k`` the bound is ``|perp_j(t_k)| + |t_k'| + ... + max |p| + pad``
    (offsets ``t`` of the joints below ``j``, their full stroke for prismatic joints).

    Args:
        robot: the :class:`~safeplan.planning.robot_model.RobotModel`.
        body_joint: (n,) joint index of each body (0 = fixed base).
        body_points: per body, (k, 3) points in its joint's frame whose hull grown by
            ``body_pad`` contains it.
        body_pad: (n,) growth radius per body.

    Returns:
        (n, dof) array, m/rad (m/m for prismatic joints).
    """
    joints = robot.joints
    R = np.zeros((len(body_joint), robot.dof))
    for b, (j, pts, pad) in enumerate(zip(body_joint.tolist(), body_points, body_pad, strict=True)):
        if j == 0:
            continue
        info = joints[j - 1]
        if info.kind == "prismatic":
            R[b, j - 1] = 1.0
        else:
            R[b, j - 1] = float(np.max(_perp_norm(pts, info.axis))) + pad
        tail = float(np.max(np.linalg.norm(pts, axis=1))) + pad
        cur = j
        while joints[cur - 1].parent != 0:
            cur_info = joints[cur - 1]
            par = cur_info.parent
            t = cur_info.T_parent_joint[:3, 3]
            stroke = (
                max(abs(cur_info.lower), abs(cur_info.upper))
                if cur_info.kind == "prismatic"
                else 0.0
            )
            par_info = joints[par - 1]
            if par_info.kind == "prismatic":
                R[b, par - 1] = 1.0
            else:
                R[b, par - 1] = float(_perp_norm(t[None], par_info.axis)[0]) + stroke + tail
            tail += float(np.linalg.norm(t)) + stroke
            cur = par
    return R


def _halves(Q0, Qm, Q1, item, pairs, d0, dm, d1, m) -> tuple:
    """The (interval, pair) entries of a bisection level, each interval split in two.

    Interval ``k`` (``Q0 -> Q1``, midpoint ``Qm``) becomes ``2k`` (``Q0 -> Qm``) and
    ``2k + 1`` (``Qm -> Q1``); an entry keeps its pair and motion bound ``m`` (already
    halved by the caller) and gets the end distances of its half (``dm`` at ``Qm``).
    """
    dof = Qm.shape[1]
    return (
        np.stack([Q0, Qm], axis=1).reshape(-1, dof),
        np.stack([Qm, Q1], axis=1).reshape(-1, dof),
        np.concatenate([2 * item, 2 * item + 1]),
        np.concatenate([pairs, pairs]),
        np.concatenate([d0, dm]),
        np.concatenate([dm, d1]),
        np.concatenate([m, m]),
    )


def _ancestors(robot, body_joint: np.ndarray) -> np.ndarray:
    """(n, dof) bool: joint j moves body b."""
    A = np.zeros((len(body_joint), robot.dof), dtype=bool)
    for b, j in enumerate(body_joint.tolist()):
        while j != 0:
            A[b, j - 1] = True
            j = robot.joints[j - 1].parent
    return A


def _descendants(robot) -> np.ndarray:
    """(dof, dof) bool: joint k is below joint j (j moves k's frame), k != j."""
    D = np.zeros((robot.dof, robot.dof), dtype=bool)
    for k in range(1, robot.dof + 1):
        j = robot.joints[k - 1].parent
        while j != 0:
            D[j - 1, k - 1] = True
            j = robot.joints[j - 1].parent
    return D


#: Levi-Civita symbol: ``einsum("ijk,...j,...k->...i", _EPS, a, b)`` is ``a x b``.
_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0


def _cross_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``out[...] = a x b`` over the last axis (np.cross is slow on small arrays)."""
    np.einsum("ijk,...j,...k->...i", _EPS, a, b, out=out)


def _perp_norm(pts: np.ndarray, axis: np.ndarray) -> np.ndarray:
    along = pts @ axis
    return np.sqrt(np.maximum(np.einsum("ij,ij->i", pts, pts) - along * along, 0.0))
