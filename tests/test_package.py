"""Package hygiene: the public names resolve, the layers hold, importing safeplan stays light."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import safeplan

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(
    ["safeplan"]
    + [m.name for m in pkgutil.walk_packages(safeplan.__path__, "safeplan.") if m.ispkg]
)
#: modules that stand at the top like a package root (the public entry points)
ROOT_MODULES = ["safeplan.errors", "safeplan.pipeline", "safeplan.tolerances"]
#: packages whose roots export nothing yet (the evaluation campaigns are used by module)
WITHOUT_ALL = {"safeplan.evaluation"}


def _submodules(package: str) -> list[str]:
    mod = importlib.import_module(package)
    return [m.name for m in pkgutil.iter_modules(mod.__path__)]


@pytest.mark.parametrize("name", PACKAGES + ROOT_MODULES)
def test_every_name_in_all_resolves(name):
    mod = importlib.import_module(name)
    if name in WITHOUT_ALL:
        return
    assert hasattr(mod, "__all__"), f"{name} has no __all__"
    assert len(set(mod.__all__)) == len(mod.__all__), f"{name}.__all__ lists a name twice"
    for attr in mod.__all__:
        assert getattr(mod, attr) is not None, f"{name}.{attr}"


@pytest.mark.parametrize("name", PACKAGES)
def test_no_submodule_is_hidden_by_a_package_attribute(name):
    # ``safeplan.margins.margin`` was once a function hiding the module of that name
    mod = importlib.import_module(name)
    for sub in _submodules(name):
        module = importlib.import_module(f"{name}.{sub}")
        assert getattr(mod, sub) is module, f"{name}.{sub} is not the module {module.__name__}"


def _safeplan_imports(path: Path) -> list[str]:
    """Every ``safeplan...`` module a file imports (lazy imports inside functions too)."""
    tree = ast.parse(path.read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append(node.module)
        elif isinstance(node, ast.Import):
            out.extend(a.name for a in node.names)
    return [m for m in out if m == "safeplan" or m.startswith("safeplan.")]


#: what each stage may import besides errors, tolerances, _lazy, io.files / io.values / io.yaml_
#: (docs/architecture.md, "Who imports whom")
MAY_IMPORT = {
    "adapters": set(),
    "geometry": {"adapters"},
    "pose": {"adapters", "geometry"},
    "margins": {"adapters", "geometry", "pose"},
    "collision": {"adapters", "geometry", "pose", "margins", "io.moveit", "io.scenario"},
    "planning": {"adapters", "geometry"},
    # the views read every stage's results, never the CLI or the evaluation
    "view": {
        "adapters",
        "geometry",
        "pose",
        "margins",
        "collision",
        "planning",
        "pipeline",
        "io",
        "io.task",
        "io.scenario",
        "io.moveit",
    },
}
_LEAVES = {"errors", "tolerances", "_lazy", "io.files", "io.values", "io.yaml_"}
#: the geometry stage's shape values, which adapters may build (Pinocchio's link shapes)
#: or read (FCL); nothing else of a stage
SHAPE_MODULES = {
    "safeplan.geometry.shapes",
    "safeplan.geometry.primitives",
    "safeplan.geometry.meshes",
}


def _stage_of(module: str) -> str:
    parts = module.split(".")[1:]
    if not parts:
        return ""
    if parts[0] == "io" and len(parts) > 1:
        return f"io.{parts[1]}"
    return parts[0]


@pytest.mark.parametrize("stage", sorted(MAY_IMPORT))
def test_a_stage_imports_only_earlier_stages(stage):
    allowed = MAY_IMPORT[stage] | _LEAVES | {stage}
    bad = []
    for path in sorted((ROOT / "safeplan" / stage).rglob("*.py")):
        for module in _safeplan_imports(path):
            if stage == "adapters" and module in SHAPE_MODULES:
                continue
            if _stage_of(module) not in allowed:
                bad.append(f"{path.relative_to(ROOT)} imports {module}")
    assert not bad, "\n".join(bad)


#: third-party libraries whose APIs live in safeplan/adapters/ only (docs/architecture.md)
ADAPTED = (
    "fcl", "trimesh", "coacd", "pinocchio", "ompl", "highspy", "meshcat", "umsgpack", "numba",
)  # fmt: skip


def _third_party_imports(path: Path) -> list[str]:
    """Top-level names of every module a file imports (lazy imports inside functions too)."""
    tree = ast.parse(path.read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append(node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            out.extend(a.name.split(".")[0] for a in node.names)
    return out


def test_backends_are_imported_only_by_the_adapters():
    adapters = ROOT / "safeplan" / "adapters"
    bad = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in sorted((ROOT / "safeplan").rglob("*.py"))
        if adapters not in path.parents
        for name in _third_party_imports(path)
        if name in ADAPTED
    ]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("path", sorted((ROOT / "examples").glob("*.py")), ids=lambda p: p.name)
def test_examples_import_only_package_roots(path):
    roots = set(PACKAGES) | set(ROOT_MODULES)
    bad = [m for m in _safeplan_imports(path) if m not in roots]
    assert not bad, f"{path.name} imports {bad}; use the package roots"


def test_import_safeplan_does_not_import_heavy_backends():
    code = (
        "import sys, safeplan; "
        "mods = ('fcl', 'ompl', 'pinocchio', 'trimesh', 'highspy', 'meshcat'); "
        "heavy = [m for m in mods if m in sys.modules]; "
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
