"""Nothing hangs, crashes or prints a traceback (issue 9, section 4, CLI side).

Every command ends with a documented exit code and one line on stderr: unwritable
outputs, non-finite numbers in JSON, out-of-range seeds, a closed or broken stdout,
Ctrl-C, a figure that cannot be written and unexpected exceptions.
"""

from __future__ import annotations

import errno
import io
import json
import math
import os
import re
import signal
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from safeplan.cli import (
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_INVALID,
    EXIT_OK,
    main,
)
from safeplan.cli import bounds_cmd as bounds_cmd_module
from safeplan.cli.demo_cmd import demo_task_path
from safeplan.cli.output import OutputError, json_text, write_atomic
from safeplan.cli.plan_cmd import MAX_SEED

ROOT = Path(__file__).resolve().parents[1]
BOX = ROOT / "tests" / "data" / "pose" / "box_faces_edges.json"
MARGIN_BOX = ROOT / "tests" / "data" / "margins" / "box_scenario.json"
TASK = demo_task_path()


def one_line(err: str) -> str:
    """The single stderr line (asserting there is exactly one and no traceback)."""
    assert "Traceback" not in err, err
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    return err.rstrip("\n")


def strict_json(text: str):
    """Parse JSON refusing the non-standard NaN / Infinity constants."""

    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def leftovers(folder: Path) -> list[str]:
    """Temporary files an atomic write would leave behind."""
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def console() -> list[str]:
    script = Path(sys.executable).with_name("safeplan")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "from safeplan.cli import main; raise SystemExit(main())"]


def _script(tmp_path: Path, body: str) -> subprocess.CompletedProcess:
    """Run ``body`` (Python source) in a fresh interpreter."""
    script = tmp_path / "script.py"
    script.write_text(textwrap.dedent(body))
    return subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120, check=False
    )


# --- unwritable --json OUT: checked before planning ------------------------------------
def _read_only(tmp_path: Path) -> Path:
    p = tmp_path / "ro.json"
    p.write_text("previous")
    p.chmod(stat.S_IRUSR | stat.S_IRGRP)
    return p


def _under_a_file(tmp_path: Path) -> Path:
    (tmp_path / "f").write_text("")
    return tmp_path / "f" / "x.json"


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda t: t / "absent" / "x.json", "directory .*absent does not exist"),
        (lambda t: t, "is a directory"),
        (_read_only, "read-only file"),
        (_under_a_file, "f is not a directory"),
    ],
    ids=["missing-dir", "directory", "read-only", "parent-is-file"],
)
def test_unwritable_json_out_exits_2_before_planning(capsys, tmp_path, make, reason):
    out = make(tmp_path)
    code = main(["plan", str(TASK), "--json", str(out)])
    captured = capsys.readouterr()
    assert code == EXIT_INVALID
    line = one_line(captured.err)
    assert line.startswith(f"error: cannot write {out}: ")
    assert re.search(reason, line), line
    assert captured.out == ""  # refused before any planning was reported
    if out.name == "ro.json":
        assert out.read_text() == "previous"
    assert leftovers(tmp_path) == []


def test_empty_json_out_is_refused(capsys):
    assert main(["plan", str(TASK), "--json", ""]) == EXIT_INVALID
    assert one_line(capsys.readouterr().err) == "error: cannot write '': empty file name"


# --- atomic writes -------------------------------------------------------------------------
def test_failed_write_keeps_the_previous_file(capsys, tmp_path, monkeypatch):
    out = tmp_path / "plan.json"
    out.write_text("previous result")
    out.chmod(0o640)

    def disk_full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("safeplan.cli.output.os.fsync", disk_full)
    code = main(["plan", str(TASK), "--json", str(out)])
    captured = capsys.readouterr()
    assert code == EXIT_INVALID
    assert one_line(captured.err) == f"error: cannot write {out}: No space left on device"
    assert out.read_text() == "previous result"
    assert leftovers(tmp_path) == []

    monkeypatch.undo()
    assert main(["plan", str(TASK), "--json", str(out)]) == EXIT_OK
    assert strict_json(out.read_text())["status"] == "exact"
    assert stat.S_IMODE(out.stat().st_mode) == 0o640  # the replacement keeps the mode
    assert leftovers(tmp_path) == []


