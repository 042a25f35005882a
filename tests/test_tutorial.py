"""docs/tutorial.md, executed: every block in order, in a copy of the project.

The copy is the project as shipped, whatever the checkout holds: a reader who followed
the tutorial in the checkout has the marker in domain/objects.yaml, lay_down.pddl,
marker_on_table.yaml and runs/marker there already, and the test must neither trip over
them nor touch them.
"""
from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest

from sbaes.cli import main
from sbaes.io.experiments import PROJECT_ROOT

BLOCK = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```", re.S | re.M)


def _blocks():
    text = (PROJECT_ROOT / "docs" / "tutorial.md").read_text()
    return [(kind, info.split(), body) for kind, info, body in BLOCK.findall(text)]


def _as_shipped(project: Path) -> None:
    """Undo in the copy what the tutorial adds, if the checkout has it already."""
    for _, info, body in _blocks():
        if info[:1] == ["append"]:
            path = project / info[1]
            path.write_text(path.read_text().replace(body, ""))
        elif info[:1] == ["file"]:
            (project / info[1]).unlink(missing_ok=True)


def test_tutorial_blocks_are_what_the_test_knows():
    kinds = [(kind, info[:1]) for kind, info, _ in _blocks()]
    assert kinds == [("yaml", ["append"]), ("pddl", ["file"]), ("yaml", ["file"]), ("sh", []),
                     ("text", []), ("sh", []), ("sh", [])]


@pytest.mark.slow
def test_tutorial_runs(project_copy, monkeypatch, capsys):
    _as_shipped(project_copy)
    assert not (project_copy / "runs").exists()
    monkeypatch.chdir(project_copy)
    outputs = []
    for kind, info, body in _blocks():
        if info[:1] == ["append"]:
            with open(project_copy / info[1], "a") as fh:
                fh.write(body)
        elif info[:1] == ["file"]:
            (project_copy / info[1]).write_text(body)
        elif kind == "sh":
            for line in body.strip().splitlines():
                argv = shlex.split(line)
                assert argv[0] == "sbaes"
                code = main(argv[1:])
                out, err = capsys.readouterr()
                outputs.append(out)
                # With 400 samples per size the region is empty on purpose: run exits 1.
                want = 1 if argv[1] == "run" else 0
                assert code == want, f"{line}: exit status {code}, not {want}\n{out}{err}"
    described = json.loads(outputs[0])
    assert {"lying(marker)", "on(marker,table)", "at_rest(marker)"} <= set(described["end"])
    assert "success requires" in outputs[1] and "lying(marker)" in outputs[1]
    run = Path(project_copy / "runs" / "marker")
    doc = json.loads((run / "safe_region.json").read_text())
    assert doc["experiment"] == "marker_on_table" and doc["object"] == "marker"
    assert doc["samples"] == {"small": 400, "middle": 400, "large": 400}
    # As the tutorial says: empty, failed, and report.md says why and what to do.
    assert doc["regions"]["all"]["boxes"] == [] and not doc["validation"]["all"]["passed"]
    report = (run / "report.md").read_text()
    assert "400 samples per size give 2 bins on each of" in report and "--samples" in report
