"""docs/tutorial.md, executed: every block in order, in a copy of the project."""
from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

from sbaes.cli import main
from sbaes.io.experiments import PROJECT_ROOT

BLOCK = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```", re.S | re.M)


def _blocks():
    text = (PROJECT_ROOT / "docs" / "tutorial.md").read_text()
    return [(kind, info.split(), body) for kind, info, body in BLOCK.findall(text)]


def test_tutorial_blocks_are_what_the_test_knows():
    kinds = [(kind, info[:1]) for kind, info, _ in _blocks()]
    assert kinds == [("yaml", ["append"]), ("pddl", ["file"]), ("yaml", ["file"]), ("sh", []),
                     ("text", []), ("sh", []), ("sh", [])]


def test_tutorial_runs(project_copy, monkeypatch, capsys):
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
                outputs.append(capsys.readouterr().out)
                assert code in ((0, 1) if argv[1] == "run" else (0,)), line
    described = json.loads(outputs[0])
    assert {"lying(marker)", "on(marker,table)", "at_rest(marker)"} <= set(described["end"])
    assert "success requires" in outputs[1] and "lying(marker)" in outputs[1]
    run = Path(project_copy / "runs" / "marker")
    doc = json.loads((run / "safe_region.json").read_text())
    assert doc["experiment"] == "marker_on_table" and doc["object"] == "marker"
    assert doc["samples"] == {"small": 400, "middle": 400, "large": 400}
    if not doc["validation"]["all"]["passed"]:      # as the tutorial says: why, and what to do
        report = (run / "report.md").read_text()
        assert "400 samples per size give" in report and "--samples" in report
