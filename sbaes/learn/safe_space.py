"""FIND-SAFE-STATE-SPACE (Algorithm 1): one safe region per size, then their intersection.

The three size categories (smallest graspable, actual, largest graspable
object of the same shape) are learned independently (lines 1-8); the region
safe for *every* graspable scale is their intersection (line 9).  Each size
may have its own sampling box (e.g. the release height depends on the size),
so limits are given per size; the intersection also intersects the limits.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from sbaes.errors import SbaesValueError
from sbaes.learn.base import LearnerMixin, clone
from sbaes.learn.findhist import FindHist
from sbaes.model.constants import SIZES
from sbaes.model.region import Region, intersect_all


@dataclass(frozen=True, slots=True)
class SafeSpace:
    """Result of FIND-SAFE-STATE-SPACE.

    ``regions`` maps each size and ``"all"`` (the intersection) to a Region;
    ``weights`` maps each size to its WEIGHT-INDEXES; ``learners`` holds the
    fitted learner per size for diagnostics.
    """

    regions: dict[str, Region]
    weights: dict[str, dict[str, float]]
    threshold: float
    samples: dict[str, int]
    learners: dict[str, Any] = field(repr=False, default_factory=dict)
    history: dict[str, list[tuple[tuple[str, ...], float]]] = field(default_factory=dict)

    @property
    def all(self) -> Region:
        return self.regions["all"]


def find_safe_state_space(samples: Mapping[str, tuple[Any, Any]],
                          limits: Mapping[str, Any], *, threshold: float = 0.9,
                          learner: LearnerMixin | None = None,
                          sizes: Sequence[str] | None = None) -> SafeSpace:
    """Algorithm 1.

    Parameters
    ----------
    samples:
        ``{size: (X, y)}`` per size category (Algorithm 1, line 2), or
        ``{size: source}`` with ``source()`` a fresh iterator of ``(X, y)``
        chunks, for learners that stream (``fit_chunks``) over a sample store.
    limits:
        Either one dict ``name -> (lo, hi)`` shared by all sizes, or
        ``{size: limits}`` per size.
    threshold:
        Desired success probability; overrides the learner's own threshold.
    learner:
        A prototype learner (default ``FindHist()``); it is cloned per size.
    sizes:
        Sizes to use, in order (default: those of ``samples``, in the order
        small, middle, large first).
    """
    if not samples:
        raise SbaesValueError("find_safe_state_space needs samples for at least one size.")
    if sizes is None:
        sizes = [s for s in SIZES if s in samples] + [s for s in samples if s not in SIZES]
    if "all" in sizes:
        raise SbaesValueError('"all" is reserved for the intersection; rename that size.')
    proto = learner if learner is not None else FindHist()
    per_size_limits = all(s in limits for s in sizes) and all(
        isinstance(limits[s], Mapping) for s in sizes)
    regions: dict[str, Region] = {}
    weights: dict[str, dict[str, float]] = {}
    learners: dict[str, Any] = {}
    counts: dict[str, int] = {}
    history: dict[str, list[tuple[tuple[str, ...], float]]] = {}
    for size in sizes:                                        # Algorithm 1, line 1
        if size not in samples:
            raise SbaesValueError(f"no samples for size {size!r}; have {sorted(samples)}.")
        lim = limits[size] if per_size_limits else limits
        est = clone(proto)
        if "threshold" in est.get_params():
            est.set_params(threshold=threshold)
        if callable(samples[size]):                           # line 2, streamed
            est.fit_chunks(samples[size], lim)                # lines 3-7
            counts[size] = int(est.n_samples_)
        else:
            X, y = samples[size]                              # line 2
            est.fit(X, y, lim)                                # lines 3-7
            counts[size] = int(len(y))
        regions[size] = est.region_
        weights[size] = dict(getattr(est, "weights_", {}))
        learners[size] = est
        history[size] = [(tuple(s.dims), s.max_rate) for s in getattr(est, "history_", [])]
    regions["all"] = intersect_all(regions[s] for s in sizes)  # line 9
    return SafeSpace(regions, weights, float(threshold), counts, learners, history)
