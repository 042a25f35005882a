"""The run's verdict is the exported intersection's; a failing per-size region is a warning.

The verdicts are made from validation counts written by hand: ``sbaes learn`` runs with its
stage replaced by one that returns them, so the test sees what a user sees (the printed
lines and the exit status), and ``report.md``'s verdict comes from ``report``.
"""
from __future__ import annotations

from support.export import die_document, release_from, write_run

import sbaes.stages
from sbaes.cli import main
from sbaes.io.safe_region import load_safe_region
from sbaes.learn.advice import explain
from sbaes.learn.validation import from_counts, pooled
from sbaes.planning import write_asp
from sbaes.stages import LearnResult
from sbaes.stages.report import report

# (successes, n) per size of each region's validation.
GOOD, POOR = (1990, 2000), (1798, 2000)      # lower bounds 0.990 and 0.885 against 0.9


def _run(tmp_path, small_region, intersection_small):
    doc = die_document()
    v = {size: pooled({size: from_counts(*small_region if size == "small" else GOOD, 0.9)}, 0.9)
         for size in ("small", "middle", "large")}
    sizes = {"small": intersection_small, "middle": GOOD, "large": GOOD,
             "0.0075": GOOD, "0.0125": GOOD}
    v["all"] = pooled({k: from_counts(*c, 0.9) for k, c in sizes.items()}, 0.9)
    doc["validation"] = v
    run = write_run(tmp_path, doc)
    loaded = load_safe_region(run / "safe_region.json")
    return run, loaded, LearnResult(run / "safe_region.json", run / "report.md", loaded,
                                    loaded.passed)


def _learn(run, result, monkeypatch, capsys) -> tuple[int, str, str]:
    """``sbaes learn`` on ``run``, its stage returning ``result``: exit status, stdout, stderr."""
    monkeypatch.setattr(sbaes.stages, "learn_step", lambda *args, **kwargs: result)
    code = main(["learn", "die_on_table", "--run", str(run)])
    return code, *capsys.readouterr()


def _verdict(doc) -> str:
    """The verdict line of ``report.md`` for ``doc``."""
    text = report({**doc.to_json(), "certified": True, "grid": "relevant"}, {}, {})
    return next(line for line in text.splitlines() if line.startswith("**Validation"))


def test_a_failing_size_region_warns_but_the_passing_intersection_decides(tmp_path, monkeypatch,
                                                                          capsys):
    run, doc, result = _run(tmp_path, POOR, GOOD)
    assert result.passed and result.failing_sizes == ("small",)
    code, out, err = _learn(run, result, monkeypatch, capsys)
    assert code == 0
    assert out.splitlines()[1].endswith(": passed")
    assert "warning: the per-size regions of small failed" in err and "0.885" in err
    assert _verdict(doc).startswith("**Validation: PASSED**: the exported intersection")
    assert "small failed their own validation" in _verdict(doc)
    text = write_asp([release_from(run, "die_on_table")], tmp_path / "f.lp").read_text()
    assert "safe_region_size_status(release_on,die,table,small,failed)." in text
    assert "safe_region_size_status(release_on,die,table,large,passed)." in text


def test_an_intersection_failing_at_one_size_fails_the_run(tmp_path, monkeypatch, capsys):
    run, doc, result = _run(tmp_path, GOOD, POOR)
    assert not result.passed and result.failing_sizes == ()
    code, out, err = _learn(run, result, monkeypatch, capsys)
    assert code == 1
    assert out.splitlines()[1].endswith(": FAILED")
    assert "validation FAILED for the intersection" in err
    assert _verdict(doc).startswith("**Validation: FAILED** for all")


def test_a_run_that_validates_only_its_one_region_has_no_per_size_verdict(tmp_path, monkeypatch,
                                                                          capsys):
    """A continuous-size run validates one region, ``all``, over the whole range."""
    doc = die_document()
    doc["validation"] = {"all": pooled({k: from_counts(*GOOD, 0.9) for k in
                                        ("small", "middle", "large", "range")}, 0.9)}
    run = write_run(tmp_path, doc)
    loaded = load_safe_region(run / "safe_region.json")
    result = LearnResult(run / "safe_region.json", run / "report.md", loaded, loaded.passed)
    assert result.passed and result.failing_sizes == ()
    code, _, err = _learn(run, result, monkeypatch, capsys)
    assert code == 0 and "warning" not in err
    text = write_asp([release_from(run, "die_on_table")], tmp_path / "f.lp").read_text()
    assert "safe_region_size_status" not in text


def test_why_a_failing_intersection_names_its_weakest_size_not_the_pooled_bound(tmp_path):
    """Pooled over six sizes the bound can pass while one size fails: the reason must
    quote a bound that is really below the threshold, and where."""
    doc = load_safe_region(write_run(tmp_path, die_document()) / "safe_region.json")
    weak = pooled({"small": from_counts(*GOOD, 0.9), "middle": from_counts(29, 30, 0.9),
                   "0.0075": from_counts(*GOOD, 0.9)}, 0.9)
    assert weak["wilson95"][0] >= 0.9 and not weak["passed"]
    lines = explain(doc.regions, {s: weak for s in ("small", "middle", "large", "all")}, {},
                    0.9, ())
    assert lines == [f"all (the intersection) failed validation: Wilson 95% lower bound "
                     f"{weak['by_size']['middle']['wilson95'][0]:.3f} < 0.9 at size middle "
                     "(every size, held-out and random ones included, must pass); more samples "
                     "give finer cells."]
