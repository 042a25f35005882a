"""Helpers shared by the hostile-input tests."""
from __future__ import annotations

import io
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from sbaes.cli import main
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
    """Loading the experiment fails with one ``InputError`` matching ``match``, and the
    command line says so as docs/input.md promises: exit status 2, that one line on
    stderr, nothing on stdout, no traceback."""
    simulation = project / "simulations" / f"{experiment}.yaml"
    with pytest.raises(InputError, match=match) as info:
        load_setup(simulation)
    assert "\n" not in str(info.value)
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["describe", str(simulation)])
    assert (code, out.getvalue(), err.getvalue()) == (2, "", f"sbaes: error: {info.value}\n")
    return info.value
