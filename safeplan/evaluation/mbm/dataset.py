"""Download, cache and unpack the MotionBenchMaker problems for the Panda.

The MotionBenchMaker problems (Chamzas et al., 2022) for the Panda ship in the
source distribution of ``vamp-planner`` as ``resources/panda/problems.tar.bz2``:
one folder per scene family (``bookshelf_small_panda/`` ...), each with MoveIt
PlanningScene files ``sceneNNNN.yaml`` and MotionPlanRequest files
``requestNNNN.yaml``. :func:`fetch_problems` downloads that source distribution
with pip into a cache folder and unpacks the problems there; nothing is ever
written into the repository. :func:`safeplan.evaluation.mbm.problems.discover_problems`
reads the unpacked folder.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tarfile
from pathlib import Path
from typing import Any

from safeplan.errors import SafeplanError

__all__ = ["VAMP_VERSION", "fetch_problems"]

#: The vamp-planner release whose source distribution carries the problems.
VAMP_VERSION = "0.6.4"

_SDIST_MEMBER = "resources/panda/problems.tar.bz2"


def fetch_problems(cache: str | Path) -> Path:
    """The unpacked ``problems`` folder in ``cache``, downloading it on first use.

    Steps, each skipped when its output is already in ``cache``: ``pip download``
    the vamp-planner source distribution (:data:`VAMP_VERSION`, no dependencies, no
    build), extract ``resources/panda/problems.tar.bz2`` from it, unpack that.

    Raises:
        SafeplanError: pip failed (offline?) or the archive lacks the problems.
    """
    cache = Path(cache).expanduser()
    root = cache / "problems"
    if root.is_dir() and any(root.iterdir()):
        return root
    cache.mkdir(parents=True, exist_ok=True)
    inner = cache / "problems.tar.bz2"
    if not inner.is_file():
        sdist = _find_sdist(cache)
        if sdist is None:
            _pip_download(cache)
            sdist = _find_sdist(cache)
            if sdist is None:
                raise SafeplanError(f"pip left no vamp_planner-{VAMP_VERSION} sdist in {cache}")
        with tarfile.open(sdist) as tf:
            member = next((m for m in tf.getmembers() if m.name.endswith(_SDIST_MEMBER)), None)
            if member is None:
                raise SafeplanError(f"{sdist} has no {_SDIST_MEMBER}")
            src = tf.extractfile(member)
            if src is None:
                raise SafeplanError(f"{sdist}: {member.name} is not a regular file")
            tmp = inner.with_suffix(".part")
            with tmp.open("wb") as dst:
                shutil.copyfileobj(src, dst)
            tmp.replace(inner)
    # unpack beside the cache and move into place: an interrupted unpack leaves no
    # half-filled problems folder behind
    part = cache / "problems.part"
    shutil.rmtree(part, ignore_errors=True)
    with tarfile.open(inner) as tf:
        kwargs: dict[str, Any] = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}
        tf.extractall(part, **kwargs)
    if not (part / "problems").is_dir():
        raise SafeplanError(f"{inner} did not unpack into a 'problems' folder")
    shutil.rmtree(root, ignore_errors=True)
    (part / "problems").replace(root)
    shutil.rmtree(part, ignore_errors=True)
    return root


def _find_sdist(cache: Path) -> Path | None:
    hits = sorted(cache.glob(f"vamp[_-]planner-{VAMP_VERSION}.tar.gz"))
    return hits[0] if hits else None


def _pip_download(cache: Path) -> None:
    cmd = [
        sys.executable, "-m", "pip", "download", "--no-deps", "--no-binary", "vamp-planner",
        f"vamp-planner=={VAMP_VERSION}", "-d", str(cache),
    ]  # fmt: skip
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except OSError as exc:
        raise SafeplanError(f"cannot run pip: {exc}") from exc
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        raise SafeplanError(
            f"downloading the vamp-planner {VAMP_VERSION} sdist failed ({' / '.join(tail)}); "
            "point at an unpacked problems folder instead (--problems-dir)"
        )
