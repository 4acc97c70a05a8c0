"""Test-session settings: the decomposition cache lives in a temporary folder.

Tests (and the CLI processes they start, which inherit the environment) never read
or write the user's ``~/.cache/safeplan``. The planning kernels are compiled once,
first, for this checkout and for the installed ``safeplan`` command, so that no test
(and no child process with a timeout) pays for the compilation.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from safeplan.geometry.decomp_cache import ENV_VAR


@pytest.fixture(autouse=True, scope="session")
def _private_decomposition_cache(tmp_path_factory):
    old = os.environ.get(ENV_VAR)
    os.environ[ENV_VAR] = str(tmp_path_factory.mktemp("safeplan-cache"))
    yield
    if old is None:
        os.environ.pop(ENV_VAR, None)
    else:
        os.environ[ENV_VAR] = old


@pytest.fixture(autouse=True, scope="session")
def _compiled_kernels():
    from safeplan.adapters import numba_

    if not numba_.available():
        yield
        return
    from safeplan.planning import SafetyChecker
    from tests.planning_helpers import arm6, table_scene

    SafetyChecker(arm6(), table_scene())  # compiles (or loads) the kernels of this checkout
    console = Path(sys.executable).with_name("safeplan")
    if console.exists():  # the installed package has its own compiled copies
        task = Path(__file__).resolve().parents[1] / "safeplan" / "data" / "demo" / "task.yaml"
        subprocess.run(
            [str(console), "check", str(task), "--at", "start"],
            capture_output=True,
            timeout=1800,
            check=False,
        )
    yield
