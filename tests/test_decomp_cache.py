"""The on-disk cache of convex decompositions (safeplan/geometry/decomp_cache.py)."""

from __future__ import annotations

import numpy as np
import pytest

from safeplan.adapters import coacd_
from safeplan.geometry import Mesh, decomp_cache, meshes
from safeplan.geometry.decomp_cache import decomposition_key, load_pieces, store_pieces
from safeplan.pose.synthetic import l_bracket_mesh


def _l_prism():
    """A watertight L-shaped plate (12 vertices, 20 triangles): coacd splits it."""
    return l_bracket_mesh(length=0.1, height=0.1, thickness=0.01, depth=0.01)


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    """A fresh cache folder and an empty in-process cache."""
    monkeypatch.setenv(decomp_cache.ENV_VAR, str(tmp_path))
    monkeypatch.setattr(meshes, "_DECOMPOSITIONS", {})
    return tmp_path / "decomp"


def _covered(V, F, pieces) -> bool:
    from scipy.spatial import ConvexHull

    inside = np.zeros(len(F), dtype=bool)
    for p in pieces:
        eq = ConvexHull(p).equations
        v = V[F].reshape(-1, 3) @ eq[:, :3].T + eq[:, 3]
        inside |= np.all(v <= 1e-9, axis=1).reshape(-1, 3).all(axis=1)
    return bool(inside.all())


def test_the_key_follows_content_and_settings():
    V, F = _l_prism()
    k = decomposition_key(V, F, "coacd 1 {'threshold': 0.05}")
    assert k == decomposition_key(V.copy(), F.copy(), "coacd 1 {'threshold': 0.05}")
    assert k != decomposition_key(V, F, "coacd 1 {'threshold': 0.04}")
    assert k != decomposition_key(V, F, "coacd 2 {'threshold': 0.05}")
    W = V.copy()
    W[0, 0] += 1e-12
    assert k != decomposition_key(W, F, "coacd 1 {'threshold': 0.05}")
    assert k != decomposition_key(V, F[::-1], "coacd 1 {'threshold': 0.05}")


def test_the_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(decomp_cache.ENV_VAR, str(tmp_path / "x"))
    assert decomp_cache.cache_dir() == tmp_path / "x" / "decomp"
    monkeypatch.delenv(decomp_cache.ENV_VAR)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert decomp_cache.cache_dir() == tmp_path / "xdg" / "safeplan" / "decomp"


def test_bad_entries_are_refused(cache):
    cube = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    assert store_pieces("k1", (cube,))
    assert np.array_equal(load_pieces("k1")[0], cube)
    assert load_pieces("missing") is None
    (cache / "k2.npz").write_bytes((cache / "k1.npz").read_bytes())
    assert load_pieces("k2") is None  # names another key
    for bad in (cube[:3], np.c_[cube, cube[:, :1]], np.vstack([cube, [np.nan] * 3])):
        store_pieces("k3", (cube, bad))
        assert load_pieces("k3") is None
    store_pieces("k4", (cube,))
    data = bytearray((cache / "k4.npz").read_bytes())
    at = data.find(cube.tobytes())
    data[at + 8] ^= 0x10  # one bit of one coordinate: the checksum no longer matches
    (cache / "k4.npz").write_bytes(bytes(data))
    assert load_pieces("k4") is None
    (cache / "k5.npz").write_bytes(b"not a zip file")
    assert load_pieces("k5") is None


def test_a_second_run_reads_the_cache_and_a_corrupt_entry_is_recomputed(cache, monkeypatch, capsys):
    pytest.importorskip("coacd")
    V, F = _l_prism()
    first = Mesh(V, F, source="L plate").convex_pieces()
    err = capsys.readouterr().err
    assert "decomposing L plate (20 triangles) with coacd ..." in err and " done in " in err
    (entry,) = cache.glob("*.npz")
    assert len(first) >= 2 and _covered(V, F, first)

    # a new process: nothing in memory; the entry is read, no child process started
    monkeypatch.setattr(meshes, "_DECOMPOSITIONS", {})
    real = coacd_.decompose

    def refuse(*args, **kwargs):
        raise AssertionError("coacd ran although the decomposition is cached")

    monkeypatch.setattr(coacd_, "decompose", refuse)
    again = Mesh(V.copy(), F.copy(), source="L plate").convex_pieces()
    assert capsys.readouterr().err == ""
    assert len(again) == len(first)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))

    # a corrupt entry is ignored: decomposed again, and the entry rewritten
    monkeypatch.setattr(meshes, "_DECOMPOSITIONS", {})
    monkeypatch.setattr(coacd_, "decompose", real)
    entry.write_bytes(entry.read_bytes()[:100])
    third = Mesh(V, F, source="L plate").convex_pieces()
    assert "decomposing L plate" in capsys.readouterr().err
    assert _covered(V, F, third)
    assert load_pieces(entry.stem) is not None
