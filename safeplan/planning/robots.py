"""Where the robots safeplan knows by name live on disk.

``arm6`` is safeplan's own arm, shipped in the wheel as ``safeplan/_robots``
(the repository's top-level ``robots/`` folder in a source checkout). ``panda``
is the Franka Panda from example-robot-data (optional extra ``robots``), with its
URDF's own joint and link names and the two finger joints locked (7 DOF).
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass, field
from pathlib import Path

from safeplan.errors import InvalidInputError, MissingExtraError

__all__ = ["BUILTIN_ROBOTS", "RobotFiles", "builtin_robot", "builtin_robot_files"]

#: Names accepted by :func:`builtin_robot`.
BUILTIN_ROBOTS = ("arm6", "panda")

#: Position (m) at which the Panda's finger joints are locked: fully open.
PANDA_FINGER_OPENING_M = 0.04

_PANDA_DIR = "cmeel.prefix/share/example-robot-data/robots/panda_description"


@dataclass(frozen=True)
class RobotFiles:
    """Everything needed to load a robot model.

    Attributes:
        urdf: the URDF file.
        srdf: the SRDF file (self-collision filter).
        package_dirs: folders that ``package://`` mesh paths resolve against.
        locked_joints: joint name -> position of joints frozen out of the model.
    """

    urdf: Path
    srdf: Path
    package_dirs: tuple[Path, ...] = ()
    locked_joints: dict[str, float] = field(default_factory=dict)


def builtin_robot(name: str) -> tuple[Path, Path]:
    """URDF and SRDF paths of a built-in robot.

    Args:
        name: one of :data:`BUILTIN_ROBOTS`.

    Raises:
        InvalidInputError: unknown name.
        MissingExtraError: ``panda`` without the ``robots`` extra.
    """
    files = builtin_robot_files(name)
    return files.urdf, files.srdf


def builtin_robot_files(name: str) -> RobotFiles:
    """All load options of a built-in robot (see :func:`builtin_robot`)."""
    if name == "arm6":
        folder = _own_robots_dir() / "arm6"
        return RobotFiles(urdf=folder / "arm6.urdf", srdf=folder / "arm6.srdf")
    if name == "panda":
        return _panda_files()
    raise InvalidInputError(
        f"unknown built-in robot {name!r}; known: {', '.join(BUILTIN_ROBOTS)}", where="builtin"
    )


def _own_robots_dir() -> Path:
    package = Path(__file__).resolve().parent.parent
    for candidate in (package / "_robots", package.parent / "robots"):
        if (candidate / "arm6" / "arm6.urdf").is_file():
            return candidate
    raise MissingExtraError("the built-in arm6 robot (files missing from the install)", "robots")


def _panda_files() -> RobotFiles:
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise MissingExtraError("the Panda robot", "robots") from exc
    folder = Path(str(dist.locate_file(_PANDA_DIR)))
    urdf = folder / "urdf" / "panda.urdf"
    srdf = folder / "srdf" / "panda.srdf"
    if not (urdf.is_file() and srdf.is_file()):
        raise MissingExtraError("the Panda robot (example-robot-data files not found)", "robots")
    return RobotFiles(
        urdf=urdf,
        srdf=srdf,
        package_dirs=(folder.parents[2],),
        locked_joints={
            "panda_finger_joint1": PANDA_FINGER_OPENING_M,
            "panda_finger_joint2": PANDA_FINGER_OPENING_M,
        },
    )
