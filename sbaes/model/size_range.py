"""Releases over the continuous graspable range: each draws its own size.

The paper certifies three sizes (the smallest graspable, the actual and the
largest graspable object) and intersects their regions; between them it only
hopes.  A continuous-size run instead gives every release its own largest
extent, drawn uniformly in the robot's graspable range for the shape, so one
region is learnt from releases of every size and its certificate covers the
whole range.

A release's size depends on nothing but the seed, its key and its sample id:
``extent = lo + (hi - lo) * u`` with ``u`` the first draw of
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(SIZE_STREAM, *key,
sample_id))).random()``.  Whatever the chunking, the workers or the executor,
the same release gets the same size.  The shape keeps its proportions: the
geometry at extent ``e`` is the object's own scaled by ``e`` over its largest
extent (``World.geometry``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.model.streams import SIZE_STREAM, VALIDATION_SIZE_STREAM

DRAW = ("extent = lo + (hi - lo) * u, u = numpy.random.default_rng(numpy.random.SeedSequence("
        "seed, spawn_key=(stream, *key, sample_id))).random(); the geometry is the object's "
        "own scaled by extent / its largest extent (every dimension alike)")


@dataclass(frozen=True, slots=True)
class SizeRange:
    """The interval of largest extents (m) a continuous-size run draws from."""

    lo: float
    hi: float

    def __post_init__(self) -> None:
        lo, hi = float(self.lo), float(self.hi)
        if not (math.isfinite(lo) and math.isfinite(hi)) or not 0 < lo <= hi:
            raise SbaesValueError(f"a size range needs finite extents 0 < lo <= hi; "
                                  f"got [{self.lo!r}, {self.hi!r}]")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @classmethod
    def graspable(cls, world, object_name: str) -> "SizeRange":
        """The robot's graspable range for the object (its own, else its shape's)."""
        sizes = world.sizes(object_name)
        return cls(sizes["small"].largest_extent, sizes["large"].largest_extent)

    def draw(self, seed: int, key: tuple[int, ...], ids: np.ndarray) -> np.ndarray:
        """The largest extent of each release ``ids`` of the stream ``(seed, key)``."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        u = np.empty(len(ids))
        for row, i in enumerate(ids):
            seq = np.random.SeedSequence(int(seed), spawn_key=(*key, int(i)))
            u[row] = np.random.default_rng(seq).random()
        return np.minimum(self.lo + (self.hi - self.lo) * u, self.hi)

    def to_dict(self) -> dict:
        """How a release's size is drawn (the store's hash and safe_region.json hold it)."""
        return {"extent": [self.lo, self.hi], "unit": "m, the object's largest extent",
                "distribution": "uniform", "draw": DRAW,
                "streams": {"training": [SIZE_STREAM, "sample set index (range: 3)"],
                            "validation": [VALIDATION_SIZE_STREAM, "validated size's position"]},
                "column": "extent"}
