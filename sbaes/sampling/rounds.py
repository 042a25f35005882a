"""The chunks of adaptive rounds: each part of a planned block drawn from its own stream.

A round's blocks (boxes with a number of releases, ``sbaes.learn.adaptive.Block``) are
cut into parts of at most ``chunk_size`` releases and packed into chunks; the store and
the labellers see ordinary chunks. The states of a part are drawn from
``SeedSequence(seed, spawn_key=(size, stream, round, key_hi, key_lo, part))``, where
``stream`` is the block's word (``ROUND_STREAM``; ``STRIP_ROUND_STREAM`` for the
confirmation's face strips) and ``key`` the stable 64-bit key of the cell (or box) the
block samples: a pure function
of the seed, the round and the cell, whatever the workers, the executor or the order in
which chunks finish. Running the rounds is ``sbaes.stages.rounds``.
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.sampling.sampler import ChunkTask, sample_uniform

Part = tuple[int, int, int, int, tuple, int]   # round, key, part, count, box ((name, lo, hi), ...), stream


class PlannedBlock(Protocol):
    """What a round plans: ``count`` releases inside ``box`` from stream ``(stream, round, key)``."""

    round: int
    key: int
    count: int
    box: tuple[tuple[str, float, float], ...]
    stream: int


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
    round_, key, index, count, box, stream = part
    seq = np.random.SeedSequence(seed, spawn_key=(size_idx, stream, round_, key >> 32,
                                                  key & 0xFFFFFFFF, index))
    return sample_uniform(box, count, np.random.default_rng(seq))


def pack(blocks: Iterable[PlannedBlock], chunk_size: int) -> list[tuple[Part, ...]]:
    """Blocks cut into parts of at most ``chunk_size`` and packed, in order, into chunks."""
    chunks, current, rows = [], [], 0
    for block in blocks:
        for index, start in enumerate(range(0, block.count, chunk_size)):
            count = min(chunk_size, block.count - start)
            if current and rows + count > chunk_size:
                chunks.append(tuple(current))
                current, rows = [], 0
            current.append((block.round, block.key, index, count, block.box, block.stream))
            rows += count
    if current:
        chunks.append(tuple(current))
    return chunks
