"""Sensed obstacles: fixtures and workpieces whose pose is known only from contacts.

A scene obstacle may give ``sensing: contacts.json`` (a scenario file whose sensed
values are in the scene frame) instead of a fixed pose. Its pose is then as uncertain
as a held part's: the pose stage gives its nominal pose and guaranteed pose polytope
in the scene frame, the margins stage its directional margins and swept hull.

What a scene then holds for such an obstacle:

- in :attr:`Scene.obstacles <safeplan.collision.Scene.obstacles>`: an obstacle made of
  its swept hull's convex pieces (scene frame), which contains the obstacle at every
  pose its data allow. Whatever reads only the obstacles (the planner, a user's own
  checker, exports) therefore avoids every consistent pose without knowing about the
  sensing;
- in :attr:`Scene.sensed <safeplan.collision.Scene.sensed>`: this module's
  :class:`SensedObstacle`, with the nominal geometry and margins, which the clearance
  check uses for its directional test (the object's and the obstacle's margins along
  the separating direction add up) and a planner uses to choose another inflation mode
  (:meth:`SensedObstacle.inflated`).

Theory: docs/margins.md, "Sensed obstacles".
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from safeplan.errors import (
    EnclosureError,
    InconsistentDataError,
    InvalidInputError,
    SafeplanError,
    UnboundedError,
)
from safeplan.geometry.obstacle import Obstacle
from safeplan.geometry.primitives import Shape
from safeplan.margins.directional import MarginModel
from safeplan.margins.inflation import INFLATION_MODES, SweptHull, inflate, swept_hull

if TYPE_CHECKING:
    from safeplan.io.scenario import Scenario
    from safeplan.pose.estimate import PoseBounds

__all__ = ["SensedObstacle", "sense_obstacle"]


@dataclass(frozen=True, eq=False)
class SensedObstacle:
    """An obstacle located by sensing: its shape, pose bounds and margins.

    Attributes:
        name: the obstacle's name in its scene.
        shape: its shape in its own frame (the frame its sensing scenario's model
            points are given in).
        bounds: the pose stage's result: nominal pose of the obstacle in the scene
            frame and its pose polytope.
        margins: its directional margins (reference frame: the scene frame).
        sensing: the sensing file, for messages.
    """

    name: str
    shape: Shape
    bounds: PoseBounds
    margins: MarginModel
    sensing: str

    @property
    def T_nominal(self) -> np.ndarray:
        """(4, 4) nominal pose of the obstacle in the scene frame."""
        return self.bounds.nominal.homogeneous()

    @property
    def nominal(self) -> Obstacle:
        """The obstacle at its nominal pose (its own shape, not inflated)."""
        return self.at_pose(self.T_nominal)

    @cached_property
    def swept(self) -> SweptHull:
        """Its swept hull: pieces (obstacle frame at the nominal pose) covering every pose."""
        return swept_hull(self.margins)

    def inflated(self, mode: str = "swept") -> Obstacle:
        """The obstacle as geometry that covers it in inflation ``mode``, scene frame.

        Args:
            mode: ``"swept"`` (the swept hull: every consistent pose), ``"padding"``
                (the nominal shape grown by the scalar pad) or ``"none"`` (the nominal
                obstacle: its uncertainty ignored, for comparisons only).

        Raises:
            InvalidInputError: unknown mode.
        """
        if mode not in INFLATION_MODES:
            raise InvalidInputError(
                f'unknown inflation mode "{mode}" (accepted: {", ".join(INFLATION_MODES)})',
                where=f'obstacle "{self.name}"',
            )
        if mode == "swept":
            pieces: tuple[Shape, ...] = self.swept_shapes
        else:
            pieces = inflate(self.margins, mode).pieces
        return Obstacle(self.name, tuple((p, np.eye(4)) for p in pieces), self.T_nominal)

    @property
    def swept_shapes(self) -> tuple[Shape, ...]:
        """The swept hull's pieces as convex meshes, obstacle frame at the nominal pose."""
        return self.swept.shapes()

    @property
    def guarantee(self) -> str:
        """``"rigorous"`` or ``"first_order"``: what the obstacle's pose polytope guarantees."""
        return self.margins.polytope.guarantee

    def as_dict(self) -> dict:
        """JSON-ready summary: name, sensing file, guarantee, nominal pose, pad, hull size."""
        nom = self.bounds.nominal
        return {
            "name": self.name,
            "sensing": self.sensing,
            "features": len(self.bounds.features),
            "guarantee": self.guarantee,
            "nominal_position": nom.position.tolist(),
            "nominal_rotation": nom.rotation.tolist(),
            "padding_m": float(self.margins.padding.padding_m),
            "swept_pieces": len(self.swept.pieces),
            "swept_vertices": sum(len(p) for p in self.swept.pieces),
        }

    def at_pose(self, T_scene_obstacle: np.ndarray) -> Obstacle:
        """The obstacle's own shape at a given pose (for Monte Carlo re-checks)."""
        return Obstacle(self.name, ((self.shape, np.eye(4)),), T_scene_obstacle)


