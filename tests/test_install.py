"""A lean core: every extra brings one thing, the README says which, make test installs them all."""
from __future__ import annotations

import re
import sys


import pytest

from sbaes.cli import main
from sbaes.io.experiments import PROJECT_ROOT

tomllib = pytest.importorskip("tomllib")

HEAVY = ("matplotlib", "ray", "unified-planning", "up-enhsp", "pytest")


def _project():
    return tomllib.loads((PROJECT_ROOT / "pyproject.toml").read_text())["project"]


def test_the_core_leaves_figures_clusters_planners_and_tests_to_extras():
    core = " ".join(_project()["dependencies"])
    assert not [name for name in HEAVY if name in core]
    extras = _project()["optional-dependencies"]
    assert {"plot", "ray", "planning", "dev"} <= set(extras)


def test_the_readme_names_every_extra_and_make_test_installs_them():
    extras = set(_project()["optional-dependencies"]) - {"all"}
    readme = (PROJECT_ROOT / "README.md").read_text()
    for extra in extras:
        assert f"`{extra}`" in readme, extra
    makefile = (PROJECT_ROOT / "Makefile").read_text()
    test_extras = re.search(r"^TEST_EXTRAS \?= (\S+)$", makefile, re.M).group(1).split(",")
    assert set(test_extras) == extras


def test_plot_without_the_plot_extra_is_one_clear_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)      # import matplotlib fails
    assert main(["plot", "die_on_table", "--run", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'sbaes[plot]'" in err
