"""The best guarantee a run's labels allow: per size, the highest threshold at which the
learner's region is non-empty, and the intersection's best common threshold.

Nothing is labelled again: each threshold is asked of the statistics the learner already
holds (FIND-HIST's histogram, ``FindHist.region_at``; the adaptive rounds' cells, judged
on each size's own releases). The thresholds tried are a grid of ``STEP`` from the top
down, and the first that gives a non-empty region is the answer: a scan, not a
bisection, because FIND-HIST stops adding dims once a cell beats the threshold, so a
region at one threshold is not nested in the region at a lower one, and whether the
sizes' regions still intersect need not change only once. Each look costs a histogram
marginal (or a pass over the cells), so the whole search costs seconds (2.6 s for three
sizes of 60,000 uniform labels on a loaded machine) beside the minutes of the fit.

What it is: the best threshold *this learner finds on these labels*, an optimistic one
(the highest of many noisy cell rates). The region learned there is validated on fresh
releases like every region; its verdict, not the search, is the guarantee
(docs/learning.md, "The best threshold").
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from sbaes.learn.adaptive import AdaptiveLearner
from sbaes.learn.adaptive.cells import in_cell
from sbaes.learn.findhist import FindHist
from sbaes.learn.validation import wilson
from sbaes.model.constants import PARAMETERS
from sbaes.model.region import Region, intersect_all

#: The thresholds tried: 0.99, 0.98, ..., 0.01 (a user's threshold is given in hundredths).
STEP = 0.01
GRID = tuple(round(k * STEP, 2) for k in range(99, 0, -1))

#: How the best threshold was searched, recorded in safe_region.json.
FIND_HIST = "find-hist histogram of the uniform labels"
ADAPTIVE_CELLS = ("adaptive cells, each size's own releases of the rounds, and the boxes "
                  "confirmed at the labelling threshold")

RegionAt = Callable[[float], Region]


@dataclass(frozen=True, slots=True)
class Best:
    """The best threshold of one region: None if it is empty at every threshold of the
    grid. ``share``: the region's share of its limits there; ``recall``: per size, the
    share of its successful uniform releases the region holds."""

    threshold: float | None
    share: float = 0.0
    recall: Mapping[str, float] = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"threshold": self.threshold, "share": self.share,
                "recall": {s: None if r != r else r for s, r in self.recall.items()}}


@dataclass(frozen=True, slots=True)
class BestThresholds:
    """Per size its best threshold, and the intersection's best common one (``all``)."""

    sizes: Mapping[str, Best]
    all: Best
    source: str
    certified: bool = False

    def to_json(self) -> dict:
        """What safe_region.json records under ``best_threshold`` (docs/formats.md)."""
        return {"source": self.source, "step": STEP, "certified": self.certified,
                "sizes": {s: b.to_json() for s, b in self.sizes.items()},
                "all": self.all.to_json()}


def highest(nonempty: Callable[[float], bool], below: float = 1.0) -> float | None:
    """The highest threshold of the grid, below ``below`` too, at which ``nonempty`` holds."""
    return next((t for t in GRID if t <= below + 1e-12 and nonempty(t)), None)


def _recall(region: Region, successes: Mapping[str, np.ndarray], sizes: Sequence[str]) -> dict:
    out = {}
    for size in sizes:
        X = successes[size]
        out[size] = float(region.contains(X, PARAMETERS).mean()) if len(X) else float("nan")
    return out


