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
linearly in ``t``, a pair with distances ``d_a`` at ``qa`` and ``d_b`` at ``qb``
is free along the whole segment when

    d_a + d_b > M_bc.

Pairs not certified this way are bisected: the midpoint's distances are computed
and each half is tested with half the bound, until every pair of every piece is
certified (accept) or a distance is <= 0 or the bound falls below
``min_motion_m`` with the pair still uncertified (reject). The test is
conservative: nothing is ever accepted on a sample alone. Cheap lower bounds
from the broadphase (bounding spheres and boxes) stand in for exact distances
at the segment's ends, so most pairs never reach FCL.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from dataclasses import dataclass

import numpy as np

from safeplan.planning.validity import BodyState, ValidityChecker

__all__ = ["CertificationSettings", "MotionCertifier", "reach_radii"]


@dataclass(frozen=True)
class CertificationSettings:
    """Knobs of the certified motion validator.

    Attributes:
        distance_slack_m: subtracted from every FCL distance before it is trusted
            (FCL is exact to ~1e-14 m between polytopes; this absorbs rounding in the poses).
        min_motion_m: a sub-segment whose motion bound for a pair is below this while
            the pair is still uncertified is rejected (the bodies nearly touch there).
        max_evaluations: configurations evaluated for one edge before giving up (reject).
        cache_size: configurations whose body poses and lower bounds are kept for reuse
            (planners test many edges from the same tree node).
    """

    distance_slack_m: float = 1e-9
    min_motion_m: float = 1e-6
    max_evaluations: int = 20_000
    cache_size: int = 256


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
        self._cache: OrderedDict[bytes, BodyState] = OrderedDict()
        self.motion_checks = 0
        self.evaluations = 0

    def check_motion(self, qa: np.ndarray, qb: np.ndarray) -> bool:
        """True when the whole segment ``qa -> qb`` is collision-free (both ends included).

        Args:
            qa: (dof,) start of the segment, trusted (in limits).
            qb: (dof,) end of the segment, trusted (in limits).
        """
        self.motion_checks += 1
        s = self.settings
        slack = s.distance_slack_m
        M = self.weights @ np.abs(qb - qa)
        sa, sb = self._state(qa), self._state(qb)
        need = np.flatnonzero(sa.lower_bounds + sb.lower_bounds <= M)
        if need.size == 0:
            return True
        val = self.validity
        da = np.asarray(val.distances(sa, need.tolist())) - slack
        if da.min() <= 0.0:
            return False
        db = np.asarray(val.distances(sb, need.tolist())) - slack
        if db.min() <= 0.0:
            return False
        keep = da + db <= M[need]
        if not keep.any():
            return True
        # Breadth-first bisection: midpoints first, as collisions are found fastest there.
        todo = deque([(qa, qb, 1.0, need[keep], da[keep], db[keep])])
        budget = s.max_evaluations
        while todo:
            q0, q1, frac, idx, d0, d1 = todo.popleft()
            half = 0.5 * frac
            Mh = M[idx] * half
            if Mh.min() < s.min_motion_m:
                return False
            budget -= 1
            if budget < 0:
                return False
            qm = 0.5 * (q0 + q1)
            self.evaluations += 1
            sm = val.state(qm)
            # The broadphase bound alone may certify both halves; FCL only for the rest.
            dm = sm.lower_bounds[idx]
            exact = np.flatnonzero((d0 + dm <= Mh) | (dm + d1 <= Mh))
            if exact.size:
                dm[exact] = np.asarray(val.distances(sm, idx[exact].tolist())) - slack
                if dm[exact].min() <= 0.0:
                    return False
            left = d0 + dm <= Mh
            right = dm + d1 <= Mh
            if left.any():
                todo.append((q0, qm, half, idx[left], d0[left], dm[left]))
            if right.any():
                todo.append((qm, q1, half, idx[right], dm[right], d1[right]))
        return True

    def _state(self, q: np.ndarray) -> BodyState:
        key = q.tobytes()
        cache = self._cache
        st = cache.get(key)
        if st is not None:
            cache.move_to_end(key)
            return st
        st = self.validity.state(q)
        cache[key] = st
        if len(cache) > self.settings.cache_size:
            cache.popitem(last=False)
        return st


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


def _ancestors(robot, body_joint: np.ndarray) -> np.ndarray:
    """(n, dof) bool: joint j moves body b."""
    A = np.zeros((len(body_joint), robot.dof), dtype=bool)
    for b, j in enumerate(body_joint.tolist()):
        while j != 0:
            A[b, j - 1] = True
            j = robot.joints[j - 1].parent
    return A


def _perp_norm(pts: np.ndarray, axis: np.ndarray) -> np.ndarray:
    along = pts @ axis
    return np.sqrt(np.maximum(np.einsum("ij,ij->i", pts, pts) - along * along, 0.0))
