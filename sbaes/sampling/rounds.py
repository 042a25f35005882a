"""Adaptive labelling: seeded rounds of releases over the sample store, resumable after any crash.

Each size's :class:`~sbaes.learn.adaptive.Refinement` plans a round (blocks: boxes with a
number of releases); the round's blocks are cut into parts of at most ``chunk_size``
releases and packed into chunks, the chunks are labelled on the executor and written to
the store as they arrive, and the round's labels go back to the refinement, which plans
the next. The states of a part are drawn from
``SeedSequence(seed, spawn_key=(size, ROUND_STREAM, round, key_hi, key_lo, part))``, where
``key`` is the stable 64-bit key of the cell (or box) the block samples: a pure function
of the seed, the round and the cell, whatever the workers, the executor or the order in
which chunks finish.

A plan is a pure function of the labels of the earlier rounds, so a rerun after a kill
replays the finished rounds from the store, plans the interrupted round again (the same
chunks, the same ids), labels only its missing chunks and goes on: nothing is lost or
labelled twice. ``replay`` does the same without labelling, for the learn step.
"""
from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from itertools import zip_longest
from pathlib import Path
from typing import Any

import numpy as np

from sbaes.errors import SbaesValueError, StoreError
from sbaes.learn.adaptive import AdaptiveOptions, Block, Cuts, Refinement
from sbaes.sampling.executors import Executor
from sbaes.sampling.labelling import Labeller, LabelSummary, run_config, write_results
from sbaes.sampling.progress import Progress
from sbaes.model.constants import PARAMETERS, SAMPLE_SETS
from sbaes.model.streams import ROUND_STREAM
from sbaes.sampling.sampler import ChunkTask, normalize_limits, sample_uniform, size_index
from sbaes.sampling.store import SampleStore, SizeTally

# 2: the sizes share one partition, judged on all their labels; 3: they confirm the
# same boxes (the cover of the cells every size can reach), planned together; 4: small
# boxes are pooled, and the plan spends only what raises the expected kept mass
ROUNDS_VERSION = "sbaes.rounds/4"

Part = tuple[int, int, int, int, tuple]   # round, key, part, count, box ((name, lo, hi), ...)


@dataclass(frozen=True, slots=True)
class RoundChunk(ChunkTask):
    """A chunk of an adaptive round: the concatenated parts of one or more blocks.

    The store and the labellers see an ordinary :class:`ChunkTask`; only ``states()``
    differs, drawing each part inside its own box from its own stream.
    """

    parts: tuple[Part, ...] = ()

    def __post_init__(self) -> None:
        ChunkTask.__post_init__(self)
        if sum(p[3] for p in self.parts) != self.count:
            raise SbaesValueError(f"The parts of {self.name} hold {sum(p[3] for p in self.parts)} "
                                  f"releases, not its count {self.count}.")

    def states(self) -> np.ndarray:
        return np.concatenate([part_states(self.seed, self.size_index, part) for part in self.parts])


def part_states(seed: int, size_idx: int, part: Part) -> np.ndarray:
    """The states of one part of a block (see the module docstring for its stream)."""
    round_, key, index, count, box = part
    seq = np.random.SeedSequence(seed, spawn_key=(size_idx, ROUND_STREAM, round_, key >> 32,
                                                  key & 0xFFFFFFFF, index))
    return sample_uniform(box, count, np.random.default_rng(seq))


def pack(blocks: list[Block], chunk_size: int) -> list[tuple[Part, ...]]:
    """Blocks cut into parts of at most ``chunk_size`` and packed, in order, into chunks."""
    chunks, current, rows = [], [], 0
    for block in blocks:
        for index, start in enumerate(range(0, block.count, chunk_size)):
            count = min(chunk_size, block.count - start)
            if current and rows + count > chunk_size:
                chunks.append(tuple(current))
                current, rows = [], 0
            current.append((block.round, block.key, index, count, block.box))
            rows += count
    if current:
        chunks.append(tuple(current))
    return chunks


