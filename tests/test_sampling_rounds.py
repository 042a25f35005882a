"""Adaptive rounds over the store: the same result for any executor, resume after SIGKILL, replay."""
from __future__ import annotations

import json
import signal

import numpy as np
import pytest

from sbaes.errors import SbaesValueError, StoreError
from sbaes.model.constants import SIZES
from sbaes.sampling import LocalExecutor, RayExecutor, SampleStore
from sbaes.learn.adaptive import AdaptiveOptions
from sbaes.stages.rounds import adaptive_config, adaptive_learners, label_adaptive, replay, strategy_of
from support.analytic import AnalyticConfig, analytic_labeller
from support.sampling import (LIMITS_BY_SIZE, all_rows, child_pythonpath, count_chunks,
                              kill_after_chunks, run)

BUDGET, CHUNK = 1500, 100


def adaptive(run_dir, executor=None, *, budget=BUDGET, labeller_config=None):
    executor = executor or LocalExecutor(1)
    with executor:
        return label_adaptive(run_dir, run_id="run-1", experiment="die_on_table",
                              limits_by_size=LIMITS_BY_SIZE, budget=budget, threshold=0.9, seed=7,
                              chunk_size=CHUNK,
                              labeller=analytic_labeller,
                              labeller_config=labeller_config or AnalyticConfig(),
                              config_for_hash={"labeller": "analytic"}, executor=executor,
                              progress=False)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("adaptive")
    summary, refinements = adaptive(run_dir)
    return run_dir, summary, refinements


def test_budget_rounds_and_region(reference):
    run_dir, summary, refinements = reference
    store = SampleStore(run_dir)
    assert strategy_of(store) == "adaptive" and store.config["adaptive"]["budget"] == BUDGET
    for size in SIZES:
        r = refinements[size]
        assert r.done and r.round >= 3 and r.used == store.counts()[size] <= BUDGET
        ids = store.read(size, columns=["sample_id"]).column("sample_id").to_numpy()
        assert np.array_equal(ids, np.arange(len(ids)))
        region = r.region()
        assert not region.is_empty() and set(region.dims) == {"x", "y"}
        # The analytic rule: success iff |x|, |y| < 0.3; the region stays inside it.
        assert all(abs(v) <= 0.3 + 1e-9 for b in region.boxes for d in "xy" for v in b[d])
    # Later rounds sample where the answer is open: their releases are near the edge.
    X = store.read("small")
    x = np.abs(X.column("x").to_numpy()[refinements["small"].uniform_rows:])
    y = np.abs(X.column("y").to_numpy()[refinements["small"].uniform_rows:])
    assert np.mean(np.abs(np.maximum(x, y) - 0.3) < 0.1) > 0.6
    assert summary.new_releases == sum(r.used for r in refinements.values())


@pytest.mark.slow
def test_two_workers_give_the_same_store_and_region(tmp_path, reference):
    run_dir, _, refinements = reference
    _, again = adaptive(tmp_path, LocalExecutor(2))
    assert all_rows(SampleStore(tmp_path)).equals(all_rows(SampleStore(run_dir)))
    assert all(again[s].region() == refinements[s].region() for s in SIZES)


@pytest.mark.slow
@pytest.mark.ray
def test_ray_gives_the_same_store(tmp_path, reference, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", child_pythonpath())     # the workers import support.*
    run_dir, _, _ = reference
    adaptive(tmp_path, RayExecutor(num_cpus=2))
    assert all_rows(SampleStore(tmp_path)).equals(all_rows(SampleStore(run_dir)))


def test_replay_and_rerun_label_nothing(reference):
    run_dir, _, refinements = reference
    replayed = replay(run_dir)
    assert all(replayed[s].summary() == refinements[s].summary() for s in SIZES)
    summary, _ = adaptive(run_dir)
    assert summary.nothing_to_do and summary.chunks_labelled == 0
    learners = adaptive_learners(SampleStore(run_dir), 0.9)
    assert learners["middle"].region_ == refinements["middle"].region()
    with pytest.raises(SbaesValueError, match="threshold 0.9"):
        adaptive_learners(SampleStore(run_dir), 0.8)


def test_a_uniform_store_is_not_relabelled_adaptively(tmp_path):
    run(tmp_path)
    with pytest.raises(StoreError, match="adaptive"):
        adaptive(tmp_path)
    with pytest.raises(StoreError, match="not labelled with --strategy adaptive"):
        replay(tmp_path)


def test_the_recorded_settings_stay_those_older_stores_recorded():
    # A store's identity hashes these, and safe_region.json lists them in this order:
    # the threshold first, as when AdaptiveOptions held it.
    recorded = json.dumps(adaptive_config(0.9, AdaptiveOptions(), 4000))
    assert recorded == (
        '{"strategy": "adaptive", "adaptive": {"threshold": 0.9, "confidence": 0.95, '
        '"initial_fraction": 0.25, "round_fraction": 0.1, "confirm_fraction": 0.2, "min_samples": 30, '
        '"cell_samples": 60, "max_cell_samples": 400, "min_width": 0.015625, "splits": 8, "bins": 8, '
        '"slice_z": 1.0, "unsafe_share": 0.25, "min_safe_volume": 0.015625, "split_evidence": 9.0, '
        '"unsafe_margin": 0.1, "z": 2.5, "widen_alpha": 0.0001, "strip_fraction": 0.2, '
        '"strip_samples": 20, "strip_rounds": 6, "budget": 4000, '
        '"version": "sbaes.rounds/5"}}')


def test_another_budget_is_refused(tmp_path):
    adaptive(tmp_path, budget=600)
    with pytest.raises(StoreError, match="adaptive.budget"):
        adaptive(tmp_path, budget=900)


CHILD = """
import sys
from sbaes.sampling import LocalExecutor
from sbaes.stages.rounds import label_adaptive
from support.analytic import AnalyticConfig, analytic_labeller
label_adaptive(sys.argv[1], run_id="run-1", experiment="die_on_table", limits_by_size={limits!r},
               budget={budget}, threshold=0.9, seed=7, chunk_size={chunk}, labeller=analytic_labeller,
               labeller_config=AnalyticConfig(delay=0.02),
               config_for_hash={{"labeller": "analytic"}}, executor=LocalExecutor(1), progress=False)
"""


@pytest.mark.slow
@pytest.mark.parametrize("kill_after", [4, 20])
def test_sigkill_mid_round_then_resume(tmp_path, reference, kill_after):
    run_dir = tmp_path / "killed"
    code = CHILD.format(limits=LIMITS_BY_SIZE, budget=BUDGET, chunk=CHUNK)
    assert kill_after_chunks(code, run_dir, kill_after, 60) == -signal.SIGKILL
    written = count_chunks(run_dir)
    with pytest.raises(StoreError, match="does not hold the finished rounds"):
        replay(run_dir)                       # the learn step refuses an unfinished run
    summary, refinements = adaptive(run_dir)
    total = count_chunks(reference[0])
    assert written < total and summary.chunks_labelled == total - written
    store = SampleStore(run_dir)
    for size in SIZES:
        ids = store.read(size, columns=["sample_id"]).column("sample_id").to_numpy()
        assert np.array_equal(ids, np.arange(len(ids)))
    assert all_rows(store).equals(all_rows(SampleStore(reference[0])))
    assert all(refinements[s].region() == reference[2][s].region() for s in SIZES)