def test_write_atomic_failing_writer_leaves_nothing(tmp_path):
    out = tmp_path / "fig.png"
    out.write_bytes(b"old figure")

    def writer(f):
        f.write(b"half a fig")
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    with pytest.raises(OutputError, match=r"cannot write .*fig\.png: Input/output error"):
        write_atomic(out, writer)
    assert out.read_bytes() == b"old figure"
    assert leftovers(tmp_path) == []


def test_write_atomic_new_file_mode_follows_the_umask(tmp_path):
    mask = os.umask(0o027)
    try:
        p = write_atomic(tmp_path / "new.json", "{}")
    finally:
        os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o640
    assert p.read_text() == "{}"


def test_write_atomic_follows_a_symlink(tmp_path):
    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    write_atomic(link, "new")
    assert link.is_symlink() and real.read_text() == "new"


# --- strict JSON with non-finite numbers -------------------------------------------------
def test_json_text_is_strict_and_keeps_non_finite_numbers():
    doc = {
        "a": math.inf,
        "b": [-np.inf, np.float32(np.nan), 1.5],
        "c": np.array([1.0, np.inf]),
        "d": (np.int64(3), np.bool_(True), None, "x"),
    }
    back = strict_json(json_text(doc))
    assert back == {
        "a": "Infinity",
        "b": ["-Infinity", "NaN", 1.5],
        "c": [1.0, "Infinity"],
        "d": [3, True, None, "x"],
    }
    assert float(back["a"]) == math.inf and math.isnan(float(back["b"][1]))


@pytest.mark.parametrize("dest", ["file", "-", "flag", "json-out"])
def test_plan_json_with_infinite_clearance(capsys, tmp_path, monkeypatch, dest):
    from safeplan.pipeline import TaskRun

    as_dict = TaskRun.as_dict

    def with_inf(self):
        return {**as_dict(self), "min_clearance_m": math.inf, "padding_m": math.nan}

    monkeypatch.setattr(TaskRun, "as_dict", with_inf)
    out = tmp_path / "plan.json"
    json_args = {
        "file": ["--json", str(out)],
        "-": ["--json", "-"],
        "flag": ["--json"],  # the flag form: the document on stdout
        "json-out": ["--json-out", str(out)],
    }[dest]
    code = main(["plan", str(TASK), *json_args])
    captured = capsys.readouterr()
    assert code == EXIT_OK, captured.err
    assert captured.err == ""
    to_file = dest in ("file", "json-out")
    doc = strict_json(out.read_text() if to_file else captured.out)
    assert doc["min_clearance_m"] == "Infinity" and doc["padding_m"] == "NaN"


# --- seeds ---------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [2**64, MAX_SEED + 1, 0, -1])
def test_out_of_range_seed_exits_2(capsys, seed):
    assert main(["plan", str(TASK), "--seed", str(seed)]) == EXIT_INVALID
    line = one_line(capsys.readouterr().err)
    assert line == (
        f"error: invalid input: --seed: must be an integer in 1 .. {MAX_SEED}, got {seed}"
    )


@pytest.mark.parametrize("limit", ["1e300", "inf", "nan", "0", "-1"])
def test_out_of_range_time_limit_exits_2(capsys, limit):
    assert main(["plan", str(TASK), "--time-limit", limit]) == EXIT_INVALID
    line = one_line(capsys.readouterr().err)
    assert line.startswith("error: invalid input: --time-limit: must be a number of seconds in")


def test_largest_seed_plans(capsys):
    assert main(["plan", str(TASK), "--seed", str(MAX_SEED)]) == EXIT_OK
    assert capsys.readouterr().err == ""


def test_out_of_range_seed_in_task_file_exits_2(capsys, tmp_path):
    for f in TASK.parent.iterdir():
        (tmp_path / f.name).write_text(f.read_text())
    task = tmp_path / "task.yaml"
    task.write_text(TASK.read_text().replace("seed: 1", f"seed: {2**64}"))
    assert main(["plan", str(task)]) == EXIT_INVALID
    line = one_line(capsys.readouterr().err)
    assert line.startswith("error: invalid input: ") and "seed" in line and str(2**64) in line