def adaptive_config(options: AdaptiveOptions, budget: int) -> dict[str, Any]:
    """What an adaptive store adds to its configuration (all of it changes the samples)."""
    return {"strategy": "adaptive",
            "adaptive": {**options.to_config(), "budget": budget, "version": ROUNDS_VERSION}}


def strategy_of(store: SampleStore) -> str:
    """``adaptive`` for a store labelled in rounds, ``uniform`` otherwise."""
    return "adaptive" if store.exists and store.config.get("strategy") == "adaptive" else "uniform"


def _rounds(store: SampleStore, refinements: dict[str, Refinement], *, run_id: str, experiment: str,
            seed: int, chunk_size: int, limits: Mapping[str, tuple], labeller: Labeller | None,
            labeller_config: Any, executor: Executor | None, progress: bool | None
            ) -> tuple[dict[str, SizeTally], int]:
    next_chunk = {size: 0 for size in refinements}
    next_id = {size: 0 for size in refinements}
    new = {size: SizeTally() for size in refinements}
    labelled = 0
    columns = list(PARAMETERS) + ["label"]
    total = sum(r.budget for r in refinements.values())
    with Progress(total, enabled=progress if executor is not None else False) as bar:
        while True:
            plans = {size: r.plan() for size, r in refinements.items()}
            # A size that ended its refinement before the others waits for their shared
            # confirmation plan, which the last of them makes: ask the waiting ones again.
            plans.update({size: r.plan() for size, r in refinements.items() if not plans[size] and not r.done})
            plans = {size: plan for size, plan in plans.items() if plan}
            if not plans:
                break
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
                if executor is None:
                    raise StoreError(f"run directory {store.run_dir} holds an unfinished adaptive run "
                                     f"({todo[0].name} is missing); label again to resume it")
                write_results(store, executor, labeller, todo, bar, new)
                labelled += len(todo)
            for size, ts in tasks.items():
                tables = [store.read_chunk(size, t.chunk_index, columns) for t in ts]
                X = np.concatenate([np.column_stack([tb.column(p).to_numpy() for p in PARAMETERS])
                                    for tb in tables])
                y = np.concatenate([tb.column("label").to_numpy() for tb in tables])
                refinements[size].add(X, y)
    return new, labelled


def _refinements(limits: Mapping[str, tuple], sizes: list[str], budget: int,
                 options: AdaptiveOptions) -> dict[str, Refinement]:
    """One refinement per size, all on one shared partition (``Cuts``), in size order."""
    per_size = {size: {n: (lo, hi) for n, lo, hi in limits[size]} for size in sizes}
    cuts = Cuts.union(per_size)
    return {size: Refinement(per_size[size], budget, options, cuts=cuts) for size in sizes}


