"""Uniform releasing states, seeded per chunk, and the unit of work that carries them.

A chunk's states are a pure function of ``(seed, size, chunk index, count)``:
each chunk owns the random stream ``SeedSequence(seed, spawn_key=(size_index,
chunk_index))``, the same stream ``SeedSequence(seed).spawn`` hands out by index.
Nothing about workers, executors or the order chunks finish in can change them.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.model.constants import PARAMETERS, SAMPLE_SETS

Limits = tuple[tuple[str, float, float], ...]


def normalize_limits(limits: Mapping[str, tuple[float, float]] | Limits) -> Limits:
    """Checked limits as ``((name, lo, hi), ...)`` in ``PARAMETERS`` order.

    Accepts a mapping ``{name: (lo, hi)}`` or the tuple form itself. Every
    parameter must be present, finite, and satisfy ``lo <= hi``.
    """
    if not isinstance(limits, Mapping):
        try:
            limits = {name: (lo, hi) for name, lo, hi in limits}
        except (TypeError, ValueError):
            raise SbaesValueError(
                f"Limits must be a mapping {{parameter: (lo, hi)}}. Got {limits!r} instead.") from None
    unknown = sorted(set(limits) - set(PARAMETERS))
    if unknown:
        raise SbaesValueError(f"Limits name unknown parameters {unknown}; expected {list(PARAMETERS)}.")
    missing = [name for name in PARAMETERS if name not in limits]
    if missing:
        raise SbaesValueError(f"Limits are missing parameters {missing}; expected {list(PARAMETERS)}.")
    out = []
    for name in PARAMETERS:
        interval = limits[name]
        try:
            lo, hi = (float(v) for v in interval)
        except (TypeError, ValueError):
            raise SbaesValueError(
                f"The limit of '{name}' must be a pair (lo, hi) of numbers. Got {interval!r} instead.") from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise SbaesValueError(f"The limit of '{name}' must be finite. Got ({lo}, {hi}) instead.")
        if lo > hi:
            raise SbaesValueError(f"The limit of '{name}' must have lo <= hi. Got ({lo}, {hi}) instead.")
        out.append((name, lo, hi))
    return tuple(out)


def sample_uniform(limits: Mapping[str, tuple[float, float]] | Limits, n: int,
                   rng: np.random.Generator) -> np.ndarray:
    """``n`` states drawn uniformly inside ``limits``: shape (n, 6), float64, columns ``PARAMETERS``.

    One ``rng.random((n, 6))`` call fills the rows in order, so the first ``k``
    rows of a draw of ``n`` equal a draw of ``k`` from the same stream. A
    degenerate interval (lo == hi) yields exactly that constant.
    """
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 0:
        raise SbaesValueError(f"The number of samples must be an int >= 0. Got {n!r} instead.")
    checked = normalize_limits(limits)
    lo = np.array([item[1] for item in checked])
    hi = np.array([item[2] for item in checked])
    u = rng.random((int(n), len(PARAMETERS)))
    states = lo + (hi - lo) * u
    # lo + (hi-lo)*u can round one ulp past hi; clipping keeps the contract exact.
    return np.minimum(states, hi, out=states)


def _check_index(name: str, value: Any) -> int:
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
        raise SbaesValueError(f"The '{name}' must be an int >= 0. Got {value!r} instead.")
    return int(value)


def chunk_rng(seed: int, size_index: int, chunk_index: int) -> np.random.Generator:
    """The generator of one chunk: ``SeedSequence(seed, spawn_key=(size_index, chunk_index))``."""
    seq = np.random.SeedSequence(_check_index("seed", seed),
                                 spawn_key=(_check_index("size_index", size_index),
                                            _check_index("chunk_index", chunk_index)))
    return np.random.default_rng(seq)


def chunk_layout(n_samples: int, chunk_size: int) -> list[tuple[int, int, int]]:
    """``[(chunk_index, start_id, count), ...]`` covering sample ids ``0 .. n_samples-1``.

    All chunks are full but the last, so growing ``n_samples`` keeps every full
    chunk of the smaller layout unchanged.
    """
    n_samples = _check_index("n_samples", n_samples)
    chunk_size = _check_index("chunk_size", chunk_size)
    if chunk_size == 0:
        raise SbaesValueError("The 'chunk_size' must be an int >= 1. Got 0 instead.")
    return [(i, start, min(chunk_size, n_samples - start))
            for i, start in enumerate(range(0, n_samples, chunk_size))]


def size_index(size: str) -> int:
    """The fixed position of a sample set (a size category, or the range), used in the
    chunk's spawn key."""
    try:
        return SAMPLE_SETS.index(size)
    except ValueError:
        raise SbaesValueError(f"The size must be one of {list(SAMPLE_SETS)}. Got {size!r} instead.") from None


@dataclass(frozen=True, slots=True)
class ChunkTask:
    """One chunk of releases to label, small enough to pickle to any worker.

    The states are not carried: ``states()`` redraws them from the seed inside
    the worker. ``config`` is the labeller's own picklable payload (scene,
    settle tolerances, ...), passed through untouched.
    """

    run_id: str
    experiment: str
    size: str
    size_index: int
    chunk_index: int
    start_id: int
    count: int
    seed: int
    limits: Limits
    config: Any = field(default=None, hash=False)

    def __post_init__(self) -> None:
        if size_index(self.size) != self.size_index:
            raise SbaesValueError(
                f"The size_index of size '{self.size}' must be {size_index(self.size)}. "
                f"Got {self.size_index!r} instead.")
        for name in ("chunk_index", "start_id", "seed"):
            _check_index(name, getattr(self, name))
        if _check_index("count", self.count) == 0:
            raise SbaesValueError("The 'count' of a chunk must be >= 1. Got 0 instead.")
        object.__setattr__(self, "limits", normalize_limits(self.limits))

    @property
    def name(self) -> str:
        """How messages refer to this chunk."""
        return f"{self.size} chunk {self.chunk_index}"

    @property
    def stop_id(self) -> int:
        """One past the last sample id of the chunk."""
        return self.start_id + self.count

    def limits_dict(self) -> dict[str, tuple[float, float]]:
        """The limits as ``{parameter: (lo, hi)}``."""
        return {name: (lo, hi) for name, lo, hi in self.limits}

    def sample_ids(self) -> np.ndarray:
        """The chunk's sample ids, ``start_id .. start_id + count - 1`` (int64)."""
        return np.arange(self.start_id, self.stop_id, dtype=np.int64)

    def states(self) -> np.ndarray:
        """The chunk's releasing states, (count, 6) float64 in ``PARAMETERS`` order."""
        return sample_uniform(self.limits, self.count,
                              chunk_rng(self.seed, self.size_index, self.chunk_index))
