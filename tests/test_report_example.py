"""The report's section 2 example: a planar object sensed at vertices."""

from __future__ import annotations

import numpy as np

from safeplan.pose import Feature, compute_pose_bounds
from safeplan.pose.constraints import pose_jacobians


def _vertex(index, u, p, eps=1e-3):
    return Feature.from_dict(
        {
            "kind": "vertex",
            "model": {"point": list(u)},
            "point": list(p),
            "bounds": {"position": [eps, eps]},  # the report's box in x and y
        },
        index,
        space="se2",
    )


def test_vertex_jacobian_equals_report_matrix():
    r, theta = 0.2, 0.7
    # origin = p + r (cos t, sin t): the vertex sits at u = (-r, 0) in the object frame
    origin = np.array([0.3, -0.1])
    p = origin - r * np.array([np.cos(theta), np.sin(theta)])
    u = np.array([-r, 0.0])
    u2 = np.array([0.1, 0.15])
    c, s = np.cos(theta), np.sin(theta)
    p2 = origin + np.array([[c, -s], [s, c]]) @ u2
    pb = compute_pose_bounds([_vertex(0, u, p), _vertex(1, u2, p2)], method="first_order")
    np.testing.assert_allclose(pb.nominal.position, origin, atol=1e-12)
    batch, (R_y, t_y) = pb.batches[0], pb.projected[0]
    J = pose_jacobians(batch, pb.chart("se2"), R_y, t_y)[0]
    expected = np.array([[1, 0, -r * np.sin(theta)], [0, 1, r * np.cos(theta)], [0, 0, 1]])
    np.testing.assert_allclose(J, expected, atol=1e-12)


def test_two_vertices_give_eight_planes_and_a_bounded_prism_intersection():
    theta = -0.4
    origin = np.array([1.0, 2.0])
    c, s = np.cos(theta), np.sin(theta)
    Rt = np.array([[c, -s], [s, c]])
    us = [np.array([0.2, 0.0]), np.array([-0.1, 0.15])]
    feats = [_vertex(i, u, origin + Rt @ u) for i, u in enumerate(us)]
    one = compute_pose_bounds(feats[:1], method="first_order")
    assert one.polytope.m == 4 and not one.polytope.bounded  # a single vertex: a helix prism
    pb = compute_pose_bounds(feats, method="first_order")
    P = pb.polytope
    assert P.m == 8
    assert P.bounded
    assert len(P.vertices()) >= 6
    ext = pb.deviation_extents()
    assert np.all(np.isfinite(ext))
    # eps = 1 mm on each coordinate: position uncertainty of the order of millimetres
    assert 5e-4 < ext[0, 1] < 5e-3
