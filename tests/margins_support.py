"""Shared helpers for the margin-stage tests: polytopes, pose sampling, exact posing."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from safeplan.geometry import Box, Capsule, Cone, Cylinder, Mesh, Shape, Sphere
from safeplan.pose.polytope import PosePolytope
from safeplan.pose.rotations import exp_so3
from safeplan.pose.sampling import sample_polytope

DATA = Path(__file__).parent / "data" / "margins"

#: scale of a pose error: 1 mm and 0.5 degree per axis
SCALES = np.array([1e-3, 1e-3, 1e-3, *np.radians([0.5, 0.5, 0.5])])


def box_polytope(t_mm=(1.0, 2.0, 1.0), w_deg=(0.5, 1.0, 0.3), asym=0.8) -> PosePolytope:
    """Axis box polytope, slightly asymmetric so x = 0 is not its centre."""
    hi = np.array([*np.array(t_mm) * 1e-3, *np.radians(w_deg)])
    return PosePolytope.from_box(-hi, asym * hi)


def random_polytope(rng: np.random.Generator, m: int = 16, scale: float = 1.0) -> PosePolytope:
    """Random bounded polytope containing x = 0 (not centred), mm / half-degree sized."""
    for _ in range(100):
        A = rng.normal(size=(m, 6))
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        b = rng.uniform(0.3, 1.0, m)
        P = PosePolytope(A / (scale * SCALES), b, np.zeros(6))
        if P.bounded:
            return P
    raise AssertionError("no bounded random polytope")


def pose_samples(P: PosePolytope, n: int, rng: np.random.Generator) -> np.ndarray:
    """Vertices (the worst cases), random edge points and hit-and-run interior points."""
    V = P.vertices()
    i, j = rng.integers(0, len(V), (2, n))
    lam = rng.uniform(size=(n, 1))
    edges = lam * V[i] + (1 - lam) * V[j]
    return np.vstack([V, edges, sample_polytope(P, n, rng, include_vertices=False)])


def exact_pose(x: np.ndarray, R_nom: np.ndarray, t_nom: np.ndarray):
    """(R, t) of local-chart point ``x``: ``R = expm([w]x) R_nom``, ``t = t_nom + dt``."""
    return exp_so3(x[3:]) @ R_nom, t_nom + x[:3]


def posed_support(shape: Shape, R: np.ndarray, t: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Exact support of ``shape`` posed at ``(R, t)`` along world directions ``D`` (k, 3)."""
    return D @ t + np.atleast_1d(shape.support(D @ R))


def surface_points(shape: Shape, n: int, rng: np.random.Generator) -> np.ndarray:
    """Points on the true surface of ``shape`` (its extreme points included)."""
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    if isinstance(shape, Box):
        h = shape.half
        p = rng.uniform(-1, 1, (n, 3)) * h
        ax = rng.integers(0, 3, n)
        p[np.arange(n), ax] = np.sign(u[np.arange(n), ax]) * h[ax]
        return np.vstack([p, shape.hull_vertices()])
    if isinstance(shape, Sphere):
        return shape.radius * u
    if isinstance(shape, (Cylinder, Cone)):
        ang = rng.uniform(0, 2 * np.pi, n)
        half = shape.length / 2
        z = rng.uniform(-half, half, n)
        rad = (
            shape.radius if isinstance(shape, Cylinder) else shape.radius * (half - z) / (2 * half)
        )
        side = np.column_stack([rad * np.cos(ang), rad * np.sin(ang), z])
        rim_lo = np.column_stack(
            [shape.radius * np.cos(ang), shape.radius * np.sin(ang), -half + 0 * z]
        )
        rim_hi = rim_lo.copy()
        rim_hi[:, 2] = half
        if isinstance(shape, Cone):
            rim_hi = np.array([[0.0, 0.0, half]])
        return np.vstack([side, rim_lo, rim_hi])
    if isinstance(shape, Capsule):
        half = shape.length / 2
        caps = shape.radius * u + np.where(u[:, 2:] >= 0, half, -half) * np.array([0, 0, 1.0])
        ang = rng.uniform(0, 2 * np.pi, n)
        side = np.column_stack(
            [shape.radius * np.cos(ang), shape.radius * np.sin(ang), rng.uniform(-half, half, n)]
        )
        return np.vstack([caps, side])
    if isinstance(shape, Mesh):
        import trimesh

        tm = trimesh.Trimesh(shape.vertices, shape.faces, process=False)
        pts, _ = trimesh.sample.sample_surface(tm, n, seed=int(rng.integers(1 << 31)))
        return np.vstack([pts, shape.vertices])
    raise TypeError(shape)


ALL_SHAPES = (
    Box((0.12, 0.08, 0.05)),
    Sphere(0.05),
    Cylinder(0.03, 0.1),
    Capsule(0.02, 0.08),
    Cone(0.04, 0.1),
)