# --- a closed or broken stdout -------------------------------------------------------------
class _FailingStdout(io.StringIO):
    def __init__(self, err: int) -> None:
        super().__init__()
        self.err = err

    def write(self, text):
        raise OSError(self.err, os.strerror(self.err))  # EPIPE makes a BrokenPipeError


def test_broken_pipe_in_process_keeps_the_verdict(capsys, monkeypatch):
    monkeypatch.setattr(sys, "stdout", _FailingStdout(errno.EPIPE))
    assert main(["bounds", str(BOX)]) == EXIT_OK
    assert capsys.readouterr().err == ""


def test_stdout_write_error_exits_2(capsys, monkeypatch):
    monkeypatch.setattr(sys, "stdout", _FailingStdout(errno.ENOSPC))
    assert main(["bounds", str(BOX)]) == EXIT_INVALID
    err = one_line(capsys.readouterr().err)
    assert err == "error: cannot write stdout: No space left on device"


def test_no_stdout_in_process(capsys, monkeypatch):
    monkeypatch.setattr(sys, "stdout", None)
    assert main(["bounds", str(BOX)]) == EXIT_INVALID
    assert one_line(capsys.readouterr().err) == "error: cannot write stdout: it is closed"


def test_closed_stdout_object_in_process(capsys, monkeypatch):
    closed = io.StringIO()
    closed.close()
    monkeypatch.setattr(sys, "stdout", closed)
    assert main(["bounds", str(BOX)]) == EXIT_INVALID
    assert one_line(capsys.readouterr().err) == "error: cannot write stdout: it is closed"


def test_closed_stdout_console_script():
    run = subprocess.run(
        ["sh", "-c", 'exec "$@" >&-', "sh", *console(), "bounds", str(BOX)],
        capture_output=False,
        stderr=subprocess.PIPE,
        text=True,
        timeout=120,
        check=False,
    )
    assert run.returncode == EXIT_INVALID
    assert one_line(run.stderr) == "error: cannot write stdout: it is closed"


