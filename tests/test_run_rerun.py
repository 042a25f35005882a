"""``sbaes run`` twice does nothing the second time and says so; an empty region says why."""
from __future__ import annotations

import pytest

from sbaes.cli import main

SMALL = ["--samples", "60", "--validation-samples", "20", "--workers", "1", "--points", "500"]


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    import contextlib
    import io
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["run", "die_on_table", *SMALL, "--run", str(run)])
    return run, code, out.getvalue(), err.getvalue()


def _outputs(run):
    names = ["safe_region.json", "report.md", "safe_region.lp", "figures/safe_region.png",
             "figures/scene.png"]
    return {n: (run / n).read_bytes() for n in names}


def test_an_empty_region_says_why_and_how_many_samples_would_help(first_run):
    run, code, out, err = first_run
    assert code == 1
    assert "nan" not in out and "over 0 releases" not in out
    assert "is empty" in out
    assert "60 samples per size give 2 bins" in err and "--samples" in err
    report = (run / "report.md").read_text()
    assert "## Why, and what to do" in report and "2 bins" in report


def test_the_report_has_boxes_limits_seed_and_units(first_run):
    run, *_ = first_run
    report = (run / "report.md").read_text()
    assert "samples labelled with seed 0" in report and "validation draws with seed 0" in report
    assert "## Limits of the releasing state" in report and "| common |" in report
    assert "## Boxes" in report and "**all**" in report
    assert "7.5 mm (held out)" in report and "small (5 mm)" in report


@pytest.mark.slow
def test_a_complete_run_does_nothing_the_second_time_and_force_redoes_it(first_run, capsys):
    run, *_ = first_run
    before = _outputs(run)
    mtimes = {n: (run / n).stat().st_mtime_ns for n in before}
    assert main(["run", "die_on_table", *SMALL, "--run", str(run)]) == 1   # still failing
    out = capsys.readouterr().out
    assert "already complete: nothing to do" in out and "kept" in out
    assert {n: (run / n).stat().st_mtime_ns for n in before} == mtimes
    # Another learning option relearns; the exports follow the new region.
    assert main(["run", "die_on_table", *SMALL, "--threshold", "0.5", "--run", str(run)]) in (0, 1)
    out = capsys.readouterr().out
    assert "learn: samples and options unchanged" not in out and "nothing to do (" not in out
    assert (run / "safe_region.json").read_bytes() != before["safe_region.json"]
    assert main(["run", "die_on_table", *SMALL, "--threshold", "0.5", "--run", str(run),
                 "--force"]) in (0, 1)
    out = capsys.readouterr().out
    assert "kept" not in out.split("\n", 2)[2]


def test_a_hand_edited_output_is_made_again(first_run, capsys):
    run, *_ = first_run
    main(["run", "die_on_table", *SMALL, "--run", str(run)])
    capsys.readouterr()
    (run / "safe_region.lp").write_text("% edited\n")
    main(["run", "die_on_table", *SMALL, "--run", str(run)])
    out = capsys.readouterr().out
    assert "  exported for planners" in out and "unchanged, kept the figures" in out
    assert (run / "safe_region.lp").read_text() != "% edited\n"
