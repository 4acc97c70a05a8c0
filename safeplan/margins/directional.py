"""Directional margins of an object whose pose is known to lie in a pose polytope.

Theory: docs/margins.md, sections "Directional margins" and "Padding".

The pose polytope ``P`` lives in the LOCAL chart about the nominal pose: ``x = (dt, w)``,
``R(x) = expm([w]x) R_nom``, ``t(x) = t_nom + dt``, both in the reference frame.
For a world (reference-frame) unit direction ``d`` the margin is how much further along
``d`` the object can reach at some pose of ``P`` than it reaches at the nominal pose:

    margin(d) = max_{x in P} h_{S(x)}(d) - h_{S(0)}(d),

where ``h_K(d) = max_{p in K} d . p`` is the support function and ``S(x)`` the posed
object. Since ``h_{S(x)}(d) = d . t(x) + h_S(R(x)^T d)`` and
``expm(-[w]x) d = d + d x w + rho`` with ``|rho| <= |w|^2 / 2``, and ``h_S(u) <= r_S |u|``
(``r_S`` the shape's radius about its origin),

    margin(d) <= linear(d) + remainder,
    linear(d) = max_{x in P} [d . dt + h_{S_ref}(d + d x w)] - h_{S_ref}(d),
    remainder = r_S max_{x in P} |w|^2 / 2,

with ``S_ref = R_nom S``. The maximum of the convex function of ``x`` is attained at a
vertex of ``P``. Over a polytope's vertices ``(dt_v, w_v)`` and the shape's hull vertices
``r_q`` the first term is the support of the point cloud ``{r_q + dt_v + w_v x r_q}``: the
linearised swept hull. For each hull vertex the inner maximum is the LP
``max_{x in P} [d, r_q x d] . x`` (the "lp" method, used when vertex enumeration is too
costly).

The margin bounds every point's reach, so a plane ``n . p = h_{S(0)}(n) + margin(n)``
bounds the object at every pose of ``P``: that is what the directional clearance test
needs. ``padding = max_d margin(d)`` is the single pad a user would otherwise guess.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from safeplan.errors import InvalidInputError, UnboundedError
from safeplan.geometry.circumscribe import _hull_points, circumscribed_vertices
from safeplan.geometry.shapes import Mesh, Shape
from safeplan.io.values import direction_rows, read_rotation
from safeplan.tolerances import TOL

if TYPE_CHECKING:  # pragma: no cover
    from safeplan.pose.polytope import PosePolytope

__all__ = [
    "METHODS",
    "MarginModel",
    "MarginReport",
    "Padding",
    "circumscribed_vertices",
    "describe_pose_direction",
    "fibonacci_directions",
    "margin",
    "padding",
    "pin_symmetries",
    "symmetry_directions",
    "unit_directions",
]

#: how linear margins are computed: from polytope vertices, by LPs, or automatically
METHODS = ("auto", "vertices", "lp")

# rows of the point cloud reduced by one hull at a time (bounds memory, not results)
_CLOUD_CHUNK = 400_000


def unit_directions(directions: ArrayLike, where: str = "directions") -> np.ndarray:
    """Validate and normalise (3,) or (k, 3) directions to (k, 3) unit rows.

    Raises:
        InvalidInputError: wrong shape, non-finite or zero direction (its index is named).
    """
    D = direction_rows(directions, 3, where)
    # scaled by the largest component first: 1e200 0 0 is +x (its norm overflows)
    big = np.max(np.abs(D), axis=1)
    if np.any(big <= TOL.zero):
        k = int(np.argmin(big))
        raise InvalidInputError(f"direction {k} is zero: {D[k].tolist()}", where)
    D = D / big[:, None]
    return D / np.linalg.norm(D, axis=1)[:, None]


def fibonacci_directions(k: int) -> np.ndarray:
    """(k, 3) unit directions spread evenly over the sphere (deterministic).

    The Fibonacci lattice of :func:`safeplan.geometry.circumscribe.fibonacci_sphere`
    (a writable copy).
    """
    from safeplan.geometry.circumscribe import fibonacci_sphere

    return np.array(fibonacci_sphere(k))


def describe_pose_direction(v: ArrayLike) -> str:
    """Human-readable name of a local-chart direction ``(dt, w)`` (6,)."""
    v = np.asarray(v, dtype=float)
    t, w = v[:3], v[3:]
    parts = []
    for name, part in (("translation along", t), ("rotation about", w)):
        nrm = float(np.linalg.norm(part))
        if nrm > TOL.null_space * max(float(np.linalg.norm(v)), TOL.zero):
            parts.append(f"{name} {np.round(part / nrm, 3).tolist()}")
    return " with ".join(parts) if parts else str(np.round(v, 3).tolist())


def symmetry_directions(shape: Shape, R_nominal: np.ndarray) -> np.ndarray:
    """(s, 6) local-chart directions whose motions map ``shape`` onto itself.

    A sphere is unchanged by every rotation about its centre (its frame's origin); a
    cylinder, capsule or cone by the spin about its frame's z axis. In the local
    chart about a nominal rotation ``R_nominal`` these are ``(0, w)``: every ``w`` for
    a sphere, ``w`` along ``R_nominal z`` for the solids of revolution.
    """
    from safeplan.geometry import Capsule, Cone, Cylinder, Sphere

    if isinstance(shape, Sphere):
        return np.hstack([np.zeros((3, 3)), np.eye(3)])
    if isinstance(shape, (Cylinder, Capsule, Cone)):
        return np.concatenate([np.zeros(3), R_nominal[:, 2]])[None, :]
    return np.zeros((0, 6))


def pin_symmetries(polytope: PosePolytope, shape: Shape, R_nominal: np.ndarray) -> PosePolytope:
    """The polytope with its free directions pinned, when they only turn ``shape`` onto itself.

    A cylinder sensed on its side and ends leaves its spin free: every pose on that
    line occupies the same space. Every consistent pose is such a motion of one in
    the slice orthogonal to the free directions (which the polytope's guarantee
    covers), so margins over ``P n {|F (x - x_nom)| <= TOL.symmetry_pin}`` hold for
    all of them; the tiny slab keeps the polytope full-dimensional. Returns the
    polytope unchanged when some free direction is not such a motion (it stays
    unbounded, and the caller says so).
    """
    F = polytope.free_directions
    if polytope.n != 6 or not F.shape[0]:
        return polytope
    S = symmetry_directions(shape, R_nominal)
    if S.shape[0] < F.shape[0]:
        return polytope
    Q, _ = np.linalg.qr(S.T)  # orthonormal basis of the symmetries
    off = F - (F @ Q) @ Q.T
    if float(np.max(np.linalg.norm(off, axis=1))) > TOL.symmetry_free:
        return polytope
    return polytope.with_free_slab(TOL.symmetry_pin)


def _unbounded(what: str, polytope: PosePolytope) -> UnboundedError:
    free = polytope.free_directions
    names = "; ".join(describe_pose_direction(f) for f in free)
    return UnboundedError(
        f"{what} is unbounded: the sensed data leave {len(free)} pose direction(s) free ({names})",
        free,
    )


@dataclass(frozen=True)
class MarginReport:
    """Margins along several directions.

    Attributes:
        directions: (k, 3) unit directions, reference frame.
        margin_m: (k,) margins (``linear_m + remainder_m``), metres.
        linear_m: (k,) linearised part, metres.
        remainder_m: bound on the rotation remainder (same for every direction), metres.
        method: ``"vertices"`` or ``"lp"``.
    """

    directions: np.ndarray
    margin_m: np.ndarray
    linear_m: np.ndarray
    remainder_m: float
    method: str

    def as_dict(self) -> dict:
        """The report as a JSON-ready dict: ``method``, ``remainder_m`` and ``directions``.

        ``directions`` holds one ``{"direction", "margin_m", "linear_m", "remainder_m"}``
        dict per direction.
        """
        return {
            "method": self.method,
            "remainder_m": float(self.remainder_m),
            "directions": [
                {
                    "direction": [float(v) for v in d],
                    "margin_m": float(m),
                    "linear_m": float(lin),
                    "remainder_m": float(self.remainder_m),
                }
                for d, m, lin in zip(self.directions, self.margin_m, self.linear_m, strict=True)
            ],
        }


@dataclass(frozen=True)
class Padding:
    """The scalar pad ``max_d margin(d)``: grown by it, the object covers every pose.

    Attributes:
        padding_m: ``linear_m + remainder_m``, metres.
        linear_m: largest linearised margin (exact over the vertex set, or an upper
            bound for the ``"lp"`` method).
        remainder_m: rotation remainder bound, metres.
        exact: whether ``linear_m`` is the exact maximum (vertex method) or a bound.
    """

    padding_m: float
    linear_m: float
    remainder_m: float
    exact: bool


@dataclass(frozen=True, eq=False)
class MarginModel:
    """An object with its pose polytope, prepared for many margin queries.

    Build it with :meth:`build`. Queries (:meth:`margin`) are then batched matrix
    products over the linearised swept hull (meshes), vectorised exact support
    functions (primitives), or LPs (``method == "lp"``).

    Attributes:
        shape: the object's shape, object frame.
        polytope: the pose polytope, local chart about the nominal pose.
        R_nominal: (3, 3) nominal rotation, reference frame from object frame.
        method: ``"vertices"`` or ``"lp"``.
        w_max_rad: upper bound of ``|w|`` over the polytope (exact for vertices).
        remainder_m: ``radius_m * w_max_rad**2 / 2``.
        vertices: (nv, 6) polytope vertices (``None`` for the LP method).
        swept_points: (p, 3) vertices of the linearised swept hull, reference
            orientation, relative to the nominal position (``None`` for the LP method).
        symmetric_free: how many free pose directions the data leave that only turn
            the shape onto itself (a cylinder's spin): pinned in ``polytope``.
    """

    shape: Shape
    polytope: PosePolytope
    R_nominal: np.ndarray
    method: str
    w_max_rad: float
    remainder_m: float
    vertices: np.ndarray | None
    swept_points: np.ndarray | None
    #: free pose directions that only turn the shape onto itself (pinned in ``polytope``)
    symmetric_free: int = 0

    def __post_init__(self) -> None:
        if self.method not in ("vertices", "lp"):
            raise InvalidInputError(
                f'unknown margin method "{self.method}" (accepted: vertices, lp)', "MarginModel"
            )
        if self.method == "vertices":
            self.vertex_data()  # both arrays present

    def vertex_data(self) -> tuple[np.ndarray, np.ndarray]:
        """``(vertices, swept_points)`` of a model built by the vertices method.

        Raises:
            InvalidInputError: the model has none (the LP method, or made by hand
                without them; :meth:`build` sets both).
        """
        if self.vertices is None or self.swept_points is None:
            raise InvalidInputError(
                "this margin model has no polytope vertices (method "
                f'"{self.method}"); build it with MarginModel.build',
                "MarginModel",
            )
        return self.vertices, self.swept_points

    @classmethod
    def build(
        cls,
        polytope: PosePolytope,
        shape: Shape,
        R_nominal: ArrayLike | None = None,
        method: str = "auto",
    ) -> MarginModel:
        """Prepare margin queries for ``shape`` posed anywhere in ``polytope``.

        Args:
            polytope: pose polytope in the local chart (n = 6).
            shape: the object's shape.
            R_nominal: (3, 3) nominal rotation (identity if None).
            method: ``"auto"`` (vertices unless the polytope has more than
                ``TOL.max_vertex_rows`` rows), ``"vertices"`` or ``"lp"``.

        Raises:
            InvalidInputError: not a 6-D local-chart polytope, bad rotation, unknown method.
            InconsistentDataError: the polytope is empty.
            UnboundedError: the rotation part is unbounded (or, for vertices, any part).
        """
        from safeplan.pose.polytope import PosePolytope

        if not isinstance(polytope, PosePolytope):
            raise InvalidInputError(
                f"expected a PosePolytope, got {type(polytope).__name__}",
                "MarginModel.build(polytope)",
            )
        if not isinstance(shape, Shape):
            raise InvalidInputError(
                f"expected a Shape (safeplan.geometry: Box, Sphere, Mesh, ...), got "
                f"{type(shape).__name__}",
                "MarginModel.build(shape)",
            )
        if method not in METHODS:
            raise InvalidInputError(
                f'unknown margin method "{method}" (accepted: {", ".join(METHODS)})'
            )
        if polytope.n != 6 or polytope.chart != "local":
            raise InvalidInputError(
                f"margins need a 6-D polytope in the local chart, got n = {polytope.n}, "
                f'chart "{polytope.chart}"',
                where="polytope",
            )
        R = _rotation(R_nominal)
        _ = polytope.chebyshev  # raises InconsistentDataError when empty
        n_free = 0
        if not polytope.bounded:
            n_free = int(polytope.free_directions.shape[0])
            polytope = pin_symmetries(polytope, shape, R)
            n_free = n_free if polytope.bounded else 0
        if polytope.guarantee == "rigorous" and not polytope.bounded:
            # the guarantee covers the slice orthogonal to the free directions; along
            # them the object moves in its own frame, which rotations carry everywhere
            raise _unbounded("a guaranteed margin", polytope)
        if method == "auto":
            method = "vertices" if polytope.bounded and polytope.m <= TOL.max_vertex_rows else "lp"
        if method == "vertices":
            if not polytope.bounded:
                raise _unbounded("the pose polytope", polytope)
            V = polytope.vertex_set  # complete (checked against LPs) or None
            if V is not None:
                V = V.copy()
                if shape.rotation_invariant:
                    V[:, 3:] = 0.0  # rotations about the origin map the shape onto itself
                w_max = float(np.max(np.linalg.norm(V[:, 3:], axis=1)))
                rem = 0.5 * shape.radius_m * w_max**2
                pts = _swept_cloud_hull(_containing_points(shape) @ R.T, V)
                return cls(shape, polytope, R, "vertices", w_max, rem, V, pts, n_free)
        w_max = 0.0 if shape.rotation_invariant else _w_bound(polytope)
        rem = 0.5 * shape.radius_m * w_max**2
        return cls(shape, polytope, R, "lp", w_max, rem, None, None, n_free)

    @cached_property
    def _object_points(self) -> np.ndarray:
        """(q, 3) object-frame points whose hull contains the shape (LP method)."""
        return _containing_points(self.shape)

    # ------------------------------------------------------------------ queries
    def nominal_support(self, directions: ArrayLike) -> np.ndarray:
        """(k,) support of the object at the nominal pose, relative to its position.

        Raises:
            InvalidInputError: directions not (3,) or (k, 3), or not finite.
        """
        D = direction_rows(directions, 3, "nominal_support", allow_empty=True)
        return np.atleast_1d(self.shape.support(D @ self.R_nominal))

    def linear(self, directions: ArrayLike) -> np.ndarray:
        """(k,) linearised margins for unit directions (k, 3) (validated by the caller)."""
        D = np.atleast_2d(np.asarray(directions, dtype=float))
        if self.method == "lp" and self.shape.rotation_invariant:
            return _linear_support_lp(self.polytope, np.zeros((1, 3)), D, rotations=False)
        if self.method == "lp":
            return _linear_support_lp(
                self.polytope, self._object_points @ self.R_nominal.T, D
            ) - self.nominal_support(D)
        V, swept = self.vertex_data()
        if isinstance(self.shape, Mesh):
            return _support_of_points(swept, D) - self.nominal_support(D)
        return _linear_exact(self.shape, self.R_nominal, V, D)

    def margin(self, directions: ArrayLike) -> MarginReport:
        """Margins along (3,) or (k, 3) reference-frame directions (normalised here).

        Raises:
            InvalidInputError: zero, non-finite or malformed direction.
            UnboundedError: some direction's margin is unbounded (the free pose
                directions are named).
        """
        D = unit_directions(directions)
        lin = self.linear(D)
        return MarginReport(D, lin + self.remainder_m, lin, float(self.remainder_m), self.method)

    @cached_property
    def padding(self) -> Padding:
        """The scalar pad ``max_d margin(d)`` (see :class:`Padding`)."""
        if self.method == "vertices":
            V, swept = self.vertex_data()
            if self.shape.rotation_invariant:
                lin = float(np.max(np.linalg.norm(V[:, :3], axis=1)))
            else:
                pts_obj = swept @ self.R_nominal
                lin = float(np.max(self.shape.distance_to_points(pts_obj)))
            return Padding(lin + self.remainder_m, lin, float(self.remainder_m), True)
        if not self.polytope.bounded:
            raise _unbounded("the padding", self.polytope)
        # no vertices: every point moves by at most |dt| + |w| |r| (an upper bound)
        ext = _abs_extents(self.polytope)
        lin = float(np.linalg.norm(ext[:3])) + self.w_max_rad * self.shape.radius_m
        return Padding(lin + self.remainder_m, lin, float(self.remainder_m), False)


def margin(
    polytope: PosePolytope,
    shape: Shape,
    directions: ArrayLike,
    R_nominal: ArrayLike | None = None,
    method: str = "auto",
) -> MarginReport:
    """Margins of ``shape`` posed anywhere in ``polytope`` along reference-frame ``directions``.

    See :class:`MarginModel` (build one to answer many queries).
    """
    return MarginModel.build(polytope, shape, R_nominal, method).margin(directions)


def padding(
    polytope: PosePolytope,
    shape: Shape,
    R_nominal: ArrayLike | None = None,
    method: str = "auto",
) -> Padding:
    """The scalar pad ``max_d margin(d)`` (see :class:`Padding`)."""
    return MarginModel.build(polytope, shape, R_nominal, method).padding


# ---------------------------------------------------------------------- internals
def _rotation(R_nominal: ArrayLike | None) -> np.ndarray:
    if R_nominal is None:
        return np.eye(3)
    return read_rotation(R_nominal, "R_nominal")


def _containing_points(shape: Shape) -> np.ndarray:
    """(q, 3) points whose hull contains the shape: its hull vertices, or fewer.

    Above ``TOL.max_swept_object_vertices`` hull vertices, the vertices of a containing
    polytope of half as many supporting planes (:func:`circumscribed_vertices`): the
    swept cloud has one point per object point and polytope vertex, the LP method one
    LP per point and direction. Conservative (the polytope contains the hull).
    """
    r = shape.hull_vertices()
    if r.shape[0] > TOL.max_swept_object_vertices:
        r = circumscribed_vertices(r, TOL.max_swept_object_vertices // 2)
    return r


def _abs_extents(polytope: PosePolytope) -> np.ndarray:
    """(6,) largest ``|x_i|`` over the polytope per chart axis."""
    E = np.vstack([np.eye(6), -np.eye(6)])
    s = polytope.support(E, method="lp")
    return np.maximum(s[:6], s[6:])


def _w_bound(polytope: PosePolytope) -> float:
    """Upper bound of ``|w|`` over the polytope from its extents along the w axes."""
    E = np.vstack([np.eye(6)[3:], -np.eye(6)[3:]])
    s = np.array([polytope.extent(e)[1] for e in E])
    if not np.all(np.isfinite(s)):
        raise _unbounded("the object's rotation", polytope)
    return float(np.linalg.norm(np.maximum(s[:3], s[3:])))


def _support_of_points(P: np.ndarray, D: np.ndarray) -> np.ndarray:
    out = np.empty(D.shape[0])
    step = max(1, 250_000 // max(P.shape[0], 1))
    for i in range(0, D.shape[0], step):
        out[i : i + step] = np.max(D[i : i + step] @ P.T, axis=1)
    return out


def _swept_cloud_hull(r: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Hull vertices of ``{r_q + dt_v + w_v x r_q}`` for points (nq, 3), vertices (nv, 6)."""
    step = max(1, _CLOUD_CHUNK // max(r.shape[0], 1))
    kept = []
    for i in range(0, V.shape[0], step):
        Vi = V[i : i + step]
        cloud = r[None, :, :] + Vi[:, None, :3] + np.cross(Vi[:, None, 3:], r[None, :, :])
        kept.append(_hull_points(cloud.reshape(-1, 3)))
    pts = np.vstack(kept)
    return _hull_points(pts) if len(kept) > 1 else pts


def _linear_exact(shape: Shape, R: np.ndarray, V: np.ndarray, D: np.ndarray) -> np.ndarray:
    """``max_v [d . dt_v + h_S(R^T (d + d x w_v))] - h_S(R^T d)`` with exact supports."""
    dt, W = V[:, :3], V[:, 3:]
    out = np.empty(D.shape[0])
    step = max(1, 200_000 // V.shape[0])
    for i in range(0, D.shape[0], step):
        Di = D[i : i + step]
        U = Di[:, None, :] + np.cross(Di[:, None, :], W[None, :, :])
        h = np.asarray(shape.support((U @ R).reshape(-1, 3))).reshape(len(Di), len(V))
        out[i : i + step] = np.max(h + Di @ dt.T, axis=1)
    return out - np.atleast_1d(shape.support(D @ R))


def _linear_support_lp(
    polytope: PosePolytope, r: np.ndarray, D: np.ndarray, rotations: bool = True
) -> np.ndarray:
    """``max_q [d . r_q + max_{x in P} [d, r_q x d] . x]`` by one LP per (d, q) pair.

    This is the support along ``d`` of the linearised swept set of the points ``r``
    (``rotations=False`` drops the rotation part of the objective).

    Raises:
        UnboundedError: the LP is unbounded for some direction (named in the message).
    """
    if not rotations:
        # the objective no longer depends on the point: one LP per direction
        C = np.hstack([D, np.zeros_like(D)])
        try:
            s = polytope.support(C, method="lp")
        except UnboundedError as exc:
            bad: int | None = _first_unbounded(polytope, C) or 0
            raise _unbounded(
                f"the margin along direction {np.round(D[bad], 6).tolist()}", polytope
            ) from exc
        return s + np.max(D @ r.T, axis=1)
    nq = r.shape[0]
    step = max(1, _CLOUD_CHUNK // nq)
    if D.shape[0] > step:
        # blocks of directions: the (nd, nq, 6) objectives stay within _CLOUD_CHUNK rows
        return np.concatenate(
            [_linear_support_lp(polytope, r, D[i : i + step]) for i in range(0, len(D), step)]
        )
    rot = np.cross(r[None, :, :], D[:, None, :])  # (nd, nq, 3): r_q x d
    base = D @ r.T  # (nd, nq)
    C_all = np.concatenate([np.repeat(D[:, None, :], nq, axis=1), rot], axis=2)
    try:
        # one LP per direction for the translation part and for the leading point
        T = polytope.support(np.hstack([D, np.zeros_like(D)]), method="lp")
        lead = np.argmax(base, axis=1)
        rows = np.arange(len(D))
        lower = base[rows, lead] + polytope.support(C_all[rows, lead], method="lp")
        # LP_q <= T + |r_q x d| |w|_max: skip points that cannot beat the leader
        upper = base + T[:, None] + np.linalg.norm(rot, axis=2) * _w_bound(polytope)
        cand = upper >= lower[:, None] - TOL.lp_feasibility * (1.0 + np.abs(lower[:, None]))
        cand[rows, lead] = False
        ii, qq = np.nonzero(cand)
        s_c = polytope.support(C_all[ii, qq], method="lp") if ii.size else np.zeros(0)
    except UnboundedError as exc:
        C = C_all.reshape(-1, 6)
        bad = _first_unbounded(polytope, C)
        k = bad // nq if bad is not None else 0
        raise _unbounded(
            f"the margin along direction {np.round(D[k], 6).tolist()}", polytope
        ) from exc
    out = lower.copy()
    np.maximum.at(out, ii, base[ii, qq] + s_c)
    return out


def _first_unbounded(polytope: PosePolytope, C: np.ndarray) -> int | None:
    fd = polytope.free_directions
    if fd.shape[0] == 0:
        return None
    bad = np.any(
        np.abs(C @ fd.T) > TOL.null_space * np.maximum(1.0, np.linalg.norm(C, axis=1))[:, None],
        axis=1,
    )
    return int(np.argmax(bad)) if np.any(bad) else None
