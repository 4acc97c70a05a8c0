"""Bounded time and memory: inputs near the limits end with a verdict or an error.

Each test runs the thing that used to hang, crash or allocate without bound, in a
child process with a wall-clock limit where a regression would hang the test run
itself (a hang inside FCL cannot be interrupted from Python).
"""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from safeplan.errors import SafeplanWarning
from safeplan.geometry import Mesh

#: wall-clock limit of one child process; the commands tested take ~1-3 s
CHILD_TIMEOUT_S = 120


def _cli() -> list[str]:
    """The ``safeplan`` command: the installed script, else ``python -c`` on its entry point."""
    script = Path(sys.executable).with_name("safeplan")
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-c", "from safeplan.cli import main; raise SystemExit(main())"]


def _run(args, timeout=CHILD_TIMEOUT_S, **kw) -> subprocess.CompletedProcess:
    """``safeplan ARGS`` (or ``python -c CODE``) in a child, killed after ``timeout``."""
    cmd = [sys.executable, *args] if args[0] == "-c" else [*_cli(), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)


def _corner_scenario(path: Path, size=(0.12, 0.08, 0.05)) -> Path:
    """A scenario of the box's eight corners, each sensed within 1 mm (frame tool0)."""
    half = [s / 2 for s in size]
    features = []
    for signs in itertools.product([-1, 1], repeat=3):
        p = [s * h for s, h in zip(signs, half, strict=True)]
        features.append(
            {"kind": "vertex", "model": {"point": p}, "point": p, "bounds": {"position": 0.001}}
        )
    doc = {"space": "se3", "frame": "tool0", "object": {"box": {"size": list(size)}}}
    doc["features"] = features
    path.write_text(json.dumps(doc))
    return path


def _scene(path: Path, shape: dict, position) -> Path:
    obstacle = {"name": "big", **shape, "position": list(position)}
    path.write_text(json.dumps({"frame": "tool0", "obstacles": [obstacle]}))
    return path


def _one_line_error(proc: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr


# ------------------------------------------------- 1. curved obstacles of any size
@pytest.mark.parametrize(
    ("shape", "position", "status", "code"),
    [
        # a 0.1 m box near the centre of a 1000 m sphere: FCL's signed distance never returned
        ({"sphere": {"radius": 1000.0}}, (0.0, 0.3, 0.2), "colliding", 1),
        ({"sphere": {"radius": 1000.0}}, (0.0, 1000.3, 0.0), "safe", 0),
        ({"sphere": {"radius": 100.0}}, (0.0, 0.0, -99.9), "colliding", 1),
        ({"sphere": {"radius": 10.0}}, (0.0, 0.0, -10.2), "safe", 0),
        ({"capsule": {"radius": 1000.0, "length": 1.0}}, (0.3, 0.0, 0.0), "colliding", 1),
        # the object on the axis of a 100 m cylinder: the same hang
        ({"cylinder": {"radius": 100.0, "length": 200.0}}, (0.0, 0.0, 0.0), "colliding", 1),
        ({"cone": {"radius": 1000.0, "length": 1000.0}}, (0.0, 0.0, 0.0), "colliding", 1),
    ],
    ids=[
        "sphere1000-in",
        "sphere1000-out",
        "sphere100-in",
        "sphere10-out",
        "capsule",
        "cyl",
        "cone",
    ],
)
def test_check_with_a_huge_curved_obstacle_ends_with_its_verdict(
    tmp_path, shape, position, status, code
):
    scenario = _corner_scenario(tmp_path / "corners.json")
    scene = _scene(tmp_path / "scene.json", shape, position)
    proc = _run(["check", str(scenario), "--scene", str(scene), "--json"])
    assert proc.returncode == code, proc.stderr
    report = json.loads(proc.stdout)
    (entry,) = report["obstacles"]
    assert entry["status"] == status
    if status == "safe":
        # the 1000 m sphere's surface is 0.3 - 0.04 m from the box top (within its 1 mm data)
        assert 0.0 < entry["distance_m"] < 0.3


# ------------------------------------------------- 2. convex decomposition is bounded
def _thin_l_prism():
    """A watertight L-shaped plate, 0.1 m arms 1 cm thick (12 vertices, 20 triangles)."""
    from safeplan.pose.synthetic import l_bracket_mesh

    return l_bracket_mesh(length=0.1, height=0.1, thickness=0.01, depth=0.01)


def test_a_thin_l_shape_is_decomposed_into_pieces_covering_it():
    pytest.importorskip("coacd")
    V, F = _thin_l_prism()
    mesh = Mesh(V, F, source="L plate")
    assert not mesh.is_convex
    pieces = mesh.convex_pieces()
    assert len(pieces) >= 2
    # every triangle lies in some piece, and the pieces stay far inside the hull
    inside = np.zeros(len(F), dtype=bool)
    for p in pieces:
        eq = ConvexHull(p).equations
        inside |= (
            np.all(V[F].reshape(-1, 3) @ eq[:, :3].T + eq[:, 3] <= 1e-9, axis=1)
            .reshape(-1, 3)
            .all(axis=1)
        )
    assert inside.all()
    assert sum(ConvexHull(p).volume for p in pieces) < 0.5 * ConvexHull(V).volume


def test_a_triangle_soup_that_coacd_cannot_finish_falls_back_to_the_hull():
    # ten loose random triangles: coacd ran for minutes and gigabytes on such soups;
    # the child process is killed at TOL.decomposition_time_s and the hull is used
    pytest.importorskip("coacd")
    rng = np.random.default_rng(0)
    V = rng.normal(size=(30, 3)) * 0.05
    mesh = Mesh(V, np.arange(30).reshape(-1, 3), source="soup")
    with pytest.warns(SafeplanWarning, match=r"soup: convex decomposition \(coacd\) failed: "):
        pieces = mesh.convex_pieces()
    (hull,) = pieces
    assert sorted(map(tuple, hull)) == sorted(map(tuple, mesh.hull_vertices()))
    # the answer is cached by content: a second mesh with the same data does not rerun it
    again = Mesh(V.copy(), np.arange(30).reshape(-1, 3), source="soup")
    assert len(again.convex_pieces()) == 1


# ------------------------------------------------- 3. large object meshes, bounded memory
_LARGE_MESH_CHILD = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (2 * 2**30, 2 * 2**30))
import numpy as np, trimesh
from safeplan.geometry import Mesh
from safeplan.geometry.meshes import _point_triangle_distance

