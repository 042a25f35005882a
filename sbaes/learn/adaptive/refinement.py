"""The rounds of the adaptive refinement: what each round draws and what it learns.

A :class:`Refinement` plans the rounds of one sample set and learns from their labels;
the sets of a run share one partition, their :class:`Cuts`. Both see parameter vectors
and labels only (frame-agnostic); drawing the states, labelling them and keeping them
in the store is ``sbaes/stages/rounds.py``.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.learn.adaptive.cells import (EXHAUSTED, OPEN, SAFE, UNSAFE, Cell, in_cell, partition, plan_cells,
                                       stable_key)
from sbaes.learn.adaptive.confirmation import clopper_pearson_lower, joint_plans, spread
from sbaes.learn.adaptive.options import AdaptiveOptions, check_threshold
from sbaes.learn.adaptive.strips import StripRounds, faces, slab, widths_for
from sbaes.model.region import Box, Region
from sbaes.model.streams import ROUND_STREAM, STRIP_ROUND_STREAM
from sbaes.learn.validation import wilson
from sbaes.learn.weights import WeightIndexes, weight_indexes


@dataclass(frozen=True, slots=True)
class Block:
    """Releases to draw uniformly inside a box: ``count`` states of stream ``(round, key)``."""

    round: int
    key: int                                   # 64-bit, stable: hash of the cell or box
    count: int
    box: tuple[tuple[str, float, float], ...]  # every parameter, in the refinement's order
    stream: int = ROUND_STREAM                 # the spawn-key word (the face strips': their own)

    def limits(self) -> dict[str, tuple[float, float]]:
        return {name: (lo, hi) for name, lo, hi in self.box}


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
    _strips: StripRounds | None = field(default=None, repr=False, compare=False)
    _confirmation: list | None = field(default=None, repr=False, compare=False)

    def join(self, member: "Refinement") -> int:
        """A new member size; its index."""
        self.members.append(member)
        return len(self.members) - 1

    def judge(self, threshold: float, options: AdaptiveOptions) -> list[Cell]:
        """The cells, judged on the releases of every member size together.

        Pooling the sizes triples the evidence each in-round decision rests on; a cell is
        safe only if no size's own releases in it are shown below the threshold (see
        ``partition``'s ``groups``). The cells only steer the sampling and propose the
        boxes: each size then confirms the boxes on fresh releases of its own. Recomputed
        only when some member has new releases or the split parameters changed, so every
        member planning a round sees the same cells.
        """
        state = (self.dims, tuple(m.labelled for m in self.members))
        if state != self._judged:
            held = [(i, r) for i, m in enumerate(self.members) if (r := m.unit_releases()) is not None]
            U = np.concatenate([u for _, (u, _) in held])
            y = np.concatenate([positive for _, (_, positive) in held])
            groups = (np.concatenate([np.full(len(positive), i) for i, (_, positive) in held])
                      if len(held) > 1 else None)
            self.leaves = partition(U, y, threshold, options, self.splits, groups)
            self._judged = state
        return self.leaves

    def strips(self, threshold: float, options: AdaptiveOptions) -> StripRounds | None:
        """The face strip rounds the sizes share (``strips.py``); None while a member still refines.

        The candidate boxes: the cells safe and within reach of every size, those every size
        clearly passes (its own releases' Wilson lower bound at z = 1 at least halfway from
        the threshold to 1) covered apart from the close calls, each tier as few disjoint
        boxes (``Region.cover``). Every box tested costs releases and a share of the level,
        so few boxes are better than many."""
        if not all(m.refined for m in self.members):
            return None
        if self._strips is None:
            cells, own = self._confirmable(threshold, options)
            clear = (1 + threshold) / 2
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
                        cover = Region(self.dims, tuple(self.frame_box(c.lo, c.hi) for c in tier),
                                       self.frame).cover()
                        boxes += cover
                        tier_of += [t] * len(cover)
            # Strips only for boxes the confirmation would test for every size (alone or
            # pooled), planned as it will be, on what the strips will leave of the budget:
            # the others are lost to the intersection anyway.
            budgets = [max(m.confirm_budget, m.remaining - m.strip_budget) for m in self.members]
            items, plans = self._plan_items(boxes, tier_of, budgets, cells, own, threshold, options)
            planned = {j for k, item in enumerate(items) if all(p[k] > 0 for p in plans) for j in item}
            self._strips = StripRounds(boxes, tier_of, widths_for(self.frame, self.dims), threshold,
                                       options, len(self.members))
            self._strips.start(self._afford, planned)
        return self._strips

    def _afford(self, member: int, releases: int) -> bool:
        """Whether a member may spend ``releases`` more on strips and keep its confirmation share."""
        m = self.members[member]
        return releases <= m.remaining - m.confirm_budget

    def _confirmable(self, threshold: float, options: AdaptiveOptions) -> tuple[list[Cell], list[list[float]]]:
        """The safe cells every size reaches, and each size's own rate in them."""
        leaves = self.judge(threshold, options)
        cells = [c for c in leaves if c.status == SAFE and all(m.reachable(c) for m in self.members)]
        return cells, [m.own_rates(cells) for m in self.members]

    def confirmation(self, threshold: float,
                     options: AdaptiveOptions) -> list[tuple[list[list[Box]], list[int]]] | None:
        """Per member, its confirmation items (each a list of boxes tested as one) and their
        releases; None while a member still refines or the strip rounds go on.

        Planned once for all sizes, on the rounds' labels only: what planners get is the
        intersection, so every size tests the same boxes (those the strip rounds kept, some
        of them shrunk), and a box one size is unlikely to pass is worth less to the others.
        The releases: each size
        plans its own budget (``confirmation_plan``) with every box's worth scaled by the
        chance that the other sizes pass it under their plans, a few rounds of best
        responses from plans made alone (``joint_plans``). The boxes of a tier that some
        size would leave untested (too small to be worth a test of their own) are then
        pooled into one item per tier and the plans made again.
        """
        strips = self.strips(threshold, options)
        if strips is None or not strips.finished:
            return None
        if self._confirmation is not None:
            return self._confirmation
        cells, own = self._confirmable(threshold, options)
        boxes, tier_of = strips.kept()
        items, plans = self._plan_items(boxes, tier_of, [m.remaining for m in self.members], cells, own,
                                        threshold, options)
        shaped = [[m.clip(b) for b in boxes] for m in self.members]
        self._confirmation = [([[bs[j] for j in item] for item in items], plan)
                              for bs, plan in zip(shaped, plans)]
        return self._confirmation

    def _plan_items(self, boxes: list[Box], tier_of: list[int], budgets: list[int], cells: list[Cell],
                    own: list[list[float]], threshold: float, options: AdaptiveOptions
                    ) -> tuple[list[list[int]], list[list[int]]]:
        """The confirmation's items (lists of box indices) and each member's releases per item."""
        members = self.members
        shaped = [[m.clip(b) for b in boxes] for m in members]
        volumes = [[b.volume() for b in bs] for bs in shaped]
        rates = [m.box_rates(bs, cells, r) for m, bs, r in zip(members, shaped, own)]
        items = [[j] for j in range(len(boxes))]
        plans = joint_plans(items, volumes, rates, budgets, threshold, options)
        # Boxes some size leaves untested are lost to the intersection; pooled per tier they
        # may be worth a test together (one Bonferroni share, one minimum of releases).
        loose = [j for j in range(len(boxes)) if any(p[j] == 0 for p in plans)
                 and all(r[j] > threshold for r in rates)]
        groups = [g for g in ([j for j in loose if tier_of[j] == t] for t in (0, 1)) if len(g) > 1]
        if groups:
            pooled = {j for g in groups for j in g}
            items = [[j] for j in range(len(boxes)) if j not in pooled] + groups
            plans = joint_plans(items, volumes, rates, budgets, threshold, options)
        return items, plans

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
    """The rounds of one sample set: ``plan()`` the next blocks, ``add()`` their labels.

    ``limits`` covers every parameter (SI units), in the order of the state vectors;
    ``budget`` the releases the set may be labelled with, every round included;
    ``threshold`` the success probability the confirmed boxes must reach.
    ``cuts``: the partition shared with the other sets of the run (:class:`Cuts`); by
    default one of its own over its limits. The whole procedure is a pure function of
    the labels it is given: replaying a finished run's labels gives the same plans and
    the same region.
    """

    limits: Mapping[str, tuple[float, float]]
    budget: int
    threshold: float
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
        check_threshold(self.threshold, "Refinement")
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
    def strip_budget(self) -> int:
        """Kept from the refinement for the face strips (they may spend more if it ends early)."""
        return round(self.options.strip_fraction * self.budget)

    @property
    def done(self) -> bool:
        return self.phase == "done"

    @property
    def refined(self) -> bool:
        """Whether the refinement rounds are over (testing the strips, confirming or done)."""
        return self.phase in ("strips", "confirm", "done")

    @property
    def remaining(self) -> int:
        """Releases of the budget not yet spent."""
        return self.budget - self.used

    @property
    def labelled(self) -> int:
        """Releases of the uniform and refinement rounds, those the cells are judged on."""
        return 0 if self.y is None else len(self.y)

    def unit_releases(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The judged releases in unit coordinates of the split parameters, and their
        success; None before the first round's labels."""
        return None if self.X is None else (self.unit(self.X), self.y)

    def _box(self, cell_lo: Sequence[float], cell_hi: Sequence[float]) -> tuple:
        """A cell in SI units, clipped to this size's limits (every parameter)."""
        return self._full_box(self.clip(self.cuts.frame_box(cell_lo, cell_hi)))

    def reachable(self, cell: Cell) -> bool:
        """Whether the cell overlaps this size's limits (with some width in every split parameter)."""
        return all(hi > lo for p, lo, hi in self._box(cell.lo, cell.hi) if p in self.dims)

    def _cell_box(self, cell: Cell) -> Box:
        """A cell in SI units over the split parameters, clipped to this size's limits."""
        return self.clip(self.cuts.frame_box(cell.lo, cell.hi))

    def unit(self, X: np.ndarray) -> np.ndarray:
        """Releases (rows of every parameter) in unit coordinates of the shared frame's
        split parameters (0.5 where the frame has no width)."""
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
            left = self.budget - self.confirm_budget - self.strip_budget - self.used
            step = max(1, round(self.options.round_fraction * self.budget))
            self.leaves = self.cuts.judge(self.threshold, self.options)
            if self._widen():
                self.leaves = self.cuts.judge(self.threshold, self.options)
            self.history.append(self._tally())
            plan = plan_cells([c for c in self.leaves if self.reachable(c)], min(left, step), self.options)
            if plan:
                self._pending = [Block(self.round, c.key, n, self._box(c.lo, c.hi)) for c, n in plan]
            else:
                self._start_confirmation()
        if self.phase == "strips" and not self._pending:
            self._plan_strips()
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
        elif self.phase == "strips":
            self._record_strips(positive)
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
        U = self.unit(self.X)
        mask = np.zeros(len(self.X), dtype=bool)
        for c in self.leaves:
            if c.status in (OPEN, EXHAUSTED) or (c.status == UNSAFE and c.rate >= self.threshold / 2):
                mask |= in_cell(U, c)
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
        self.phase = "strips"

    def _plan_strips(self) -> None:
        """This size's releases of the current strip round: ``strip_samples`` in the inner
        strip along each face under test, of the box clipped to this size's limits. Waits
        (plans nothing) while another size still refines or has not labelled the round."""
        strips = self.cuts.strips(self.threshold, self.options)
        while strips is not None:
            if strips.finished:
                self.phase = "confirm"
                return
            if len(strips.labels) == strips.members:
                strips.resolve(self.cuts._afford)
                continue
            if self._member in strips.labels:
                return                  # labelled; the other sizes have not yet
            self._pending, self._tested = [], []
            for i, box_faces in strips.testing.items():
                own = self.clip(strips.boxes[i])
                for face in box_faces:
                    part = slab(own, face, strips.widths[face[0]])
                    if part.volume() <= 0:
                        continue
                    key = stable_key(f"strip:{face!r}:" + repr(sorted(part.bounds.items())))
                    self._pending.append(Block(self.round, key, strips.draws[i, face],
                                               self._full_box(part), STRIP_ROUND_STREAM))
                    self._tested.append((i, face))
            if self._pending:
                return
            strips.record(self._member, {})

    def _record_strips(self, positive: np.ndarray) -> None:
        results: dict = {}
        start = 0
        for target, block in zip(self._tested, self._pending):
            results[target] = (int(positive[start:start + block.count].sum()), block.count)
            start += block.count
        self._tested = []
        self.cuts.strips(self.threshold, self.options).record(self._member, results)

    def own_rates(self, cells: Sequence[Cell]) -> list[float]:
        """Per cell, the Wilson lower bound (z = 1) of this size's own releases in it.

        The cells are judged on every size's releases; each size's confirmation is
        planned on its own (its releases are uniform in every cell they fall in)."""
        U = self.unit(self.X)
        out = []
        for cell in cells:
            inside = in_cell(U, cell)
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
        shared = self.cuts.confirmation(self.threshold, self.options)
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
                record.update(n=n[i], successes=s[i], lower=lower, passed=bool(lower >= self.threshold))
            self.confirmation.append(record)
        self.phase = "done"

    # -- the result -----------------------------------------------------------------------
    def _strip_history(self) -> list[dict]:
        strips = self.cuts._strips
        return [] if strips is None else [_own_counts(e, self._member) for e in strips.history]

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
                "history": self.history, "strips": self._strip_history(), "confirmation": self.confirmation,
                "alpha_per_item": ((1 - self.options.confidence) / max(1, sum(c["n"] > 0 for c in self.confirmation))),
                "options": {"threshold": self.threshold, **self.options.to_config()}}


