from __future__ import annotations

import json

import pytest
from margins_support import DATA

from safeplan.cli import main


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_margin_default_table(capsys):
    code, out, _ = _run(capsys, "margin", DATA / "box_scenario.json")
    assert code == 0
    for label in ("+x", "-x", "+y", "-y", "+z", "-z"):
        assert f"\n{label} [" in out
    assert "over 1006 directions (the 6 above and 1000" in out and "padding (max margin" in out


def test_margin_json(capsys):
    code, out, _ = _run(
        capsys,
        "margin",
        DATA / "box_scenario.json",
        "--json",
        "--direction",
        0,
        0,
        -2,
        "--direction",
        1,
        0,
        0,
    )
    assert code == 0
    doc = json.loads(out)
    assert [d["direction"] for d in doc["directions"]] == [[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]
    for d in doc["directions"]:
        assert set(d) == {"direction", "margin_m", "linear_m", "remainder_m"}
        assert d["margin_m"] == pytest.approx(d["linear_m"] + d["remainder_m"])
        assert 0 < d["margin_m"] <= doc["padding_m"]
    assert doc["method"] == "vertices" and "sphere" not in doc


def test_margin_json_default_has_summary(capsys):
    code, out, _ = _run(capsys, "margin", DATA / "cylinder_scenario.json", "--json")
    doc = json.loads(out)
    assert code == 0 and len(doc["directions"]) == 6
    assert doc["sphere"]["count"] == 1006 and doc["sphere"]["max_m"] <= doc["padding_m"]
    # the summary's min is never above a margin printed next to it
    assert doc["sphere"]["min_m"] <= min(d["margin_m"] for d in doc["directions"])


def test_margin_lp_method_and_mesh(capsys):
    code, out, _ = _run(
        capsys, "margin", DATA / "mesh_scenario.json", "--support", "lp", "--direction", 0, 0, 1
    )
    assert code == 0 and "method: lp" in out and "(upper bound)" in out


@pytest.mark.parametrize(
    ("argv", "code", "match"),
    [
        (["--direction", "0", "0", "0"], 2, "direction 0 is zero"),
        (["--direction", "nan", "0", "1"], 2, "direction 0 is not finite"),
    ],
)
def test_margin_bad_directions(capsys, argv, code, match):
    got, _, err = _run(capsys, "margin", DATA / "box_scenario.json", *argv)
    assert got == code and match in err


def test_margin_errors(capsys, tmp_path):
    code, _, err = _run(capsys, "margin", DATA / "no_object_scenario.json")
    assert code == 2 and 'no "object"' in err
    code, _, err = _run(capsys, "margin", DATA / "unbounded_scenario.json")
    assert code == 3 and "unbounded" in err and "rotation about" in err
    code, _, err = _run(capsys, "margin", tmp_path / "missing.json")
    assert code == 2 and "file not found" in err


def test_check_safe_and_unsafe(capsys):
    code, out, _ = _run(
        capsys, "check", DATA / "box_scenario.json", "--scene", DATA / "scene_safe.json"
    )
    assert code == 0 and "verdict: SAFE" in out and "directional" in out
    code, out, _ = _run(
        capsys, "check", DATA / "box_scenario.json", "--scene", DATA / "scene_tight.yaml"
    )
    assert code == 1 and "UNSAFE" in out and "swept" in out
    code, out, _ = _run(
        capsys, "check", DATA / "box_scenario.json", "--scene", DATA / "moveit_scene.yaml", "--json"
    )
    doc = json.loads(out)
    assert (
        code == 0
        and doc["safe"]
        and [o["name"] for o in doc["obstacles"]] == ["table", "post", "rock"]
    )
    assert {
        "distance_m",
        "point_object",
        "point_obstacle",
        "normal",
        "gap_m",
        "margin_m",
        "slack_m",
        "decided_by",
        "status",
    } <= set(doc["obstacles"][0])


def test_check_package_dir_and_errors(capsys, tmp_path):
    code, _, _ = _run(
        capsys,
        "check",
        DATA / "box_scenario.json",
        "--scene",
        DATA / "moveit_msg_scene.yaml",
        "--package-dir",
        tmp_path,
    )
    assert code == 0
    empty = tmp_path / "empty.json"
    empty.write_text('{"obstacles": []}')
    code, _, err = _run(capsys, "check", DATA / "box_scenario.json", "--scene", empty)
    assert code == 2 and "no obstacles" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("obstacles:\n  - name: x\n    torus: {radius: 1}\n")
    code, _, err = _run(capsys, "check", DATA / "box_scenario.json", "--scene", bad)
    assert code == 2 and 'obstacle "x": unknown field "torus"' in err
    code, _, err = _run(
        capsys, "check", DATA / "unbounded_scenario.json", "--scene", DATA / "scene_safe.json"
    )
    assert code == 3 and "unbounded" in err


# ---------------------------------------------------------------------- frames
def _in_frame(tmp_path, src, frame: str | None):
    import json as _json

    doc = _json.loads(src.read_text())
    if frame is None:
        doc.pop("frame", None)
    else:
        doc["frame"] = frame
    out = tmp_path / f"scenario_{frame}.json"
    out.write_text(_json.dumps(doc))
    return out


def test_check_refuses_data_and_scene_in_different_frames(tmp_path, capsys):
    from safeplan.cli import EXIT_INVALID, main

    hand = _in_frame(tmp_path, DATA / "box_scenario.json", "tool0")
    code = main(["check", str(hand), "--scene", str(DATA / "scene_safe.json")])
    err = capsys.readouterr().err
    assert code == EXIT_INVALID
    assert '"tool0"' in err and '"world"' in err and "--pose" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_check_places_the_data_frame_with_pose(tmp_path, capsys):
    from safeplan.cli import EXIT_OK, EXIT_UNSAFE, main

    hand = _in_frame(tmp_path, DATA / "box_scenario.json", "tool0")
    scene = str(DATA / "scene_safe.json")
    same = main(["check", str(DATA / "box_scenario.json"), "--scene", scene, "--json"])
    doc_same = json.loads(capsys.readouterr().out)
    ident = ["--pose", "0", "0", "0", "0", "0", "0", "1"]
    assert main(["check", str(hand), "--scene", scene, "--json", *ident]) == same
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames"]["pose"] is True and doc["frames"]["scenario"] == "tool0"
    assert doc["safe"] == doc_same["safe"]
    # the hand frame placed 5 cm towards the wall: the verdict follows the placement
    moved = main(
        ["check", str(hand), "--scene", scene, "--pose", "0.05", "0", "0", "0", "0", "0", "1"]
    )
    capsys.readouterr()
    assert same == EXIT_OK and moved == EXIT_UNSAFE


def test_check_says_which_frame_it_assumed(tmp_path, capsys):
    from safeplan.cli import main

    unnamed = _in_frame(tmp_path, DATA / "box_scenario.json", None)
    main(["check", str(unnamed), "--scene", str(DATA / "scene_safe.json")])
    out = capsys.readouterr().out
    assert 'the scenario names no frame: its data are taken in scene frame "world"' in out


def test_check_table_cells_keep_a_space_for_large_values():
    from safeplan.cli.check_cmd import _mm

    for v in (0.0012, 200.0, -1234.5, -1e10, 1e300, float("inf"), None):
        cell = _mm(v)
        assert len(cell) == 10 and cell[0] == " ", cell