@pytest.mark.parametrize("extra", [[], ["--json"]])
def test_reader_gone_console_script(extra):
    # the reader closes its end before safeplan writes: `safeplan bounds FILE | head -0`
    proc = subprocess.Popen(
        [*console(), "bounds", str(BOX), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    proc.stdout.close()
    err = proc.stderr.read()
    proc.stderr.close()
    assert proc.wait(timeout=120) == EXIT_OK
    assert err == ""  # no traceback, no "Exception ignored" at interpreter exit


def test_disk_full_stdout_console_script():
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    with open("/dev/full", "w") as full:
        run = subprocess.run(
            [*console(), "bounds", str(BOX)],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
            check=False,
        )
    assert run.returncode == EXIT_INVALID
    assert one_line(run.stderr) == "error: cannot write stdout: No space left on device"


# --- Ctrl-C --------------------------------------------------------------------------------
def test_keyboard_interrupt_in_process(capsys, monkeypatch):
    def interrupted(args):
        print("partial output")
        raise KeyboardInterrupt

    monkeypatch.setattr(bounds_cmd_module, "run", interrupted)
    assert main(["bounds", str(BOX)]) == EXIT_INTERRUPTED
    captured = capsys.readouterr()
    assert one_line(captured.err) == "interrupted"
    assert captured.out == "partial output\n"


def test_sigint_console(tmp_path):
    run = _script(
        tmp_path,
        f"""
        import os, signal, sys, time
        import safeplan.cli.bounds_cmd as bounds_cmd
        from safeplan.cli import main

        def run(args):
            # as at a console: a job started in the background inherits SIGINT ignored
            signal.signal(signal.SIGINT, signal.default_int_handler)
            os.kill(os.getpid(), signal.{signal.SIGINT.name})
            time.sleep(30)

        bounds_cmd.run = run
        sys.exit(main(["bounds", {str(BOX)!r}]))
        """,
    )
    assert run.returncode == EXIT_INTERRUPTED == 130
    assert one_line(run.stderr) == "interrupted"


def test_python_warnings_take_one_line_each(tmp_path):
    run = _script(
        tmp_path,
        f"""
        import sys, warnings
        import safeplan.cli.bounds_cmd as bounds_cmd
        from safeplan.cli import main

        def run(args):
            warnings.warn("overflow\\nsomewhere", RuntimeWarning)
            return 0

        bounds_cmd.run = run
        sys.exit(main(["bounds", {str(BOX)!r}]))
        """,
    )
    assert run.returncode == EXIT_OK
    line = one_line(run.stderr)
    assert re.fullmatch(r"warning: RuntimeWarning: overflow somewhere \(.*script\.py:\d+\)", line)


# --- the demo's figure ---------------------------------------------------------------------
def test_demo_succeeds_when_its_png_cannot_be_written(capsys, tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "absent" / "clearance.png"
    assert main(["demo", "--png", str(png)]) == EXIT_OK
    captured = capsys.readouterr()
    assert "demo OK" in captured.out
    line = one_line(captured.err)
    assert line == (
        f"warning: clearance plot not written: cannot write {png}: "
        f"directory {png.parent} does not exist"
    )


def test_demo_png_is_written_atomically(capsys, tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "clearance"  # no suffix: written as named, not as "clearance.png"
    assert main(["demo", "--png", str(png)]) == EXIT_OK
    capsys.readouterr()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clearance"]


@pytest.mark.parametrize("samples", ["0", "-3", "10001", "1000000000000"])
def test_demo_needs_a_bounded_positive_sample_count(capsys, samples):
    # 10**12 poses would re-check for days (the fuzzer's find): refused before any work
    assert main(["demo", "--samples", samples, "--no-png"]) == EXIT_INVALID
    assert one_line(capsys.readouterr().err) == (
        f"error: invalid input: --samples: must be an integer in 1 .. 10000, got {samples}"
    )


# --- unexpected exceptions -----------------------------------------------------------------
@pytest.mark.parametrize(
    ("exc", "expected"),
    [
        (
            ValueError("boom\n  on two lines"),
            "error: internal error: ValueError: boom on two lines (please report)",
        ),
        (
            RecursionError("maximum recursion depth exceeded"),
            "error: recursion too deep: maximum recursion depth exceeded "
            "(an input file nested too deeply? if not, please report)",
        ),
        (MemoryError(), "error: out of memory: the problem is too large for this machine"),
    ],
    ids=["bug", "recursion", "memory"],
)
def test_unexpected_exception_is_one_line(capsys, monkeypatch, exc, expected):
    def broken(args):
        raise exc

    monkeypatch.setattr(bounds_cmd_module, "run", broken)
    assert main(["bounds", str(BOX)]) == EXIT_INTERNAL == 70
    assert one_line(capsys.readouterr().err) == expected


def test_traceback_flag_shows_where_a_bug_is(capsys, monkeypatch):
    def broken(args):
        raise ValueError("boom")

    monkeypatch.setattr(bounds_cmd_module, "run", broken)
    assert main(["--traceback", "bounds", str(BOX)]) == EXIT_INTERNAL
    err = capsys.readouterr().err
    assert err.startswith("error: internal error: ValueError: boom (please report)\n")
    assert "Traceback (most recent call last)" in err and "in broken" in err


def test_deeply_nested_input_is_one_line(capsys, tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    # the loader may classify it as invalid input (2); never a traceback
    assert main(["bounds", str(deep)]) in (EXIT_INVALID, EXIT_INTERNAL)
    one_line(capsys.readouterr().err)


# --- other user input ----------------------------------------------------------------------
def test_huge_direction_components_keep_their_direction(capsys):
    code = main(["margin", str(MARGIN_BOX), "--json", "--direction", "1e308", "1e308", "0"])
    captured = capsys.readouterr()
    assert code == EXIT_OK and captured.err == ""
    (d,) = strict_json(captured.out)["directions"]
    np.testing.assert_allclose(d["direction"], [2**-0.5, 2**-0.5, 0.0], atol=1e-12)
    assert d["margin_m"] > 1e-4


def test_empty_planner_name_is_invalid(capsys):
    assert main(["plan", str(TASK), "--planner", ""]) == EXIT_INVALID
    assert "unknown planner ''" in one_line(capsys.readouterr().err)
