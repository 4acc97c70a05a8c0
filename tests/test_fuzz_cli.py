"""Every command survives garbage files and garbage arguments (issue 9, section 7).

``safeplan bounds``, ``margin``, ``check``, ``plan`` and ``demo`` are run in-process
(``main(argv)`` with stdout and stderr captured) on broken copies of the shipped
documents and on random argument lists built from each command's own options.
Every run must end with a documented exit code other than 70 (an internal error is
a bug), print no traceback and at most one ``error:`` line (argparse's usage
message is a few lines; progress lines, :data:`PROGRESS`, are allowed), write
strict JSON where JSON was asked for, and finish in
bounded time: a watchdog stops a run that takes longer than :data:`WATCHDOG_S`
(and, should a native call never return, ends the test process with every thread's
traceback instead of hanging CI). A few runs go through the real ``safeplan``
executable to check the entry point itself.

Planning runs get ``--time-limit`` of a few hundredths of a second, appended after
the garbage so that it wins.
"""

from __future__ import annotations

import contextlib
import faulthandler
import io
import json
import os
import re
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context, event

from safeplan.cli import EXIT_EXTRA, EXIT_INCONSISTENT, EXIT_INVALID, EXIT_OK, EXIT_UNSAFE, main
from tests.fuzz_files import OBJECT_SCENARIOS, SCENARIOS, SCENES, TASKS, broken_file, copy_tree
from tests.fuzz_support import NASTY_STRINGS

ROOT = Path(__file__).resolve().parents[1]
#: what a run on bad input may end with: 70 (internal error) and 130 are never expected
ALLOWED = {EXIT_OK, EXIT_UNSAFE, EXIT_INVALID, EXIT_INCONSISTENT, EXIT_EXTRA}
#: a run that takes longer than this is stopped and reported as a hang
WATCHDOG_S = 60.0
#: planning time limit forced onto every fuzzed ``plan``
PLAN_TIME_S = "0.05"

CLI = settings(
    max_examples=50,
    deadline=20_000,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)


# ---------------------------------------------------------------- harness
class Hang(BaseException):
    """Raised by the watchdog; not an Exception, so the CLI's handlers cannot swallow it."""


