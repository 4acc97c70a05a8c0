"""Package hygiene: the public names resolve and importing safeplan stays light."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

MODULES = ["safeplan", "safeplan.pose", "safeplan.errors", "safeplan.planning"]


@pytest.mark.parametrize("name", MODULES)
def test_every_name_in_all_resolves(name):
    mod = importlib.import_module(name)
    for attr in mod.__all__:
        assert getattr(mod, attr) is not None


def test_import_safeplan_does_not_import_heavy_backends():
    code = (
        "import sys, safeplan; "
        "mods = ('fcl', 'ompl', 'pinocchio', 'trimesh', 'highspy'); "
        "heavy = [m for m in mods if m in sys.modules]; "
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
