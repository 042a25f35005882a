"""Label a run chunk by chunk into its sample store, resuming whatever an earlier call left.

The labeller is injected: any picklable top-level callable
``labeller(task: ChunkTask) -> pyarrow.Table`` returning ``RESULT_SCHEMA`` rows
for ``task.states()``. This module only plans chunks, hands them to an
executor and records each result the moment it arrives, so an interrupted run
loses at most the chunks still in flight.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from sbaes.errors import SbaesValueError
from sbaes.io.canonical import plain
from sbaes.model.constants import SAMPLE_SETS
from sbaes.sampling.executors import Executor
from sbaes.sampling.progress import Progress, endings_legend, summary_line
from sbaes.sampling.sampler import ChunkTask, chunk_layout, normalize_limits, size_index
from sbaes.sampling.store import SampleStore, SizeTally

Labeller = Callable[[ChunkTask], pa.Table]


@dataclass(frozen=True, slots=True)
class LabelSummary:
    """The outcome of one ``label_run`` call.

    ``sizes`` is what the store holds afterwards, ``new`` what this call
    labelled; ``nothing_to_do`` is true when every chunk was already complete.
    """

    run_dir: str
    sizes: Mapping[str, SizeTally]
    new: Mapping[str, SizeTally]
    chunks_labelled: int
    wall_time: float
    nothing_to_do: bool

    @property
    def new_releases(self) -> int:
        return sum(t.rows for t in self.new.values())

    def line(self) -> str:
        """The final summary line for the user (the caller prints it)."""
        return summary_line(self.sizes, new_releases=self.new_releases, wall_time=self.wall_time,
                            nothing_to_do=self.nothing_to_do)

    def legend(self) -> str:
        """What the unusual endings in the line mean ('' when there are none)."""
        return endings_legend(self.sizes)

    def __str__(self) -> str:
        return self.line()


def run_config(*, run_id: str, experiment: str, limits_by_size: Mapping[str, Any], seed: int,
               chunk_size: int, config_for_hash: Mapping[str, Any]) -> dict[str, Any]:
    """The configuration a store is identified by: the caller's ``config_for_hash`` plus the
    arguments that decide the samples (run id, experiment, limits per size, seed, chunk size).

    A key of ``config_for_hash`` that repeats one of those arguments must agree with it.
    """
    fixed = plain({
        "run_id": run_id, "experiment": experiment, "seed": seed, "chunk_size": chunk_size,
        "limits": {size: {name: [lo, hi] for name, lo, hi in normalize_limits(limits_by_size[size])}
                   for size in SAMPLE_SETS if size in limits_by_size}})
    config = plain(config_for_hash)
    for key, value in fixed.items():
        if key in config and config[key] != value:
            raise SbaesValueError(f"config_for_hash['{key}'] ({config[key]!r}) disagrees with the "
                                  f"{key} argument ({value!r}).")
    config.update(fixed)
    return config


def _check_int(name: str, value: Any, minimum: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise SbaesValueError(f"The '{name}' parameter of label_run must be an int >= {minimum}. "
                              f"Got {value!r} instead.")
    return value


def write_results(store: SampleStore, executor: Executor, labeller, todo: list,
                  bar, new: dict) -> None:
    """Run the chunks ``todo`` on ``executor`` and store each result the moment it arrives;
    on Ctrl-C the workers are stopped and what was stored is kept."""
    results = executor.map_unordered(labeller, todo)
    try:
        for task, table in results:
            record = store.write_chunk(task, table)
            new[task.size] = new[task.size] + SizeTally.of_records([record])
            bar.update(record.rows, record.successes)
    except KeyboardInterrupt:
        results.close()
        executor.terminate()
        raise
    finally:
        results.close()


def label_run(run_dir: str | Path, *, run_id: str, experiment: str,
              limits_by_size: Mapping[str, Mapping[str, tuple[float, float]]], budget: int,
              seed: int, chunk_size: int, labeller: Labeller, labeller_config: Any,
              config_for_hash: Mapping[str, Any], executor: Executor,
              progress: bool | None = None) -> LabelSummary:
    """Label ``budget`` releases for every sample set in ``limits_by_size``, resumably.

    Parameters
    ----------
    run_dir:
        The run directory; samples go to ``run_dir/samples``.
    run_id, experiment:
        Written into every task (``run_id`` into every row); both are part of the config hash,
        so ``run_id`` must stay the same when a run is resumed or extended.
    limits_by_size:
        ``{size: {parameter: (lo, hi)}}`` for sizes among ``small``, ``middle``, ``large``
        (or the one set ``range`` of a continuous-size run).
    budget:
        Releases per sample set (the store's manifest records it as ``samples_per_size``).
        Not hashed: a later call may ask for more and only new chunks run.
    seed, chunk_size:
        Decide every sample (see ``chunk_rng``); both are hashed.
    labeller:
        Picklable top-level callable ``labeller(task) -> pyarrow.Table`` in ``RESULT_SCHEMA``.
    labeller_config:
        Opaque picklable payload handed to the labeller as ``task.config``; not hashed.
    config_for_hash:
        JSON-like settings that change labels (scene, physics, settle tolerances,
        postcondition, labeller version ...); hashed together with the arguments above.
    executor:
        Where chunks run; the caller owns it (on Ctrl-C it is terminated here).
    progress:
        Show the progress bar: ``None`` means when stderr is a terminal.

    Raises ``StoreError`` if ``run_dir`` holds samples of another configuration,
    ``SbaesValueError`` on bad arguments (such as limits with lo > hi).
    """
    start = time.perf_counter()
    for name, value in (("run_id", run_id), ("experiment", experiment)):
        if not isinstance(value, str) or not value:
            raise SbaesValueError(f"The '{name}' parameter of label_run must be a non-empty str. "
                                  f"Got {value!r} instead.")
    if not limits_by_size:
        raise SbaesValueError("The 'limits_by_size' parameter of label_run must name at least one size.")
    for size in limits_by_size:
        size_index(size)
    _check_int("budget", budget, 0)
    _check_int("seed", seed, 0)
    _check_int("chunk_size", chunk_size, 1)
    if not callable(labeller):
        raise SbaesValueError(f"The 'labeller' parameter of label_run must be callable. Got {labeller!r} instead.")

    config = run_config(run_id=run_id, experiment=experiment, limits_by_size=limits_by_size, seed=seed,
                        chunk_size=chunk_size, config_for_hash=config_for_hash)
    sizes = [size for size in SAMPLE_SETS if size in limits_by_size]
    limits = {size: normalize_limits(limits_by_size[size]) for size in sizes}
    store = SampleStore(run_dir)
    with store.lock():
        store.prepare(config, seed=seed, chunk_size=chunk_size,
                      samples_per_size={size: budget for size in sizes})
        todo = []
        # Sizes take turns: their releases cost differently (the small die's finer step),
        # so the rate, and the estimate of the time left, stays steady through the run.
        for index, start_id, count in chunk_layout(budget, chunk_size):
            for size in sizes:
                task = ChunkTask(run_id=run_id, experiment=experiment, size=size,
                                 size_index=size_index(size), chunk_index=index, start_id=start_id,
                                 count=count, seed=seed, limits=limits[size], config=labeller_config)
                if not store.chunk_complete(task):
                    todo.append(task)
        new = {size: SizeTally() for size in sizes}
        if todo:
            with Progress(sum(t.count for t in todo), enabled=progress) as bar:
                write_results(store, executor, labeller, todo, bar, new)
        return LabelSummary(run_dir=str(run_dir), sizes={size: store.tally(size) for size in sizes},
                            new=new, chunks_labelled=len(todo), wall_time=time.perf_counter() - start,
                            nothing_to_do=not todo)