@contextlib.contextmanager
def watchdog(seconds: float = WATCHDOG_S):
    """Stop Python code after ``seconds``; kill the process (with tracebacks) at twice that."""

    def stop(signum, frame):
        raise Hang(f"still running after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, stop)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    faulthandler.dump_traceback_later(2 * seconds, exit=True)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        faulthandler.cancel_dump_traceback_later()
        signal.signal(signal.SIGALRM, previous)


@contextlib.contextmanager
def working_directory(path: Path):
    before = Path.cwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(before)


def run_cli(argv: list[str], cwd: Path) -> tuple[int, str, str]:
    """``safeplan ARGV`` in-process: (exit code, stdout, stderr); argparse's exits included."""
    out, err = io.StringIO(), io.StringIO()
    with (
        working_directory(cwd),
        watchdog(),
        warnings.catch_warnings(),
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
    ):
        warnings.simplefilter("ignore")
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: usage errors (2) and --help (0)
            code = exc.code if isinstance(exc.code, int) else EXIT_INVALID
    return code, out.getvalue(), err.getvalue()


def strict_json(text: str):
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def _note(what: str) -> None:
    if currently_in_test_context():  # the statistics of --hypothesis-show-statistics
        event(what)


#: stderr lines that say what a long step is doing: a mesh's convex decomposition (not
#: yet in the cache) and the planning kernels' one-off compilation
PROGRESS = ("decomposing ", "safeplan: compiling the planning kernels")


def assert_clean_exit(argv: list[str], code: int, out: str, err: str) -> None:
    """The documented contract for a run on bad input (module docstring)."""
    shown = f"safeplan {' '.join(argv)!r} -> {code}\nstderr: {err[-2000:]}"
    assert code in ALLOWED, shown
    assert "Traceback" not in err, shown
    lines = [
        line
        for line in err.splitlines()
        if not line.startswith("warning:") and not line.startswith(PROGRESS)
    ]
    if err.startswith("usage:"):  # argparse: usage lines, then one "PROG: error:" line
        assert code == EXIT_INVALID and len(lines) <= 20, shown
        assert lines[-1].startswith("safeplan"), shown
        _note("usage error")
        return
    errors = [line for line in lines if line.startswith("error:")]
    assert len(lines) == len(errors) <= 1, shown
    numbers_only = argv[:1] in (["bounds"], ["margin"])  # outputs that print no names
    if numbers_only:
        assert not re.search(r"\bnan\b", out, re.I), shown
    if code >= EXIT_INVALID and not (code == EXIT_OK and "--help" in argv):
        assert len(errors) == 1 and len(errors[0]) > len("error: "), shown
    if code in (EXIT_OK, EXIT_UNSAFE) and out.lstrip().startswith(("{", "[")):
        doc = strict_json(out)  # JSON output never holds NaN or Infinity literals
        assert not (numbers_only and '"NaN"' in json.dumps(doc)), shown  # nor "NaN" strings
    _note(f"exit {code}")


@pytest.fixture(scope="module")
def tree(tmp_path_factory) -> Path:
    """A copy of the shipped data (relative references resolve) and ``out/`` to write in."""
    root = copy_tree(tmp_path_factory.mktemp("fuzz_cli"))
    (root / "out").mkdir()
    return root


def _fuzz(tree: Path, argv: list[str]) -> tuple[int, str, str]:
    code, out, err = run_cli(argv, tree / "out")
    assert_clean_exit(argv, code, out, err)
    return code, out, err


def _broken(tree, originals):
    return broken_file(originals, tree, intact=True)


# ---------------------------------------------------------------- broken files
_METHOD = st.sampled_from([[], ["--method", "first-order"], ["--method", "rigorous"]])


@CLI
@given(data=st.data(), options=_METHOD, as_json=st.booleans())
def test_fuzz_bounds_on_broken_scenarios(tree, data, options, as_json):
    path = data.draw(_broken(tree, SCENARIOS))
    extra = data.draw(st.sampled_from([[], ["--chart", "euler_zyz"], ["--nominal", "appendix3"]]))
    _fuzz(tree, ["bounds", str(path), *options, *extra, *(["--json"] if as_json else [])])


@settings(CLI, max_examples=30)
@given(data=st.data(), options=_METHOD, as_json=st.booleans())
def test_fuzz_margin_on_broken_scenarios(tree, data, options, as_json):
    path = data.draw(_broken(tree, OBJECT_SCENARIOS))
    extra = data.draw(st.sampled_from([[], ["--support", "lp"], ["--direction", "0", "0", "1"]]))
    _fuzz(tree, ["margin", str(path), *options, *extra, *(["--json"] if as_json else [])])


@settings(CLI, max_examples=30)
@given(data=st.data(), options=_METHOD, as_json=st.booleans())
def test_fuzz_inflate_on_broken_scenarios(tree, data, options, as_json):
    path = data.draw(_broken(tree, OBJECT_SCENARIOS))
    extra = data.draw(
        st.sampled_from(
            [
                ["--out", "hull.stl"],
                ["--mode", "padding", "--out", "hull.obj", "--pieces"],
                ["--moveit", "tool0", "attached.yaml", "--touch", "finger"],
                ["--urdf", "tool0", "held.urdf"],
            ]
        )
    )
    _fuzz(tree, ["inflate", str(path), *options, *extra, *(["--json"] if as_json else [])])


@CLI
@given(data=st.data(), options=_METHOD, as_json=st.booleans())
def test_fuzz_check_on_broken_scenarios_and_scenes(tree, data, options, as_json):
    scenario = data.draw(_broken(tree, OBJECT_SCENARIOS))
    scene = data.draw(_broken(tree, [p for p in SCENES if "tasks" not in p.parts]))
    pose = data.draw(st.sampled_from([[], ["--pose", "0", "0", "0", "0", "0", "0", "1"]]))
    argv = ["check", str(scenario), "--scene", str(scene), *options, *pose]
    _fuzz(tree, [*argv, "--package-dir", str(tree / "tests"), *(["--json"] if as_json else [])])


@settings(CLI, max_examples=25)
@given(data=st.data())
def test_fuzz_plan_on_broken_tasks(tree, data):
    task = data.draw(_broken(tree, TASKS))
    extra = data.draw(st.sampled_from([[], ["--inflation", "padding"], ["--json", "-"]]))
    _fuzz(tree, ["plan", str(task), *extra, "--time-limit", PLAN_TIME_S])


# ---------------------------------------------------------------- garbage arguments
_NUMBERS = st.one_of(
    st.integers(-(2**70), 2**70).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(
        ["0", "-0", "1", "-1", "4294967295", "4294967296", "1e400", "-1e400", "nan", "inf",
         "-inf", "1e-300", "0x10", "1_0", "1.5", "86400", "86401", "1e9", "٣", "", " "]
    ),
)  # fmt: skip


def _options() -> dict[str, list]:
    """Every command's options, from the parser itself: {command: [(flag, nargs, choices)]}."""
    from safeplan.cli import _parser

    parser = _parser()
    (sub,) = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    return {
        name: [(a.option_strings[-1], a.nargs, a.choices) for a in p._actions if a.option_strings]
        for name, p in sub.choices.items()
    }


OPTIONS = _options()
#: argument values; nothing under /proc (an output there would be written in place)
_STRINGS = [t for t in NASTY_STRINGS if not t.startswith("/proc")]


@st.composite
def garbage_argv(draw, tree: Path, command: str) -> list[str]:
    """``command`` with its options in random order, with right, wrong and missing values."""
    files = [
        str(tree / "safeplan/data/demo/contacts.json"),
        str(tree / "safeplan/data/demo/task.yaml"),
        str(tree / "safeplan/data/demo/scene.yaml"),
        str(tree / "tests/data/margins/box_scenario.json"),
        str(tree / "tests/data/margins/scene_safe.json"),
        str(tree / "tests/data/margins/rock.obj"),
        str(tree / "missing.json"),
        str(tree),
        "/dev/null",
        "-",
    ]
    value = st.one_of(_NUMBERS, st.sampled_from(files), st.sampled_from(_STRINGS))
    out_name = st.sampled_from(["plan.json", "-", "", "fig.png", str(tree / "nope" / "x")])
    argv = [command]
    if draw(st.booleans()):
        argv.append(draw(st.sampled_from(files)))  # the positional, usually right
    for _ in range(draw(st.integers(0, 5))):
        flag, nargs, choices = draw(st.sampled_from(OPTIONS[command]))
        if flag == "--help":
            continue
        argv.append(flag)
        if nargs == 0:
            continue
        count = {None: 1, "?": draw(st.integers(0, 1)), "+": draw(st.integers(1, 3))}.get(
            nargs, nargs
        )
        count = draw(st.sampled_from([count, count, 0, count + 1]))  # sometimes wrong
        for _ in range(count):
            if choices and draw(st.booleans()):
                argv.append(draw(st.sampled_from(list(choices))))
            elif flag in ("--json", "--json-out", "--png") and command in ("plan", "demo"):
                argv.append(draw(out_name))
            else:
                argv.append(draw(value))
    if draw(st.integers(0, 9)) == 0:
        argv.insert(draw(st.integers(1, len(argv))), draw(value))  # a stray token
    if command == "plan":
        argv += ["--time-limit", PLAN_TIME_S]  # last, so it wins
    return argv


@settings(CLI, max_examples=120)
@given(data=st.data(), command=st.sampled_from(["bounds", "margin", "check", "plan", "inflate"]))
def test_fuzz_garbage_arguments(tree, data, command):
    _fuzz(tree, data.draw(garbage_argv(tree, command)))


@settings(CLI, max_examples=12)
@given(data=st.data())
def test_fuzz_demo_arguments(tree, data):
    argv = data.draw(garbage_argv(tree, "demo"))
    if "--samples" not in argv:
        argv += ["--samples", data.draw(st.sampled_from(["0", "-3", "x", "1e3", "10**9"]))]
    _fuzz(tree, argv)


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["--traceback"],
        ["nope"],
        ["bounds"],
        ["bounds", "--json"],
        ["--help"],
        ["plan", "--help"],
        ["margin", "--direction", "0", "0"],
        ["check", "-", "--scene", "-"],
        ["demo", "--samples", "1000000000000"],
        ["demo", "--samples", "99999999999999999999999"],
    ],
)
def test_odd_argument_lists(tree, argv):
    _fuzz(tree, argv)


