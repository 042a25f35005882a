"""Enclosing-ellipsoid drop region (Jorgensen et al. 2012), as a baseline.

Jorgensen et al. fit the largest ellipsoid that contains only positive
samples.  The general problem (largest empty ellipsoid among negatives,
around positives) is a hard non-convex search; we use a documented
approximation:

1. only the parameters WEIGHT-INDEXES finds relevant are used (Jorgensen et
   al. assume two relevant parameters; irrelevant ones are free);
2. the centre is the densest-positive spot: among the trusted HyperGrid
   cells whose success rate is statistically as high as the best one's
   (overlapping Wilson intervals), the cell nearest to their common centroid;
   the centre is the mean of the positives in it;
3. the ellipsoid is axis-aligned in normalised units, with semi-axes
   proportional to the spread (std) of the positives per parameter;
4. it grows from the centre until it touches the first negative sample
   (``tolerance=0``, Jorgensen's "only positives"), or until the share of
   negatives inside would exceed ``tolerance`` (for noisy labels, where a
   strictly negative-free ellipsoid collapses to a point).

``region_`` is the largest axis-aligned box inscribed in the ellipsoid
(half-widths ``a_j / sqrt(d)``), clipped to the limits: an inner, exportable
approximation; ``predict`` uses the ellipsoid itself.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.learn.base import (
    LearnerMixin,
    check_X,
    int_at_least,
    nonneg_float,
    open_unit_float,
    parameter_names,
    unit_float_closed_open,
)
from sbaes.learn.grid import HyperGrid
from sbaes.learn.validation import wilson
from sbaes.learn.weights import normalise, weight_indexes
from sbaes.model.constants import PARAMETERS
from sbaes.model.region import Box, Region


class EnclosingEllipsoid(LearnerMixin):
    """Axis-aligned ellipsoid of (almost) only positives around the best spot.

    Parameters
    ----------
    tolerance:
        Largest share of negatives allowed inside (0 = touches the first negative).
    min_count:
        Smallest trusted cell when looking for the centre; also the fewest
        samples the ellipsoid holds before ``tolerance`` is applied.
    alpha, min_effect:
        WEIGHT-INDEXES settings for choosing the relevant parameters.
    parameters:
        Column names of ``X``.
    """

    _parameter_constraints = {
        "tolerance": unit_float_closed_open(),
        "min_count": int_at_least(1),
        "alpha": open_unit_float(),
        "min_effect": nonneg_float(),
        "parameters": parameter_names(),
    }

    def __init__(self, tolerance: float = 0.0, min_count: int = 30, alpha: float = 1e-3,
                 min_effect: float = 0.02,
                 parameters: Sequence[str] = PARAMETERS) -> None:
        self.tolerance = tolerance
        self.min_count = min_count
        self.alpha = alpha
        self.min_effect = min_effect
        self.parameters = parameters

    def fit(self, X: Any, y: Any, limits: Mapping[str, Sequence[float]]) -> "EnclosingEllipsoid":
        params, lim, X, positive = self._fit_input(X, y, limits)
        if not positive.any():
            raise SbaesValueError("EnclosingEllipsoid needs at least one positive sample.")
        wi = weight_indexes(X, positive, lim, params, alpha=self.alpha, min_effect=self.min_effect)
        dims = tuple(p for p in wi.order() if wi.weights[p] > 0) or params
        cols = [params.index(d) for d in dims]
        U = normalise(X, lim, params)[:, cols]

        # Centre: the densest-positive spot.  Cells whose rate cannot be told
        # apart from the best one (Wilson intervals overlap) are candidates;
        # the centre is the positives' mean in the candidate cell nearest to
        # the centroid of all candidates' positives (robust to label noise).
        grid = HyperGrid.from_samples({d: lim[d] for d in dims}, dims, X.shape[0])
        flat = grid.flat_index(U)
        tot = np.bincount(flat, minlength=grid.n_cells())
        pos = np.bincount(flat[positive], minlength=grid.n_cells())
        trusted = tot >= self.min_count
        if not trusted.any():
            trusted = tot > 0
        lower, upper = wilson(pos, tot)
        best_lower = float(np.max(np.where(trusted, lower, -1.0)))
        cand = trusted & (upper >= best_lower) & (pos > 0)
        in_cand = cand[flat] & positive
        centroid = U[in_cand].mean(axis=0)
        cells = np.nonzero(cand)[0]
        cell_centres = (np.column_stack(np.unravel_index(cells, grid.bins)) + 0.5) / np.array(grid.bins)
        best = int(cells[np.argmin(((cell_centres - centroid) ** 2).sum(axis=1))])
        centre = U[(flat == best) & positive].mean(axis=0)

        # Shape: spread of the positives; radius: grow until the criterion breaks.
        scale = U[positive].std(axis=0)
        scale = np.where(scale > 0, scale, 1.0 / math.sqrt(12.0))
        rho = np.sqrt((((U - centre) / scale) ** 2).sum(axis=1))
        order = np.argsort(rho, kind="stable")
        neg_sorted = ~positive[order]
        if self.tolerance == 0.0:
            hits = np.nonzero(neg_sorted)[0]
            k = int(hits[0]) if hits.size else rho.size
        else:
            count = np.arange(1, rho.size + 1)
            bad = (np.cumsum(neg_sorted) > self.tolerance * count) & (count >= self.min_count)
            hits = np.nonzero(bad)[0]
            k = int(hits[0]) if hits.size else rho.size
        # The boundary passes through the first offending sample; shrink by a
        # hair so rounding in ``predict`` never puts that sample inside.
        radius = (float(rho[order[k]]) * (1 - 1e-9) if k < rho.size
                  else float(rho.max()) * (1 + 1e-9))

        span = np.array([lim[d][1] - lim[d][0] for d in dims])
        lo = np.array([lim[d][0] for d in dims])
        self.dims_ = dims
        self.weights_ = dict(wi.weights)
        self.limits_ = lim
        self.centre_ = {d: float(lo[j] + centre[j] * span[j]) for j, d in enumerate(dims)}
        self.semi_axes_ = {d: float(radius * scale[j] * span[j]) for j, d in enumerate(dims)}
        self.n_inside_ = int(k)
        half = {d: self.semi_axes_[d] / math.sqrt(len(dims)) for d in dims}
        box = Box({d: (self.centre_[d] - half[d], self.centre_[d] + half[d]) for d in dims})
        self.region_ = Region(dims, (box,), lim)
        self.best_state_ = {p: self.centre_.get(p, 0.5 * (lim[p][0] + lim[p][1])) for p in params}
        self._fitted = True
        return self

    def predict(self, X: Any) -> np.ndarray:
        """True inside the ellipsoid and the limits."""
        self._check_is_fitted()
        params = tuple(self.parameters)
        X = check_X(X, params)
        inside = np.ones(X.shape[0], dtype=bool)
        for j, p in enumerate(params):
            lo, hi = self.limits_[p]
            inside &= (X[:, j] >= lo) & (X[:, j] <= hi)
        r2 = np.zeros(X.shape[0])
        for d in self.dims_:
            a = self.semi_axes_[d]
            r2 += ((X[:, params.index(d)] - self.centre_[d]) / a) ** 2 if a > 0 else np.inf
        return inside & (r2 < 1.0)
