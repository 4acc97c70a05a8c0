"""One Obstacle for scenes, the clearance check and the planner."""

from __future__ import annotations

import numpy as np
import pytest
from planning_helpers import pose

import safeplan.collision as collision
import safeplan.planning as planning
from safeplan.adapters import fcl_
from safeplan.collision import Scene, check_clearance
from safeplan.errors import InvalidInputError
from safeplan.geometry import Box, Cylinder, Mesh, Obstacle, Sphere
from safeplan.planning.bodies import obstacle_pieces


def test_one_class_everywhere():
    assert collision.Obstacle is Obstacle
    assert planning.Obstacle is Obstacle


def test_the_two_constructor_forms_agree():
    T = pose(0.5, 0.1, 0.2)
    a = Obstacle("wall", Box((0.1, 0.2, 0.3)), T)
    b = Obstacle("wall", ((Box((0.1, 0.2, 0.3)), T),))
    assert np.allclose(a.world_parts()[0][1], b.world_parts()[0][1])
    assert a.group == "wall" and Obstacle("w", Box((1, 1, 1)), group="shelf").group == "shelf"


def test_fcl_primitives_become_shapes_and_vertices_a_convex_mesh():
    ob = Obstacle("o", fcl_.cylinder(0.05, 0.3))
    ((shape, _),) = ob.parts
    assert isinstance(shape, Cylinder) and (shape.radius, shape.length) == (0.05, 0.3)
    corners = Box((0.1, 0.1, 0.1)).hull_vertices()
    ((mesh, _),) = Obstacle("v", corners).parts
    assert isinstance(mesh, Mesh) and mesh.is_convex
    ((ell, _),) = Obstacle("e", fcl_.fcl.Ellipsoid(0.1, 0.2, 0.3)).parts
    assert np.all(ell.support(np.eye(3)) >= np.array([0.1, 0.2, 0.3]) - 1e-12)


def test_opaque_geometry_is_kept_apart_and_refused_by_the_clearance_check():
    from margins_support import box_polytope

    from safeplan.margins import MarginModel

    model = MarginModel.build(box_polytope(), Box((0.1, 0.05, 0.02)), np.eye(3))
    opaque = fcl_.convex(Box((0.1, 0.1, 0.1)).hull_vertices())
    ob = Obstacle("opaque", opaque, pose(0.5, 0.0, 0.0))
    assert ob.parts == () and len(ob.opaque) == 1
    ((name, piece),) = obstacle_pieces(ob)
    assert name == "opaque" and piece.vertices is None
    with pytest.raises(InvalidInputError, match=r"obstacle 'opaque'.*opaque FCL geometry"):
        check_clearance(model, np.eye(4), Scene((ob,)))


@pytest.mark.parametrize(
    "parts, match",
    [
        (np.zeros((3, 3)), r"part 0: expected \(k, 3\) hull vertices with k >= 4"),
        (np.full((5, 3), np.nan), "part 0: hull vertices must be finite"),
        (np.zeros((6, 3)), "part 0: hull vertices are degenerate"),
        ("box", "part 0: expected a shape"),
        ((), "at least one shape"),
        (fcl_.box([0.0, 1.0, 1.0]), r"part 0: box with invalid parameters"),
    ],
)
def test_bad_parts_are_named(parts, match):
    with pytest.raises(InvalidInputError, match=match):
        Obstacle("bad", parts)


def test_multi_part_obstacles_give_one_named_planner_piece_per_convex_part():
    ob = Obstacle("table", ((Box((1, 1, 0.1)), pose(0, 0, 0.5)), (Sphere(0.1), pose(0, 0, 1))))
    names = [n for n, _ in obstacle_pieces(ob)]
    assert names == ["table", "table#1"]
    # placed in the world frame through T_world
    moved = Obstacle("table", ob.parts, pose(1.0, 0.0, 0.0))
    (_, p0), _ = obstacle_pieces(moved)
    assert np.allclose(p0.T_frame_piece[:3, 3], [1.0, 0.0, 0.5])


def test_the_safety_checker_takes_a_scene():
    from planning_helpers import arm6

    robot = arm6()
    T = pose(0.0, 0.55, 0.4)
    scene = Scene((Obstacle("post", ((Box((0.1, 0.1, 0.8)), T),)),))
    a = planning.SafetyChecker(robot, scene)
    b = planning.SafetyChecker(robot, [Obstacle("post", Box((0.1, 0.1, 0.8)), T)])
    q = np.zeros(robot.dof)
    assert a.clearance(q) == b.clearance(q)
    assert planning.SafetyChecker(robot, None).validity.obstacles == ()
