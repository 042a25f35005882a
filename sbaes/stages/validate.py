"""Validate a learned region on fresh releases simulated inside it, in the physics engine.

Never the training samples: the states are drawn anew, uniformly inside the
region, at each size category, at held-out sizes between small and large, and
at random sizes (``range``: every release draws its own size uniformly in the
graspable range; the paper claims the intersection is safe for every graspable
size, and a continuous-size run claims it outright).  Under an
uncertainty model every validation release draws a fresh perturbation, from a
stream no training release uses.  The verdict statistics are
:mod:`sbaes.learn.validation`'s.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sbaes.learn.validation import ValidationResult, decided, from_counts, from_looks, looks
from sbaes.model.constants import PARAMETERS, RANGE
from sbaes.model.region import Region
from sbaes.model.size_range import VALIDATION_SIZE_STREAM, SizeRange
from sbaes.model.uncertainty import VALIDATION_PERTURBATION_STREAM
from sbaes.sampling.executors import Executor
from sbaes.sampling.progress import Progress
from sbaes.sampling.worker import LabelConfig, label_states, perturbations_for

VALIDATION_STREAM = 7_000_000  # spawn key offset: validation draws never meet training draws
CHUNK = 1000


@dataclass(frozen=True, slots=True)
class _Job:
    config: LabelConfig
    size: str | float
    states: np.ndarray
    seed: int = 0
    key: tuple[int, ...] = ()
    ids: np.ndarray | None = None     # the releases' ids in the perturbation stream
    extents: np.ndarray | None = None  # each release's own size (the range), else None


def _simulate(job: _Job) -> np.ndarray:
    perturbation = None if job.ids is None else \
        perturbations_for(job.config, job.seed, job.key, job.ids)
    return label_states(job.config, job.size, job.states, perturbation=perturbation,
                        extents=job.extents).labels


def held_out_extents(small: float, middle: float, large: float) -> list[float]:
    """Largest extents halfway between the size categories (7.5 and 12.5 mm for dice)."""
    return [(small + middle) / 2, (middle + large) / 2]


def size_key(size: str | float) -> str:
    return size if isinstance(size, str) else f"{size:.4g}"


def validate(region: Region, sizes: list[str | float], config: LabelConfig, *, n: int,
             threshold: float, seed: int, executor: Executor,
             desc: str = "validating", size_range: SizeRange | None = None
             ) -> dict[str, ValidationResult]:
    """Success rate and Wilson interval of up to ``n`` fresh releases inside ``region`` per size.

    Staged (:func:`sbaes.learn.validation.looks`): each size stops at the first look that
    decides its verdict, so a region far from the threshold costs a fraction of ``n``.
    Release ``i`` of a size is the same whichever look simulates it, so a seed fixes the
    result. A size ``range`` draws each release's size uniformly in ``size_range`` (from
    the stream ``(VALIDATION_SIZE_STREAM, k)``, ``k`` its position in ``sizes``)."""
    if region.is_empty():
        return {size_key(s): from_counts(0, 0, threshold) for s in sizes}
    states, extents = {}, {}
    for k, size in enumerate(sizes):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(VALIDATION_STREAM, k)))
        states[k] = region.sample(n, rng, PARAMETERS)
        extents[k] = size_range.draw(seed, (VALIDATION_SIZE_STREAM, k), np.arange(n)) \
            if size == RANGE else None
    successes = dict.fromkeys(range(len(sizes)), 0)
    done = dict.fromkeys(range(len(sizes)), 0)
    open_sizes = list(range(len(sizes)))
    with Progress(n * len(sizes), desc=desc) as bar:
        for upto in looks(n):
            jobs = []
            for k in open_sizes:
                for start in range(done[k], upto, CHUNK):
                    stop = min(upto, start + CHUNK)
                    ids = np.arange(start, stop) if config.uncertainty is not None else None
                    jobs.append(_Job(config, sizes[k], states[k][start:stop], seed,
                                     (VALIDATION_PERTURBATION_STREAM, k), ids,
                                     None if extents[k] is None else extents[k][start:stop]))
            for job, labels in executor.map_unordered(_simulate, jobs):
                won = int(np.sum(labels == 1))
                successes[job.key[1]] += won
                bar.update(len(labels), won)
            for k in open_sizes:
                done[k] = upto
            open_sizes = [k for k in open_sizes if not decided(successes[k], upto, n, threshold)]
            if not open_sizes:
                break
    return {size_key(s): from_looks(successes[k], done[k], n, threshold) for k, s in enumerate(sizes)}
