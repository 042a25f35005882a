"""Helpers shared by the hostile-input tests."""
from __future__ import annotations

from pathlib import Path

import pytest

from sbaes.errors import InputError
from sbaes.io.experiments import load_setup


def edit(path: Path, old: str, new: str) -> Path:
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new, 1))
    return path


def append(path: Path, text: str) -> Path:
    path.write_text(path.read_text() + text)
    return path


def refused(project: Path, *, experiment: str = "die_on_table", match: str) -> InputError:
    """Loading the experiment fails with one ``InputError`` matching ``match``."""
    with pytest.raises(InputError, match=match) as info:
        load_setup(project / "simulations" / f"{experiment}.yaml")
    assert "\n" not in str(info.value)
    return info.value