def label_adaptive(run_dir: str | Path, *, run_id: str, experiment: str,
                   limits_by_size: Mapping[str, Mapping[str, tuple[float, float]]], budget: int,
                   seed: int, chunk_size: int, labeller: Labeller, labeller_config: Any,
                   config_for_hash: Mapping[str, Any], executor: Executor,
                   options: AdaptiveOptions = AdaptiveOptions(),
                   progress: bool | None = None) -> tuple[LabelSummary, dict[str, Refinement]]:
    """Label adaptively, ``budget`` releases at most per size, resuming whatever is stored.

    The arguments are those of :func:`~sbaes.sampling.labelling.label_run`, with the
    budget in place of ``samples_per_size`` (here it is hashed: it sizes the rounds) and
    the refinement's ``options``. Returns the summary and each size's finished refinement.
    """
    start = time.perf_counter()
    for name, value in (("budget", budget), ("seed", seed), ("chunk_size", chunk_size)):
        if not isinstance(value, int) or isinstance(value, bool) or value < (0 if name == "seed" else 1):
            raise SbaesValueError(f"The '{name}' parameter of label_adaptive must be an int >= "
                                  f"{0 if name == 'seed' else 1}. Got {value!r} instead.")
    if not limits_by_size:
        raise SbaesValueError("The 'limits_by_size' parameter of label_adaptive must name at least one size.")
    sizes = [size for size in SAMPLE_SETS if size in limits_by_size]
    for size in limits_by_size:
        size_index(size)
    config = run_config(run_id=run_id, experiment=experiment, limits_by_size=limits_by_size, seed=seed,
                        chunk_size=chunk_size,
                        config_for_hash={**config_for_hash, **adaptive_config(options, budget)})
    limits = {size: normalize_limits(limits_by_size[size]) for size in sizes}
    store = SampleStore(run_dir)
    with store.lock():
        store.prepare(config, seed=seed, chunk_size=chunk_size,
                      samples_per_size={size: budget for size in sizes})
        refinements = _refinements(limits, sizes, budget, options)
        new, labelled = _rounds(store, refinements, run_id=run_id, experiment=experiment, seed=seed,
                                chunk_size=chunk_size, limits=limits, labeller=labeller,
                                labeller_config=labeller_config, executor=executor, progress=progress)
        summary = LabelSummary(run_dir=str(run_dir), sizes={s: store.tally(s) for s in sizes}, new=new,
                               chunks_labelled=labelled, wall_time=time.perf_counter() - start,
                               nothing_to_do=not labelled)
    return summary, refinements


def replay(run_dir: str | Path) -> dict[str, Refinement]:
    """The finished refinement of every size of an adaptive store, from its labels alone."""
    store = SampleStore(run_dir)
    if strategy_of(store) != "adaptive":
        raise StoreError(f"run directory {run_dir} was not labelled with --strategy adaptive")
    config = store.config
    settings = dict(config["adaptive"])
    budget = settings.pop("budget")
    version = settings.pop("version")
    if version != ROUNDS_VERSION:
        raise StoreError(f"run directory {run_dir} was labelled in rounds of format {version!r}; "
                         f"this version reads {ROUNDS_VERSION!r}: label it again in a new --run")
    options = AdaptiveOptions(**settings)
    limits = {size: normalize_limits({p: tuple(v) for p, v in per.items()})
              for size, per in config["limits"].items()}
    refinements = _refinements(limits, [size for size in SAMPLE_SETS if size in limits], budget, options)
    _rounds(store, refinements, run_id=config["run_id"], experiment=config["experiment"],
            seed=store.seed, chunk_size=store.chunk_size, limits=limits, labeller=None,
            labeller_config=None, executor=None, progress=False)
    return refinements


@dataclass(frozen=True, slots=True)
class AdaptiveLearner:
    """A finished refinement seen as a learner by the learn step (``region_``, ``weights_``)."""

    refinement: Refinement

    @property
    def region_(self):
        return self.refinement.region()

    @property
    def weights_(self) -> dict[str, float]:
        return dict(self.refinement.weights.weights)

    def uniform_chunks(self):
        """The initial round's releases, the only uniform ones (recall is measured on them)."""
        r = self.refinement
        yield r.X[:r.uniform_rows], np.where(r.y[:r.uniform_rows], 1, -1)

    def summary(self) -> dict:
        return self.refinement.summary()


def adaptive_learners(store: SampleStore, threshold: float) -> dict[str, AdaptiveLearner]:
    """The learners of an adaptive store, replayed; its threshold must be the one asked for."""
    labelled = store.config["adaptive"]["threshold"]
    if labelled != threshold:
        raise SbaesValueError(f"run directory {store.run_dir} was labelled adaptively for threshold "
                              f"{labelled}; learn it with --threshold {labelled}, or label again in a "
                              f"new --run for {threshold}")
    return {size: AdaptiveLearner(r) for size, r in replay(store.run_dir).items()}
