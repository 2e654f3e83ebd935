"""Shared fixtures."""

from __future__ import annotations

import os
import shutil

import pytest

IN_CI = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


@pytest.fixture(scope="session")
def ccx():
    """Path of ccx (session-wide, so module fixtures may run ccx); skip when missing locally,
    fail when missing in CI (CI installs it)."""
    path = shutil.which(os.environ.get("CCX", "ccx"))
    if path is None:
        if IN_CI:
            pytest.fail("ccx (calculix-ccx) is not installed in CI: CalculiX tests must run")
        pytest.skip("ccx not installed (apt-get install calculix-ccx)")
    return path


@pytest.fixture(autouse=True)
def _fresh_crush_memo():
    """Each test starts without the crushes of earlier tests (pdemesh.container.crushmemo):
    a test that patches the crush must see its patch, not an earlier test's result."""
    from pdemesh.container import crushmemo

    crushmemo.clear()
    yield
    crushmemo.clear()
