"""Adaptive, boundary-focused refinement of the safe region: the statistics, no simulator.

A :class:`Refinement` plans rounds of releases for one size category and learns from
their labels. It sees parameter vectors and labels only (frame-agnostic); drawing the
states, labelling them and keeping them in the store is ``sbaes/sampling/rounds.py``.

1. An initial uniform round over the limits; WEIGHT-INDEXES on it decides which
   parameters the partition splits (those with a non-zero weight).
2. The cells: a binary partition of those parameters, extended from all labels so far.
   A cell with enough releases is *safe* when the Wilson lower bound of its success rate
   reaches the threshold and none of its slices is shown to fall below it; *unsafe* when
   its upper bound is below the threshold and no cut shows a better part (or it is too
   narrow to cut), or below ``unsafe_share`` times the threshold (``min_safe_volume`` of
   the whole box over the cell's volume, if smaller); *open* otherwise. An
   open cell is cut along its most informative parameter (the largest drop of the
   binomial entropy over cuts at ``k / splits`` of its width) when that cut has the
   evidence ``split_evidence`` (likelihood-ratio G); otherwise it gets fresh releases.
   Cells narrower than ``min_width`` are not cut; one that stays open after
   ``max_cell_samples`` is *exhausted* and left out.
3. Refinement rounds give ``cell_samples`` fresh releases to each open cell, most
   promising first, until the refinement budget is spent or no open cell remains.
4. The safe cells every size can reach become few disjoint boxes (``Region.cover``), the
   same for every size (``Cuts.confirmation``, planned for all sizes together); a
   confirmation round of fresh releases (the rest of the budget, at least
   ``confirm_fraction`` of it, no more than raises the expected kept mass) tests each
   box, the small ones of a tier pooled into one item: one-sided Clopper-Pearson at
   ``1 - confidence``, shared by Bonferroni over the items the size tests. Only items
   that pass form the size's region.

What this guarantees (docs/learning.md): with probability at least ``confidence`` every
confirmed item of the region (a box, or a pool of small boxes) has a success
probability, averaged uniformly over it (and over the parameters it leaves free), of at
least the threshold. The in-round decisions only steer sampling and carry no guarantee;
no point-wise guarantee is made.
"""
from __future__ import annotations

import functools
import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats

from sbaes.errors import SbaesValueError
from sbaes.model.region import Box, Region
from sbaes.learn.validation import wilson
from sbaes.learn.weights import WeightIndexes, weight_indexes

SAFE, UNSAFE, OPEN, EXHAUSTED = "safe", "unsafe", "open", "exhausted"
SPARE = 1e-3     # share of the expected kept mass not worth more confirmation releases


@dataclass(frozen=True, slots=True)
class AdaptiveOptions:
    """How the rounds are sized and the cells decided (all part of the store's identity)."""

    threshold: float = 0.9
    confidence: float = 0.95          # family-wise, of the confirmation round
    initial_fraction: float = 0.25    # of the budget: the uniform round
    round_fraction: float = 0.1       # of the budget: each refinement round at most
    confirm_fraction: float = 0.2     # of the budget: kept for the confirmation round
    min_samples: int = 30             # a cell is judged (and each half of a split kept) with this many
    cell_samples: int = 60            # fresh releases per open cell per round
    max_cell_samples: int = 400       # an unsplittable cell open after this many is exhausted
    min_width: float = 1 / 64         # share of a parameter's range below which no split
    splits: int = 8                   # candidate cuts at k / splits of a cell's width
    bins: int = 8                     # slices per parameter of the homogeneity check
    slice_z: float = 1.0              # Wilson bound of a slice: a weak hint of failure suffices to split
    unsafe_share: float = 0.25        # a splittable cell is unsafe if even this share of it cannot be safe
    min_safe_volume: float = 1 / 64   # ... or this share of the whole box, if smaller
    split_evidence: float = 9.0       # likelihood-ratio G a cut needs; a cell without one is resampled
    unsafe_margin: float = 0.1        # an uncut cell this far below the threshold is given up
    z: float = 2.5                    # Wilson bound of the in-round "safe" (stricter than 95 %: the
                                      # confirmation must pass too, and a close call rarely does)
    widen_alpha: float = 1e-4         # KS level at which an undecided band adds a parameter

    def __post_init__(self) -> None:
        def check(name: str, ok: bool, what: str) -> None:
            if not ok:
                raise SbaesValueError(f"The adaptive option '{name}' must be {what}. "
                                      f"Got {getattr(self, name)!r} instead.")
        for name in ("threshold", "confidence", "initial_fraction", "round_fraction",
                     "confirm_fraction", "min_width", "unsafe_share", "unsafe_margin",
                     "min_safe_volume", "widen_alpha"):
            v = getattr(self, name)
            check(name, isinstance(v, (int, float)) and 0 < v < 1, "a number in (0, 1)")
        check("initial_fraction", self.initial_fraction + self.confirm_fraction < 1,
              "such that initial_fraction + confirm_fraction < 1")
        for name in ("min_samples", "cell_samples", "max_cell_samples", "bins", "splits"):
            v = getattr(self, name)
            check(name, isinstance(v, int) and not isinstance(v, bool) and v >= 1, "an int >= 1")
        for name in ("z", "slice_z", "split_evidence"):
            check(name, isinstance(getattr(self, name), (int, float)) and getattr(self, name) > 0,
                  "a positive number")

    def to_config(self) -> dict:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class Block:
    """Releases to draw uniformly inside a box: ``count`` states of stream ``(round, key)``."""

    round: int
    key: int                                   # 64-bit, stable: hash of the cell or box
    count: int
    box: tuple[tuple[str, float, float], ...]  # every parameter, in the refinement's order

    def limits(self) -> dict[str, tuple[float, float]]:
        return {name: (lo, hi) for name, lo, hi in self.box}


