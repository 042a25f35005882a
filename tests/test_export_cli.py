"""The export verb: writes the files, warns on a failed region, one-line errors."""
from __future__ import annotations

from pathlib import Path

from support.export import die_document, write_run

from sbaes.cli import main

FILES = ["safe_region.lp", "pddl/numeric_domain.pddl", "pddl/numeric_box_domain.pddl",
         "pddl/numeric_problem.pddl", "pddl/classical_domain.pddl", "pddl/classical_problem.pddl",
         "pddl/stream.pddl", "pddl/poses.json"]


def test_export_writes_and_prints_every_file(tmp_path, capsys):
    run = write_run(tmp_path / "run", die_document())
    assert main(["export", "die_on_table", "--run", str(run)]) == 0
    out, err = capsys.readouterr()
    assert [Path(line) for line in out.splitlines()] == [run / f for f in FILES]
    assert all((run / f).stat().st_size > 0 for f in FILES)
    assert err == ""


def test_failed_region_warns_but_exports(tmp_path, capsys):
    run = write_run(tmp_path / "run", die_document(passed=False))
    assert main(["export", "die_on_table", "--run", str(run)]) == 0
    out, err = capsys.readouterr()
    assert len(out.splitlines()) == len(FILES)
    assert err.count("\n") == 1 and "warning" in err and "failed validation" in err
    assert "FAILED validation" in (run / "pddl" / "classical_domain.pddl").read_text()


def test_missing_or_corrupt_region_is_one_line_exit_2(tmp_path, capsys):
    assert main(["export", "die_on_table", "--run", str(tmp_path / "none")]) == 2
    _, err = capsys.readouterr()
    assert err.count("\n") == 1 and "safe_region.json" in err and "run 'sbaes learn'" in err
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "safe_region.json").write_text('{"format": "sbaes.safe_region/1",\n  oops')
    assert main(["export", "die_on_table", "--run", str(tmp_path / "bad")]) == 2
    _, err = capsys.readouterr()
    assert err.count("\n") == 1 and "safe_region.json:2" in err and "corrupt JSON" in err
    assert not (tmp_path / "bad" / "safe_region.lp").exists()
