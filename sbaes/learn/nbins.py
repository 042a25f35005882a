"""N-Bins: the learner of the previous SBAES (Akhtar 2012), kept as a baseline.

Each parameter gets its own histogram; the safest state is the product of the
per-parameter best bins.  It treats parameters as independent, which is
exactly what the paper criticises ("the closer the released object is to the
edge of the table, the lower the releasing height should be"), and it yields
one state, not a space of states.  ``region_`` is the box of the best bins.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.learn.base import LearnerMixin, bins_spec, int_at_least, parameter_names
from sbaes.learn.grid import HyperGrid
from sbaes.learn.weights import normalise
from sbaes.model.constants import PARAMETERS
from sbaes.model.region import Box, Region


class NBins(LearnerMixin):
    """Independent per-parameter bins; best state = product of the best bins.

    Parameters
    ----------
    bins:
        Bins per parameter (None: the same rule as FindHist's HyperGrid, so
        both learners see the same partition).
    min_count:
        Bins with fewer samples cannot be the best bin.
    parameters:
        Column names of ``X``.
    """

    _parameter_constraints = {
        "bins": bins_spec(),
        "min_count": int_at_least(1),
        "parameters": parameter_names(),
    }

    def __init__(self, bins: int | Mapping[str, int] | None = None, min_count: int = 30,
                 parameters: Sequence[str] = PARAMETERS) -> None:
        self.bins = bins
        self.min_count = min_count
        self.parameters = parameters

    def fit(self, X: Any, y: Any, limits: Mapping[str, Sequence[float]]) -> "NBins":
        params, lim, X, positive = self._fit_input(X, y, limits)
        if X.shape[0] == 0:
            raise SbaesValueError("NBins.fit needs at least one sample.")
        bins = dict(self.bins) if isinstance(self.bins, Mapping) else self.bins
        grid = HyperGrid.from_samples(lim, params, X.shape[0], bins)
        idx = grid.bin_index(normalise(X, lim, params))
        rates, best = {}, {}
        for j, p in enumerate(params):
            b = grid.bins[j]
            tot = np.bincount(idx[:, j], minlength=b)
            pos = np.bincount(idx[positive, j], minlength=b)
            with np.errstate(invalid="ignore", divide="ignore"):
                rate = np.where(tot > 0, pos / np.maximum(tot, 1), np.nan)
            rates[p] = rate
            score = np.where(tot >= self.min_count, np.nan_to_num(rate, nan=-1.0), -1.0)
            # Ties (e.g. an irrelevant parameter) go to the bin nearest the middle.
            centre_dist = np.abs(np.arange(b) - (b - 1) / 2.0)
            best[p] = int(np.lexsort((centre_dist, -score))[0])
        box = {}
        for p in params:
            e = grid.edges(p)
            box[p] = (float(e[best[p]]), float(e[best[p] + 1]))
        self.grid_ = grid
        self.rates_ = rates
        self.best_bins_ = best
        self.best_state_ = {p: 0.5 * (lo + hi) for p, (lo, hi) in box.items()}
        self.region_ = Region(params, (Box(box),), lim)
        self._fitted = True
        return self
