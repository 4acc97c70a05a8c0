"""Thin adapter around coacd (optional): convex decomposition in a bounded child process.

coacd (``pip install 'safeplan[decomp]'``) splits a non-convex triangle mesh into
convex pieces. Its native code never runs in safeplan's process: :func:`decompose`
starts a child (:func:`_child`) with an address-space limit and a wall-clock limit
(``TOL.decomposition_memory_bytes``, ``TOL.decomposition_time_s``) and reads the
pieces back as numpy arrays. This module does not import coacd itself;
:func:`is_installed` finds it without loading it.
"""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np

from safeplan.tolerances import TOL

__all__ = ["SETTINGS", "decompose", "is_installed", "version"]

#: coacd's settings: its defaults, spelled out (they are part of a cached answer)
SETTINGS = {"threshold": 0.05, "preprocess_mode": "auto", "max_ch_vertex": 256, "seed": 0}


def is_installed() -> bool:
    """Whether coacd can be imported (found without loading its native code)."""
    try:
        return importlib.util.find_spec("coacd") is not None
    except (ValueError, ImportError):
        return False


def version() -> str:
    """Coacd's installed version (from its package metadata; ``"unknown"`` if absent)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("coacd")
    except PackageNotFoundError:
        return "unknown"


def _solid(points: np.ndarray) -> bool:
    """Whether the hull of ``points`` (k, 3) has volume."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(points).volume > 0.0
    except (QhullError, ValueError):
        return False


def decompose(
    V: np.ndarray, F: np.ndarray, what: str, limit_s: float | None = None
) -> tuple[np.ndarray, ...] | None:
    """The convex pieces (each (k, 3) vertices) coacd finds for a mesh, or None.

    coacd runs in a child process (:func:`_child`) with an address-space limit of
    ``TOL.decomposition_memory_bytes`` and is killed after ``limit_s`` (default
    ``TOL.decomposition_time_s``): it can loop, exhaust memory or crash on small
    non-convex meshes (measured: 10-60-triangle soups ran for minutes and 1.8 GB;
    some settings segfault). None, with a :class:`~safeplan.errors.SafeplanWarning`
    naming ``what`` and the reason, when it did not finish or gave no usable piece.

    Args:
        V: (n, 3) mesh vertices.
        F: (m, 3) triangles.
        what: the mesh, for the warning.
        limit_s: wall-clock limit of the child, seconds.
    """
    import io
    import subprocess
    import sys
    import warnings

    from safeplan.errors import SafeplanWarning

    payload = io.BytesIO()
    np.savez(payload, vertices=V, faces=F)
    code = "from safeplan.adapters.coacd_ import _child; _child()"
    limit_s = TOL.decomposition_time_s if limit_s is None else float(limit_s)
    budget = f"{limit_s:g} s and {TOL.decomposition_memory_bytes / 2**30:g} GiB"
    try:
        proc = subprocess.run(
            [sys.executable, "-c", code],
            input=payload.getvalue(),
            capture_output=True,
            timeout=limit_s,
            check=False,
        )
    except subprocess.TimeoutExpired:
        reason = f"it did not finish within {limit_s:g} s"
    except OSError as exc:
        reason = f"its process could not start ({exc})"
    else:
        pieces = _read_pieces(proc.stdout) if proc.returncode == 0 else None
        if pieces is not None:
            return pieces
        reason = _child_failure(proc, budget)
    warnings.warn(
        f"{what}: convex decomposition (coacd) failed: {reason}; using the mesh's convex "
        "hull instead, which contains the mesh (safe, but looser)",
        SafeplanWarning,
        stacklevel=2,
    )
    return None


def _read_pieces(data: bytes) -> tuple[np.ndarray, ...] | None:
    """The pieces a child wrote (an ``.npz`` of ``p0, p1, ...``), None if unreadable."""
    import io
    import zipfile

    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            pieces = [np.asarray(z[f"p{i}"], dtype=float) for i in range(int(z["count"]))]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None
    pieces = [p.reshape(-1, 3) for p in pieces]
    pieces = [p for p in pieces if p.shape[0] >= 4 and np.all(np.isfinite(p)) and _solid(p)]
    return tuple(pieces) if pieces else None


def _child_failure(proc, budget: str) -> str:
    """One phrase saying why the decomposition child failed."""
    import signal

    if proc.returncode < 0:
        try:
            name = signal.Signals(-proc.returncode).name
        except ValueError:
            name = f"signal {-proc.returncode}"
        return f"its process ended with {name} (limits: {budget})"
    if proc.returncode == 0:
        return "it returned no usable piece"
    last = proc.stderr.decode(errors="replace").strip().splitlines()
    detail = f": {last[-1][:200]}" if last else ""
    return f"its process exited with status {proc.returncode} (limits: {budget}){detail}"


def _child() -> None:
    """Child-process entry: read an ``.npz`` mesh on stdin, write coacd's pieces to stdout.

    The address space is limited first, so an allocation past the budget fails in
    the child; coacd's own printing is sent to stderr, away from the result.
    """
    import io
    import os
    import resource
    import sys

    limit = int(TOL.decomposition_memory_bytes)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    with np.load(io.BytesIO(sys.stdin.buffer.read()), allow_pickle=False) as z:
        V, F = np.asarray(z["vertices"], float), np.asarray(z["faces"], np.int64)
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(V, F), **SETTINGS)
    result = io.BytesIO()
    arrays: dict[str, Any] = {f"p{i}": np.asarray(v, dtype=float) for i, (v, _) in enumerate(parts)}
    np.savez(result, count=len(parts), **arrays)
    out.write(result.getvalue())
    out.flush()
