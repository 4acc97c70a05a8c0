"""Every command line, dotted Python name and import in the README, docs and examples works."""

from __future__ import annotations

import importlib
import re
import shlex
from pathlib import Path

import pytest

from safeplan.cli import main

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
#: long-running commands are run elsewhere (test_cli_plan_demo, test_end_to_end)
SLOW = ("safeplan plan", "safeplan demo")


def _code_lines() -> list[tuple[str, str]]:
    """(document, command) for every line of a code block that runs ``safeplan``."""
    out = []
    for doc in DOCS:
        in_block = False
        for line in doc.read_text().splitlines():
            if line.startswith("```"):
                in_block = not in_block
                continue
            cmd = line.split("#")[0].strip()
            if in_block and cmd.startswith("safeplan ") and not cmd.startswith(SLOW):
                out.append((doc.name, cmd))
    return out


def _dotted_names() -> list[tuple[str, str]]:
    """(document, name) for every ``safeplan.a.b`` written in backquotes."""
    out = set()
    for doc in DOCS:
        for name in re.findall(r"`(safeplan(?:\.[A-Za-z_][A-Za-z0-9_]*)+)`", doc.read_text()):
            out.add((doc.name, name))
    return sorted(out)


@pytest.mark.parametrize(("doc", "cmd"), _code_lines())
def test_documented_commands_run(doc, cmd, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    argv = shlex.split(cmd)[1:]
    code = main(argv)
    err = capsys.readouterr().err
    assert code in (0, 1), f"{doc}: `{cmd}` exited {code}: {err}"
    assert "Traceback" not in err


@pytest.mark.parametrize(("doc", "name"), _dotted_names())
def test_documented_python_names_resolve(doc, name):
    # resolved as a user writes it: attribute by attribute from the top package
    parts = name.split(".")
    obj = importlib.import_module(parts[0])
    for i, part in enumerate(parts[1:], start=1):
        if not hasattr(obj, part):
            try:
                importlib.import_module(".".join(parts[: i + 1]))
            except ImportError:
                pass
        assert hasattr(obj, part), f"{doc}: `{name}` does not resolve at {part!r}"
        obj = getattr(obj, part)


def _documented_imports() -> list[tuple[str, str, str]]:
    """(file, module, name) of every ``from safeplan... import name`` in the docs and examples."""
    files = [*DOCS, *sorted((ROOT / "examples").glob("*.py"))]
    out = set()
    pattern = re.compile(r"^\s*from (safeplan(?:\.\w+)*) import \(?([\w, \n]+)\)?", re.M)
    for f in files:
        for module, names in pattern.findall(f.read_text()):
            for name in names.replace("\n", " ").split(","):
                if name.strip():
                    out.add((f.relative_to(ROOT).as_posix(), module, name.strip().split()[0]))
    return sorted(out)


@pytest.mark.parametrize(("file", "module", "name"), _documented_imports())
def test_documented_imports_resolve(file, module, name):
    mod = importlib.import_module(module)
    assert hasattr(mod, name), f"{file}: from {module} import {name} fails"
