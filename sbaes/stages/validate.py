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
from sbaes.model.constants import PARAMETERS, RANGE, STRIP_WIDTH  # noqa: F401 (STRIP_WIDTH: learn's)
from sbaes.model.region import Region
from sbaes.model.size_range import SizeRange
from sbaes.model.streams import (STRIP_PERTURBATION_STREAM, STRIP_STREAM,
                                 VALIDATION_PERTURBATION_STREAM, VALIDATION_SIZE_STREAM,
                                 VALIDATION_STREAM)
from sbaes.sampling.executors import Executor
from sbaes.sampling.progress import Progress
from sbaes.labeller import LabelConfig, label_states, perturbations_for

CHUNK = 1000
MIN_CHUNK = 25    # releases: smaller jobs cost more in setting up than they spread


@dataclass(frozen=True, slots=True)
class _Job:
    config: LabelConfig
    size: str | float
    states: np.ndarray
    seed: int = 0
    key: tuple[int, ...] = ()
    ids: np.ndarray | None = None     # the releases' ids in the perturbation stream
    extents: np.ndarray | None = None  # each release's own size (the range), else None
    request: int = 0                   # which region of a validate_many call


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


@dataclass(frozen=True, slots=True)
class Request:
    """One region to validate at ``sizes``, its draws from ``seed``; with ``strip``, its
    inner boundary strip of that width instead (``Region.sample_strip``)."""

    region: Region
    sizes: tuple[str | float, ...]
    seed: int
    size_range: SizeRange | None = None
    strip: dict[str, float] | None = None

    @property
    def streams(self) -> tuple[int, int]:
        """The spawn-key words of its states and its perturbations."""
        return (STRIP_STREAM, STRIP_PERTURBATION_STREAM) if self.strip else \
            (VALIDATION_STREAM, VALIDATION_PERTURBATION_STREAM)

    def draw(self, n: int, rng: np.random.Generator) -> np.ndarray:
        if self.strip:
            return self.region.sample_strip(n, rng, self.strip, PARAMETERS)
        return self.region.sample(n, rng, PARAMETERS)


def validate(region: Region, sizes: list[str | float], config: LabelConfig, *, n: int,
             threshold: float, seed: int, executor: Executor,
             desc: str = "validating", size_range: SizeRange | None = None
             ) -> dict[str, ValidationResult]:
    """Success rate and Wilson interval of up to ``n`` fresh releases inside ``region`` per size.

    Staged (:func:`sbaes.learn.validation.looks`): each size stops at the first look that
    decides its verdict, so a region far from the threshold costs a fraction of ``n``.
    A size ``range`` draws each release's size uniformly in ``size_range`` (from the stream
    ``(VALIDATION_SIZE_STREAM, k)``, ``k`` its position in ``sizes``)."""
    return validate_many([Request(region, tuple(sizes), seed, size_range)], config, n=n,
                         threshold=threshold, executor=executor, desc=desc)[0]


def validate_many(requests: list[Request], config: LabelConfig, *, n: int, threshold: float,
                  executor: Executor, desc: str = "validating") -> list[dict[str, ValidationResult]]:
    """:func:`validate` for several regions at once: each look simulates what every region
    still undecided needs, in chunks spread over the workers. Release ``i`` of a region
    and size is the same whichever look and chunk simulates it, so a seed fixes the result."""
    states, extents, pending = {}, {}, []
    for r, req in enumerate(requests):
        if req.region.is_empty():
            continue
        for k, size in enumerate(req.sizes):
            rng = np.random.default_rng(np.random.SeedSequence(req.seed, spawn_key=(req.streams[0], k)))
            states[r, k] = req.draw(n, rng)
            extents[r, k] = req.size_range.draw(req.seed, (VALIDATION_SIZE_STREAM, k), np.arange(n)) \
                if size == RANGE else None
            pending.append((r, k))
    successes = dict.fromkeys(pending, 0)
    done = dict.fromkeys(pending, 0)
    workers = max(1, getattr(executor, "workers", 1))
    # The bar's total is what the looks so far need: the staged validation of a region far
    # from the threshold stops at n / 8, and an estimate for all n would be eight times off.
    with Progress(0, desc=desc) as bar:
        simulated = 0
        for upto in looks(n):
            if not pending:
                break
            need = sum(upto - done[p] for p in pending)
            bar.set_total(simulated + need, "" if upto >= n else
                          f" (a look at {upto:,} per region and size; more where it is undecided)")
            simulated += need
            chunk = int(min(CHUNK, max(MIN_CHUNK, -(-need // (2 * workers)))))
            jobs = []
            for r, k in pending:
                req = requests[r]
                for start in range(done[r, k], upto, chunk):
                    stop = min(upto, start + chunk)
                    ids = np.arange(start, stop) if config.uncertainty is not None else None
                    ext = extents[r, k]
                    jobs.append(_Job(config, req.sizes[k], states[r, k][start:stop], req.seed,
                                     (req.streams[1], k), ids,
                                     None if ext is None else ext[start:stop], r))
            for job, labels in executor.map_unordered(_simulate, jobs):
                won = int(np.sum(labels == 1))
                successes[job.request, job.key[1]] += won
                bar.update(len(labels), won)
            for p in pending:
                done[p] = upto
            pending = [p for p in pending if not decided(successes[p], upto, n, threshold)]
    out = []
    for r, req in enumerate(requests):
        if req.region.is_empty():
            out.append({size_key(s): from_counts(0, 0, threshold) for s in req.sizes})
        else:
            out.append({size_key(s): from_looks(successes[r, k], done[r, k], n, threshold)
                        for k, s in enumerate(req.sizes)})
    return out
