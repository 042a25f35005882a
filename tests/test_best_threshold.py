"""The best threshold the labels allow: found on the learner's own statistics, per size and
for the intersection, and ``--threshold best`` learns (and says it learned) at it."""
from __future__ import annotations

import json

import numpy as np
import pytest

from sbaes.cli import main
from sbaes.errors import SbaesValueError
from sbaes.learn.best_threshold import GRID, adaptive_search, find_hist_search, highest
from sbaes.learn.findhist import FindHist
from sbaes.learn.safe_space import find_safe_state_space
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.sampling import SampleStore
from sbaes.stages.learn import chunk_source
from sbaes.stages.rounds import replay
from support.analytic import AnalyticConfig
from support.sampling import LIMITS_BY_SIZE, run
from test_sampling_rounds import adaptive

PLATEAU = 0.8       # success rate inside |x|, |y| < 0.3; none outside


def _successes(store, sizes=SIZES):
    out = {}
    for size in sizes:
        X, y = store.xy(size)
        out[size] = X[y == 1]
    return out


@pytest.fixture(scope="module")
def plateau(tmp_path_factory):
    """40,000 uniform releases per size; FIND-HIST with cells of about 2,500 releases, so a
    cell's rate is within about 0.02 of the plateau."""
    run_dir = tmp_path_factory.mktemp("plateau")
    run(run_dir, samples=40_000, chunk_size=5_000, labeller_config=AnalyticConfig(rate=PLATEAU))
    store = SampleStore(run_dir)
    learner = FindHist(samples_per_bin=2_000, min_count=1_000)
    space = find_safe_state_space({s: chunk_source(store, s) for s in SIZES}, LIMITS_BY_SIZE,
                                  threshold=0.9, learner=learner)
    return store, space


def test_the_search_finds_the_plateau_of_every_size_and_of_the_intersection(plateau):
    store, space = plateau
    assert space.all.is_empty()                       # 0.9 is out of reach
    best = find_hist_search(space.learners, _successes(store))
    for size in SIZES:
        b = best.sizes[size]
        assert PLATEAU - 0.03 <= b.threshold <= PLATEAU + 0.02, (size, b)
        # The region there lies on the plateau and holds some of its successes.
        region = space.learners[size].region_at(b.threshold)
        assert all(abs(v) <= 0.3 + 1e-9 for box in region.boxes for d in ("x", "y") for v in box[d])
        assert 0 < b.recall[size] <= 1 and 0 < b.share < 0.56
    common = best.all.threshold
    assert PLATEAU - 0.03 <= common <= min(b.threshold for b in best.sizes.values())
    assert set(best.all.recall) == set(SIZES) and min(best.all.recall.values()) > 0
    # One grid step higher the intersection is empty.
    above = [l.region_at(round(common + 0.01, 2)) for l in space.learners.values()]
    assert any(r.is_empty() for r in above) or \
        not all(r.intersect(above[0]).boxes for r in above[1:])


def test_region_at_is_the_region_of_a_fit_at_that_threshold(plateau):
    store, space = plateau
    for t in (0.5, 0.75, 0.79):
        at = find_safe_state_space({s: chunk_source(store, s) for s in SIZES}, LIMITS_BY_SIZE,
                                   threshold=t, learner=FindHist(samples_per_bin=2_000, min_count=1_000))
        for size in SIZES:
            assert space.learners[size].region_at(t) == at.regions[size], (t, size)
    # refit_at learns as a fit at that threshold would, FIND-HIST's steps included.
    again = FindHist(samples_per_bin=2_000, min_count=1_000).fit_chunks(
        chunk_source(store, "small"), LIMITS_BY_SIZE["small"]).refit_at(0.79)
    assert again.region_ == at.learners["small"].region_ and again.threshold == 0.79
    assert again.history_ == at.learners["small"].history_
    with pytest.raises(SbaesValueError, match="threshold"):
        space.learners["small"].region_at(1.0)


def test_highest_scans_the_grid_from_the_top():
    assert GRID[0] == 0.99 and GRID[-1] == 0.01 and len(GRID) == 99
    assert highest(lambda t: t <= 0.42) == 0.42
    assert highest(lambda t: False) is None
    # Not assumed monotone: a gap below the top is not skipped.
    assert highest(lambda t: t in (0.3, 0.7), below=0.6) == 0.3


