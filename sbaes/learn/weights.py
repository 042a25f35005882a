"""WEIGHT-INDEXES (Algorithm 2): how much each parameter matters for the outcome.

Interpretation of the paper's line 3 ("IMP_p <- 0 if KS-test(PosSamples_p) > 0"):
a two-sample Kolmogorov-Smirnov test of the positives against the negatives of
parameter p.  The parameter is unimportant when the test cannot tell the two
apart (p-value > ``alpha``) *or* the difference is too small to matter (KS
statistic < ``min_effect``): with millions of samples every tiny difference
is "significant", so a significance test alone would keep every parameter.

Otherwise (line 4) ``IMP_p = |dmean| + |dstd| + |dskew| + |dkurt|`` of the
positive and negative distributions of p, computed on p normalised to [0, 1]
by its limits, so that a parameter in metres and one in radians are compared
on the same scale (skewness and kurtosis are scale-free anyway).  Line 2:
``W_p = IMP_p / sum(IMP)``, all zero when the sum is zero.

Everything here can be accumulated chunk by chunk (:class:`WeightAccumulator`)
for data that does not fit in memory: moments merge exactly (Pebay's
formulas for central moments), and the KS statistic is taken from cumulative
histograms on ``n_bins`` bins over the limits ("binned KS", see
:func:`binned_ks`).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from sbaes.errors import SbaesValueError

#: Above this many samples in a class, :func:`weight_indexes` uses the binned KS.
EXACT_KS_MAX = 2_000_000
#: Bins of the cumulative histograms of the binned KS.
KS_BINS = 4096


def normalise(X: np.ndarray, limits: Mapping[str, tuple[float, float]],
              parameters: Sequence[str]) -> np.ndarray:
    """Columns mapped to [0, 1] by their limits (lo -> 0, hi -> 1)."""
    lo = np.array([limits[p][0] for p in parameters])
    span = np.array([limits[p][1] - limits[p][0] for p in parameters])
    return (X - lo) / span


# --------------------------------------------------------------------------
# Streaming moments
# --------------------------------------------------------------------------

@dataclass(slots=True)
class MomentAccumulator:
    """Count, mean and central sums M2..M4 per column, mergeable across chunks.

    Chunks are combined with Pebay's (2008) pairwise update, which is exact and
    stays stable for 10^7+ samples, unlike raw sums of powers.
    """

    n_columns: int
    n: int = 0
    mean: np.ndarray = field(default=None)  # type: ignore[assignment]
    m2: np.ndarray = field(default=None)  # type: ignore[assignment]
    m3: np.ndarray = field(default=None)  # type: ignore[assignment]
    m4: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        zeros = np.zeros(self.n_columns)
        self.mean = zeros.copy() if self.mean is None else self.mean
        self.m2 = zeros.copy() if self.m2 is None else self.m2
        self.m3 = zeros.copy() if self.m3 is None else self.m3
        self.m4 = zeros.copy() if self.m4 is None else self.m4

    def update(self, X: np.ndarray) -> "MomentAccumulator":
        """Add the rows of ``X`` (k, n_columns)."""
        k = X.shape[0]
        if k == 0:
            return self
        mean_b = X.mean(axis=0)
        d = X - mean_b
        d2 = d * d
        m2_b = d2.sum(axis=0)
        m3_b = (d2 * d).sum(axis=0)
        m4_b = (d2 * d2).sum(axis=0)
        self._merge(k, mean_b, m2_b, m3_b, m4_b)
        return self

    def merge(self, other: "MomentAccumulator") -> "MomentAccumulator":
        """Add everything ``other`` has seen."""
        if other.n:
            self._merge(other.n, other.mean, other.m2, other.m3, other.m4)
        return self

    def _merge(self, nb: int, mean_b, m2_b, m3_b, m4_b) -> None:
        na = self.n
        if na == 0:
            self.n, self.mean, self.m2, self.m3, self.m4 = (
                nb, mean_b.copy(), m2_b.copy(), m3_b.copy(), m4_b.copy())
            return
        n = na + nb
        delta = mean_b - self.mean
        d_n = delta / n
        m2 = self.m2 + m2_b + delta * d_n * na * nb
        m3 = (self.m3 + m3_b + delta * d_n * d_n * na * nb * (na - nb)
              + 3.0 * d_n * (na * m2_b - nb * self.m2))
        m4 = (self.m4 + m4_b
              + delta * d_n ** 3 * na * nb * (na * na - na * nb + nb * nb)
              + 6.0 * d_n * d_n * (na * na * m2_b + nb * nb * self.m2)
              + 4.0 * d_n * (na * m3_b - nb * self.m3))
        self.n, self.mean, self.m2, self.m3, self.m4 = n, self.mean + d_n * nb, m2, m3, m4

    def moments(self) -> "Moments":
        """Population mean, std, skewness and excess kurtosis (scipy's biased defaults)."""
        n = max(self.n, 1)
        var = self.m2 / n
        with np.errstate(invalid="ignore", divide="ignore"):
            skew = np.where(var > 0, (self.m3 / n) / var ** 1.5, 0.0)
            kurt = np.where(var > 0, (self.m4 / n) / var ** 2 - 3.0, 0.0)
        return Moments(self.n, self.mean.copy(), np.sqrt(var), skew, kurt)


@dataclass(frozen=True, slots=True)
class Moments:
    """The four moments WEIGHT-INDEXES compares, one entry per parameter."""

    n: int
    mean: np.ndarray
    std: np.ndarray
    skew: np.ndarray
    kurt: np.ndarray


# --------------------------------------------------------------------------
# KS statistics
# --------------------------------------------------------------------------

def ks_pvalue(d: float, n1: int, n2: int) -> float:
    """Asymptotic two-sample KS p-value, as scipy's ``ks_2samp(method='asymp')``."""
    if n1 == 0 or n2 == 0:
        return 1.0
    en = n1 * n2 / (n1 + n2)
    return float(stats.kstwo.sf(d, max(1, int(round(en)))))


def binned_ks(hist_pos: np.ndarray, hist_neg: np.ndarray) -> float:
    """KS statistic from two histograms on the same bins: max |CDF_pos - CDF_neg|.

    Evaluated at bin edges, so it never exceeds the exact statistic and falls
    short of it by at most the larger per-bin probability mass of the two
    classes (about 1/4096 for uniform sampling on 4096 bins), far below
    ``min_effect``.
    """
    n1, n2 = hist_pos.sum(), hist_neg.sum()
    if n1 == 0 or n2 == 0:
        return 0.0
    cdf1 = np.cumsum(hist_pos) / n1
    cdf2 = np.cumsum(hist_neg) / n2
    return float(np.max(np.abs(cdf1 - cdf2)))


@dataclass(slots=True)
class WeightAccumulator:
    """Streaming state of WEIGHT-INDEXES: moments and binned CDFs per class.

    Works on normalised data (columns in [0, 1]); call :meth:`update` per chunk
    and :meth:`result` at the end.
    """

    n_columns: int
    n_bins: int = KS_BINS
    pos: MomentAccumulator = field(default=None)  # type: ignore[assignment]
    neg: MomentAccumulator = field(default=None)  # type: ignore[assignment]
    hist_pos: np.ndarray = field(default=None)  # type: ignore[assignment]
    hist_neg: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        self.pos = self.pos or MomentAccumulator(self.n_columns)
        self.neg = self.neg or MomentAccumulator(self.n_columns)
        shape = (self.n_columns, self.n_bins)
        self.hist_pos = np.zeros(shape, np.int64) if self.hist_pos is None else self.hist_pos
        self.hist_neg = np.zeros(shape, np.int64) if self.hist_neg is None else self.hist_neg

    def update(self, U: np.ndarray, positive: np.ndarray) -> "WeightAccumulator":
        """Add a chunk of normalised states ``U`` with boolean labels."""
        up, un = U[positive], U[~positive]
        self.pos.update(up)
        self.neg.update(un)
        self._hist(up, self.hist_pos)
        self._hist(un, self.hist_neg)
        return self

    def _hist(self, U: np.ndarray, out: np.ndarray) -> None:
        if U.shape[0] == 0:
            return
        idx = np.clip((U * self.n_bins).astype(np.int64), 0, self.n_bins - 1)
        offsets = np.arange(self.n_columns, dtype=np.int64) * self.n_bins
        out += np.bincount((idx + offsets).ravel(),
                           minlength=self.n_columns * self.n_bins).reshape(out.shape)

    def result(self, parameters: Sequence[str], *, alpha: float = 1e-3,
               min_effect: float = 0.02) -> "WeightIndexes":
        d = np.array([binned_ks(self.hist_pos[j], self.hist_neg[j])
                      for j in range(self.n_columns)])
        return _finish(parameters, self.pos.moments(), self.neg.moments(), d,
                       alpha=alpha, min_effect=min_effect, method="binned")


# --------------------------------------------------------------------------
# Result and the in-memory entry point
# --------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class WeightIndexes:
    """Outcome of WEIGHT-INDEXES, with the evidence behind each weight."""

    parameters: tuple[str, ...]
    weights: dict[str, float]
    importance: dict[str, float]
    ks_statistic: dict[str, float]
    ks_pvalue: dict[str, float]
    method: str  # "exact" or "binned" KS
    n_positive: int
    n_negative: int

    def order(self) -> tuple[str, ...]:
        """Parameters by decreasing weight (ties keep the parameter order)."""
        w = np.array([self.weights[p] for p in self.parameters])
        return tuple(self.parameters[i] for i in np.argsort(-w, kind="stable"))

    def nonzero(self) -> int:
        """Number of non-zero weights (the bound of Algorithm 3, line 2)."""
        return sum(1 for w in self.weights.values() if w > 0)


def _finish(parameters: Sequence[str], mp: Moments, mn: Moments, d: np.ndarray, *,
            alpha: float, min_effect: float, method: str,
            pvals: np.ndarray | None = None) -> WeightIndexes:
    parameters = tuple(parameters)
    if pvals is None:
        pvals = np.array([ks_pvalue(float(dj), mp.n, mn.n) for dj in d])
    # Algorithm 2, line 4: sum of absolute moment differences.
    imp = (np.abs(mp.mean - mn.mean) + np.abs(mp.std - mn.std)
           + np.abs(mp.skew - mn.skew) + np.abs(mp.kurt - mn.kurt))
    # Algorithm 2, line 3: the KS test finds no (relevant) difference -> IMP = 0.
    unimportant = (pvals > alpha) | (d < min_effect)
    if mp.n == 0 or mn.n == 0:
        unimportant[:] = True  # one class only: nothing separates outcomes
    imp = np.where(unimportant, 0.0, imp)
    total = imp.sum()
    # Algorithm 2, line 2: normalise to weights.
    w = imp / total if total > 0 else np.zeros_like(imp)
    return WeightIndexes(
        parameters=parameters,
        weights={p: float(w[j]) for j, p in enumerate(parameters)},
        importance={p: float(imp[j]) for j, p in enumerate(parameters)},
        ks_statistic={p: float(d[j]) for j, p in enumerate(parameters)},
        ks_pvalue={p: float(pvals[j]) for j, p in enumerate(parameters)},
        method=method, n_positive=int(mp.n), n_negative=int(mn.n))


def weight_indexes(X: np.ndarray, positive: np.ndarray,
                   limits: Mapping[str, tuple[float, float]],
                   parameters: Sequence[str], *, alpha: float = 1e-3,
                   min_effect: float = 0.02,
                   exact_max: int = EXACT_KS_MAX) -> WeightIndexes:
    """WEIGHT-INDEXES on in-memory data.

    ``positive`` is a boolean label array.  The KS statistic is exact (scipy's
    ``ks_2samp``) while both classes have at most ``exact_max`` samples, and
    binned beyond that, as in the streaming path.
    """
    if not 0.0 < alpha < 1.0:
        raise SbaesValueError(f"alpha must be in (0, 1); got {alpha}.")
    U = normalise(X, limits, parameters)
    n_pos = int(positive.sum())
    n_neg = int(positive.size - n_pos)
    if max(n_pos, n_neg) > exact_max:
        acc = WeightAccumulator(len(parameters))
        acc.update(U, positive)
        return acc.result(parameters, alpha=alpha, min_effect=min_effect)
    up, un = U[positive], U[~positive]
    mp = MomentAccumulator(len(parameters)).update(up).moments()
    mn = MomentAccumulator(len(parameters)).update(un).moments()
    d = np.zeros(len(parameters))
    pvals = np.ones(len(parameters))
    if n_pos and n_neg:
        for j in range(len(parameters)):
            # scipy picks the exact distribution for small samples, asymptotic beyond.
            res = stats.ks_2samp(up[:, j], un[:, j])
            d[j], pvals[j] = res.statistic, res.pvalue
    return _finish(parameters, mp, mn, d, alpha=alpha, min_effect=min_effect,
                   method="exact", pvals=pvals)