def stable_key(text: str) -> int:
    """A 64-bit key of a text that is the same in every process and Python version."""
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "big")


@dataclass(frozen=True, slots=True)
class Cell:
    """A cell of the partition: unit coordinates ``lo``/``hi`` over the split parameters."""

    path: tuple[tuple[int, int, int], ...]   # (parameter, cut k, side) of each split from the root
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    n: int
    successes: int
    status: str

    @property
    def key(self) -> int:
        return stable_key("cell:" + ",".join(f"{d}.{k}{'lr'[s]}" for d, k, s in self.path))

    @property
    def volume(self) -> float:
        return float(np.prod(np.subtract(self.hi, self.lo))) if self.lo else 1.0

    @property
    def rate(self) -> float:
        return self.successes / self.n if self.n else float("nan")


def _entropy(s: np.ndarray, n: np.ndarray) -> np.ndarray:
    """n times the binomial entropy of s successes in n (0 for n == 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(n > 0, s / np.maximum(n, 1), 0.0)
        h = -(np.where(p > 0, p * np.log(np.where(p > 0, p, 1)), 0.0)
              + np.where(p < 1, (1 - p) * np.log(np.where(p < 1, 1 - p, 1)), 0.0))
    return n * h


def partition(U: np.ndarray, positive: np.ndarray, options: AdaptiveOptions,
              splits: dict[tuple, tuple[int, int]] | None = None,
              groups: np.ndarray | None = None) -> list[Cell]:
    """The leaves of the partition of the unit cube over ``U``'s columns, in depth-first order.

    ``U`` holds the releases in unit coordinates of the split parameters (columns in the
    order of preference for ties), ``positive`` their success. ``splits`` (path -> split
    parameter) is the partition of the earlier rounds and is extended in place: a cell once
    split stays split, so no cell is ever judged on releases that are not uniform in it
    (an ancestor's later rounds sample only some of its descendants). ``groups`` (an int
    per release, e.g. its size) pools releases of several kinds: a cell is then safe only
    if no group's releases in it are shown below the threshold (Wilson upper bound at
    ``slice_z``). Deterministic.
    """
    U = np.asarray(U, dtype=np.float64)
    positive = np.asarray(positive, dtype=bool)
    splits = {} if splits is None else splits
    k = U.shape[1]
    t = options.threshold
    leaves: list[Cell] = []
    stack = [((), np.zeros(k), np.ones(k), np.arange(len(U)))]
    while stack:
        path, lo, hi, idx = stack.pop()
        if path in splits:
            d, k = splits[path]
            left = U[idx, d] < lo[d] + (hi[d] - lo[d]) * k / options.splits
        else:
            n = len(idx)
            s = int(positive[idx].sum())
            split, evidence = _best_split(U[idx], positive[idx], lo, hi, options)
            informative = split is not None and evidence >= options.split_evidence
            narrow = not _splittable(lo, hi, options)
            status = OPEN
            if n >= options.min_samples:
                wlo, whi = wilson(s, n, options.z)
                # Below the threshold and no sign of a better part (or no room to find one).
                # A large mixed cell (failing along two opposite faces) may show no single
                # good cut yet: only a clearly low or well-sampled one is given up.
                hopeless = narrow or (split is not None and not informative and (
                    whi < t - options.unsafe_margin or n >= options.max_cell_samples))
                # Not even a safe part of unsafe_share of the cell (or of min_safe_volume of
                # the whole box, if smaller: a rare success is not given up at the root).
                share = min(options.unsafe_share, options.min_safe_volume / float(np.prod(hi - lo)))
                if whi < share * t or (whi < t and hopeless):
                    status = UNSAFE
                elif (wlo >= t and not np.any(_slice_upper(U[idx], positive[idx], lo, hi, options) < t)
                      and (groups is None or not np.any(_group_upper(groups[idx], positive[idx], options) < t))):
                    status = SAFE
            if status != OPEN or not informative:
                if status == OPEN and n >= options.max_cell_samples:
                    # A slice that looked low but, after this many releases, no cut that
                    # separates it: the hint was noise and the whole cell's bound decides.
                    wlo = wilson(s, n, options.z)[0]
                    grouped = groups is None or not np.any(_group_upper(groups[idx], positive[idx], options) < t)
                    status = SAFE if wlo >= t and grouped else EXHAUSTED
                leaves.append(Cell(path, tuple(lo.tolist()), tuple(hi.tolist()), n, s, status))
                continue
            (d, k), left = split
            splits[path] = (d, k)
        cut = lo[d] + (hi[d] - lo[d]) * k / options.splits
        hi_l, lo_r = hi.copy(), lo.copy()
        hi_l[d], lo_r[d] = cut, cut
        # Right first on the stack, so the left child is visited (and listed) first.
        stack.append((path + ((d, k, 1),), lo_r, hi, idx[~left]))
        stack.append((path + ((d, k, 0),), lo, hi_l, idx[left]))
    return leaves


def _in_cell(U: np.ndarray, cell: Cell) -> np.ndarray:
    """Which rows of ``U`` (unit coordinates of the split parameters) lie in the cell: at
    or above its low faces and below its high ones, the box's own high faces included (as
    ``partition`` assigns them)."""
    lo, hi = np.asarray(cell.lo), np.asarray(cell.hi)
    return np.all((U >= lo) & ((U < hi) | (hi >= 1)), axis=1)


def _best_split(U: np.ndarray, positive: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                options: AdaptiveOptions) -> tuple[tuple[tuple[int, int], np.ndarray] | None, float]:
    """The most informative split of a cell and its evidence, or (None, 0) (too narrow or
    too few releases).

    Candidates: every parameter at ``k / splits`` of the cell's width (``k = 1 ..
    splits - 1``), both parts at least ``min_width`` wide and holding ``min_samples``.
    Informative: the largest drop of the binomial entropy, so a cell is cut where its
    success rate changes (at the table's edge) rather than only in halves; ties go to
    the most central cut, then to the wider parameter, then to the earlier column.
    """
    n = len(U)
    if n < 2 * options.min_samples:
        return None, 0.0
    m = options.splits
    s = int(positive.sum())
    whole = float(_entropy(np.array(s), np.array(n)))
    best, best_score = None, None
    for d in range(U.shape[1]):
        width = hi[d] - lo[d]
        ks = np.arange(1, m)
        ok = np.minimum(ks, m - ks) * width / m >= options.min_width * (1 - 1e-9)
        if not ok.any():
            continue
        j = np.clip(((U[:, d] - lo[d]) / width * m).astype(np.int64), 0, m - 1)
        nl = np.cumsum(np.bincount(j, minlength=m))[:-1]
        sl = np.cumsum(np.bincount(j, weights=positive.astype(np.float64), minlength=m))[:-1]
        ok &= (nl >= options.min_samples) & (n - nl >= options.min_samples)
        gain = whole - _entropy(sl, nl) - _entropy(s - sl, n - nl)
        for k in ks[ok]:
            score = (round(float(gain[k - 1]), 9), -abs(2 * k - m), width, -d)
            if best_score is None or score > best_score:
                best, best_score = (d, int(k)), score
    if best is None:
        return None, 0.0
    d, k = best
    left = U[:, d] < lo[d] + (hi[d] - lo[d]) * k / m
    return (best, left), 2 * best_score[0]   # the likelihood-ratio statistic G


def _group_upper(groups: np.ndarray, positive: np.ndarray, options: AdaptiveOptions) -> np.ndarray:
    """Wilson upper bounds (at ``slice_z``) of each group's success rate in a cell."""
    ids, inverse = np.unique(groups, return_inverse=True)
    n = np.bincount(inverse, minlength=len(ids))
    s = np.bincount(inverse, weights=positive.astype(np.float64), minlength=len(ids))
    return np.atleast_1d(wilson(s, n, options.slice_z)[1])


def _splittable(lo: np.ndarray, hi: np.ndarray, options: AdaptiveOptions) -> bool:
    """Whether some cut at ``k / splits`` leaves both parts at least ``min_width`` wide."""
    m = options.splits
    return bool(np.any((hi - lo) * (m // 2) / m >= options.min_width * (1 - 1e-9)))


def _slice_upper(U: np.ndarray, positive: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 options: AdaptiveOptions) -> np.ndarray:
    """Wilson upper bounds of the slices of a cell (empty ones: 1).

    The slices: ``bins`` per parameter, and per parameter the two strips twice
    ``min_width`` wide along the cell's faces. A cell is safe only if no slice is shown below the
    threshold, so a failing strip averaged with a safe bulk (the table's edge inside a
    cell, or just beyond a cut that overshoots it) is split, not certified.
    """
    b = options.bins
    out = []
    for d in range(U.shape[1]):
        width = hi[d] - lo[d]
        j = np.clip(((U[:, d] - lo[d]) / width * b).astype(np.int64), 0, b - 1)
        n = np.bincount(j, minlength=b)
        s = np.bincount(j, weights=positive.astype(np.float64), minlength=b)
        out.append(wilson(s, n, options.slice_z)[1])
        face = 2 * options.min_width
        if width > 2 * face:
            for strip in (U[:, d] < lo[d] + face, U[:, d] > hi[d] - face):
                out.append(np.atleast_1d(wilson(int(positive[strip].sum()), int(strip.sum()),
                                                options.slice_z)[1]))
    return np.concatenate(out) if out else np.ones(0)


def plan_cells(leaves: Sequence[Cell], budget: int, options: AdaptiveOptions) -> list[tuple[Cell, int]]:
    """Fresh releases for the open cells: ``cell_samples`` each, most promising first.

    Promising: the successes a cell may add to the region, its volume times its
    (Laplace-smoothed) success rate; a cell mostly off the table waits.
    """
    def promise(c: Cell) -> float:
        return c.volume * (c.successes + 1) / (c.n + 2)
    open_cells = sorted((c for c in leaves if c.status == OPEN), key=lambda c: (-promise(c), c.key))
    plan = []
    for cell in open_cells:
        if budget <= 0:
            break
        count = min(options.cell_samples, budget)
        plan.append((cell, count))
        budget -= count
    return plan


def clopper_pearson_lower(successes: int, n: int, alpha: float) -> float:
    """One-sided lower confidence bound of a binomial rate at level ``1 - alpha``."""
    if n == 0 or successes == 0:
        return 0.0
    return float(stats.beta.ppf(alpha, successes, n - successes + 1))


def pass_counts(ns: Sequence[int], alpha: float, threshold: float) -> np.ndarray:
    """For each ``n``: the fewest successes whose Clopper-Pearson lower bound reaches
    ``threshold`` (``n + 1`` if none does). A bisection over all ``n`` at once (the bound
    grows with the successes); remembered, as the confirmation's plans ask the same
    grids at the same levels many times (every size, every best response, the replay)."""
    return np.array(_pass_counts(tuple(int(v) for v in np.atleast_1d(ns)), float(alpha), float(threshold)))


@functools.lru_cache(maxsize=4096)
def _pass_counts(ns: tuple[int, ...], alpha: float, threshold: float) -> tuple[int, ...]:
    n = np.asarray(ns, dtype=np.int64)
    lo, hi = np.ones_like(n), n + 1          # hi passes or is n + 1; lo - 1 does not pass
    while np.any(lo < hi):
        mid = (lo + hi) // 2
        ok = (mid <= n) & (stats.beta.ppf(alpha, np.maximum(mid, 1), np.maximum(n - mid + 1, 1)) >= threshold)
        hi = np.where((lo < hi) & ok, mid, hi)
        lo = np.where((lo < hi) & ~ok, mid + 1, lo)
    return tuple(int(v) for v in hi)


def confirmation_plan(volumes: Sequence[float], rates: Sequence[float], budget: int,
                      options: AdaptiveOptions) -> list[int]:
    """Releases per box (0: not tested, dropped), chosen to keep the most success mass.

    ``rates`` are the rounds' (conservative) estimates of each box's success rate. The
    plan maximises the expected kept mass, sum of volume x rate x P(the box passes), over
    the boxes tested and their shares of the budget (a knapsack over steps of 1/200 of the
    budget), for each number M of boxes tested (the Bonferroni level alpha / M), M = 1, 2,
    ... until three in a row keep less than the best. Of the budget it spends only the
    fewest steps that keep all but ``SPARE`` of that plan's expected mass.
    A box deep inside needs few releases to pass, a box close to the threshold many; one
    too close to be worth its releases is not tested and no longer counts in M. The plan
    uses the rounds' labels only, never the confirmation's, so the test keeps its level.
    """
    k = len(volumes)
    counts = [0] * k
    if not k or budget <= 0:
        return counts
    alpha, t = 1 - options.confidence, options.threshold
    steps = min(200, budget)
    unit = budget / steps
    grid = [int(round(j * unit)) for j in range(steps + 1)]
    best_plan, best_value = counts, 0.0
    rate = np.asarray(rates, dtype=np.float64)
    worth = np.asarray(volumes, dtype=np.float64) * rate * (rate > t)
    n = np.array(grid)
    rest = np.arange(steps + 1)[:, None] - np.arange(steps + 1)[None, :]
    worse = 0
    for m in range(1, int((worth > 0).sum()) + 1):
        if worse >= 3:
            break         # the kept mass peaks over M and falls after: three in a row below, done
        need = pass_counts(grid, alpha / m, t)
        # value[i, j]: the expected mass box i keeps with grid[j] releases
        value = worth[:, None] * np.where(need <= n, stats.binom.sf(need - 1, n, rate[:, None]), 0.0)
        # knapsack over boxes: total[b] the best value with b steps, choice[i][b] the steps of box i
        total = np.zeros(steps + 1)
        choice = np.zeros((k, steps + 1), dtype=np.int64)
        for i in range(k):
            # cand[b, j]: b steps in all, j of them to box i
            cand = np.where(rest >= 0, total[np.maximum(rest, 0)] + value[i][None, :], -np.inf)
            choice[i] = np.argmax(cand, axis=1)
            total = cand[np.arange(steps + 1), choice[i]]
        # The fewest steps that keep all but SPARE of the best: releases that would raise the
        # expected mass by less are not simulated (a box already certain to pass gains nothing).
        b = int(np.argmax(total >= total[steps] * (1 - SPARE)))
        plan = [0] * k
        for i in reversed(range(k)):
            j = int(choice[i, b])
            plan[i] = grid[j] if j else 0
            b -= j
        tested = sum(n > 0 for n in plan)
        if tested > m:
            continue          # planned at a level looser than its own count allows
        if total[steps] > best_value * (1 + 1e-12):
            best_plan, best_value, worse = plan, float(total[steps]), 0
        else:
            worse += 1
    return best_plan


def pass_chances(counts: Sequence[int], rates: Sequence[float], options: AdaptiveOptions) -> np.ndarray:
    """The chance each box passes the confirmation with ``counts`` releases (0 if untested),
    were its success rate ``rates``: Clopper-Pearson at alpha / M, M the boxes tested."""
    n = np.asarray(counts, dtype=np.int64)
    tested = int((n > 0).sum())
    if not tested:
        return np.zeros(len(n))
    need = pass_counts(np.maximum(n, 1), (1 - options.confidence) / tested, options.threshold)
    p = stats.binom.sf(need - 1, n, np.clip(np.asarray(rates, dtype=np.float64), 0, 1))
    return np.where((n > 0) & (need <= n), p, 0.0)


def spread(n: int, weights: Sequence[float]) -> list[int]:
    """``n`` releases over boxes in proportion to ``weights`` (largest remainders, ties to
    the first): a stratified draw over a pooled item."""
    w = np.asarray(weights, dtype=np.float64)
    w = w / w.sum() if w.sum() > 0 else np.full(len(w), 1.0 / len(w))
    base = np.floor(n * w).astype(np.int64)
    order = sorted(range(len(w)), key=lambda i: (-(n * w[i] - base[i]), i))
    for i in order[:n - int(base.sum())]:
        base[i] += 1
    return [int(v) for v in base]


def _joint_plans(items: Sequence[Sequence[int]], volumes: Sequence[Sequence[float]],
                 rates: Sequence[Sequence[float]], budgets: Sequence[int],
                 options: AdaptiveOptions) -> list[list[int]]:
    """Per size, the releases of each item (a set of boxes tested as one): each size plans
    its own budget with an item's worth scaled by the chance that the other sizes pass it
    under their plans, a few rounds of best responses from plans made alone. An item's
    volume is its boxes', its rate their volume-weighted rate."""
    vol = [np.array([sum(v[j] for j in item) for item in items], dtype=np.float64) for v in volumes]
    mass = [np.array([sum(v[j] * r[j] for j in item) for item in items], dtype=np.float64)
            for v, r in zip(volumes, rates)]
    rate = [np.divide(m, w, out=np.zeros_like(w), where=w > 0) for m, w in zip(mass, vol)]
    sizes = len(budgets)
    chance = [np.ones(len(items)) for _ in range(sizes)]     # P(size i passes item b) under its plan
    plans = [[0] * len(items) for _ in range(sizes)]
    for _ in range(3 if sizes > 1 else 1):
        for i in range(sizes):
            others = np.prod([chance[k] for k in range(sizes) if k != i], axis=0)   # 1.0 if alone
            plans[i] = confirmation_plan(list(vol[i] * others), list(rate[i]), budgets[i], options)
            chance[i] = pass_chances(plans[i], rate[i], options)
    return plans


@dataclass(slots=True)
class Cuts:
    """The partition the sizes of a run share: the split parameters and the cuts.

    Cells are in unit coordinates of ``frame``, the union of the sizes' limits, so every
    size's region is a union of the same cells (each clipped to the size's own limits)
    and their intersection loses nothing at faces that would otherwise not line up. A
    cut made on one size's labels splits the cell for every size; each size still judges
    every cell on its own releases, which stay uniform in every cell (see ``partition``).
    """

    frame: dict[str, tuple[float, float]]
    dims: tuple[str, ...] = ()
    splits: dict = field(default_factory=dict)
    members: list = field(default_factory=list, repr=False, compare=False)
    leaves: list = field(default_factory=list, repr=False, compare=False)
    _judged: tuple = ()
    _confirmation: list | None = field(default=None, repr=False, compare=False)

    def join(self, member: "Refinement") -> int:
        """A new member size; its index."""
        self.members.append(member)
        return len(self.members) - 1

    def judge(self, options: AdaptiveOptions) -> list[Cell]:
        """The cells, judged on the releases of every member size together.

        Pooling the sizes triples the evidence each in-round decision rests on; a cell is
        safe only if no size's own releases in it are shown below the threshold (see
        ``partition``'s ``groups``). The cells only steer the sampling and propose the
        boxes: each size then confirms the boxes on fresh releases of its own. Recomputed
        only when some member has new releases or the split parameters changed, so every
        member planning a round sees the same cells.
        """
        state = (self.dims, tuple(0 if m.y is None else len(m.y) for m in self.members))
        if state != self._judged:
            held = [(i, m) for i, m in enumerate(self.members) if m.X is not None]
            U = np.concatenate([m._unit(m.X) for _, m in held])
            y = np.concatenate([m.y for _, m in held])
            groups = np.concatenate([np.full(len(m.y), i) for i, m in held]) if len(held) > 1 else None
            self.leaves = partition(U, y, options, self.splits, groups)
            self._judged = state
        return self.leaves

    def confirmation(self, options: AdaptiveOptions) -> list[tuple[list[list[Box]], list[int]]] | None:
        """Per member, its confirmation items (each a list of boxes tested as one) and their
        releases; None while a member still refines.

        Planned once for all sizes, on the rounds' labels only: what planners get is the
        intersection, so every size tests the same boxes, and a box one size is unlikely
        to pass is worth less to the others. The boxes: the cells safe and within reach of
        every size, those every size clearly passes (its own releases' Wilson lower bound
        at z = 1 at least halfway from the threshold to 1) covered apart from the close
        calls, each tier as few disjoint boxes (``Region.cover``). The releases: each size
        plans its own budget (``confirmation_plan``) with every box's worth scaled by the
        chance that the other sizes pass it under their plans, a few rounds of best
        responses from plans made alone (``_joint_plans``). The boxes of a tier that some
        size would leave untested (too small to be worth a test of their own) are then
        pooled into one item per tier and the plans made again.
        """
        if any(m.phase not in ("confirm", "done") for m in self.members):
            return None
        if self._confirmation is not None:
            return self._confirmation
        leaves = self.judge(options)
        members = self.members
        cells = [c for c in leaves if c.status == SAFE and all(m._reachable(c) for m in members)]
        own = [m.own_rates(cells) for m in members]
        clear = (1 + options.threshold) / 2
        tiers = ([c for j, c in enumerate(cells) if min(r[j] for r in own) >= clear],
                 [c for j, c in enumerate(cells) if min(r[j] for r in own) < clear])
        boxes: list[Box] = []
        tier_of: list[int] = []
        if not self.dims:
            boxes = [Box({})] if cells else []
            tier_of = [0] * len(boxes)
        else:
            for t, tier in enumerate(tiers):
                if tier:
                    cover = Region(self.dims, tuple(self.frame_box(c.lo, c.hi) for c in tier), self.frame).cover()
                    boxes += cover
                    tier_of += [t] * len(cover)
        shaped = [[m.clip(b) for b in boxes] for m in members]
        volumes = [[b.volume() for b in bs] for bs in shaped]
        rates = [m.box_rates(bs, cells, r) for m, bs, r in zip(members, shaped, own)]
        budgets = [m.budget - m.used for m in members]
        items = [[j] for j in range(len(boxes))]
        plans = _joint_plans(items, volumes, rates, budgets, options)
        # Boxes some size leaves untested are lost to the intersection; pooled per tier they
        # may be worth a test together (one Bonferroni share, one minimum of releases).
        loose = [j for j in range(len(boxes)) if any(p[j] == 0 for p in plans)
                 and all(r[j] > options.threshold for r in rates)]
        groups = [g for g in ([j for j in loose if tier_of[j] == t] for t in (0, 1)) if len(g) > 1]
        if groups:
            pooled = {j for g in groups for j in g}
            items = [[j] for j in range(len(boxes)) if j not in pooled] + groups
            plans = _joint_plans(items, volumes, rates, budgets, options)
        self._confirmation = [([[bs[j] for j in item] for item in items], plan)
                              for bs, plan in zip(shaped, plans)]
        return self._confirmation

    def frame_box(self, lo: Sequence[float], hi: Sequence[float]) -> Box:
        """Unit coordinates of the split parameters in SI units of the shared frame (not
        clipped to any size's limits); rounded, so a cut at a round number (the table's
        edge) is that number."""
        out = {}
        for j, d in enumerate(self.dims):
            flo, fhi = self.frame[d]
            out[d] = (round(flo + (fhi - flo) * lo[j], 12), round(flo + (fhi - flo) * hi[j], 12))
        return Box(out)

    def add(self, names: Sequence[str]) -> tuple[str, ...]:
        """Append the parameters not yet split (the earlier cuts keep their columns)."""
        new = tuple(p for p in names if p not in self.dims)
        self.dims += new
        return new

    @staticmethod
    def union(limits_by_size: Mapping[str, Mapping[str, tuple[float, float]]]) -> "Cuts":
        """Shared cuts over the union of the sizes' limits."""
        names = list(next(iter(limits_by_size.values())))
        return Cuts({p: (min(float(l[p][0]) for l in limits_by_size.values()),
                         max(float(l[p][1]) for l in limits_by_size.values())) for p in names})


@dataclass(slots=True)
class Refinement:
    """The rounds of one size category: ``plan()`` the next blocks, ``add()`` their labels.

    ``limits`` covers every parameter (SI units), in the order of the state vectors.
    ``cuts``: the partition shared with the other sizes of the run (:class:`Cuts`); by
    default one of its own over its limits. The whole procedure is a pure function of the labels it is given: replaying a
    finished run's labels gives the same plans and the same region.
    """

    limits: Mapping[str, tuple[float, float]]
    budget: int
    options: AdaptiveOptions = field(default_factory=AdaptiveOptions)
    parameters: tuple[str, ...] = ()
    phase: str = "initial"
    round: int = 0
    used: int = 0
    X: np.ndarray | None = None
    y: np.ndarray | None = None
    weights: WeightIndexes | None = None
    cuts: Cuts | None = None
    leaves: list[Cell] = field(default_factory=list)
    boxes: list[Box] = field(default_factory=list)
    items: list[list[Box]] = field(default_factory=list)
    confirmation: list[dict] = field(default_factory=list)
    history: list[dict] = field(default_factory=list)
    widened: list[dict] = field(default_factory=list)
    uniform_rows: int = 0
    _pending: list = field(default_factory=list)
    _tested: list = field(default_factory=list)       # per pending confirmation block, its item
    _member: int = 0                 # this size's index among the cuts' members

    def __post_init__(self) -> None:
        self.parameters = tuple(self.limits)
        self.limits = {p: (float(lo), float(hi)) for p, (lo, hi) in self.limits.items()}
        if not isinstance(self.budget, int) or self.budget < 1:
            raise SbaesValueError(f"The adaptive budget must be an int >= 1. Got {self.budget!r} instead.")
        if self.cuts is None:
            self.cuts = Cuts(dict(self.limits))
        elif set(self.cuts.frame) != set(self.parameters) or any(
                not (self.cuts.frame[p][0] <= lo and hi <= self.cuts.frame[p][1])
                for p, (lo, hi) in self.limits.items()):
            raise SbaesValueError("The shared cuts' frame must cover the limits of every size.")
        self._member = self.cuts.join(self)

    @property
    def dims(self) -> tuple[str, ...]:
        """The split parameters (shared with the other sizes)."""
        return self.cuts.dims

    @property
    def splits(self) -> dict:
        return self.cuts.splits

    # -- the sizes of the phases ----------------------------------------------------------
    @property
    def initial_budget(self) -> int:
        return max(1, min(self.budget, round(self.options.initial_fraction * self.budget)))

    @property
    def confirm_budget(self) -> int:
        return round(self.options.confirm_fraction * self.budget)

    @property
    def done(self) -> bool:
        return self.phase == "done"

    def _box(self, cell_lo: Sequence[float], cell_hi: Sequence[float]) -> tuple:
        """A cell in SI units, clipped to this size's limits (every parameter)."""
        return self._full_box(self.clip(self.cuts.frame_box(cell_lo, cell_hi)))

    def _reachable(self, cell: Cell) -> bool:
        """Whether the cell overlaps this size's limits (with some width in every split parameter)."""
        return all(hi > lo for p, lo, hi in self._box(cell.lo, cell.hi) if p in self.dims)

    def _cell_box(self, cell: Cell) -> Box:
        """A cell in SI units over the split parameters, clipped to this size's limits."""
        return self.clip(self.cuts.frame_box(cell.lo, cell.hi))

    def _unit(self, X: np.ndarray) -> np.ndarray:
        cols = [self.parameters.index(d) for d in self.dims]
        lo = np.array([self.cuts.frame[d][0] for d in self.dims])
        span = np.array([self.cuts.frame[d][1] - self.cuts.frame[d][0] for d in self.dims])
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(span > 0, (X[:, cols] - lo) / np.where(span > 0, span, 1), 0.5)

    # -- the rounds -----------------------------------------------------------------------
    def plan(self) -> list[Block]:
        """The blocks of the next round (empty once done). Asking twice gives the same plan."""
        if self._pending or self.done:
            return list(self._pending)
        if self.phase == "initial":
            box = tuple((p, *self.limits[p]) for p in self.parameters)
            self._pending = [Block(0, stable_key("uniform"), self.initial_budget, box)]
        elif self.phase == "refine":
            left = self.budget - self.confirm_budget - self.used
            step = max(1, round(self.options.round_fraction * self.budget))
            self.leaves = self.cuts.judge(self.options)
            if self._widen():
                self.leaves = self.cuts.judge(self.options)
            self.history.append(self._tally())
            plan = plan_cells([c for c in self.leaves if self._reachable(c)], min(left, step), self.options)
            if plan:
                self._pending = [Block(self.round, c.key, n, self._box(c.lo, c.hi)) for c, n in plan]
            else:
                self._start_confirmation()
        if self.phase == "confirm" and not self._pending:
            self._plan_confirmation()
        return list(self._pending)

    def add(self, X: np.ndarray, y: np.ndarray) -> None:
        """The labels of the planned round, rows in the order of the plan's blocks."""
        X = np.asarray(X, dtype=np.float64)
        y = np.asarray(y)
        expected = sum(b.count for b in self._pending)
        if not self._pending or len(X) != expected or len(y) != expected:
            raise SbaesValueError(f"add() expects the {expected} releases of the planned round; "
                                  f"got {len(X)}.")
        self.used += expected
        positive = y == 1
        if self.phase == "confirm":
            self._finish_confirmation(X, positive)
        else:
            self.X = X if self.X is None else np.concatenate([self.X, X])
            self.y = positive if self.y is None else np.concatenate([self.y, positive])
            if self.phase == "initial":
                self.uniform_rows = len(X)
                self.weights = weight_indexes(X, positive, self.limits, self.parameters)
                self.cuts.add(p for p in self.weights.order() if self.weights.weights[p] > 0)
                self.phase = "refine"
        self._pending = []
        self.round += 1

    def _widen(self) -> bool:
        """Add the parameters that matter where the rounds are undecided; True if any was added.

        WEIGHT-INDEXES on the initial round compares all successes with all failures; a
        parameter that matters only near the boundary (the release height at the table's
        edge) can hide among failures that do not depend on it (releases off the table).
        Here the test is repeated on the releases of the undecided cells: open, exhausted
        and near misses (unsafe, rate at least half the threshold). A parameter not yet
        split is uniform over its whole range in every cell, so under "it does not matter"
        it is independent of the label in this mix too and the KS test keeps its level.
        New parameters are appended, so the cuts made so far keep their meaning.
        """
        free = [p for p in self.parameters if p not in self.dims]
        if not free or not self.leaves:
            return False
        U = self._unit(self.X)
        mask = np.zeros(len(self.X), dtype=bool)
        for c in self.leaves:
            if c.status in (OPEN, EXHAUSTED) or (c.status == UNSAFE and c.rate >= self.options.threshold / 2):
                mask |= _in_cell(U, c)
        if mask.sum() < 2 * self.options.min_samples:
            return False
        cols = [self.parameters.index(p) for p in free]
        found = weight_indexes(self.X[mask][:, cols], self.y[mask], self.limits, free,
                               alpha=self.options.widen_alpha)
        added = self.cuts.add([p for p in found.order() if found.weights[p] > 0])
        self.widened.extend({"round": self.round, "parameter": p, "releases": int(mask.sum()),
                             "ks_pvalue": found.ks_pvalue[p]} for p in added)
        return bool(added)

    def _tally(self) -> dict:
        count = {s: 0 for s in (SAFE, UNSAFE, OPEN, EXHAUSTED)}
        for c in self.leaves:
            count[c.status] += 1
        return {"round": self.round, "releases": int(self.used), "cells": count}

    def _start_confirmation(self) -> None:
        self.phase = "confirm"

    def own_rates(self, cells: Sequence[Cell]) -> list[float]:
        """Per cell, the Wilson lower bound (z = 1) of this size's own releases in it.

        The cells are judged on every size's releases; each size's confirmation is
        planned on its own (its releases are uniform in every cell they fall in)."""
        U = self._unit(self.X)
        out = []
        for cell in cells:
            inside = _in_cell(U, cell)
            out.append(wilson(int(self.y[inside].sum()), int(inside.sum()), 1.0)[0])
        return out

    def clip(self, box: Box) -> Box:
        """A box of the shared frame clipped to this size's limits (zero width if outside)."""
        out = {}
        for d, (lo, hi) in box.bounds.items():
            a, b = max(lo, self.limits[d][0]), min(hi, self.limits[d][1])
            out[d] = (a, max(a, b))
        return Box(out)

    def box_rates(self, boxes: Sequence[Box], cells: Sequence[Cell], rates: Sequence[float]) -> list[float]:
        """Each box's success rate as the rounds saw it, conservatively (for the plan only):
        the ``rates`` of the cells it overlaps, weighted by the volume they share. The
        cells were sampled at different densities, so the releases in a box are not
        uniform in it and their pooled rate would be biased."""
        bounds = [self._cell_box(c).bounds for c in cells]
        out = []
        for box in boxes:
            mass = vol = 0.0
            for cell, rate in zip(bounds, rates):
                overlap = math.prod(max(0.0, min(hi, box[d][1]) - max(lo, box[d][0]))
                                    for d, (lo, hi) in cell.items())
                mass += overlap * rate
                vol += overlap
            out.append(mass / vol if vol else 0.0)
        return out

    def _plan_confirmation(self) -> None:
        shared = self.cuts.confirmation(self.options)
        if shared is None:
            return                      # another size still refines: nothing to draw yet
        self.items, counts = shared[self._member]
        self.boxes = [b for item in self.items for b in item]
        self._pending, self._tested = [], []
        for i, item in enumerate(self.items):
            if counts[i] <= 0:
                continue
            for box, n in zip(item, spread(counts[i], [b.volume() for b in item])):
                if n:
                    key = stable_key("confirm:" + repr(sorted(box.bounds.items())))
                    self._pending.append(Block(self.round, key, n, self._full_box(box)))
                    self._tested.append(i)
        if not self._pending:
            self._finish_confirmation(np.zeros((0, len(self.parameters))), np.zeros(0, dtype=bool))

    def _full_box(self, box: Box) -> tuple:
        return tuple((p, *(box[p] if p in box.bounds else self.limits[p])) for p in self.parameters)

    def _finish_confirmation(self, X: np.ndarray, positive: np.ndarray) -> None:
        """Each tested item's releases pooled: one Clopper-Pearson bound at alpha / M, M the
        items tested. A pooled item's releases are spread over its boxes in proportion to
        their volumes; that stratified count is no more variable than a uniform draw over
        the item (Hoeffding 1956), so the bound keeps its level."""
        tested = sorted(set(self._tested))
        alpha = (1 - self.options.confidence) / max(1, len(tested))
        n = dict.fromkeys(tested, 0)
        s = dict.fromkeys(tested, 0)
        start = 0
        for i, block in zip(self._tested, self._pending):
            n[i] += block.count
            s[i] += int(positive[start:start + block.count].sum())
            start += block.count
        self.confirmation = []
        for i, item in enumerate(self.items):
            record = {"boxes": [b.to_dict() for b in item], "n": 0, "successes": 0, "lower": 0.0, "passed": False}
            if i in n:
                lower = clopper_pearson_lower(s[i], n[i], alpha)
                record.update(n=n[i], successes=s[i], lower=lower, passed=bool(lower >= self.options.threshold))
            self.confirmation.append(record)
        self.phase = "done"

    # -- the result -----------------------------------------------------------------------
    def region(self) -> Region:
        """The union of the confirmed boxes (over the split parameters)."""
        if not self.done:
            raise SbaesValueError("the refinement has not finished its rounds")
        kept = [b for item, c in zip(self.items, self.confirmation) if c["passed"] for b in item]
        if not self.dims:
            return Region.whole(self.limits) if kept else Region.empty(self.limits)
        return Region(self.dims, tuple(kept), self.limits)

    def summary(self) -> dict:
        """What safe_region.json records of the rounds."""
        return {"budget": self.budget, "used": int(self.used), "rounds": self.round,
                "uniform": int(self.uniform_rows), "dims": list(self.dims), "widened": self.widened,
                "history": self.history, "confirmation": self.confirmation,
                "alpha_per_item": ((1 - self.options.confidence) / max(1, sum(c["n"] > 0 for c in self.confirmation))),
                "options": self.options.to_config()}