ico = trimesh.creation.icosphere(subdivisions=6, radius=0.05)  # 40962 vertices
mesh = Mesh(ico.vertices, ico.faces, source="icosphere")
assert len(mesh.hull_vertices()) == len(ico.vertices) > 40000
rng = np.random.default_rng(50)
# 5000 hull vertices pushed out or in along random directions: the dense version
# wanted 5000 x 81920 floats (3 GiB) here, and 40962 x 81920 (25 GiB) for the padding
P = mesh.vertices[rng.choice(len(mesh.vertices), 5000, replace=False)]
P = P + rng.normal(size=P.shape) * 1e-3
d = mesh.distance_to_points(P)
# exact: the dense reference on a sample of the points
eq, tri = mesh._hull.equations, mesh.vertices[mesh._hull.simplices]
for k in rng.choice(len(P), 100, replace=False):
    hit = P[k] @ eq[:, :3].T + eq[:, 3] > 0
    ref = 0.0
    if hit.any():
        q = np.repeat(P[k : k + 1], hit.sum(), axis=0)
        ref = _point_triangle_distance(q, tri[hit, 0], tri[hit, 1], tri[hit, 2]).min()
    assert abs(d[k] - ref) <= 1e-15, (k, d[k], ref)
assert (d > 0).sum() > 1000 and (d == 0).sum() > 1000
# the padded mesh contains every vertex grown by the pad, and not much more
pad = 0.002
grown = mesh.grown(pad)
U = rng.normal(size=mesh.vertices.shape)
U /= np.linalg.norm(U, axis=1, keepdims=True)
assert grown.distance_to_points(mesh.vertices + pad * U).max() == 0.0
assert mesh.distance_to_points(grown.vertices[:5000]).max() <= pad * 1.1
print("ok")
"""


def test_distances_and_padding_of_a_40k_vertex_mesh_stay_within_2_gib():
    proc = _run(["-c", _LARGE_MESH_CHILD])
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]


# ------------------------------------------------- 4. HiGHS with fd 1 closed or piped
DEMO = Path(__file__).resolve().parents[1] / "safeplan" / "data" / "demo"

_HIGHS_CHILD = """
import os, numpy as np
from safeplan.adapters.highs_ import ReusableLP
square = np.vstack([np.eye(2), -np.eye(2)])
answers = [ReusableLP(square, np.ones(4)).maximize(np.array([1.0, 2.0])) for _ in range(2)]
try:
    os.fstat(1)
    state = "open"
except OSError:
    state = "closed"
os.write(2, f"{[a.status for a in answers]} {[a.value for a in answers]} fd1 {state}".encode())
"""


def _close_fds(*fds):
    import os

    def close():
        for fd in fds:
            os.close(fd)

    return close


@pytest.mark.parametrize("closed", [(1,), (0, 1)], ids=["stdout", "stdin+stdout"])
def test_highs_runs_with_fd_1_closed_and_leaves_it_closed(closed):
    proc = _run(["-c", _HIGHS_CHILD], preexec_fn=_close_fds(*closed))
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "['optimal', 'optimal'] [3.0, 3.0] fd1 closed"


def test_highs_banner_never_reaches_a_piped_stdout():
    proc = _run(["-c", _HIGHS_CHILD])
    assert proc.returncode == 0 and proc.stdout == "", proc.stdout
    assert proc.stderr.endswith("fd1 open")


def test_bounds_with_stdout_closed_exits_2_with_one_line():
    proc = _run(["bounds", str(DEMO / "contacts.json")], preexec_fn=_close_fds(1))
    assert proc.returncode == 2
    _one_line_error(proc)
    assert "cannot write stdout" in proc.stderr


def test_plan_with_a_huge_sphere_obstacle_ends_with_its_status(tmp_path):
    # planning replaces the sphere by a polytope; the re-check of the path uses the
    # sphere itself: neither may hang, and a start inside the sphere is reported
    _corner_scenario(tmp_path / "corners.json")
    scene = {"frame": "world", "obstacles": [{"name": "ball", "sphere": {"radius": 1000.0}}]}
    scene["obstacles"][0]["position"] = [0.5, 0.0, 0.5]
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    task = (DEMO / "task.yaml").read_text()
    task = task.replace("scene: scene.yaml", "scene: scene.json")
    task = task.replace("sensing: contacts.json", "sensing: corners.json")
    assert "scene: scene.json" in task and "sensing: corners.json" in task
    (tmp_path / "task.yaml").write_text(task)
    proc = _run(["plan", str(tmp_path / "task.yaml"), "--time-limit", "5"])
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert 'in collision: "' in proc.stdout and '"ball"' in proc.stdout, proc.stdout
