"""``safeplan plan`` and ``safeplan demo`` through the command line."""

from __future__ import annotations

import json

from safeplan.cli import main
from safeplan.cli.demo_cmd import demo_task_path


def test_plan_json_document(capsys, tmp_path):
    out = tmp_path / "plan.json"
    assert main(["plan", str(demo_task_path()), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    for key in (
        "status",
        "joint_names",
        "path",
        "planning_time_s",
        "min_clearance_m",
        "certified",
        "object_pose_in_link",
        "inflation",
    ):
        assert key in doc
    assert doc["status"] == "exact" and doc["certified"] is True and doc["inflation"] == "swept"
    assert len(doc["path"][0]) == len(doc["joint_names"]) == 6
    assert set(doc["object_pose_in_link"]) >= {"position", "rotation"}
    out_text = capsys.readouterr().out
    assert "certified: yes" in out_text
    # where the wall time goes, stage by stage, in pipeline order
    stages = ["load", "bounds", "inflation", "checker", "solve", "simplify", "certify", "other"]
    assert list(doc["stage_times_s"]) == stages
    assert all(t >= 0.0 for t in doc["stage_times_s"].values())
    assert "stages [s]: load " in out_text and "certify" in out_text


def test_plan_no_path_is_a_status_not_a_crash(capsys, tmp_path):
    task = (
        demo_task_path()
        .read_text()
        .replace("goal: [1.579, 0.301, 1.362, 0.292, -0.093, -2.7]", "goal: [0, 0, 0, 0, 0, 0]")
    )
    # q = 0 points the arm straight up: valid. Put the goal inside the table instead.
    task = task.replace("goal: [0, 0, 0, 0, 0, 0]", "goal: [0, 1.6, 0.9, 0, 0.6, 0]")
    for f in demo_task_path().parent.iterdir():
        (tmp_path / f.name).write_text(f.read_text())
    (tmp_path / "task.yaml").write_text(task)
    code = main(["plan", str(tmp_path / "task.yaml"), "--json", "-"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 1
    assert doc["status"] == "invalid_goal" and doc["path"] == []


def test_plan_invalid_input_exit_code(capsys, tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text("robot: {builtin: arm6}\nstart: [0, 0]\ngoal: [0, 0, 0, 0, 0, 0]\n")
    assert main(["plan", str(p)]) == 2
    err = capsys.readouterr().err
    assert "start" in err and "Traceback" not in err


def test_demo_runs_and_reports_every_stage(capsys, tmp_path):
    png = tmp_path / "clearance.png"
    assert main(["demo", "--png", str(png)]) == 0
    out = capsys.readouterr().out
    for text in ("pose bounds", "margins", "certified: yes", "no collision", "demo OK"):
        assert text in out
    assert png.exists() and png.stat().st_size > 1000