# ---------------------------------------------------------------- the real entry point
def _console() -> list[str]:
    script = Path(sys.executable).with_name("safeplan")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "from safeplan.cli import main; raise SystemExit(main())"]


def test_the_entry_point_gives_no_traceback(tmp_path):
    (tmp_path / "binary.json").write_bytes(b"\x00\xff\xfe garbage")
    (tmp_path / "deep.yaml").write_text("[" * 10_000 + "]" * 10_000)
    (tmp_path / "nan.json").write_text('{"features": [{"kind": "face", "point": [NaN, 0, 0]}]}')
    (tmp_path / "bomb.yaml").write_text(
        "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n"
        + "".join(
            f"a{i}: &a{i} [{', '.join(['*a' if i == 0 else f'*a{i - 1}'] * 10)}]\n"
            for i in range(9)
        )
    )
    runs = [
        ["bounds", "binary.json"],
        ["margin", "deep.yaml", "--json"],
        ["check", "nan.json", "--scene", "bomb.yaml"],
        ["plan", "bomb.yaml", "--seed", "0"],
        ["bounds", "--chart", "nope", "x.json"],
    ]
    for argv in runs:
        proc = subprocess.run(
            [*_console(), *argv],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
            cwd=tmp_path,
        )
        assert_clean_exit(argv, proc.returncode, proc.stdout, proc.stderr)
        assert proc.returncode == EXIT_INVALID, (argv, proc.stderr)


