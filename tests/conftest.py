"""Test-session settings: the decomposition cache lives in a temporary folder.

Tests (and the CLI processes they start, which inherit the environment) never read
or write the user's ``~/.cache/safeplan``.
"""

from __future__ import annotations

import os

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
