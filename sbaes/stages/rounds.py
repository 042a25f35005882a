"""Adaptive labelling: seeded rounds of releases over the sample store, resumable after any
crash, and their replay for the learn step.

Each sample set's :class:`~sbaes.learn.adaptive.Refinement` plans a round (blocks: boxes
with a number of releases); the round's blocks are packed into chunks
(``sbaes.sampling.rounds``, which also fixes each part's random stream), the chunks are
labelled on the executor and written to the store as they arrive, and the round's labels
go back to the refinements, which plan the next.

A plan is a pure function of the labels of the earlier rounds, so a rerun after a kill
replays the finished rounds from the store, plans the interrupted round again (the same
chunks, the same ids), labels only its missing chunks and goes on: nothing is lost or
labelled twice. ``replay`` fits the adaptive learners on the store's releases, which
replays the rounds without labelling (``AdaptiveLearner.fit``).

This joins the store and executors (``sampling``) to the refinement (``learn``), so it
sits above both.
"""
from __future__ import annotations

import time
from collections.abc import Mapping
from itertools import zip_longest
from pathlib import Path
from typing import Any

import numpy as np

from sbaes.errors import SbaesValueError, StoreError
from sbaes.learn.adaptive import (AdaptiveLearner, AdaptiveOptions, Refinement, fit_together, next_plans,
                                  shared_refinements)
from sbaes.learn.adaptive.options import check_threshold
from sbaes.learn.base import clone
from sbaes.model.constants import PARAMETERS, SAMPLE_SETS
from sbaes.sampling.executors import Executor
from sbaes.sampling.labelling import Labeller, LabelSummary, run_config, write_results
from sbaes.sampling.progress import Progress
from sbaes.sampling.rounds import RoundChunk, pack
from sbaes.sampling.sampler import normalize_limits, size_index
from sbaes.sampling.store import SampleStore, SizeTally

# 2: the sizes share one partition, judged on all their labels; 3: they confirm the
# same boxes (the cover of the cells every size can reach), planned together; 4: small
# boxes are pooled, and the plan spends only what raises the expected kept mass; 5: the
# boxes' face strips are tested (and failing faces cut off) before the confirmation
ROUNDS_VERSION = "sbaes.rounds/5"


def adaptive_config(threshold: float, options: AdaptiveOptions, budget: int) -> dict[str, Any]:
    """What an adaptive store adds to its configuration (all of it changes the samples).

    The threshold leads, as it did when the options held it: the recorded dict (and so
    the store's identity) stays what older stores recorded."""
    return {"strategy": "adaptive",
            "adaptive": {"threshold": threshold, **options.to_config(), "budget": budget,
                         "version": ROUNDS_VERSION}}


def strategy_of(store: SampleStore) -> str:
    """``adaptive`` for a store labelled in rounds, ``uniform`` otherwise."""
    return "adaptive" if store.exists and store.config.get("strategy") == "adaptive" else "uniform"


def _rounds(store: SampleStore, refinements: dict[str, Refinement], *, run_id: str, experiment: str,
            seed: int, chunk_size: int, limits: Mapping[str, tuple], labeller: Labeller,
            labeller_config: Any, executor: Executor, progress: bool | None
            ) -> tuple[dict[str, SizeTally], int]:
    next_chunk = {size: 0 for size in refinements}
    next_id = {size: 0 for size in refinements}
    new = {size: SizeTally() for size in refinements}
    labelled = 0
    columns = list(PARAMETERS) + ["label"]
    total = sum(r.budget for r in refinements.values())
    with Progress(total, enabled=progress) as bar:
        while plans := next_plans(refinements):
            tasks: dict[str, list[RoundChunk]] = {}
            for size, plan in plans.items():
                tasks[size] = []
                for parts in pack(plan, chunk_size):
                    count = sum(p[3] for p in parts)
                    tasks[size].append(RoundChunk(
                        run_id=run_id, experiment=experiment, size=size, size_index=size_index(size),
                        chunk_index=next_chunk[size], start_id=next_id[size], count=count, seed=seed,
                        limits=limits[size], config=labeller_config, parts=parts))
                    next_chunk[size] += 1
                    next_id[size] += count
            # Sizes take turns, as in label_run (a steady rate for the progress estimate).
            todo = [t for turn in zip_longest(*tasks.values()) for t in turn
                    if t is not None and not store.chunk_complete(t)]
            if todo:
                write_results(store, executor, labeller, todo, bar, new)
                labelled += len(todo)
            for size, ts in tasks.items():
                tables = [store.read_chunk(size, t.chunk_index, columns) for t in ts]
                X = np.concatenate([np.column_stack([tb.column(p).to_numpy() for p in PARAMETERS])
                                    for tb in tables])
                y = np.concatenate([tb.column("label").to_numpy() for tb in tables])
                refinements[size].add(X, y)
    return new, labelled


