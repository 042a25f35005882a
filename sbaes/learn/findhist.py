"""FIND-HIST (Algorithm 3) and the FindHist learner (Algorithm 1, lines 2-7).

FIND-HIST builds a histogram on the most important dimension, and adds
dimensions in order of decreasing weight until some hyper-rectangle reaches
the threshold.  ``F`` here is the *success rate* per hyper-rectangle
(positives / all samples in it): the paper compares ``max F`` with a
probability ``threshold``, which only makes sense for a rate, and the rate is
what Algorithm 1, line 7 ("HR : F > threshold") needs to mean "safe with the
desired probability".  Cells with fewer than ``min_count`` samples are not
trusted: they neither stop the loop nor become safe.

Data that does not fit in memory goes through :meth:`FindHist.fit_chunks` or
:meth:`FindHist.partial_fit`: moments and binned CDFs feed WEIGHT-INDEXES, and
one n-D histogram of positives and totals (np.ravel_multi_index + bincount)
is accumulated once; every candidate histogram of Algorithm 3 is a
marginal of it.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.learn.base import (
    LearnerMixin,
    bins_spec,
    boolean,
    check_in_limits,
    check_limits,
    check_X,
    check_y,
    int_at_least,
    nonneg_float,
    one_of,
    open_unit_float,
    parameter_names,
)
from sbaes.learn.grid import SAMPLES_PER_BIN, HyperGrid, default_bins
from sbaes.learn.validation import wilson
from sbaes.learn.weights import (
    WeightAccumulator,
    WeightIndexes,
    normalise,
    weight_indexes,
)
from sbaes.model.constants import PARAMETERS
from sbaes.model.region import Region

#: Largest n-D histogram the streaming path accumulates (two int64 arrays).
MAX_HIST_CELLS = 1 << 24

Histogram = Callable[[tuple[str, ...]], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True, slots=True)
class HistStep:
    """One pass of Algorithm 3's while loop: the dims tried and the max trusted F."""

    dims: tuple[str, ...]
    max_rate: float
    trusted_cells: int


@dataclass(frozen=True, slots=True)
class FindHistResult:
    """What FIND-HIST returns: the final dims, counts and rates on their grid."""

    dims: tuple[str, ...]
    positives: np.ndarray
    counts: np.ndarray
    rate: np.ndarray
    trusted: np.ndarray
    max_rate: float
    steps: tuple[HistStep, ...]


def find_hist(weights: WeightIndexes, histogram: Histogram, threshold: float,
              min_count: int) -> FindHistResult:
    """Algorithm 3.  ``histogram(dims)`` returns (positives, totals) on the grid of dims.

    With no non-zero weight the loop never runs; we then return the 0-D
    histogram (the whole sampling box as one cell), so that a task that
    always (or never) succeeds still gets a well-defined answer.
    """
    order = weights.order()
    n_nonzero = weights.nonzero()
    dim_f, max_rate = 1, 0.0                      # Algorithm 3, line 1
    dims: tuple[str, ...] = ()
    pos, tot = histogram(dims)
    steps = []
    rate, trusted = _rates(pos, tot, min_count)
    if n_nonzero == 0:
        max_rate = float(rate[trusted].max()) if trusted.any() else 0.0
    while max_rate <= threshold and dim_f <= n_nonzero:   # Algorithm 3, line 2
        dims = order[:dim_f]                       # Algorithm 3, line 3
        pos, tot = histogram(dims)                 # Algorithm 3, lines 4-6
        rate, trusted = _rates(pos, tot, min_count)
        max_rate = float(rate[trusted].max()) if trusted.any() else 0.0   # line 7
        steps.append(HistStep(dims, max_rate, int(trusted.sum())))
        dim_f += 1                                 # Algorithm 3, line 8
    return FindHistResult(dims, pos, tot, rate, trusted, max_rate, tuple(steps))


def _rates(pos: np.ndarray, tot: np.ndarray, min_count: int) -> tuple[np.ndarray, np.ndarray]:
    pos = np.asarray(pos)
    tot = np.asarray(tot)
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(tot > 0, pos / np.maximum(tot, 1), np.nan)
    return rate, tot >= min_count