def test_adaptive_cells_give_a_best_threshold_below_the_plateau(tmp_path):
    adaptive(tmp_path, budget=6_000, labeller_config=AnalyticConfig(rate=PLATEAU))
    learners = replay(tmp_path)
    assert all(learners[s].region_.is_empty() for s in SIZES)     # nothing confirmed at 0.9
    uniform = {s: np.concatenate([X[y == 1] for X, y in learners[s].uniform_chunks()])
               for s in SIZES}
    best, cells = adaptive_search(learners, uniform)
    for size in SIZES:
        t = best.sizes[size].threshold
        # A cell counts by its Wilson lower bound (the rounds' z = 2.5): below the plateau.
        assert 0.6 <= t <= PLATEAU, (size, t)
        region = cells[size](t)
        assert not region.is_empty()
        # On the plateau, up to the rounds' narrowest cut (min_width: 1/64 of the 0.8 m range).
        slack = 0.8 / 64 + 1e-9
        assert all(abs(v) <= 0.3 + slack for box in region.boxes for d in ("x", "y") for v in box[d])
    assert best.all.threshold is not None and best.all.threshold <= min(
        b.threshold for b in best.sizes.values())


# -- the command line on a small physics run ---------------------------------------------

@pytest.fixture(scope="module")
def labelled(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("best_cli")
    assert main(["label", "die_on_table", "--samples", "600", "--seed", "2", "--workers", "1",
                 "--run", str(run_dir)]) == 0
    return run_dir


@pytest.mark.slow
def test_threshold_best_learns_at_the_reported_best(labelled, capsys):
    capsys.readouterr()
    code = main(["learn", "die_on_table", "--threshold", "best", "--workers", "1",
                 "--validation-samples", "100", "--run", str(labelled)])
    out = capsys.readouterr().out
    assert code in (0, 1)       # the verdict is the validation's, reported either way
    doc = json.loads((labelled / "safe_region.json").read_text())
    found = doc["best_threshold"]
    assert doc["threshold"] == found["all"]["threshold"] >= 0.5
    assert doc["regions"]["all"]["boxes"]
    assert doc["validation"]["all"]["threshold"] == doc["threshold"]
    assert f"learned at the best threshold {doc['threshold']:.2f}" in out
    report = (labelled / "report.md").read_text()
    assert f"| all (best common threshold) | {doc['threshold']:.2f} |" in report
    # A number keeps its meaning: the document of 0.9 carries no search.
    assert main(["learn", "die_on_table", "--threshold", "0.9", "--workers", "1",
                 "--validation-samples", "100", "--run", str(labelled)]) in (0, 1)
    doc = json.loads((labelled / "safe_region.json").read_text())
    assert doc["threshold"] == 0.9 and "best_threshold" not in doc


@pytest.mark.parametrize("value", ["best1", "2", "Best ", "0", "nan"])
def test_a_hostile_threshold_exits_2(value, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["learn", "die_on_table", "--threshold", value, "--run", str(tmp_path)])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "argument --threshold: expected a number in (0, 1) or 'best'" in err
    assert len(err.strip().splitlines()) == 1


def test_the_adaptive_rounds_refuse_best(tmp_path, capsys):
    code = main(["label", "die_on_table", "--strategy", "adaptive", "--threshold", "best",
                 "--samples", "100", "--run", str(tmp_path)])
    assert code == 2
    assert "learn with --threshold best" in capsys.readouterr().err


def test_boxes_confirmed_at_the_labelling_threshold_count_up_to_it(tmp_path):
    adaptive(tmp_path, budget=1_500)             # success iff |x|, |y| < 0.3: confirmed at 0.9
    learners = replay(tmp_path)
    uniform = {s: np.concatenate([X[y == 1] for X, y in learners[s].uniform_chunks()])
               for s in SIZES}
    best, cells = adaptive_search(learners, uniform)
    for size in SIZES:
        confirmed = learners[size].region_
        assert not confirmed.is_empty()
        assert best.sizes[size].threshold >= 0.9
        at = cells[size](0.9)
        points = confirmed.sample(200, np.random.default_rng(0))
        assert at.contains(points).all()
    assert best.all.threshold >= 0.9


def test_the_reader_refuses_a_best_threshold_that_is_not_the_documents(tmp_path):
    from sbaes.errors import InputError
    from sbaes.io.safe_region import SafeRegionDocument
    from support.documents import region_document

    doc = region_document()
    doc["best_threshold"] = {"source": "find-hist histogram of the uniform labels", "step": 0.01,
                             "certified": False, "sizes": {},
                             "all": {"threshold": 0.9, "share": 0.4, "recall": {}}}
    assert SafeRegionDocument.from_json(doc).learning["best_threshold"]["all"]["threshold"] == 0.9
    doc["best_threshold"]["all"]["threshold"] = 0.87
    with pytest.raises(InputError, match="best_threshold.all.threshold"):
        SafeRegionDocument.from_json(doc)
    doc["best_threshold"] = "best"
    with pytest.raises(InputError, match="best_threshold"):
        SafeRegionDocument.from_json(doc)
