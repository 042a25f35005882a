"""The confirmation round's statistics: Clopper-Pearson bounds and the plan that spends
the rest of the budget where it keeps the most success mass.

Each confirmed item (a box, or a pool of small boxes) is tested on fresh releases with a
one-sided Clopper-Pearson bound at ``1 - confidence``, shared by Bonferroni over the
items a size tests; the plans use the rounds' labels only, never the confirmation's, so
the test keeps its level.
"""
from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
from scipy import stats

from sbaes.learn.adaptive.options import AdaptiveOptions

SPARE = 1e-3     # share of the expected kept mass not worth more confirmation releases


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
                      threshold: float, options: AdaptiveOptions) -> list[int]:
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
    alpha, t = 1 - options.confidence, threshold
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
    # Each item's steps are rounded to whole releases, and the roundings can add up to a
    # few more than the budget: the largest items give them back (the budget is a promise).
    best_plan = list(best_plan)
    for _ in range(sum(best_plan) - budget):
        best_plan[int(np.argmax(best_plan))] -= 1
    return best_plan


def pass_chances(counts: Sequence[int], rates: Sequence[float], threshold: float,
                 options: AdaptiveOptions) -> np.ndarray:
    """The chance each box passes the confirmation with ``counts`` releases (0 if untested),
    were its success rate ``rates``: Clopper-Pearson at alpha / M, M the boxes tested."""
    n = np.asarray(counts, dtype=np.int64)
    tested = int((n > 0).sum())
    if not tested:
        return np.zeros(len(n))
    need = pass_counts(np.maximum(n, 1), (1 - options.confidence) / tested, threshold)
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


def joint_plans(items: Sequence[Sequence[int]], volumes: Sequence[Sequence[float]],
                rates: Sequence[Sequence[float]], budgets: Sequence[int], threshold: float,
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
            plans[i] = confirmation_plan(list(vol[i] * others), list(rate[i]), budgets[i], threshold, options)
            chance[i] = pass_chances(plans[i], rate[i], threshold, options)
    return plans