# ---------------------------------------------------------------- what the fuzzer found
_LONG = "a" * 300  # longer than a file name may be (ENAMETOOLONG)
_ZEROS = "[0, 0, 0, 0, 0, 0]"
_FACE = (
    '{"kind": "face", "model": {"normal": [0, 0, 1], "offset": 0.025}, "point": [0, 0, 0.025], '
    '"normal": [0, 0, 1], "bounds": {"offset": 0.001, "tilt": 0.01}}'
)
FOUND = {
    # name: (files {name: text}, argv, exit code, xfail reason or None once fixed)
    "demo-samples-huge": ({}, ["demo", "--no-png", "--samples", "1000000000"], 2, None),
    "no-command": ({}, [], 2, None),
    "argument-with-nul": ({}, ["bounds", "a\x00b"], 2, None),
    "task-scene-path-with-nul": (
        {"t.yaml": f'robot: {{builtin: arm6}}\nscene: "a\\0b"\nstart: {_ZEROS}\ngoal: {_ZEROS}\n'},
        ["plan", "t.yaml", "--time-limit", PLAN_TIME_S],
        EXIT_INVALID,
        None,
    ),
    "task-keys-of-two-types": (
        {"t.yaml": f"robot: {{builtin: arm6}}\n1: x\ny: z\nstart: {_ZEROS}\ngoal: {_ZEROS}\n"},
        ["plan", "t.yaml", "--time-limit", PLAN_TIME_S],
        EXIT_INVALID,
        None,
    ),
    "robot-keys-of-two-types": (
        {"t.yaml": f"robot: {{builtin: arm6, 1: x, y: z}}\nstart: {_ZEROS}\ngoal: {_ZEROS}\n"},
        ["plan", "t.yaml", "--time-limit", PLAN_TIME_S],
        EXIT_INVALID,
        None,
    ),
    "grasp-keys-of-two-types": (
        {
            "t.yaml": "robot: {builtin: arm6}\ngrasp: {link: tool0, 1: x, y: z}\n"
            f"start: {_ZEROS}\ngoal: {_ZEROS}\n"
        },
        ["plan", "t.yaml", "--time-limit", PLAN_TIME_S],
        EXIT_INVALID,
        None,
    ),
    "object-mesh-path-too-long": (
        {"s.json": f'{{"features": [{_FACE}], "object": {{"mesh": {{"path": "{_LONG}"}}}}}}'},
        ["bounds", "s.json"],
        EXIT_INVALID,
        None,
    ),
    "moveit-mesh-resource-too-long": (
        {
            "scene.yaml": "world:\n  collision_objects:\n    - id: m\n"
            f"      meshes: [{{resource: {_LONG}}}]\n      mesh_poses: [{{}}]\n",
            "s.json": f'{{"features": [{_FACE}], "object": {{"box": {{"size": [1, 1, 1]}}}}}}',
        },
        ["check", "s.json", "--scene", "scene.yaml"],
        EXIT_INVALID,
        None,
    ),
    "robot-urdf-path-too-long": (
        {"t.yaml": f"robot: {{urdf: {_LONG}}}\nstart: [0]\ngoal: [0]\n"},
        ["plan", "t.yaml", "--time-limit", PLAN_TIME_S],
        EXIT_INVALID,
        None,
    ),
    "single-face-solver-failure": (
        {"s.json": (ROOT / "tests/data/pose/single_face.json").read_text()},
        ["bounds", "s.json"],
        EXIT_INCONSISTENT,  # unbounded; between c01d174 and 0a0e2ed a SolverError (70)
        None,
    ),
}


_FOUND_CASES = [
    pytest.param(
        files,
        argv,
        expected,
        id=name,
        marks=[pytest.mark.xfail(strict=False, reason=reason)] if reason else [],
    )
    for name, (files, argv, expected, reason) in FOUND.items()
]


@pytest.mark.parametrize(("files", "argv", "expected"), _FOUND_CASES)
def test_what_the_fuzzer_found(tmp_path, files, argv, expected):
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    code, out, err = run_cli(argv, tmp_path)
    assert_clean_exit(argv, code, out, err)
    assert code == expected, err


@pytest.mark.parametrize(
    ("urdf", "said"),
    [
        ("obstacles: []\n", "not XML"),
        ("<mesh/>", "root element is <mesh>"),
        (
            '<robot name="r"><link/><joint name="j" type="revolute"><parent link="a"/>'
            '<child link="b"/></joint></robot>',
            "urdfdom: No name given for the link",
        ),
    ],
)
def test_a_urdf_that_is_not_xml_gives_one_line(tmp_path, urdf, said):
    (tmp_path / "robot.urdf").write_text(urdf)
    (tmp_path / "t.yaml").write_text("robot: {urdf: robot.urdf}\nstart: [0]\ngoal: [0]\n")
    proc = subprocess.run(
        [*_console(), "plan", "t.yaml"], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert proc.returncode == EXIT_INVALID
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert said in proc.stderr
