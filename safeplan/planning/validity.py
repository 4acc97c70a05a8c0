"""State validity: is the robot (and what it holds) collision-free at configuration q?

Section 3 of the planning issue. The bodies are the robot's link pieces, the
pieces of the attached object, and the scene's obstacles. The checked pairs:

- every moving body vs every obstacle (geometry fixed to the robot's base is
  not checked against the scene: it cannot move, and a base resting on a table
  touches it by design);
- robot self-collision pairs left by the SRDF filter;
- the attached object vs every link other than its holding link and the links
  named as ``touching``. Links that move rigidly with the object are checked
  once, at construction: an overlap there is an error, not a state property.

A robot configured by a MoveIt scene (:mod:`.scene_robot`) brings its own
pieces (padded links, attached collision objects), self pairs and
``allowed_contacts``: robot body vs scene object pairs its allowed collision
matrix exempts are left out here. The held object is never exempted.

A check runs Pinocchio FK, places bounding spheres (moving bodies) and oriented
boxes (obstacles) in one vectorised numpy pass (the broadphase), and calls FCL
only on pairs whose bounding volumes overlap. The same lower bounds and exact
FCL distances feed the certified motion validator (:mod:`.motion`), which also
asks for a few pairs at a time without the broadphase (:meth:`ValidityChecker.pair_distances`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from safeplan.adapters import fcl_
from safeplan.errors import InvalidInputError, PlanningError
from safeplan.planning.bodies import (
    AttachedObject,
    Obstacle,
    SceneLike,
    as_obstacles,
    obstacle_pieces,
)
from safeplan.planning.robot_model import RobotModel
from safeplan.tolerances import TOL

__all__ = ["AttachedObject", "BodyState", "Obstacle", "ValidityChecker"]

#: Name under which the attached object's pieces appear in pair labels.
ATTACHED_NAME = "<attached>"


@dataclass(frozen=True, eq=False)
class BodyState:
    """Where every moving body is at one configuration, and the pair lower bounds there.

    Attributes:
        q: (dof,) the configuration.
        T_world_body: (n_moving, 4, 4) world poses of the moving bodies.
        lower_bounds: (n_pairs,) distance (m) between the pair's bounding volumes, or <= 0
            when they overlap: ``max(lb, 0) <= max(d, 0)`` for the pair's signed distance d.
        joint_placements: (dof + 1, 4, 4) world transforms of the joint frames at ``q``.
    """

    q: np.ndarray
    T_world_body: np.ndarray
    lower_bounds: np.ndarray
    joint_placements: np.ndarray | None = None


class ValidityChecker:
    """Collision checks of one robot, one scene and an optional held object.

    Attributes:
        robot: the robot model.
        obstacles: the scene's obstacles (a ``Scene`` or a sequence of :class:`Obstacle`
            is accepted, see :func:`~safeplan.planning.bodies.as_obstacles`).
        attached: the held object, or None.
        body_names: names of the moving bodies (link pieces, then ``<attached>_<k>``).
        body_joint: (n_moving,) joint index that moves each body (0 = fixed base).
        body_points: per moving body, (k, 3) points in its joint's frame whose convex hull,
            grown by ``body_pad[b]``, contains the body.
        body_pad: (n_moving,) growth radius of ``body_points`` (0 unless opaque).
        sphere_centre: (n_moving, 4) homogeneous centre of each body's bounding sphere, in
            its joint's frame (the broadphase's spheres).
        sphere_radius: (n_moving,) radius of those spheres (m).
        pair_a: (n_pairs,) first body of each pair (a moving body index).
        pair_b: (n_pairs,) second body: a moving index, or ``n_moving + k`` for obstacle
            piece k (an obstacle has one piece per convex part).
        state_checks: number of :meth:`is_valid` calls so far.
    """

    def __init__(
        self,
        robot: RobotModel,
        obstacles: SceneLike | Sequence[Obstacle] | None = (),
        attached: AttachedObject | None = None,
    ) -> None:
        self.robot = robot
        self.obstacles = as_obstacles(obstacles)
        self.attached = attached
        # lists of mixed element types (reordered together below)
        names: list
        links: list
        joints: list
        T_jb: list
        geoms: list
        points: list
        pads: list
        bodies: list
        names, links, joints, T_jb, geoms, points, pads = [], [], [], [], [], [], []
        bodies = []
        for lp in robot.pieces:
            names.append(lp.name)
            links.append(lp.link)
            bodies.append(lp.body)
            joints.append(lp.joint)
            T_jb.append(lp.T_joint_piece)
            geoms.append(lp.piece.geometry)
            if lp.piece.vertices is None:  # robot links are always made from shapes
                raise PlanningError(f"robot piece {lp.name!r} has no polytope vertices")
            points.append(_apply(lp.T_joint_piece, lp.piece.vertices))
            pads.append(0.0)
        n_robot = len(names)
        if attached is not None:
            frame = robot.frame(attached.link)
            for t in attached.touching:
                if t not in robot.link_names:
                    raise InvalidInputError(
                        f"robot {robot.name!r} has no link {t!r}; links: "
                        + ", ".join(robot.link_names),
                        where="touching",
                    )
            T_jo = frame.T_joint_frame @ attached.T_link_object
            for k, piece in enumerate(attached.pieces):
                T = T_jo @ piece.T_frame_piece
                names.append(f"{ATTACHED_NAME}_{k}")
                links.append(ATTACHED_NAME)
                bodies.append(ATTACHED_NAME)
                joints.append(frame.joint)
                T_jb.append(T)
                geoms.append(piece.geometry)
                if piece.vertices is None:
                    points.append(T_jo[None, :3, 3].copy())
                    assert attached.radius_m is not None  # AttachedObject sets it
                    pads.append(float(attached.radius_m))
                else:
                    points.append(_apply(T, piece.vertices))
                    pads.append(0.0)
        # Bodies fixed to the base first: the moving-vs-scene block is then a slice.
        order = sorted(range(len(names)), key=lambda i: joints[i] != 0)
        rank = {old: new for new, old in enumerate(order)}
        names, links, bodies, joints, T_jb, geoms, points, pads = (
            [seq[i] for i in order]
            for seq in (names, links, bodies, joints, T_jb, geoms, points, pads)
        )
        nm = len(names)
        self.body_names = tuple(names)
        self.body_joint = np.array(joints, dtype=np.intp)
        self.body_points = tuple(points)
        self.body_pad = np.array(pads, dtype=float)
        self._objects = [fcl_.collision_object(g) for g in geoms]
        self._robot_body = [rank[i] for i in range(n_robot)]
        self._links = links
        self._bodies = bodies

        # Bounding spheres of the moving bodies. One batched product gives the body poses
        # (columns 0-3) and the sphere centres (column 4): X = [T_joint_body | centre].
        centres, radii = [], []
        for pts, pad in zip(points, pads, strict=True):
            c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
            centres.append(c)
            radii.append(float(np.max(np.linalg.norm(pts - c, axis=1))) + pad)
        X = np.zeros((nm, 4, 5))
        X[:, :, :4] = np.array(T_jb, dtype=float).reshape(nm, 4, 4)
        X[:, :3, 4] = np.array(centres, dtype=float).reshape(nm, 3)
        X[:, 3, 4] = 1.0
        self._X = X
        self._T_jb = X[:, :, :4]
        rho = np.array(radii, dtype=float)
        self.sphere_centre = X[:, :, 4].copy()
        self.sphere_radius = rho.copy()

        # Obstacles: FCL objects placed once, oriented bounding boxes for the broadphase.
        named = [
            (obs, name, piece) for obs in self.obstacles for name, piece in obstacle_pieces(obs)
        ]
        ns = len(named)
        self._obstacle_names = tuple(name for _, name, _ in named)
        o_list, R_list, h_list = [], [], []
        world_vertices: list[np.ndarray | None] = []
        for _, _, piece in named:
            T = piece.T_frame_piece
            self._objects.append(fcl_.collision_object(piece.geometry, T))
            if piece.vertices is None:
                lo = hi = np.zeros(3)
                half = np.full(3, np.inf)
                world_vertices.append(None)
            else:
                lo, hi = piece.vertices.min(axis=0), piece.vertices.max(axis=0)
                half = 0.5 * (hi - lo)
                world_vertices.append(_apply(T, piece.vertices))
            o_list.append(T[:3, :3] @ (0.5 * (lo + hi)) + T[:3, 3])
            R_list.append(T[:3, :3])
            h_list.append(half)
        n_fixed = int(np.sum(self.body_joint == 0))
        dynamic = np.arange(n_fixed, nm)
        self._first_dynamic = n_fixed
        # A MoveIt allowed collision matrix may let a robot body touch a scene object (by
        # id): those pairs are left out. The held object is never among them.
        contacts: frozenset = getattr(robot, "allowed_contacts", frozenset())
        groups = [obs.group for obs, _, _ in named]
        checked: frozenset = getattr(robot, "checked_contacts", frozenset())
        self._check_fixed_bodies(nm, n_fixed, bodies, links, contacts, checked, groups)
        ms_keep = None
        if contacts and ns:
            flags = np.array(
                [(bodies[d], g) not in contacts for d in dynamic.tolist() for g in groups],
                dtype=bool,
            )
            if not flags.all():
                ms_keep = np.flatnonzero(flags)
        self._ms_keep = ms_keep
        if ns:
            R_all = np.array(R_list)
            o_all = np.array(o_list)
            # c @ R_k - o_k @ R_k = R_k^T (c - o_k) for every obstacle k at once.
            self._R_cat = np.concatenate(list(R_all), axis=1)
            self._o_cat = np.einsum("ki,kij->kj", o_all, R_all).reshape(-1)
            self._half = np.array(h_list).reshape(-1)
            # Sums each (x, y, z) triple of squared excesses: one matmul.
            self._sum3 = np.kron(np.eye(ns), np.ones((3, 1)))
        n_ms = len(dynamic) * ns if ms_keep is None else len(ms_keep)

        # Moving-moving pairs.
        rb = self._robot_body
        mm = [(rb[a], rb[b]) for a, b in robot.self_pairs]
        if attached is not None:
            excluded = {attached.link, *attached.touching}
            att_joint = robot.frame(attached.link).joint
            for a in (rank[i] for i in range(n_robot, len(order))):
                for b in rb:
                    if bodies[b] in excluded:
                        continue
                    if joints[b] == att_joint:
                        self._check_rigid_pair(a, b)
                        continue
                    mm.append((a, b))
        mm_a = np.array([a for a, _ in mm], dtype=np.intp)
        mm_b = np.array([b for _, b in mm], dtype=np.intp)
        # Centre differences of all moving pairs as one sparse-in-spirit matmul.
        D = np.zeros((len(mm), nm))
        D[np.arange(len(mm)), mm_a] += 1.0
        D[np.arange(len(mm)), mm_b] -= 1.0
        self._mm_diff = D

        ms_a = np.repeat(dynamic, ns)
        ms_b = np.tile(nm + np.arange(ns), len(dynamic))
        ms_rho = np.repeat(rho[dynamic], ns)
        if ms_keep is not None:
            ms_a, ms_b, ms_rho = ms_a[ms_keep], ms_b[ms_keep], ms_rho[ms_keep]
        self.pair_a = np.concatenate([ms_a, mm_a]).astype(np.intp)
        self.pair_b = np.concatenate([ms_b, mm_b]).astype(np.intp)
        self._n_ms = n_ms
        self._n_pairs = len(self.pair_a)
        self._rho_pairs = np.concatenate([ms_rho, rho[mm_a] + rho[mm_b]]).astype(float)
        self._n_mm = len(mm)
        self._buf_ms = np.empty((len(dynamic), 3 * ns))
        self._nm, self._ns = nm, ns
        self._pa_list = self.pair_a.tolist()
        self._pb_list = self.pair_b.tolist()
        self._bj_list = self.body_joint.tolist()
        self._stamp = [0] * nm
        self._generation = 0
        self.state_checks = 0
        self._obstacle_vertices = world_vertices
        #: the compiled path's arrays (:mod:`.kernel`), or None (numpy and FCL only)
        self.kernel = _kernel_model(self, world_vertices, o_list, R_list, h_list)
        self._is_free: Any = None
        if self.kernel is not None:
            from safeplan.planning import kernel

            self._is_free = kernel.is_free  # looked up once: the state check is hot

    # ------------------------------------------------------------------ queries

    @property
    def n_pairs(self) -> int:
        """Number of checked body pairs."""
        return self._n_pairs

    def pair_label(self, p: int) -> tuple[str, str]:
        """Names of the two bodies of pair ``p``."""
        b = self._pb_list[p]
        other = self.body_names[b] if b < self._nm else self._obstacle_names[b - self._nm]
        return self.body_names[self._pa_list[p]], other

    def is_valid(self, q: np.ndarray) -> bool:
        """True when no checked pair overlaps at ``q`` (trusted (dof,) array, in limits).

        With the compiled kernels (:attr:`kernel`), a pair counts as overlapping when its
        GJK distance bound is at most ``TOL.kernel_contact_m`` (FCL's test otherwise).
        """
        self.state_checks += 1
        k = self.kernel
        if k is not None:
            return bool(self._is_free(q, *k.pack, TOL.kernel_contact_m))
        T, lb = self._place_bounds(q)
        candidates = np.flatnonzero(lb <= 0.0)
        if candidates.size == 0:
            return True
        self._generation += 1
        objs, pa, pb = self._objects, self._pa_list, self._pb_list
        collide = fcl_.collide
        for p in candidates.tolist():
            a, b = pa[p], pb[p]
            self._place(a, T)
            if b < self._nm:
                self._place(b, T)
            if collide(objs[a], objs[b]):
                return False
        return True

    def state(self, q: np.ndarray) -> BodyState:
        """Body poses and pair lower bounds at ``q`` (trusted (dof,) array)."""
        J = self.robot.joint_placements(q).copy()
        T, lb = self._place_bounds(q, J)
        return BodyState(q, T, lb, J)

    def states(self, Q: np.ndarray) -> list[BodyState]:
        """:meth:`state` at every row of ``Q`` ((n, dof), trusted), in one vectorised pass."""
        J = self.robot.joint_placements_batch(Q)
        T, lb = self._place_bounds_batch(J)
        return [BodyState(Q[i], T[i], lb[i], J[i]) for i in range(len(Q))]

    def pair_distances(
        self,
        pairs: Sequence[int],
        q: np.ndarray,
        stop_at: float = -np.inf,
        J: np.ndarray | None = None,
    ) -> list[float] | None:
        """Signed distances (m) of a few pairs at ``q``: FK, their bodies, FCL on them alone.

        None as soon as one distance is ``<= stop_at`` (a collision test needs no more).
        ``J``: the joint placements at ``q`` if already known.
        """
        if J is None:
            J = self.robot.joint_placements(q)
        if self.kernel is not None:
            kb = self._kernel_bounds(J[None], np.zeros(len(pairs), dtype=np.int64), pairs, stop_at)
            return None if kb is None else kb.tolist()
        self._generation += 1
        gen, stamp = self._generation, self._stamp
        objs, pa, pb, nm = self._objects, self._pa_list, self._pb_list, self._nm
        bj, T_jb = self._bj_list, self._T_jb
        set_pose = fcl_.set_pose
        out = []
        for p in pairs:
            a, b = pa[p], pb[p]
            if stamp[a] != gen:
                T = J[bj[a]] @ T_jb[a]
                set_pose(objs[a], T[:3, :3], T[:3, 3])
                stamp[a] = gen
            if b < nm and stamp[b] != gen:
                T = J[bj[b]] @ T_jb[b]
                set_pose(objs[b], T[:3, :3], T[:3, 3])
                stamp[b] = gen
            d = self._fcl_lower_bound(p, J, J)
            if d <= stop_at:
                return None
            out.append(d)
        return out

    def pair_distances_batch(
        self, J: np.ndarray, at: np.ndarray, pairs: np.ndarray, stop_at: float = -np.inf
    ) -> np.ndarray | None:
        """Signed distances (m) of pair ``pairs[e]`` at joint placements ``J[at[e]]``, every ``e``.

        One product for the poses of every entry's bodies; then FCL entry by entry. None
        as soon as one distance is ``<= stop_at``.

        Args:
            J: (n, dof + 1, 4, 4) joint placements of n configurations
                (:meth:`RobotModel.joint_placements_batch`).
            at: (k,) row of ``J`` of each entry.
            pairs: (k,) pair index of each entry.
            stop_at: distance at or below which the answer is None.
        """
        if self.kernel is not None:
            return self._kernel_bounds(J, at, pairs, stop_at)
        a, b = self.pair_a[pairs], self.pair_b[pairs]
        Ta = J[at, self.body_joint[a]] @ self._T_jb[a]
        mov = b < self._nm
        bm = np.where(mov, b, 0)
        Tb = J[at, self.body_joint[bm]] @ self._T_jb[bm]
        objs = self._objects
        set_pose = fcl_.set_pose
        out = np.empty(len(pairs))
        placed = [-1] * self._nm  # entry row each moving body was last placed at
        for e, (i, ia, ib, m) in enumerate(
            zip(at.tolist(), a.tolist(), b.tolist(), mov.tolist(), strict=True)
        ):
            if placed[ia] != i:
                set_pose(objs[ia], Ta[e, :3, :3], Ta[e, :3, 3])
                placed[ia] = i
            if m and placed[ib] != i:
                set_pose(objs[ib], Tb[e, :3, :3], Tb[e, :3, 3])
                placed[ib] = i
            d = self._fcl_lower_bound(int(pairs[e]), J[i], J[i])
            if d <= stop_at:
                return None
            out[e] = d
        self._generation += 1  # the bodies moved: poses placed by other calls are stale
        return out

    def distances(self, state: BodyState, pairs: Sequence[int]) -> list[float]:
        """Signed distances (m) of the given pairs at ``state`` (negative: overlap).

        Each is a lower bound of the true signed distance (see :meth:`_fcl_lower_bound`),
        tight to ~1e-10 of it; where a pair overlaps, FCL's penetration depth is reported.
        """
        self._generation += 1
        T = state.T_world_body
        J = state.joint_placements
        if J is None:
            J = self.robot.joint_placements(state.q).copy()
        pa, pb, nm = self._pa_list, self._pb_list, self._nm
        bounds = None
        if self.kernel is not None:
            bounds = self._kernel_bounds(J[None], np.zeros(len(pairs), dtype=np.int64), pairs)
        out = []
        for i, p in enumerate(pairs):
            if bounds is not None and bounds[i] > 0.0:
                out.append(float(bounds[i]))
                continue
            a, b = pa[p], pb[p]
            self._place(a, T)
            if b < nm:
                self._place(b, T)
            d = self._fcl_lower_bound(p, J, J)
            out.append(d if bounds is None else min(d, 0.0))
        return out

    def distances_into(
        self, state: BodyState, pairs: Sequence[int], out: np.ndarray, stop_at: float = -np.inf
    ) -> bool:
        """Write the signed distances of ``pairs`` at ``state`` into ``out[pairs]``.

        Stops at the first distance ``<= stop_at`` (a collision test needs no more) and
        returns False there; True when every pair was computed.
        """
        J = state.joint_placements
        if self.kernel is not None and J is not None:
            idx = np.asarray(pairs, dtype=np.int64)
            kd = np.empty(len(idx))
            from safeplan.planning import kernel

            n = kernel.pair_bounds(
                J[None], np.zeros(len(idx), dtype=np.int64), idx, *self.kernel.pack, stop_at, kd
            )
            out[idx[:n]] = kd[:n]
            return not (n and kd[n - 1] <= stop_at)
        if J is None:
            J = self.robot.joint_placements(state.q).copy()
        self._generation += 1
        gen, stamp = self._generation, self._stamp
        T = state.T_world_body
        objs, pa, pb, nm = self._objects, self._pa_list, self._pb_list, self._nm
        set_pose = fcl_.set_pose
        for p in pairs:
            a, b = pa[p], pb[p]
            if stamp[a] != gen:
                set_pose(objs[a], T[a, :3, :3], T[a, :3, 3])
                stamp[a] = gen
            if b < nm and stamp[b] != gen:
                set_pose(objs[b], T[b, :3, :3], T[b, :3, 3])
                stamp[b] = gen
            d = self._fcl_lower_bound(p, J, J)
            out[p] = d
            if d <= stop_at:
                return False
        return True

    def _kernel_bounds(
        self, J: np.ndarray, at: np.ndarray, pairs, stop_at: float = -np.inf
    ) -> np.ndarray | None:
        """GJK lower bounds of ``pairs[e]`` at ``J[at[e]]`` (:func:`.kernel.pair_bounds`).

        None as soon as one is ``<= stop_at``.
        """
        from safeplan.planning import kernel

        assert self.kernel is not None
        idx = np.asarray(pairs, dtype=np.int64)
        out = np.empty(len(idx))
        n = kernel.pair_bounds(
            np.ascontiguousarray(J), np.asarray(at, dtype=np.int64), idx,
            *self.kernel.pack, stop_at, out,
        )  # fmt: skip
        if n and out[n - 1] <= stop_at:
            return None
        return out

    def _fcl_lower_bound(self, p: int, Ja: np.ndarray, Jb: np.ndarray) -> float:
        """FCL's signed distance of pair ``p`` (bodies already placed), made a lower bound.

        python-fcl's GJK between ``fcl.Convex`` hulls overestimates some distances
        (measured: up to 1.5 mm between a 628-vertex swept hull and a Panda link, 0.3 mm
        between a finger and a box). Where the pair is apart, the answer is therefore
        capped by the gap of the two vertex sets along FCL's witness direction ``n``:
        ``min_B n . y - max_A n . x`` is at most the distance for any unit ``n``, and
        equals it when FCL is right. Opaque bodies (no vertices) keep FCL's answer.
        """
        a, b = self._pa_list[p], self._pb_list[p]
        res = fcl_.distance(self._objects[a], self._objects[b])
        d = float(res.distance_m)
        if d <= 0.0:
            return d
        nrm = res.point_b - res.point_a
        length = float(np.linalg.norm(nrm))
        if length <= 0.0:
            return 0.0
        n = nrm / length
        Ta = Ja[self._bj_list[a]]
        top = float(np.max(self.body_points[a] @ (Ta[:3, :3].T @ n))) + n @ Ta[:3, 3]
        top += self.body_pad[a]
        if b < self._nm:
            Tb = Jb[self._bj_list[b]]
            low = float(np.min(self.body_points[b] @ (Tb[:3, :3].T @ n))) + n @ Tb[:3, 3]
            low -= self.body_pad[b]
        else:
            W = self._obstacle_vertices[b - self._nm]
            if W is None:
                return d
            low = float(np.min(W @ n))
        return min(d, low - top)

    def clearance(self, q: np.ndarray) -> tuple[float, int]:
        """Smallest signed distance over all checked pairs at ``q``, and that pair's index.

        Exact: pairs are visited by increasing lower bound and the search stops once the
        next lower bound exceeds the best distance found. ``(inf, -1)`` when nothing is
        checked at all.
        """
        st = self.state(q)
        order = np.argsort(st.lower_bounds)
        best, arg = np.inf, -1
        lbs = st.lower_bounds
        for p in order.tolist():
            # a positive bound is a true lower bound; overlapping volumes must be visited
            if lbs[p] > 0.0 and lbs[p] >= best:
                break
            (d,) = self.distances(st, (p,))
            if d < best:
                best, arg = d, p
        return float(best), arg

    def closest_points(self, q: np.ndarray) -> tuple[float, int, np.ndarray, np.ndarray]:
        """:meth:`clearance` at ``q`` with the two world-frame witness points of that pair.

        Returns:
            ``(distance_m, pair, point_a, point_b)``: FCL's signed distance of the closest
            pair (``pair`` as in :meth:`pair_label`, -1 with NaN points when nothing is
            checked) and its witness points on the pair's first and second body.
        """
        d, p = self.clearance(q)
        if p < 0:
            nan = np.full(3, np.nan)
            return d, p, nan, nan
        st = self.state(q)
        self._generation += 1
        a, b = self._pa_list[p], self._pb_list[p]
        self._place(a, st.T_world_body)
        if b < self._nm:
            self._place(b, st.T_world_body)
        res = fcl_.distance(self._objects[a], self._objects[b])
        return float(res.distance_m), p, res.point_a, res.point_b

    # ------------------------------------------------------------------ internals

    def _place_bounds(
        self, q: np.ndarray, J: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        if J is None:
            J = self.robot.joint_placements(q)
        Y = J[self.body_joint] @ self._X
        T = Y[:, :, :4]
        c = Y[:, :3, 4]
        lb = np.empty(self._n_pairs)
        if self._n_ms:
            buf = self._buf_ms
            np.matmul(c[self._first_dynamic :], self._R_cat, out=buf)
            buf -= self._o_cat
            np.abs(buf, out=buf)
            buf -= self._half
            np.maximum(buf, 0.0, out=buf)
            buf *= buf
            if self._ms_keep is None:
                np.sqrt((buf @ self._sum3).ravel(), out=lb[: self._n_ms])
            else:
                lb[: self._n_ms] = np.sqrt((buf @ self._sum3).ravel()[self._ms_keep])
        if self._n_mm:
            dv = self._mm_diff @ c
            dv *= dv
            np.sqrt(dv.sum(axis=1), out=lb[self._n_ms :])
        lb -= self._rho_pairs
        return T, lb

    def _place_bounds_batch(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_place_bounds` for (n, dof + 1, 4, 4) joint placements at once."""
        n = J.shape[0]
        Y = J[:, self.body_joint] @ self._X  # (n, nm, 4, 5)
        T = Y[:, :, :, :4]
        c = Y[:, :, :3, 4]
        lb = np.empty((n, self._n_pairs))
        if self._n_ms:
            buf = c[:, self._first_dynamic :] @ self._R_cat
            buf -= self._o_cat
            np.abs(buf, out=buf)
            buf -= self._half
            np.maximum(buf, 0.0, out=buf)
            buf *= buf
            d = np.sqrt(buf @ self._sum3).reshape(n, -1)
            lb[:, : self._n_ms] = d if self._ms_keep is None else d[:, self._ms_keep]
        if self._n_mm:
            dv = self._mm_diff @ c
            dv *= dv
            np.sqrt(dv.sum(axis=2), out=lb[:, self._n_ms :])
        lb -= self._rho_pairs
        return T, lb

    def _place(self, i: int, T: np.ndarray) -> None:
        if self._stamp[i] != self._generation:
            fcl_.set_pose(self._objects[i], T[i, :3, :3], T[i, :3, 3])
            self._stamp[i] = self._generation

    def _check_rigid_pair(self, a: int, b: int) -> None:
        T = self._T_jb
        fcl_.set_pose(self._objects[a], T[a, :3, :3], T[a, :3, 3])
        fcl_.set_pose(self._objects[b], T[b, :3, :3], T[b, :3, 3])
        if fcl_.signed_distance(self._objects[a], self._objects[b]) <= 0.0:
            if self._bodies[b] != self._links[b]:
                raise PlanningError(
                    f"the held object overlaps attached collision object "
                    f"{self._bodies[b]!r} (on link {self._links[b]!r}), which moves rigidly "
                    "with it: if that object is the held part itself, remove it from the "
                    "scene's robot_state.attached_collision_objects (the task's grasp "
                    "models the held part, with its pose uncertainty)"
                )
            raise PlanningError(
                f"the held object overlaps link {self._links[b]!r}, which moves "
                "rigidly with it: list that link in 'touching' if the contact is intended"
            )

    def _check_fixed_bodies(self, nm, n_fixed, bodies, links, contacts, checked, groups) -> None:
        """Bodies on the fixed base vs the scene, once (they never move).

        Links fixed to the base are not checked against the scene (a base resting on a
        table touches it by design) unless an allowed collision matrix marks the pair as
        not allowed; an object attached there is checked, since nothing says it may
        touch the scene.
        """
        for b in range(n_fixed):
            attached = bodies[b] != links[b]
            if bodies[b] == ATTACHED_NAME:
                continue
            T = self._T_jb[b]
            fcl_.set_pose(self._objects[b], T[:3, :3], T[:3, 3])
            for k, group in enumerate(groups):
                pair = (bodies[b], group)
                if (attached and pair in contacts) or (not attached and pair not in checked):
                    continue
                if fcl_.signed_distance(self._objects[b], self._objects[nm + k]) <= 0.0:
                    what = (
                        f"attached collision object {bodies[b]!r} (on link {links[b]!r}"
                        if attached
                        else f"link {links[b]!r} (which the allowed collision matrix checks"
                    )
                    raise PlanningError(
                        f"{what}, fixed to the robot's base) overlaps obstacle "
                        f"{self._obstacle_names[k]!r} at every configuration"
                    )


@dataclass(frozen=True, eq=False)
class KernelModel:
    """A checker's bodies, pairs and chain as the arrays of :mod:`.kernel`.

    Attributes:
        arrays: the named arrays (:data:`.kernel.FLOAT_LAYOUT`, :data:`.kernel.INT_LAYOUT`):
            sphere centres and radii, pair bodies and broadphase radii, obstacle boxes,
            body vertices in their joint frames and obstacle vertices in the world (with
            their hull edge graphs), pads, and the chain (base, parents, joint
            placements, axes, prismatic flags).
        pack: ``(F, LF, I, LI)``, :func:`.kernel.pack` of ``arrays``.
    """

    arrays: dict
    pack: tuple


def _kernel_model(v: ValidityChecker, world_vertices, o_list, R_list, h_list) -> KernelModel | None:
    """The kernel arrays of ``v``, or None when a body is opaque or numba is off."""
    from safeplan.adapters import numba_

    if not numba_.available() or any(w is None for w in world_vertices):
        return None
    from safeplan.planning import kernel

    robot = v.robot
    ns = len(world_vertices)
    voff = np.concatenate([[0], np.cumsum([len(p) for p in v.body_points])]).astype(np.int64)
    ooff = np.concatenate([[0], np.cumsum([len(w) for w in world_vertices])]).astype(np.int64)
    vadj_off, vadj, vclimb = _edge_graphs(v.body_points, voff)
    oadj_off, oadj, oclimb = _edge_graphs(world_vertices, ooff)
    joints = robot.joints
    base = robot.joint_placements(np.clip(np.zeros(robot.dof), robot.lower, robot.upper))[0]
    arrays = {
        "body_joint": v.body_joint,
        "centre": v.sphere_centre[:, :3],
        "pair_a": v.pair_a,
        "pair_b": v.pair_b,
        "rho": v._rho_pairs,
        "obb_o": np.array(o_list, dtype=float).reshape(ns, 3),
        "obb_R": np.array(R_list, dtype=float).reshape(ns, 3, 3),
        "obb_h": np.array(h_list, dtype=float).reshape(ns, 3),
        "verts": np.vstack(v.body_points),
        "voff": voff,
        "pad": v.body_pad,
        "overts": np.vstack(world_vertices) if ns else np.zeros((0, 3)),
        "ooff": ooff,
        "ocentre": np.array([w.mean(axis=0) for w in world_vertices]).reshape(ns, 3),
        "radius": v.sphere_radius,
        "vadj_off": vadj_off,
        "vadj": vadj,
        "vclimb": vclimb,
        "oadj_off": oadj_off,
        "oadj": oadj,
        "oclimb": oclimb,
        "base": np.array(base, dtype=float),
        "parent": np.array([j.parent for j in joints], dtype=np.int64),
        "T_pj": np.array([j.T_parent_joint for j in joints], dtype=float).reshape(-1, 4, 4),
        "axes": np.array([j.axis for j in joints], dtype=float).reshape(-1, 3),
        "prismatic": np.array([j.kind == "prismatic" for j in joints]),
    }
    return KernelModel(arrays, kernel.pack(arrays))


#: Vertex count from which the kernels' support function walks a hull's edge graph
#: instead of scanning every vertex.
_CLIMB_FROM = 24


def _edge_graphs(point_sets, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hull edge graphs of the point sets, as the kernels' CSR arrays.

    Returns ``(aoff, adj, climb)``: the neighbours of global vertex ``i`` are
    ``adj[aoff[i]:aoff[i + 1]]``; ``climb[s]`` is True when set ``s`` has a graph (at
    least ``_CLIMB_FROM`` points, all of them vertices of a full-dimensional hull: the
    support function may then walk it, see ``kernel._support``).
    """
    from scipy.spatial import ConvexHull, QhullError

    total = int(offsets[-1])
    neighbours: list[set[int]] = [set() for _ in range(total)]
    climb = np.zeros(len(point_sets), dtype=np.bool_)
    for s, pts in enumerate(point_sets):
        if len(pts) < _CLIMB_FROM:
            continue
        try:
            hull = ConvexHull(pts)
        except QhullError:
            continue
        if len(hull.vertices) != len(pts):
            continue  # a point inside the hull could not be walked from
        base = int(offsets[s])
        for tri in hull.simplices.tolist():
            for i in range(3):
                a, b = base + tri[i], base + tri[(i + 1) % 3]
                neighbours[a].add(b)
                neighbours[b].add(a)
        climb[s] = True
    aoff = np.zeros(total + 1, dtype=np.int64)
    aoff[1:] = np.cumsum([len(n) for n in neighbours])
    adj = np.array([j for n in neighbours for j in sorted(n)], dtype=np.int64)
    return aoff, adj, climb


def _apply(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ T[:3, :3].T + T[:3, 3]
