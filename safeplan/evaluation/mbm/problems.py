"""MotionBenchMaker problems read as placements, and the parameters of their trials.

:func:`discover_problems` lists the ``sceneNNNN.yaml`` + ``requestNNNN.yaml`` pairs
of an unpacked problems folder (:func:`safeplan.evaluation.mbm.dataset.fetch_problems`).

Every goal of these problems is a grasp of one scene object (a can or a cube).
With an object already in the hand we read each problem as a *placement*
(:func:`placement_scene`): the grasped object, the obstacle whose centre is
nearest the tool centre point at the goal, is removed from the scene and the held
object is carried to where it stood.

:func:`trial_params` makes one seeded parameter dict per (problem, mode), the input
of :func:`safeplan.evaluation.mbm.trial.mbm_trial`.
"""

from __future__ import annotations

import re
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from safeplan.errors import InvalidInputError
from safeplan.evaluation.mbm.held import HELD_LINK, OBJECTS, SENSOR_POSITION_ERROR_M

__all__ = [
    "FAMILIES",
    "MODES",
    "Problem",
    "discover_problems",
    "placement_scene",
    "problem_seed",
    "trial_params",
]

#: The seven MotionBenchMaker scene families for the Panda.
FAMILIES = (
    "bookshelf_small",
    "bookshelf_tall",
    "bookshelf_thin",
    "box",
    "cage",
    "table_pick",
    "table_under_pick",
)
#: Trial modes: the three inflation modes (certified edges) and discrete edges.
MODES = ("none", "padding", "swept", "discrete")

_PROBLEM_FILE = re.compile(r"^scene(\d+)\.yaml$")
_FAMILY_SUFFIX = "_panda"


@dataclass(frozen=True)
class Problem:
    """One MotionBenchMaker problem.

    Attributes:
        family: scene family, e.g. ``bookshelf_small``.
        index: problem number within the family (the ``NNNN`` of the file names).
        scene: the MoveIt PlanningScene YAML.
        request: the MoveIt MotionPlanRequest YAML.
    """

    family: str
    index: int
    scene: Path
    request: Path

    @property
    def name(self) -> str:
        """``family/NNNN``."""
        return f"{self.family}/{self.index:04d}"


def discover_problems(
    root: str | Path,
    families: Sequence[str] | None = None,
    per_family: int | None = None,
) -> list[Problem]:
    """The problems under ``root``, by family (in the order given) and index.

    ``root`` holds one folder per family, named ``<family>_panda`` (or ``<family>``),
    each with ``sceneNNNN.yaml`` + ``requestNNNN.yaml`` pairs. A scene without its
    request is skipped.

    Args:
        root: the unpacked ``problems`` folder.
        families: families to keep (default: every family folder found, known
            families first in :data:`FAMILIES` order, then others by name).
        per_family: keep the first N problems (by index) of each family.

    Raises:
        InvalidInputError: ``root`` is not a folder, a requested family is missing,
            ``per_family`` is not positive, or no problem is found.
    """
    root = Path(root)
    if not root.is_dir():
        raise InvalidInputError("not a folder", where=str(root))
    if per_family is not None and per_family <= 0:
        raise InvalidInputError(f"must be positive, got {per_family}", where="per_family")
    found: dict[str, Path] = {}
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        name = d.name[: -len(_FAMILY_SUFFIX)] if d.name.endswith(_FAMILY_SUFFIX) else d.name
        if any(_PROBLEM_FILE.match(f.name) for f in d.iterdir()):
            found[name] = d
    if families is None:
        families = [f for f in FAMILIES if f in found] + sorted(set(found) - set(FAMILIES))
    missing = [f for f in families if f not in found]
    if missing:
        raise InvalidInputError(
            f"no problems for famil{'y' if len(missing) == 1 else 'ies'} {missing}; "
            f"found: {sorted(found)}",
            where=str(root),
        )
    out = []
    for fam in families:
        probs = []
        for f in sorted(found[fam].iterdir()):
            m = _PROBLEM_FILE.match(f.name)
            if m is None:
                continue
            req = f.with_name(f"request{m.group(1)}.yaml")
            if req.is_file():
                probs.append(Problem(fam, int(m.group(1)), f, req))
        probs.sort(key=lambda p: p.index)
        out.extend(probs[:per_family] if per_family else probs)
    if not out:
        raise InvalidInputError("no sceneNNNN.yaml + requestNNNN.yaml pairs found", where=str(root))
    return out


def problem_seed(problem: Problem, base_seed: int = 0) -> int:
    """A positive seed fixed by the problem's name and ``base_seed`` (stable across runs)."""
    return 1 + (zlib.crc32(f"{base_seed}:{problem.name}".encode()) % (2**31 - 2))


def placement_scene(scene, robot, goal: np.ndarray):
    """The scene without the object grasped at ``goal``, and that object's name.

    The grasped object is the obstacle with a part whose centre is nearest the
    :data:`~safeplan.evaluation.mbm.held.HELD_LINK` origin at the goal configuration.
    """
    from safeplan.collision.scene import Scene

    p = robot.frame_pose(goal, HELD_LINK)[:3, 3]

    def distance(ob) -> float:
        return min(float(np.linalg.norm(T[:3, 3] - p)) for _, T in ob.parts)

    target = min(scene.obstacles, key=distance)
    kept = tuple(o for o in scene.obstacles if o is not target)
    return Scene(kept, scene.frame, scene.source), target.name


def trial_params(
    problems: Sequence[Problem],
    modes: Sequence[str] = MODES,
    time_limit_s: float = 10.0,
    base_seed: int = 0,
    object_kind: str = "box",
    poses: int = 16,
    recheck_step_rad: float = 0.002,
    dense_step_rad: float = 0.002,
    error_mm: float = SENSOR_POSITION_ERROR_M * 1e3,
) -> list[dict]:
    """Parameters of every (problem, mode) trial; a problem's seed is shared by its modes.

    Raises:
        InvalidInputError: unknown mode or object, non-positive time limit or counts.
    """
    bad = [m for m in modes if m not in MODES]
    if bad:
        raise InvalidInputError(f"unknown mode(s) {bad}; accepted: {MODES}", where="modes")
    if object_kind not in OBJECTS:
        raise InvalidInputError(f"unknown {object_kind!r}; accepted: {OBJECTS}", where="object")
    if not (np.isfinite(time_limit_s) and time_limit_s > 0):
        raise InvalidInputError(f"must be positive, got {time_limit_s}", where="time_limit")
    if not (np.isfinite(error_mm) and error_mm > 0):
        raise InvalidInputError(f"must be positive, got {error_mm}", where="error_mm")
    if poses < 0 or recheck_step_rad <= 0 or dense_step_rad <= 0:
        raise InvalidInputError("pose count >= 0 and positive steps required", where="recheck")
    out = []
    for prob in problems:
        seed = problem_seed(prob, base_seed)
        for mode in modes:
            out.append(
                {
                    "family": prob.family,
                    "index": prob.index,
                    "scene": str(prob.scene),
                    "request": str(prob.request),
                    "mode": mode,
                    "seed": seed,
                    "time_limit_s": float(time_limit_s),
                    "object": object_kind,
                    "poses": int(poses),
                    "recheck_step_rad": float(recheck_step_rad),
                    "dense_step_rad": float(dense_step_rad),
                    "error_mm": float(error_mm),
                }
            )
    return out
