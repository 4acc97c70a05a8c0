"""On-disk cache of convex decompositions, keyed by mesh content and settings.

A non-convex mesh is decomposed (coacd, :mod:`safeplan.adapters.coacd_`) once per
content: the pieces are stored under ``$SAFEPLAN_CACHE_DIR/decomp/`` (default
``$XDG_CACHE_HOME/safeplan/decomp``, else ``~/.cache/safeplan/decomp``), one ``.npz``
per key, the key being the SHA-256 of the mesh's vertex and face bytes, the
decomposition settings and the decomposer's version. Entries are written to a
temporary file and renamed into place (a crash never leaves half an entry).

An entry is never trusted blindly: it must name its own key, carry a checksum of its
arrays that matches, and hold only finite ``(k, 3)`` arrays with ``k >= 4`` whose
hull has volume; anything else (a truncated file, another version's layout, a bit
flip) is ignored and the mesh decomposed again. The caller covers the mesh's
triangles with the pieces afterwards exactly as for a fresh decomposition
(``meshes._cover_triangles``), so a cached answer covers the mesh as a fresh one does.
"""

from __future__ import annotations

import hashlib
import io
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ENV_VAR", "cache_dir", "decomposition_key", "load_pieces", "store_pieces"]

#: environment variable naming the cache root (entries go to its ``decomp`` folder)
ENV_VAR = "SAFEPLAN_CACHE_DIR"


def cache_dir() -> Path:
    """The folder of decomposition entries (not created here)."""
    root = os.environ.get(ENV_VAR)
    if root:
        return Path(root) / "decomp"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "safeplan" / "decomp"


def decomposition_key(vertices: np.ndarray, faces: np.ndarray, settings: str) -> str:
    """SHA-256 (hex) of the mesh's float64 vertices, int64 faces and ``settings``."""
    V = np.ascontiguousarray(vertices, dtype=float)
    F = np.ascontiguousarray(faces, dtype=np.int64)
    h = hashlib.sha256()
    for part in (str(V.shape).encode(), V.tobytes(), str(F.shape).encode(), F.tobytes()):
        h.update(part)
        h.update(b"|")
    h.update(settings.encode())
    return h.hexdigest()


def _checksum(pieces: tuple[np.ndarray, ...]) -> str:
    h = hashlib.sha256()
    for p in pieces:
        h.update(str(p.shape).encode())
        h.update(np.ascontiguousarray(p, dtype=float).tobytes())
    return h.hexdigest()


def _solid(points: np.ndarray) -> bool:
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(points).volume > 0.0
    except (QhullError, ValueError):
        return False


def load_pieces(key: str) -> tuple[np.ndarray, ...] | None:
    """The cached pieces of ``key``, or None (no entry, or one that fails any check)."""
    path = cache_dir() / f"{key}.npz"
    try:
        data = path.read_bytes()
    except OSError:
        return None
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            if str(z["key"]) != key:
                return None
            count = int(z["count"])
            pieces = tuple(np.asarray(z[f"p{i}"]) for i in range(count))
            checksum = str(z["checksum"])
    except (OSError, ValueError, KeyError, EOFError, TypeError, zipfile.BadZipFile):
        return None
    if not pieces or _checksum(pieces) != checksum:
        return None
    for p in pieces:
        if (
            p.dtype != np.float64
            or p.ndim != 2
            or p.shape[1] != 3
            or p.shape[0] < 4
            or not np.all(np.isfinite(p))
            or not _solid(p)
        ):
            return None
    return pieces


def store_pieces(key: str, pieces: tuple[np.ndarray, ...]) -> bool:
    """Write an entry atomically; False when the cache folder is not writable."""
    folder = cache_dir()
    pieces = tuple(np.ascontiguousarray(p, dtype=float) for p in pieces)
    arrays: dict[str, Any] = {f"p{i}": p for i, p in enumerate(pieces)}
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{key[:16]}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, key=key, count=len(pieces), checksum=_checksum(pieces), **arrays)
            os.replace(tmp, folder / f"{key}.npz")
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        return False  # a read-only or full disk costs the next run a decomposition
    return True
