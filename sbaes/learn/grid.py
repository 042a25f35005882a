"""HyperGrid (Algorithm 1, line 5): a uniform partition of the sampling box.

The paper fixes the number of bins by experiment: the histogram over *all*
parameters should hold at least 50 samples per hyper-rectangle on average.
With ``m`` uniform samples and ``n`` parameters of ``b`` bins each that is
``m / b**n >= 50``, so ``b = floor((m / 50) ** (1 / n))`` (at least 2, so that
a dimension can separate anything at all).
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from sbaes.errors import SbaesValueError

SAMPLES_PER_BIN = 50


def default_bins(m: int, n: int, samples_per_bin: int = SAMPLES_PER_BIN) -> int:
    """Bins per dimension from the paper's ">= 50 samples per bin" rule."""
    if n <= 0:
        return 2
    b = math.floor((max(m, 0) / samples_per_bin) ** (1.0 / n) + 1e-9)
    return max(2, b)


@dataclass(frozen=True, slots=True)
class HyperGrid:
    """Uniform bins over ``limits`` for each parameter, in parameter order."""

    parameters: tuple[str, ...]
    limits: Mapping[str, tuple[float, float]]
    bins: tuple[int, ...]

    def __post_init__(self) -> None:
        if len(self.bins) != len(self.parameters):
            raise SbaesValueError("HyperGrid needs one bin count per parameter.")
        if any(int(b) < 1 for b in self.bins):
            raise SbaesValueError(f"HyperGrid bin counts must be >= 1; got {self.bins}.")
        missing = [p for p in self.parameters if p not in self.limits]
        if missing:
            raise SbaesValueError(f"HyperGrid limits lack {missing}.")

    @classmethod
    def from_samples(cls, limits: Mapping[str, tuple[float, float]],
                     parameters: Sequence[str], m: int,
                     bins: int | Mapping[str, int] | None = None) -> "HyperGrid":
        """The grid for ``m`` samples; ``bins`` overrides the rule (int or per parameter)."""
        parameters = tuple(parameters)
        rule = default_bins(m, len(parameters))
        if bins is None:
            per = {p: rule for p in parameters}
        elif isinstance(bins, Mapping):
            unknown = sorted(set(bins) - set(parameters))
            if unknown:
                raise SbaesValueError(f"bins names unknown parameters {unknown}; "
                                      f"parameters are {list(parameters)}.")
            per = {p: int(bins.get(p, rule)) for p in parameters}
        else:
            per = {p: int(bins) for p in parameters}
        return cls(parameters, {p: tuple(map(float, limits[p])) for p in parameters},
                   tuple(per[p] for p in parameters))

    def bins_of(self, dims: Sequence[str]) -> tuple[int, ...]:
        return tuple(self.bins[self.parameters.index(d)] for d in dims)

    def edges(self, dim: str) -> np.ndarray:
        """The ``b + 1`` bin edges of one parameter."""
        lo, hi = self.limits[dim]
        return np.linspace(lo, hi, self.bins[self.parameters.index(dim)] + 1)

    def n_cells(self, dims: Sequence[str] | None = None) -> int:
        dims = self.parameters if dims is None else dims
        return int(np.prod(self.bins_of(dims), dtype=np.int64)) if dims else 1

    def bin_index(self, U: np.ndarray, dims: Sequence[str] | None = None) -> np.ndarray:
        """Bin index per sample and dim, from *normalised* columns ``U`` (m, len(dims)).

        Values at the upper limit fall into the last bin.
        """
        b = np.array(self.bins_of(self.parameters if dims is None else dims), dtype=np.int64)
        return np.minimum((U * b).astype(np.int64), b - 1).clip(0)

    def flat_index(self, U: np.ndarray, dims: Sequence[str] | None = None) -> np.ndarray:
        """C-order flat cell index on the grid of ``dims`` (ravel_multi_index)."""
        dims = self.parameters if dims is None else tuple(dims)
        if not dims:
            return np.zeros(U.shape[0], dtype=np.int64)
        idx = self.bin_index(U, dims)
        return np.ravel_multi_index(tuple(idx.T), self.bins_of(dims))
