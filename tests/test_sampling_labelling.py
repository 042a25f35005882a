"""label_run's arguments, its summary, and the progress bar."""
from __future__ import annotations

import io

import pytest
from support.sampling import LIMITS, LIMITS_BY_SIZE, run

from sbaes.errors import SbaesValueError
from sbaes.sampling import Progress, SizeTally, summary_line
from sbaes.sampling.progress import endings_legend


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
    (dict(samples=-1), "'budget' parameter of label_run must be an int >= 0"),
    (dict(chunk_size=0), "'chunk_size' parameter of label_run must be an int >= 1"),
    (dict(seed=-3), "'seed' parameter of label_run must be an int >= 0"),
    (dict(run_id=""), "'run_id' parameter of label_run must be a non-empty str"),
    (dict(config_for_hash={"scene": object()}), "Got object at 'scene'"),
])
def test_bad_arguments(tmp_path, overrides, match):
    with pytest.raises(SbaesValueError, match=match):
        run(tmp_path, **overrides)


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_progress_off_a_terminal_prints_an_estimate_then_periodic_lines():
    out, clock = io.StringIO(), _Clock()
    with Progress(1000, file=out, interval=30, clock=clock) as bar:
        clock.now = 3.0
        bar.update(100, 50)            # first chunk, after 2 s of start-up: no estimate yet
        clock.now = 3.5
        bar.update(50, 25)             # half a second of steady rate: still too little
        clock.now = 5.0
        bar.update(150, 75)            # 200 in 2 s since the first: the estimate, 7 s
        clock.now = 10.0
        bar.update(100, 50)            # within the interval: quiet
        clock.now = 40.0
        bar.update(100, 50)            # past it: a line
        clock.now = 80.0
        bar.update(500, 250)           # done: the summary line follows elsewhere
    lines = out.getvalue().splitlines()
    # From the start the estimate would be 5 s / 300 x 700 = 12 s: the start-up counted in.
    assert lines == ["labelling: 300 of 1,000 releases took 5.0 s; about 7.0 s left",
                     "labelling: 500/1,000 releases (50%), 12 releases/s, success 50.0%, "
                     "about 46 s left"]


def test_progress_estimate_counts_no_start_up_in_the_rate():
    out, clock = io.StringIO(), _Clock()
    with Progress(10_000, file=out, clock=clock) as bar:
        clock.now = 4.0                # 3 s of start-up, then 1 s per 500 releases
        bar.update(500)
        for k in range(1, 4):
            clock.now = 4.0 + k
            bar.update(500)
    assert out.getvalue().splitlines() == [
        "labelling: 1,000 of 10,000 releases took 5.0 s; about 18 s left"]


def test_progress_disabled_prints_nothing():
    out = io.StringIO()
    with Progress(100, file=out, enabled=False) as bar:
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


def test_summary_shows_overlap_and_the_legend_explains_skipped():
    sizes = {"small": SizeTally(rows=10, successes=4, skipped=1, overlap=3)}
    line = summary_line(sizes, new_releases=10, wall_time=1.0, nothing_to_do=False)
    assert "small 10 (4 successes, 0 timeouts, 1 skipped, 3 overlap)" in line
    legend = endings_legend(sizes)
    assert "skipped: fell past every body" in legend and "overlap: started inside another body" in legend
    assert "timeouts" not in legend and endings_legend({"small": SizeTally(rows=4, successes=4)}) == ""


def test_progress_in_stages_estimates_each_stage_from_what_it_needs():
    out, clock = io.StringIO(), _Clock()
    with Progress(0, file=out, interval=30, clock=clock) as bar:
        bar.set_total(400, " (a first look)")
        for t in (1.0, 2.0, 3.0):
            clock.now = t
            bar.update(100)
        clock.now = 4.0
        bar.update(100)
        bar.set_total(800)             # the look left something undecided: 400 more
        for t in (5.0, 6.0, 7.0):
            clock.now = t
            bar.update(100)
    assert out.getvalue().splitlines() == [
        "labelling: 200 of 400 releases (a first look) took 2.0 s; about 2.0 s left",
        "labelling: 600 of 800 releases took 6.0 s; about 2.0 s left"]