def _threshold(value: Any, method: str) -> float:
    if not open_unit_float().check(value):
        raise SbaesValueError(f"The 'threshold' argument of FindHist.{method} must be a float "
                              f"in (0, 1). Got {value!r} instead.")
    return float(value)


class _HistAccumulator:
    """Counts of positives and of all samples on the grid of ``dims``."""

    def __init__(self, grid: HyperGrid, dims: Sequence[str]) -> None:
        self.grid, self.dims = grid, tuple(dims)
        n_cells = grid.n_cells(self.dims)
        if n_cells > MAX_HIST_CELLS:
            raise SbaesValueError(
                f"The HyperGrid over {list(self.dims)} has {n_cells} cells, more than the "
                f"{MAX_HIST_CELLS} the streaming histogram holds; pass fewer bins= .")
        self.pos = np.zeros(n_cells, dtype=np.int64)
        self.tot = np.zeros(n_cells, dtype=np.int64)
        self._cols = [grid.parameters.index(d) for d in self.dims]

    def update(self, U: np.ndarray, positive: np.ndarray) -> None:
        flat = self.grid.flat_index(U[:, self._cols], self.dims)
        n = self.tot.size
        self.tot += np.bincount(flat, minlength=n)
        self.pos += np.bincount(flat[positive], minlength=n)

    def marginal(self, dims: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Histogram on ``dims`` (a subset of ours, in the given order) by summing."""
        shape = self.grid.bins_of(self.dims)
        axes = [self.dims.index(d) for d in dims]
        drop = tuple(a for a in range(len(self.dims)) if a not in axes)
        out = []
        for arr in (self.pos, self.tot):
            s = arr.reshape(shape).sum(axis=drop) if drop else arr.reshape(shape)
            kept = sorted(axes)
            out.append(np.transpose(s, [kept.index(a) for a in axes]) if axes else s)
        return out[0], out[1]


class _Stream:
    """State of a streaming fit: fixed limits and accumulators."""

    def __init__(self, limits: dict, parameters: tuple[str, ...], n_bins_ks: int = 4096) -> None:
        self.limits = limits
        self.parameters = parameters
        self.weights = WeightAccumulator(len(parameters), n_bins_ks)
        self.hist: _HistAccumulator | None = None
        self.m = 0


class FindHist(LearnerMixin):
    """Safe region of one size category by FIND-HIST (the paper's learner).

    Parameters
    ----------
    threshold:
        Desired success probability inside the safe region (Algorithm 1).
    bins:
        Bins per parameter: None for the ``grid`` rule, an int for all
        parameters, or a dict by parameter name.
    grid:
        How many bins when ``bins`` is None.  ``"paper"``: the histogram over
        *all* n parameters holds ``samples_per_bin`` samples per cell on average,
        ``b = floor((m / 50) ** (1 / n))`` (the paper's rule).  ``"relevant"``
        (the default, as in the pipeline): the same rule over the parameters WEIGHT-INDEXES kept (non-zero
        weight), the only ones FIND-HIST ever histograms; with 6 parameters of
        which 3 matter, 60 000 samples give 10 bins per dimension instead of 3.
    samples_per_bin:
        The average cell population the rule aims for (the paper: 50).
    min_count:
        Hyper-rectangles with fewer samples are not trusted (neither safe nor
        counted in Algorithm 3, line 7).
    certified:
        If True a cell is safe only when the Wilson 95 % lower bound of its
        rate exceeds ``threshold``; the dims FIND-HIST picks do not change.
    alpha, min_effect:
        KS-test significance level and minimal KS statistic of WEIGHT-INDEXES.
    parameters:
        Column names of ``X``.
    """

    _parameter_constraints = {
        "threshold": open_unit_float(),
        "bins": bins_spec(),
        "grid": one_of("paper", "relevant"),
        "samples_per_bin": int_at_least(1),
        "min_count": int_at_least(1),
        "certified": boolean(),
        "alpha": open_unit_float(),
        "min_effect": nonneg_float(),
        "parameters": parameter_names(),
    }

    def __init__(self, threshold: float = 0.9, bins: int | Mapping[str, int] | None = None,
                 grid: str = "relevant", samples_per_bin: int = SAMPLES_PER_BIN,
                 min_count: int = 30, certified: bool = False, alpha: float = 1e-3,
                 min_effect: float = 0.02,
                 parameters: Sequence[str] = PARAMETERS) -> None:
        self.threshold = threshold
        self.bins = bins
        self.grid = grid
        self.samples_per_bin = samples_per_bin
        self.min_count = min_count
        self.certified = certified
        self.alpha = alpha
        self.min_effect = min_effect
        self.parameters = parameters

    # ------------------------------------------------------------------ fit

    def fit(self, X: Any, y: Any, limits: Mapping[str, Sequence[float]]) -> "FindHist":
        """Learn from in-memory samples (exact KS while a class has <= 2e6 samples)."""
        self._stream = None
        params, lim, X, positive = self._fit_input(X, y, limits)
        if X.shape[0] == 0:
            raise SbaesValueError("FindHist.fit needs at least one sample.")
        # Algorithm 1, lines 3-4: split by label, WEIGHT-INDEXES.
        wi = weight_indexes(X, positive, lim, params, alpha=self.alpha, min_effect=self.min_effect)
        # Algorithm 1, line 5: partition the space of AllSamples_size.
        grid = self._grid_rule(lim, X.shape[0], wi.nonzero())
        U = normalise(X, lim, params)

        def histogram(dims: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
            shape = grid.bins_of(dims)
            cols = [params.index(d) for d in dims]
            flat = grid.flat_index(U[:, cols], dims)
            n = grid.n_cells(dims)
            tot = np.bincount(flat, minlength=n).reshape(shape)
            pos = np.bincount(flat[positive], minlength=n).reshape(shape)
            return pos, tot

        return self._finish(wi, grid, histogram, lim, X.shape[0])

    def fit_chunks(self, chunks: Iterable[tuple[Any, Any]] | Callable[[], Iterable[tuple[Any, Any]]],
                   limits: Mapping[str, Sequence[float]], *,
                   n_samples: int | None = None) -> "FindHist":
        """Learn from chunks ``(X, y)`` without holding all samples in memory.

        ``chunks`` is a re-iterable (a list, or an object whose ``__iter__``
        starts over) or a zero-argument callable returning a fresh iterator.
        Then two passes are made: WEIGHT-INDEXES (moments + binned KS) and the
        sample count first, the histogram on the non-zero-weight dims second.
        A one-shot iterator is read once; that needs the grid fixed up front by
        ``bins=`` (an int or a dict covering every parameter) or ``n_samples=``.
        The KS statistic is always binned here (4096 bins over the limits).
        """
        self._validate_params()
        self._stream = None
        params = tuple(self.parameters)
        lim = check_limits(limits, params)
        if callable(chunks):
            source = chunks
        elif iter(chunks) is chunks:
            source = None
        else:
            source = lambda: iter(chunks)  # noqa: E731
        if source is None:
            self._require_fixed_grid("fit_chunks with a one-shot iterator")
            if not self._grid_fixed() and n_samples is None:
                raise SbaesValueError(
                    "fit_chunks got a one-shot iterator, so it can read the samples only "
                    "once; pass n_samples= (or bins= for every parameter) to fix the "
                    "HyperGrid, or pass a list or a callable that restarts the chunks.")
            for X, y in chunks:
                self._accumulate(X, y, lim, n_samples)
            return self._finish_stream()
        # Pass 1: sample count and WEIGHT-INDEXES (Algorithm 1, line 4).
        stream = _Stream(lim, params)
        for X, y in source():
            U, positive = self._chunk(X, y, lim)
            stream.weights.update(U, positive)
            stream.m += U.shape[0]
        if stream.m == 0:
            raise SbaesValueError("FindHist.fit_chunks got no samples.")
        wi = stream.weights.result(params, alpha=self.alpha, min_effect=self.min_effect)
        grid = self._grid_rule(lim, stream.m, wi.nonzero())
        # Pass 2: one histogram on all non-zero-weight dims; Algorithm 3's
        # candidates are its marginals.
        hist = _HistAccumulator(grid, wi.order()[:wi.nonzero()])
        for X, y in source():
            U, positive = self._chunk(X, y, lim)
            hist.update(U, positive)
        return self._finish(wi, grid, hist.marginal, lim, stream.m)

    def partial_fit(self, X: Any, y: Any, limits: Mapping[str, Sequence[float]], *,
                    n_samples: int | None = None) -> "FindHist":
        """Add one chunk and refresh the learned attributes.

        The first call fixes limits and HyperGrid: from ``bins=`` if it covers
        every parameter, else from ``n_samples`` (the expected total).
        ``fit`` and ``fit_chunks`` end a running stream: a later
        ``partial_fit`` starts a new one.
        """
        if getattr(self, "_stream", None) is None:
            self._validate_params()
            self._require_fixed_grid("partial_fit")
        self._accumulate(X, y, check_limits(limits, tuple(self.parameters)), n_samples)
        return self._finish_stream()

    # ------------------------------------------------------------------ internals

    def _bins(self):
        return dict(self.bins) if isinstance(self.bins, Mapping) else self.bins

    def _grid_rule(self, lim: dict, m: int, relevant: int) -> HyperGrid:
        """The HyperGrid of Algorithm 1, line 5, for ``m`` samples."""
        params = tuple(self.parameters)
        n = len(params) if self.grid == "paper" else max(1, relevant)
        rule = default_bins(m, n, self.samples_per_bin)
        bins = self._bins()
        if bins is None:
            bins = rule
        elif isinstance(bins, Mapping):
            bins = {p: bins.get(p, rule) for p in params}
        return HyperGrid.from_samples(lim, params, m, bins)

    def _require_fixed_grid(self, where: str) -> None:
        if self.grid == "relevant" and not self._grid_fixed():
            raise SbaesValueError(
                f"{where} cannot use grid='relevant': the grid depends on the weights, "
                "which are known only after all samples are seen; use fit, fit_chunks with "
                "a re-iterable source, or grid='paper'.")

    def _grid_fixed(self) -> bool:
        if self.bins is None:
            return False
        if isinstance(self.bins, Mapping):
            return all(p in self.bins for p in self.parameters)
        return True

    def _chunk(self, X: Any, y: Any, lim: dict) -> tuple[np.ndarray, np.ndarray]:
        params = tuple(self.parameters)
        X = check_X(X, params)
        positive = check_y(y, X.shape[0])
        check_in_limits(X, lim, params)
        return normalise(X, lim, params), positive

    def _accumulate(self, X: Any, y: Any, lim: dict, n_samples: int | None) -> None:
        params = tuple(self.parameters)
        stream = getattr(self, "_stream", None)
        if stream is None:
            if not self._grid_fixed() and n_samples is None:
                raise SbaesValueError(
                    "partial_fit needs bins= for every parameter or n_samples= (the "
                    "expected total) to fix the HyperGrid before all samples are seen.")
            stream = _Stream(lim, params)
            grid = HyperGrid.from_samples(lim, params, n_samples or 0, self._bins())
            stream.hist = _HistAccumulator(grid, params)
            self._stream = stream
        elif stream.limits != lim:
            raise SbaesValueError(
                "partial_fit got limits that differ from the first call's; "
                "call fit or start a new learner for another sampling box.")
        U, positive = self._chunk(X, y, lim)
        stream.weights.update(U, positive)
        stream.hist.update(U, positive)
        stream.m += U.shape[0]

    def _finish_stream(self) -> "FindHist":
        stream = self._stream
        if stream is None or stream.m == 0:
            raise SbaesValueError("FindHist got no samples.")
        wi = stream.weights.result(stream.parameters, alpha=self.alpha,
                                   min_effect=self.min_effect)
        return self._finish(wi, stream.hist.grid, stream.hist.marginal, stream.limits, stream.m)

    def _finish(self, wi: WeightIndexes, grid: HyperGrid, histogram: Histogram,
                lim: dict, m: int) -> "FindHist":
        # Kept so that region_at can ask another threshold of the same statistics.
        self._histogram = histogram
        self.weight_report_ = wi
        self.grid_ = grid
        self.limits_ = lim
        res, safe = self._decide(float(self.threshold))
        region = self._region(res, safe)

        self.weights_ = dict(wi.weights)
        self.order_ = wi.order()
        self.dims_ = res.dims
        self.counts_ = res.counts
        self.positives_ = res.positives
        self.rate_ = res.rate
        self.trusted_ = res.trusted
        self.safe_ = np.asarray(safe)
        self.max_rate_ = res.max_rate
        self.history_ = res.steps
        self.n_samples_ = int(m)
        self.region_ = region
        box = region.largest_box()
        if box is None:
            self.best_state_ = None
        else:
            centre = box.centre()
            self.best_state_ = {p: centre.get(p, 0.5 * (lim[p][0] + lim[p][1]))
                                for p in self.parameters}
        self._fitted = True
        return self

    def _decide(self, threshold: float) -> tuple[FindHistResult, np.ndarray]:
        """Algorithm 1, lines 6-7 at ``threshold``: FIND-HIST's dims and the safe cells."""
        res = find_hist(self.weight_report_, self._histogram, threshold, int(self.min_count))
        # Algorithm 1, line 7: extract HR with F > threshold (trusted cells only).
        if self.certified:
            lower, _ = wilson(res.positives, res.counts)
            safe = res.trusted & (np.asarray(lower) > threshold)
        else:
            safe = res.trusted & (np.nan_to_num(res.rate, nan=0.0) > threshold)
        return res, np.asarray(safe)

    def _region(self, res: FindHistResult, safe: np.ndarray) -> Region:
        edges = {d: self.grid_.edges(d) for d in res.dims}
        return Region.from_cells(res.dims, edges, safe, self.limits_)

    # ------------------------------------------------------------------ use

    def region_at(self, threshold: float) -> Region:
        """The region this fit gives at another ``threshold``, from the same weights, grid
        and histogram: no sample is read again (the dims FIND-HIST picks may differ, as
        they would in a fit at that threshold)."""
        self._check_is_fitted()
        res, safe = self._decide(_threshold(threshold, "region_at"))
        return self._region(res, safe)

    def refit_at(self, threshold: float) -> "FindHist":
        """Set ``threshold`` and learn again from the same statistics, as a fit at it would
        (no sample is read again); returns self."""
        self._check_is_fitted()
        self.threshold = _threshold(threshold, "refit_at")
        return self._finish(self.weight_report_, self.grid_, self._histogram, self.limits_,
                            self.n_samples_)

    def any_safe_at(self, threshold: float) -> bool:
        """Whether :meth:`region_at` would be non-empty (without building it)."""
        self._check_is_fitted()
        return bool(self._decide(_threshold(threshold, "any_safe_at"))[1].any())

    def success_rate(self, X: Any) -> np.ndarray:
        """Estimated success rate of the cell each state falls in (NaN if untrusted or outside)."""
        self._check_is_fitted()
        params = tuple(self.parameters)
        X = check_X(X, params)
        out = np.full(X.shape[0], np.nan)
        inside = np.ones(X.shape[0], dtype=bool)
        for j, p in enumerate(params):
            lo, hi = self.limits_[p]
            inside &= (X[:, j] >= lo) & (X[:, j] <= hi)
        if not self.dims_:
            if bool(self.trusted_):
                out[inside] = float(self.rate_)
            return out
        U = normalise(X[inside], self.limits_, params)
        cols = [params.index(d) for d in self.dims_]
        idx = tuple(self.grid_.bin_index(U[:, cols], self.dims_).T)
        vals = np.where(self.trusted_[idx], self.rate_[idx], np.nan)
        out[inside] = vals
        return out
