"""``safeplan bounds FILE`` (issue section 7): the text table, the ``--json`` document,
the exit codes 0 / 2 / 3 and the Euler-chart warning, in process and as a console script."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from safeplan.cli import EXIT_INCONSISTENT, EXIT_INVALID, EXIT_OK, main
from safeplan.pose.charts import Pose
from safeplan.pose.synthetic import box_features
from safeplan.tolerances import TOL

DATA = Path(__file__).parent / "data" / "pose"
BOX = DATA / "box_faces_edges.json"
BOX_YAML = DATA / "box_faces_edges.yaml"
#: first-order rows of BOX: 5 faces with a cone (offset, K/2 tilt walls), 1 with a box
#: about tilt_axis (3), 2 edges with a disk and a cone (K/2 + K/2); two walls each
BOX_ROWS = 2 * (5 * (1 + TOL.cone_sides // 2) + 3 + 2 * TOL.cone_sides)
SINGLE = DATA / "single_face.json"
PLANAR = DATA / "planar.json"
EULER = DATA / "euler_near_singular.json"
INCONSISTENT = DATA / "inconsistent_parallel_faces.json"

# the --json keys named by the issue (section 7); "warnings" carries the chart warning
ISSUE_KEYS = {
    "nominal",
    "chart",
    "axes",
    "extents",
    "bounded",
    "free_directions",
    "polytope",
    "residuals",
}
LOCAL_AXES = ["dx", "dy", "dz", "wx", "wy", "wz"]


def bounds(capsys, *args) -> tuple[int, str, str]:
    """``safeplan bounds``; these layout tests pin the first-order numbers unless told."""
    args = [str(a) for a in args]
    if "--method" not in args:
        args += ["--method", "first-order"]
    code = main(["bounds", *args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def strict_json(text: str):
    """Parse JSON refusing the non-standard NaN / Infinity constants."""

    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def table_rows(text: str) -> dict[str, tuple[str, str, str]]:
    """``axis -> (unit, min, max)`` from the extent table."""
    rows = {}
    for line in text.splitlines():
        m = re.match(r"^(\w+)\s+(mm|deg)\s+(\S+)\s+(\S+)$", line)
        if m:
            rows[m.group(1)] = (m.group(2), m.group(3), m.group(4))
    return rows


def write_json(path: Path, doc: dict) -> Path:
    path.write_text(json.dumps(doc))
    return path


# --- text output -------------------------------------------------------------------------


def test_text_table_of_a_bounded_box(capsys):
    code, out, err = bounds(capsys, BOX)
    assert code == EXIT_OK
    assert err == ""
    assert out.startswith("nominal position [mm]: ")
    assert "nominal rotation vector [deg]: " in out
    assert f"chart: local   features: 8   constraints: {BOX_ROWS}" in out
    rows = table_rows(out)
    assert list(rows) == LOCAL_AXES
    doc = strict_json(bounds(capsys, BOX, "--json")[1])
    for i, (axis, (unit, lo, hi)) in enumerate(rows.items()):
        assert unit == ("deg" if axis.startswith("w") else "mm")
        k = 1000.0 if unit == "mm" else np.degrees(1.0)
        lo_json, hi_json = doc["extents"][i]
        assert float(lo) == pytest.approx(lo_json * k, abs=1e-4)
        assert float(hi) == pytest.approx(hi_json * k, abs=1e-4)
        assert float(lo) < 0 < float(hi)
    assert "unbounded" not in out.lower()
    assert "WARNING" not in out


def test_text_marks_unbounded_axes_of_a_single_face(capsys):
    code, out, err = bounds(capsys, SINGLE)
    assert code == 3  # unbounded pose, as for every command (README, docs/formats.md)
    assert err.strip() == "error: unbounded: the data leave 3 pose direction(s) free (listed above)"
    rows = table_rows(out)
    # a level face: offset along z and the two tilts are bounded, the slides and spin free
    for axis in ("dx", "dy", "wz"):
        assert rows[axis][1:] == ("unbounded", "unbounded")
    assert rows["dz"] == ("mm", "-1.0000", "1.0000")
    for axis in ("wx", "wy"):
        assert rows[axis] == ("deg", f"{-np.degrees(0.01):.4f}", f"{np.degrees(0.01):.4f}")
    assert "UNBOUNDED: the data leave 3 pose direction(s) free" in out


def test_text_planar(capsys):
    code, out, _ = bounds(capsys, PLANAR)
    assert code == EXIT_OK
    assert "nominal rotation [deg]: 17.291" in out
    assert list(table_rows(out)) == ["x", "y", "theta"]


# --- JSON output -------------------------------------------------------------------------


def test_json_document_of_a_bounded_box(capsys):
    code, out, err = bounds(capsys, BOX, "--json")
    assert code == EXIT_OK
    assert err == ""
    doc = strict_json(out)
    assert set(doc) >= ISSUE_KEYS | {"warnings"}
    assert set(doc["nominal"]) == {"position", "rotation", "x"}
    R = np.array(doc["nominal"]["rotation"])
    assert R.shape == (3, 3)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    assert len(doc["nominal"]["position"]) == 3
    assert doc["nominal"]["x"] == [0.0] * 6  # the local chart is centred on the nominal
    assert doc["chart"] == "local"
    assert doc["axes"] == LOCAL_AXES
    assert doc["bounded"] is True
    assert doc["free_directions"] == []
    assert doc["warnings"] == []
    ext = np.array(doc["extents"], dtype=float)
    assert ext.shape == (6, 2)
    assert np.all(ext[:, 0] < 0) and np.all(ext[:, 1] > 0)
    assert len(doc["residuals"]) == 8
    for i, r in enumerate(doc["residuals"]):
        assert r["feature"] == i
        assert r["max_abs"] <= 1.0  # the nominal fits every datum of this fixture

    # the polytope in the document reproduces the extents (the report's LPs)
    A = np.array(doc["polytope"]["A"])
    b = np.array(doc["polytope"]["b"])
    x0 = np.array(doc["nominal"]["x"])
    assert A.shape == (BOX_ROWS, 6) and b.shape == (BOX_ROWS,)
    assert np.all(A @ x0 <= b)
    for i in range(6):
        c = np.eye(6)[i]
        lo = linprog(c, A_ub=A, b_ub=b, bounds=(None, None), method="highs")
        hi = linprog(-c, A_ub=A, b_ub=b, bounds=(None, None), method="highs")
        assert lo.status == 0 and hi.status == 0
        assert lo.fun - x0[i] == pytest.approx(ext[i, 0], abs=1e-9)
        assert -hi.fun - x0[i] == pytest.approx(ext[i, 1], abs=1e-9)


def test_json_marks_unbounded_sides_with_null(capsys):
    code, out, _ = bounds(capsys, SINGLE, "--json")
    assert code == 3
    doc = strict_json(out)
    assert doc["bounded"] is False
    ext = doc["extents"]
    for i in (0, 1, 5):  # dx, dy, wz
        assert ext[i] == [None, None]
    assert ext[2] == pytest.approx([-0.001, 0.001], abs=1e-12)
    for i in (3, 4):
        assert ext[i] == pytest.approx([-0.01, 0.01], abs=1e-12)
    free = np.array(doc["free_directions"])
    assert free.shape == (3, 6)
    np.testing.assert_allclose(free @ free.T, np.eye(3), atol=1e-9)
    A = np.array(doc["polytope"]["A"])
    assert A.shape == (6, 6)  # two walls per sense variable
    np.testing.assert_allclose(A @ free.T, 0.0, atol=1e-9)
    # the free space is spanned by dx, dy, wz
    proj = free.T @ free
    np.testing.assert_allclose(np.diag(proj), [1, 1, 0, 0, 0, 1], atol=1e-9)


def test_json_planar(capsys):
    doc = strict_json(bounds(capsys, PLANAR, "--json")[1])
    assert doc["chart"] == "se2"
    assert doc["axes"] == ["x", "y", "theta"]
    assert np.array(doc["nominal"]["rotation"]).shape == (2, 2)
    assert len(doc["nominal"]["x"]) == 3
    assert doc["bounded"] is True
    assert np.array(doc["polytope"]["A"]).shape == (14, 3)


def test_yaml_file_gives_the_same_document(capsys):
    a = strict_json(bounds(capsys, BOX, "--json")[1])
    b = strict_json(bounds(capsys, BOX_YAML, "--json")[1])
    np.testing.assert_allclose(
        np.array(a["extents"], float), np.array(b["extents"], float), atol=1e-12
    )
    np.testing.assert_allclose(a["nominal"]["position"], b["nominal"]["position"], atol=1e-12)


def test_chart_override(capsys):
    code, out, _ = bounds(capsys, BOX, "--json", "--chart", "euler_zyz")
    assert code == EXIT_OK
    doc = strict_json(out)
    assert doc["chart"] == "euler_zyz"
    assert doc["axes"] == ["x", "y", "z", "phi", "theta", "psi"]
    # in the Euler chart x is the nominal pose itself: position then the three angles
    np.testing.assert_allclose(doc["nominal"]["x"][:3], doc["nominal"]["position"], atol=1e-12)
    local = strict_json(bounds(capsys, BOX, "--json")[1])
    # translations are the same coordinates in both charts (up to linearisation)
    np.testing.assert_allclose(
        np.array(doc["extents"])[:3], np.array(local["extents"])[:3], atol=2e-5
    )


def test_nominal_override(capsys):
    default = strict_json(bounds(capsys, BOX, "--json")[1])
    wahba = strict_json(bounds(capsys, BOX, "--json", "--nominal", "wahba")[1])
    assert wahba == default
    assert wahba["nominal_method"] == "wahba"
    code, out, _ = bounds(capsys, BOX, "--json", "--nominal", "appendix3")
    assert code == EXIT_OK
    assert strict_json(out)["nominal_method"] == "appendix3"


# --- the Euler ZYZ singularity -----------------------------------------------------------


def test_euler_chart_near_theta_zero_warns(capsys):
    code, out, _ = bounds(capsys, EULER)
    assert code == EXIT_OK
    assert "chart: euler_zyz" in out
    warning = [line for line in out.splitlines() if line.startswith("WARNING:")]
    assert len(warning) == 1
    assert "euler_zyz chart is near its singularity" in warning[0]
    assert "use chart 'local'" in warning[0]

    code, out, _ = bounds(capsys, EULER, "--json")
    assert code == EXIT_OK
    doc = strict_json(out)
    assert len(doc["warnings"]) == 1
    assert "euler_zyz chart is near its singularity" in doc["warnings"][0]
    theta = re.search(r"theta = ([0-9.]+) deg", doc["warnings"][0])
    assert theta and 0.5 < float(theta.group(1)) < 2.0  # the fixture is tilted by ~1 deg

    # the same data in the local chart: no warning
    doc = strict_json(bounds(capsys, EULER, "--json", "--chart", "local")[1])
    assert doc["warnings"] == []


def test_euler_chart_exactly_at_identity_is_an_error_not_a_number(capsys, tmp_path):
    size = [0.12, 0.08, 0.05]
    pose = Pose(np.eye(3), np.array([0.4, 0.0, 0.3]))
    feats = box_features(np.random.default_rng(0), size, pose, ["face"] * 3 + ["vertex"], fill=0.0)
    path = write_json(tmp_path / "identity.json", {"chart": "euler_zyz", "features": feats})
    code, out, err = bounds(capsys, path)
    assert code == EXIT_INVALID
    assert out == ""
    assert "euler_zyz chart is singular" in err
    assert "Traceback" not in err


# --- exit codes 2 and 3 ------------------------------------------------------------------


def _box_doc() -> dict:
    return json.loads(BOX.read_text())


def _broken(change) -> dict:
    doc = _box_doc()
    change(doc)
    return doc


INVALID_DOCS = {
    "zero-normal": (
        lambda d: d["features"][3].update(normal=[0, 0, 0]),
        r'feature 3, field "normal": must be a non-zero vector',
    ),
    "nan-point": (
        lambda d: d["features"][5].update(point=[0.1, float("nan"), 0.2]),
        r'feature 5, field "point": values must be finite',
    ),
    "negative-bound": (
        lambda d: d["features"][0]["bounds"].update(offset=-0.001),
        r'feature 0, field "bounds.offset": bounds must be positive',
    ),
    "missing-bound": (
        lambda d: d["features"][7]["bounds"].pop("tilt"),
        r'feature 7, field "bounds.tilt": missing',
    ),
    "unknown-kind": (
        lambda d: d["features"][2].update(kind="corner"),
        r'feature 2, field "kind": unknown kind',
    ),
    "unknown-field": (
        lambda d: d["features"][1].update(colour="red"),
        r"feature 1: unknown field",
    ),
    "wrong-dimension": (
        lambda d: d["features"][6].update(direction=[0, 1]),
        r'feature 6, field "direction": expected 3 numbers',
    ),
    "unknown-chart": (lambda d: d.update(chart="quaternion"), r'field "chart": unknown chart'),
    "unknown-space": (lambda d: d.update(space="se4"), r'field "space": unknown space'),
    "unknown-nominal": (
        lambda d: d.update(nominal="magic"),
        r'field "nominal": unknown nominal method',
    ),
    "no-features": (lambda d: d.update(features=[]), r'field "features": .*at least one'),
}


@pytest.mark.parametrize("case", sorted(INVALID_DOCS))
def test_invalid_input_exits_2_naming_the_place(capsys, tmp_path, case):
    change, match = INVALID_DOCS[case]
    path = write_json(tmp_path / "bad.json", _broken(change))
    code, out, err = bounds(capsys, path)
    assert code == EXIT_INVALID
    assert out == ""
    assert err.startswith("error: invalid input: ")
    assert str(path) in err
    assert re.search(match, err), err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("name", "text", "match"),
    [
        ("trunc.json", '{"features": [', r"malformed JSON at line 1, column 15"),
        ("bad.yaml", "features: [\n  - kind: face\n", r"malformed YAML at line 2"),
        ("list.yaml", "- kind: face\n", r"a scenario must be a JSON/YAML object"),
    ],
)
def test_malformed_files_exit_2(capsys, tmp_path, name, text, match):
    path = tmp_path / name
    path.write_text(text)
    code, out, err = bounds(capsys, path, "--json")
    assert code == EXIT_INVALID
    assert out == ""
    assert re.search(match, err), err
    assert "Traceback" not in err


def test_missing_file_exits_2(capsys, tmp_path):
    code, _, err = bounds(capsys, tmp_path / "absent.json")
    assert code == EXIT_INVALID
    assert "absent.json: file not found" in err


def test_unknown_command_line_chart_exits_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["bounds", str(BOX), "--chart", "quaternion"])
    assert info.value.code == EXIT_INVALID
    assert "invalid choice: 'quaternion'" in capsys.readouterr().err


def test_inconsistent_data_exits_3(capsys):
    # two parallel faces of a 5 cm thick box sensed 10 cm apart, 1 mm bounds
    for extra in ([], ["--json"]):
        code, out, err = bounds(capsys, INCONSISTENT, *extra)
        assert code == EXIT_INCONSISTENT
        assert out == ""
        assert err.startswith("error: inconsistent data: ")
        assert "removing feature 0 makes the rest consistent" in err  # (or 1: either face)
        assert "Traceback" not in err


# --- the installed console script --------------------------------------------------------


def _console(*args: str) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("safeplan")
    cmd = (
        [str(script)]
        if script.exists()
        else [sys.executable, "-c", "from safeplan.cli import main; raise SystemExit(main())"]
    )
    return subprocess.run(
        [*cmd, "bounds", *args], capture_output=True, text=True, timeout=120, check=False
    )


def test_console_script_exit_codes(tmp_path, capsys):
    ok = _console(str(BOX), "--json")
    assert ok.returncode == EXIT_OK, ok.stderr
    doc = strict_json(ok.stdout)
    assert set(doc) >= ISSUE_KEYS
    in_process = strict_json(bounds(capsys, BOX, "--json", "--method", "rigorous")[1])
    np.testing.assert_allclose(
        np.array(doc["extents"], float), np.array(in_process["extents"], float), atol=1e-12
    )

    path = write_json(tmp_path / "bad.json", _broken(INVALID_DOCS["zero-normal"][0]))
    bad = _console(str(path))
    assert bad.returncode == EXIT_INVALID
    assert bad.stdout == ""
    assert 'feature 3, field "normal"' in bad.stderr
    assert "Traceback" not in bad.stderr

    inconsistent = _console(str(INCONSISTENT))
    assert inconsistent.returncode == EXIT_INCONSISTENT
    assert "inconsistent data" in inconsistent.stderr
    assert "Traceback" not in inconsistent.stderr


def test_a_rotation_extent_beyond_half_a_turn_is_warned_about(tmp_path, capsys):
    import warnings

    from safeplan.errors import SafeplanWarning

    feats = [
        {"kind": "vertex", "model": {"point": p}, "point": p, "bounds": {"position": 0.2}}
        for p in ([0.05, 0.05, 0.05], [-0.05, 0.05, 0.05], [0.05, -0.05, 0.05], [0.05, 0.05, -0.05])
    ]
    path = tmp_path / "wide.json"
    path.write_text(json.dumps({"features": feats}))
    with pytest.warns(SafeplanWarning, match="exceeds half a turn"):
        assert bounds(capsys, path)[0] == EXIT_OK
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert bounds(capsys, BOX)[0] == EXIT_OK


def test_table_cells_keep_their_width_for_large_values():
    from safeplan.cli.output import table_cell

    for v in (0.0, -1.5, 12345.678901, -1e7, 1e7, 9.87654321e12, float("inf"), float("-inf")):
        cell = table_cell(v)
        assert len(cell) == 12 and cell[0] == " ", cell
    assert table_cell(-1.0198) == "     -1.0198"
    assert table_cell(float("nan")).strip() == "unbounded"
