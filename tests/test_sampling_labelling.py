"""label_run's arguments, its summary, and the progress bar."""
from __future__ import annotations

import io

import pytest
from support.sampling import LIMITS, LIMITS_BY_SIZE, run

from sbaes.errors import SbaesValueError
from sbaes.sampling import Progress, SizeTally, summary_line


def test_summary_counts_and_line(tmp_path):
    summary = run(tmp_path, limits_by_size={"small": LIMITS, "large": LIMITS})
    assert list(summary.sizes) == ["small", "large"]
    assert summary.new == summary.sizes
    assert summary.new_releases == 2000 and summary.chunks_labelled == 8
    small = summary.sizes["small"]
    line = summary.line()
    assert line.startswith("labelled 2000 releases in ")
    assert f"small 1000 ({small.successes} successes, {small.timeouts} timeouts)" in line
    assert "middle" not in line
    assert str(summary) == line


def test_pathological_limits_are_refused_before_anything_is_written(tmp_path):
    bad = {**LIMITS_BY_SIZE, "middle": dict(LIMITS, z=(1.2, 0.75))}
    with pytest.raises(SbaesValueError, match=r"limit of 'z' must have lo <= hi\. Got \(1\.2, 0\.75\)"):
        run(tmp_path, limits_by_size=bad)
    assert not (tmp_path / "samples").exists()


@pytest.mark.parametrize("overrides, match", [
    (dict(limits_by_size={"huge": LIMITS}), "size must be one of"),
    (dict(limits_by_size={}), "must name at least one size"),
    (dict(samples=-1), "'samples_per_size' parameter of label_run must be an int >= 0"),
    (dict(chunk_size=0), "'chunk_size' parameter of label_run must be an int >= 1"),
    (dict(seed=-3), "'seed' parameter of label_run must be an int >= 0"),
    (dict(run_id=""), "'run_id' parameter of label_run must be a non-empty str"),
    (dict(config_for_hash={"scene": object()}), "Got object at 'scene'"),
])
def test_bad_arguments(tmp_path, overrides, match):
    with pytest.raises(SbaesValueError, match=match):
        run(tmp_path, **overrides)


def test_progress_is_silent_off_a_terminal():
    out = io.StringIO()
    with Progress(100, file=out) as bar:
        bar.update(50, 10)
    assert out.getvalue() == ""


def test_progress_shows_rate_when_enabled():
    out = io.StringIO()
    with Progress(100, file=out, enabled=True) as bar:
        bar.update(60, 30)
    text = out.getvalue()
    assert "60.0/100" in text and "releases/s" in text and "success 50.0%" in text


def test_summary_line_when_nothing_to_do():
    line = summary_line({"small": SizeTally(rows=10, successes=4, timeouts=1, diverged=2)},
                        new_releases=0, wall_time=0.01, nothing_to_do=True)
    assert line == "already complete: nothing to do; small 10 (4 successes, 1 timeouts, 2 diverged)"