def _own_counts(entry: dict, member: int) -> dict:
    """A strip round's record of one box as one size saw it (the verdict is every size's)."""
    out = {k: v for k, v in entry.items() if k != "faces"}
    if "faces" in entry:
        out["faces"] = []
        for f in entry["faces"]:
            out["faces"].append({"parameter": f["parameter"], "side": f["side"],
                                 "n": f["n"][member], "successes": f["successes"][member],
                                 "shown_below": f["shown_below"]})
    return out


def shared_refinements(limits_by_set: Mapping[str, Mapping[str, tuple[float, float]]], budget: int,
                       threshold: float, options: AdaptiveOptions) -> dict[str, Refinement]:
    """One refinement per sample set, in the given order, all on one shared partition."""
    cuts = Cuts.union(limits_by_set)
    return {name: Refinement(limits, budget, threshold, options, cuts=cuts)
            for name, limits in limits_by_set.items()}


def next_plans(refinements: Mapping[str, Refinement]) -> dict[str, list[Block]]:
    """The blocks each set draws in the next round (sets with none left out; empty once
    every set is done). Labelling and replay both step the sets through this, so the
    shared partition sees the same labels in the same order either way."""
    plans = {name: r.plan() for name, r in refinements.items()}
    # A set that ended its refinement before the others waits for their shared
    # confirmation plan, which the last of them makes: ask the waiting ones again.
    plans.update({name: r.plan() for name, r in refinements.items() if not plans[name] and not r.done})
    return {name: plan for name, plan in plans.items() if plan}
