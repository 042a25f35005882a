"""Kernel-density success probability (Jorgensen et al. 2012), as a baseline.

``P(success | state) = KDE_pos(state) / KDE_all(state)`` with one Gaussian
kernel for both, i.e. Nadaraya-Watson regression of the labels.  It is
evaluated on a regular grid over the relevant parameters (WEIGHT-INDEXES
non-zero weights, as Jorgensen et al. work with their two relevant
parameters) by *binned* KDE: histograms of positives and of all samples
smoothed with the same Gaussian filter.  The best pose is the argmax; the
safe region is the set of grid cells where the probability exceeds
``threshold``.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import ndimage

from sbaes.errors import SbaesValueError
from sbaes.learn.base import (
    LearnerMixin,
    int_at_least_or_none,
    nonneg_float,
    open_unit_float,
    parameter_names,
    positive_float_or_none,
)
from sbaes.learn.grid import HyperGrid
from sbaes.learn.weights import normalise, weight_indexes
from sbaes.model.constants import PARAMETERS
from sbaes.model.region import Region

#: Grid cells of the binned KDE when ``grid_points`` is None.
_MAX_GRID_CELLS = 1 << 20


class KDESuccess(LearnerMixin):
    """Success probability by kernel density ratio on a grid.

    Parameters
    ----------
    threshold:
        Safe where the estimated probability exceeds it.
    bandwidth:
        Kernel std in normalised units (fraction of each limit span); None for
        Scott's rule per parameter.
    grid_points:
        Grid points per relevant parameter; None for up to 32, fewer in high
        dimension (at most 2**20 cells).
    alpha, min_effect:
        WEIGHT-INDEXES settings for choosing the relevant parameters.
    parameters:
        Column names of ``X``.
    """

    _parameter_constraints = {
        "threshold": open_unit_float(),
        "bandwidth": positive_float_or_none(),
        "grid_points": int_at_least_or_none(2),
        "alpha": open_unit_float(),
        "min_effect": nonneg_float(),
        "parameters": parameter_names(),
    }

    def __init__(self, threshold: float = 0.9, bandwidth: float | None = None,
                 grid_points: int | None = None, alpha: float = 1e-3, min_effect: float = 0.02,
                 parameters: Sequence[str] = PARAMETERS) -> None:
        self.threshold = threshold
        self.bandwidth = bandwidth
        self.grid_points = grid_points
        self.alpha = alpha
        self.min_effect = min_effect
        self.parameters = parameters

    def fit(self, X: Any, y: Any, limits: Mapping[str, Sequence[float]]) -> "KDESuccess":
        params, lim, X, positive = self._fit_input(X, y, limits)
        m = X.shape[0]
        if m == 0:
            raise SbaesValueError("KDESuccess.fit needs at least one sample.")
        wi = weight_indexes(X, positive, lim, params, alpha=self.alpha, min_effect=self.min_effect)
        dims = tuple(p for p in wi.order() if wi.weights[p] > 0)
        self.weights_ = dict(wi.weights)
        self.dims_ = dims
        if not dims:
            # Nothing matters: the probability is one number everywhere.
            p = float(positive.mean())
            self.probability_ = np.array(p)
            self.region_ = Region.whole(lim) if p > self.threshold else Region.empty(lim)
            self.best_state_ = {q: 0.5 * (lim[q][0] + lim[q][1]) for q in params}
            self._fitted = True
            return self
        d = len(dims)
        g = self.grid_points or max(2, min(32, int(math.floor(_MAX_GRID_CELLS ** (1.0 / d)))))
        grid = HyperGrid(dims, {q: lim[q] for q in dims}, (g,) * d)
        U = normalise(X, lim, params)[:, [params.index(q) for q in dims]]
        flat = grid.flat_index(U)
        tot = np.bincount(flat, minlength=grid.n_cells()).reshape(grid.bins).astype(float)
        pos = np.bincount(flat[positive], minlength=grid.n_cells()).reshape(grid.bins).astype(float)
        if self.bandwidth is None:
            h = U.std(axis=0) * m ** (-1.0 / (d + 4))   # Scott's rule
            h = np.where(h > 0, h, 1.0 / g)
        else:
            h = np.full(d, float(self.bandwidth))
        sigma = h * g  # kernel std in grid cells
        st = ndimage.gaussian_filter(tot, sigma, mode="constant", truncate=4.0)
        sp = ndimage.gaussian_filter(pos, sigma, mode="constant", truncate=4.0)
        floor = 1e-9 * max(st.max(), 1.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            prob = np.where(st > floor, sp / np.maximum(st, floor), np.nan)
        safe = np.nan_to_num(prob, nan=0.0) > self.threshold
        edges = {q: grid.edges(q) for q in dims}
        self.grid_ = grid
        self.bandwidth_ = {q: float(h[j]) for j, q in enumerate(dims)}
        self.probability_ = prob
        self.region_ = Region.from_cells(dims, edges, safe, lim)
        best = np.unravel_index(int(np.nanargmax(prob)), prob.shape)
        centre = {q: 0.5 * (edges[q][i] + edges[q][i + 1]) for q, i in zip(dims, best)}
        self.best_state_ = {q: float(centre.get(q, 0.5 * (lim[q][0] + lim[q][1]))) for q in params}
        self._fitted = True
        return self