def _located(exc: SafeplanError, where: str) -> SafeplanError:
    """The same error with ``where`` in front of its message."""
    msg = f"{where}: {exc}"
    if isinstance(exc, InconsistentDataError):
        return InconsistentDataError(msg, exc.conflicting)
    if isinstance(exc, UnboundedError):
        return UnboundedError(msg, exc.free_directions)
    if isinstance(exc, EnclosureError):
        return EnclosureError(msg, exc.feature)
    if isinstance(exc, InvalidInputError):
        if exc.where and where in exc.where:
            return exc
        return InvalidInputError(str(exc), where=where)
    return exc


def sense_obstacle(
    name: str,
    shape: Shape | None,
    sensing: str | Path | Scenario,
    scene_frame: str = "world",
    where: str = "",
) -> SensedObstacle:
    """Run the pose and margins stages on an obstacle's sensing file.

    Args:
        name: the obstacle's name.
        shape: its shape from the scene file, or None to take the scenario's ``object``.
        sensing: the scenario file, or a loaded :class:`~safeplan.io.Scenario`
            (features with model points in the obstacle's frame and sensed values in
            the scene frame).
        scene_frame: the scene's frame; a scenario that names another frame is refused.
        where: the obstacle's place in the scene file, for messages (default: its name).

    Raises:
        InvalidInputError: unreadable sensing file, no shape or two shapes, a planar
            scenario, a frame other than the scene's.
        InconsistentDataError: the sensing data contradict each other.
        UnboundedError: the data leave a pose direction free that moves the obstacle.
        EnclosureError: the guaranteed bounds do not close.
    """
    from safeplan.io.scenario import Scenario, load_scenario
    from safeplan.pose import compute_pose_bounds

    where = where or f'obstacle "{name}"'
    if isinstance(sensing, Scenario):
        source, at = "(a Scenario)", where
    else:
        source = str(Path(sensing))
        at = f'{where}, sensing "{source}"'
    try:
        scen = sensing if isinstance(sensing, Scenario) else load_scenario(Path(sensing))
        if scen.space != "se3":
            raise InvalidInputError(
                "a sensed obstacle needs a 3-D (se3) scenario", where=f'{at}, field "space"'
            )
        if scen.frame is not None and scen.frame != scene_frame:
            raise InvalidInputError(
                f'the sensing data are in frame "{scen.frame}" but the scene is in frame '
                f'"{scene_frame}": a sensed obstacle\'s data must be in the scene frame',
                where=f'{at}, field "frame"',
            )
        own = scen.object_shape
        if shape is not None and own is not None:
            raise InvalidInputError(
                "the shape is given twice (in the scene and as the scenario's "
                '"object"): give it once',
                where=at,
            )
        shape = shape if shape is not None else own
        if shape is None:
            raise InvalidInputError(
                'a sensed obstacle needs a shape: a shape key in the scene (e.g. "box") '
                'or an "object" in its sensing file',
                where=where,
            )
        bounds = compute_pose_bounds(scen, chart="local", length_scale=float(shape.radius_m))
        model = MarginModel.build(bounds.polytope, shape, bounds.nominal.rotation)
        sensed = SensedObstacle(name, shape, bounds, model, source)
        _ = sensed.swept  # unbounded or failing inflation is found here, where data enter
    except SafeplanError as exc:
        raise _located(exc, at) from exc
    return sensed