def label_adaptive(run_dir: str | Path, *, run_id: str, experiment: str,
                   limits_by_size: Mapping[str, Mapping[str, tuple[float, float]]], budget: int,
                   threshold: float, seed: int, chunk_size: int, labeller: Labeller,
                   labeller_config: Any, config_for_hash: Mapping[str, Any], executor: Executor,
                   options: AdaptiveOptions = AdaptiveOptions(),
                   progress: bool | None = None) -> tuple[LabelSummary, dict[str, Refinement]]:
    """Label adaptively, ``budget`` releases at most per sample set over all its rounds,
    resuming whatever is stored.

    The arguments are those of :func:`~sbaes.sampling.labelling.label_run` (there the
    budget is what each set holds; here it sizes the rounds, so it is hashed), with the
    ``threshold`` the confirmed boxes must reach and the rounds' ``options``. Returns the
    summary and each set's finished refinement.
    """
    start = time.perf_counter()
    for name, value in (("budget", budget), ("seed", seed), ("chunk_size", chunk_size)):
        if not isinstance(value, int) or isinstance(value, bool) or value < (0 if name == "seed" else 1):
            raise SbaesValueError(f"The '{name}' parameter of label_adaptive must be an int >= "
                                  f"{0 if name == 'seed' else 1}. Got {value!r} instead.")
    check_threshold(threshold, "label_adaptive")
    if not limits_by_size:
        raise SbaesValueError("The 'limits_by_size' parameter of label_adaptive must name at least one size.")
    sizes = [size for size in SAMPLE_SETS if size in limits_by_size]
    for size in limits_by_size:
        size_index(size)
    config = run_config(run_id=run_id, experiment=experiment, limits_by_size=limits_by_size, seed=seed,
                        chunk_size=chunk_size,
                        config_for_hash={**config_for_hash, **adaptive_config(threshold, options, budget)})
    limits = {size: normalize_limits(limits_by_size[size]) for size in sizes}
    store = SampleStore(run_dir)
    with store.lock():
        store.prepare(config, seed=seed, chunk_size=chunk_size,
                      samples_per_size={size: budget for size in sizes})
        per_set = {size: {n: (lo, hi) for n, lo, hi in limits[size]} for size in sizes}
        refinements = shared_refinements(per_set, budget, threshold, options)
        new, labelled = _rounds(store, refinements, run_id=run_id, experiment=experiment, seed=seed,
                                chunk_size=chunk_size, limits=limits, labeller=labeller,
                                labeller_config=labeller_config, executor=executor, progress=progress)
        summary = LabelSummary(run_dir=str(run_dir), sizes={s: store.tally(s) for s in sizes}, new=new,
                               chunks_labelled=labelled, wall_time=time.perf_counter() - start,
                               nothing_to_do=not labelled)
    return summary, refinements


def replay(run_dir: str | Path) -> dict[str, AdaptiveLearner]:
    """The adaptive learner of every sample set of an adaptive store, fitted on its
    releases (which replays the rounds from their labels alone)."""
    store = SampleStore(run_dir)
    if strategy_of(store) != "adaptive":
        raise StoreError(f"run directory {run_dir} was not labelled with --strategy adaptive")
    config = store.config
    settings = dict(config["adaptive"])
    budget = settings.pop("budget")
    threshold = settings.pop("threshold")
    version = settings.pop("version")
    if version != ROUNDS_VERSION:
        raise StoreError(f"run directory {run_dir} was labelled in rounds of format {version!r}; "
                         f"this version reads {ROUNDS_VERSION!r}: label it again in a new --run")
    learner = AdaptiveLearner(budget, threshold, AdaptiveOptions(**settings))
    data = {}
    for size in (s for s in SAMPLE_SETS if s in config["limits"]):
        limits = normalize_limits({p: tuple(v) for p, v in config["limits"][size].items()})
        X, y = store.xy(size)
        data[size] = (X, y, {n: (lo, hi) for n, lo, hi in limits})
    try:
        return fit_together({size: clone(learner) for size in data}, data)
    except SbaesValueError as exc:
        raise StoreError(f"run directory {run_dir} does not hold the finished rounds its manifest "
                         f"describes ({exc}); label again to resume them") from exc


def adaptive_learners(store: SampleStore, threshold: float) -> dict[str, AdaptiveLearner]:
    """The learners of an adaptive store, replayed; its threshold must be the one asked for."""
    labelled = store.config["adaptive"]["threshold"]
    if labelled != threshold:
        raise SbaesValueError(f"run directory {store.run_dir} was labelled adaptively for threshold "
                              f"{labelled}; learn it with --threshold {labelled}, or label again in a "
                              f"new --run for {threshold}")
    return replay(store.run_dir)
