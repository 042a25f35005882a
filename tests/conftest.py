"""Shared example worlds and helpers for the test suite."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from sbaes.io.experiments import PROJECT_ROOT, load_setup

EXPERIMENTS = ("die_on_table", "die_on_inclined_table", "pencil_into_box", "can_on_table",
               "pencil_into_full_box")


@pytest.fixture(scope="session")
def setups():
    return {name: load_setup(name) for name in EXPERIMENTS}


@pytest.fixture()
def project_copy(tmp_path: Path) -> Path:
    """A writable copy of domain/, operators/ and simulations/ to break on purpose."""
    for folder in ("domain", "operators", "simulations"):
        shutil.copytree(PROJECT_ROOT / folder, tmp_path / folder)
    return tmp_path