def search(region_at: Mapping[str, RegionAt], successes: Mapping[str, np.ndarray], *,
           source: str, nonempty_at: Mapping[str, Callable[[float], bool]] | None = None,
           certified: bool = False) -> BestThresholds:
    """The best threshold of each size's region and of their intersection.

    ``region_at[size](t)`` is the size's region at threshold ``t`` (from the learner's own
    statistics); ``nonempty_at[size](t)``, if given, says cheaply whether it is non-empty;
    ``successes[size]`` holds the size's successful uniform releases (rows of every
    parameter), on which the recall is measured.
    """
    sizes = list(region_at)
    nonempty_at = nonempty_at or {s: (lambda t, f=region_at[s]: not f(t).is_empty()) for s in sizes}
    per_size = {}
    for size in sizes:
        t = highest(nonempty_at[size])
        if t is None:
            per_size[size] = Best(None)
            continue
        region = region_at[size](t)
        per_size[size] = Best(t, region.fraction(), _recall(region, successes, [size]))
    common = None
    if all(b.threshold is not None for b in per_size.values()):
        # Every size must be non-empty, so the lowest of the sizes' bests bounds it.
        top = min(b.threshold for b in per_size.values())
        common = highest(lambda t: not intersect_all(region_at[s](t) for s in sizes).is_empty(), top)
    if common is None:
        return BestThresholds(per_size, Best(None), source, certified)
    region = intersect_all(region_at[s](common) for s in sizes)
    return BestThresholds(per_size, Best(common, region.fraction(), _recall(region, successes, sizes)),
                          source, certified)


def find_hist_search(learners: Mapping[str, FindHist],
                     successes: Mapping[str, np.ndarray]) -> BestThresholds:
    """The best thresholds of fitted FIND-HIST learners, one per size."""
    certified = any(learner.certified for learner in learners.values())
    return search({s: learner.region_at for s, learner in learners.items()}, successes,
                  nonempty_at={s: learner.any_safe_at for s, learner in learners.items()},
                  source=FIND_HIST, certified=certified)


class CellRegions:
    """A size's region at any threshold from the adaptive rounds: the final cells within
    its reach whose own releases (at least ``min_samples`` of them) have a Wilson lower
    bound at the rounds' ``z`` at or above the threshold, the rule by which the rounds call
    a cell safe (without its slice checks); and, at thresholds up to the labelling one, the
    boxes the confirmation round confirmed (they reach the labelling threshold, so every
    lower one too). The confirmation's releases are not counted in the cells: they tested
    boxes at the labelling threshold, not these cells."""

    def __init__(self, learner: AdaptiveLearner) -> None:
        r = learner.refinement_
        self.labelled = float(r.threshold)
        self.confirmed = learner.region_
        self.dims = r.dims
        self.limits = dict(r.limits)
        options = r.options
        leaves = [c for c in r.cuts.judge(r.threshold, options) if r.reachable(c)]
        U = r.unit(r.X) if self.dims else np.zeros((len(r.y), 0))
        n = np.array([int(in_cell(U, c).sum()) for c in leaves], dtype=np.int64)
        s = np.array([int(r.y[in_cell(U, c)].sum()) for c in leaves], dtype=np.int64)
        lower = np.asarray(wilson(s, n, options.z)[0]) if len(leaves) else np.zeros(0)
        self.lower = np.where(n >= options.min_samples, lower, -1.0)
        self.boxes = [r.clip(r.cuts.frame_box(c.lo, c.hi)) for c in leaves]

    def _with_confirmed(self, threshold: float) -> bool:
        return threshold <= self.labelled + 1e-12 and not self.confirmed.is_empty()

    def nonempty(self, threshold: float) -> bool:
        return bool(np.any(self.lower >= threshold)) or self._with_confirmed(threshold)

    def __call__(self, threshold: float) -> Region:
        kept = [b for b, lo in zip(self.boxes, self.lower) if lo >= threshold]
        if self._with_confirmed(threshold):
            kept += list(self.confirmed.boxes)
        if not self.dims:
            return Region.whole(self.limits) if kept else Region.empty(self.limits)
        return Region(self.dims, tuple(kept), self.limits)


def adaptive_search(learners: Mapping[str, AdaptiveLearner],
                    successes: Mapping[str, np.ndarray]) -> tuple[BestThresholds, dict[str, CellRegions]]:
    """The best thresholds of replayed adaptive learners, from their cells; and each
    size's cell regions (to learn at the threshold found)."""
    cells = {s: CellRegions(learner) for s, learner in learners.items()}
    found = search(cells, successes, nonempty_at={s: c.nonempty for s, c in cells.items()},
                   source=ADAPTIVE_CELLS)
    return found, cells
