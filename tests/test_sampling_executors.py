"""Executors: identical stores whatever runs the chunks; errors and Ctrl-C leave the store whole."""
from __future__ import annotations

import sys

import pytest
from support.sampling import (all_rows, child_pythonpath, failing_labeller,
                              interrupting_labeller, run)

from sbaes.errors import SbaesError, SbaesValueError
from sbaes.sampling import LocalExecutor, RayExecutor, SampleStore, make_executor
from support.analytic import analytic_labeller


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("reference")
    run(run_dir, executor=LocalExecutor(1))
    return all_rows(SampleStore(run_dir))


def test_process_pool_gives_the_same_store(tmp_path, reference):
    summary = run(tmp_path, executor=LocalExecutor(2))
    assert summary.chunks_labelled == 12
    assert all_rows(SampleStore(tmp_path)).equals(reference)


@pytest.mark.slow
@pytest.mark.ray
def test_ray_gives_the_same_store(tmp_path, reference, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", child_pythonpath())     # the workers import support.*
    executor = RayExecutor(num_cpus=2)
    assert executor.workers == 2
    summary = run(tmp_path, executor=executor)
    assert summary.chunks_labelled == 12
    assert all_rows(SampleStore(tmp_path)).equals(reference)


@pytest.mark.slow
def test_map_unordered_bounds_tasks_in_flight():
    pulled = []

    def tasks():
        for i in range(50):
            pulled.append(i)
            yield i

    with LocalExecutor(2) as executor:
        results = executor.map_unordered(abs, tasks())
        _, first = next(results)       # unordered: any task may finish first
        assert len(pulled) <= 2 * 2 + 1
        assert sorted([first] + [r for _, r in results]) == list(range(50))


def test_labeller_error_propagates_and_keeps_finished_chunks(tmp_path):
    with pytest.raises(RuntimeError, match="simulated failure") as info:
        run(tmp_path, labeller=failing_labeller)
    assert any("small chunk 2" in note for note in getattr(info.value, "__notes__", []))
    # The sizes take turns, so chunks 0 and 1 of every size were done before small's chunk 2.
    assert SampleStore(tmp_path).counts() == {"small": 600, "middle": 600, "large": 600}
    assert run(tmp_path).chunks_labelled == 6


@pytest.mark.slow
def test_pool_error_propagates(tmp_path):
    with pytest.raises(RuntimeError, match="simulated failure"):
        run(tmp_path, labeller=failing_labeller, executor=LocalExecutor(2))
    run(tmp_path, executor=LocalExecutor(2))
    assert SampleStore(tmp_path).counts() == {"small": 1000, "middle": 1000, "large": 1000}


@pytest.mark.parametrize("workers", [1, 2])
def test_keyboard_interrupt_keeps_complete_chunks_and_reraises(tmp_path, workers, reference):
    executor = LocalExecutor(workers)
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, labeller=interrupting_labeller, executor=executor)
    assert executor._pool is None
    store = SampleStore(tmp_path)
    assert all(r.index != 3 for r in store.records())
    if workers == 1:
        assert store.counts()["small"] == 900
    run(tmp_path)
    assert all_rows(SampleStore(tmp_path)).equals(reference)


def test_make_executor():
    executor = make_executor("local", 3, None)
    assert isinstance(executor, LocalExecutor) and executor.workers == 3
    with pytest.raises(SbaesValueError, match="The executor must be one of"):
        make_executor("slurm", 1, None)
    with pytest.raises(SbaesValueError, match="'workers' parameter must be an int >= 1. Got 0"):
        make_executor("local", 0, None)
    with pytest.raises(SbaesValueError, match="address"):
        make_executor("local", 1, "ray://head:10001")


def test_ray_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(SbaesError, match=r"the ray executor needs the 'ray' extra: pip install 'sbaes\[ray\]'"):
        RayExecutor()


def test_in_process_executor_is_lazy():
    with LocalExecutor(1) as executor:
        results = executor.map_unordered(analytic_labeller, iter(()))
        assert list(results) == []
        assert executor._pool is None
