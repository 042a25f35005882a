"""The cells of the adaptive partition: how releases are split, judged and given more.

Cells live in unit coordinates of the split parameters; a cell with enough releases is
*safe* when the Wilson lower bound of its success rate reaches the threshold and none of
its slices is shown to fall below it; *unsafe* when its upper bound is below the
threshold and no cut shows a better part (or it is too narrow to cut), or below
``unsafe_share`` times the threshold (``min_safe_volume`` of the whole box over the
cell's volume, if smaller); *open* otherwise. An open cell is cut along its most
informative parameter (the largest drop of the binomial entropy over cuts at ``k /
splits`` of its width) when that cut has the evidence ``split_evidence``
(likelihood-ratio G); otherwise it gets fresh releases. Cells narrower than
``min_width`` are not cut; one that stays open after ``max_cell_samples`` is
*exhausted* and left out.
"""
from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sbaes.learn.adaptive.options import AdaptiveOptions
from sbaes.learn.validation import wilson

SAFE, UNSAFE, OPEN, EXHAUSTED = "safe", "unsafe", "open", "exhausted"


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


def partition(U: np.ndarray, positive: np.ndarray, threshold: float, options: AdaptiveOptions,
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
    t = threshold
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


def in_cell(U: np.ndarray, cell: Cell) -> np.ndarray:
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
