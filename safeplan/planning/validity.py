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
        for _, _, piece in named:
            T = piece.T_frame_piece
            self._objects.append(fcl_.collision_object(piece.geometry, T))
            if piece.vertices is None:
                lo = hi = np.zeros(3)
                half = np.full(3, np.inf)
            else:
                lo, hi = piece.vertices.min(axis=0), piece.vertices.max(axis=0)
                half = 0.5 * (hi - lo)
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
        """True when no checked pair overlaps at ``q`` (trusted (dof,) array, in limits)."""
        self.state_checks += 1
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
        self._generation += 1
        gen, stamp = self._generation, self._stamp
        objs, pa, pb, nm = self._objects, self._pa_list, self._pb_list, self._nm
        bj, T_jb = self._bj_list, self._T_jb
        dist, set_pose = fcl_.signed_distance, fcl_.set_pose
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
            d = dist(objs[a], objs[b])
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
        a, b = self.pair_a[pairs], self.pair_b[pairs]
        Ta = J[at, self.body_joint[a]] @ self._T_jb[a]
        mov = b < self._nm
        bm = np.where(mov, b, 0)
        Tb = J[at, self.body_joint[bm]] @ self._T_jb[bm]
        objs = self._objects
        dist, set_pose = fcl_.signed_distance, fcl_.set_pose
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
            d = dist(objs[ia], objs[ib])
            if d <= stop_at:
                return None
            out[e] = d
        self._generation += 1  # the bodies moved: poses placed by other calls are stale
        return out

    def distances(self, state: BodyState, pairs: Sequence[int]) -> list[float]:
        """Exact signed distances (m) of the given pairs at ``state`` (negative: overlap)."""
        self._generation += 1
        T = state.T_world_body
        objs, pa, pb, nm = self._objects, self._pa_list, self._pb_list, self._nm
        dist = fcl_.signed_distance
        out = []
        for p in pairs:
            a, b = pa[p], pb[p]
            self._place(a, T)
            if b < nm:
                self._place(b, T)
            out.append(dist(objs[a], objs[b]))
        return out

    def distances_into(
        self, state: BodyState, pairs: Sequence[int], out: np.ndarray, stop_at: float = -np.inf
    ) -> bool:
        """Write the signed distances of ``pairs`` at ``state`` into ``out[pairs]``.

        Stops at the first distance ``<= stop_at`` (a collision test needs no more) and
        returns False there; True when every pair was computed.
        """
        self._generation += 1
        gen, stamp = self._generation, self._stamp
        T = state.T_world_body
        objs, pa, pb, nm = self._objects, self._pa_list, self._pb_list, self._nm
        dist, set_pose = fcl_.signed_distance, fcl_.set_pose
        for p in pairs:
            a, b = pa[p], pb[p]
            if stamp[a] != gen:
                set_pose(objs[a], T[a, :3, :3], T[a, :3, 3])
                stamp[a] = gen
            if b < nm and stamp[b] != gen:
                set_pose(objs[b], T[b, :3, :3], T[b, :3, 3])
                stamp[b] = gen
            d = dist(objs[a], objs[b])
            out[p] = d
            if d <= stop_at:
                return False
        return True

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


def _apply(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ T[:3, :3].T + T[:3, 3]
