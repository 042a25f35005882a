"""Adaptive, boundary-focused refinement of the safe region: the statistics, no simulator.

A :class:`Refinement` plans rounds of releases for one sample set and learns from
their labels; :class:`AdaptiveLearner` is the same seen as a learner (``fit`` replays
labelled rounds). It sees parameter vectors and labels only (frame-agnostic); drawing
the states, labelling them and keeping them in the store is ``sbaes/stages/rounds.py``.
One module per job: ``options`` (the rounds' settings), ``cells`` (the partition and
its statistics), ``confirmation`` (Clopper-Pearson and the confirmation's knapsack),
``strips`` (the boxes' face strips), ``refinement`` (the rounds: ``Cuts``,
``Refinement``), ``learner`` (the estimator).

1. An initial uniform round over the limits; WEIGHT-INDEXES on it decides which
   parameters the partition splits (those with a non-zero weight).
2. The cells: a binary partition of those parameters, extended from all labels so far,
   each judged safe, unsafe, open or exhausted; an open one is cut where its success
   rate changes, or given fresh releases (``cells``).
3. Refinement rounds give ``cell_samples`` fresh releases to each open cell, most
   promising first, until the refinement budget is spent or no open cell remains.
4. The safe cells every size can reach become few disjoint boxes (``Region.cover``), the
   same for every size; every size tests every box's face strips on fresh releases
   and a face shown below the threshold is cut off (``strips``); then a
   confirmation round of fresh releases (the rest of the budget, at least
   ``confirm_fraction`` of it, no more than raises the expected kept mass) tests each
   box, the small ones of a tier pooled into one item: one-sided Clopper-Pearson at
   ``1 - confidence``, shared by Bonferroni over the items the size tests. Only items
   that pass form the size's region.

What this guarantees (docs/learning.md): with probability at least ``confidence`` every
confirmed item of the region (a box, or a pool of small boxes) has a success
probability, averaged uniformly over it (and over the parameters it leaves free), of at
least the threshold, and no kept box has a face strip whose fresh releases showed it
below the threshold (a Wilson upper bound at ``confidence`` under it: a check, not a
bound). The in-round decisions only steer sampling and carry no guarantee; no
point-wise guarantee is made.
"""
from sbaes.learn.adaptive.cells import EXHAUSTED, OPEN, SAFE, UNSAFE, Cell, partition, plan_cells, stable_key
from sbaes.learn.adaptive.confirmation import (clopper_pearson_lower, confirmation_plan, joint_plans,
                                               pass_chances, pass_counts, spread)
from sbaes.learn.adaptive.learner import AdaptiveLearner, fit_together, replay_rounds
from sbaes.learn.adaptive.options import AdaptiveOptions
from sbaes.learn.adaptive.refinement import Block, Cuts, Refinement, next_plans, shared_refinements

__all__ = [
    "EXHAUSTED", "OPEN", "SAFE", "UNSAFE",
    "AdaptiveLearner", "AdaptiveOptions", "Block", "Cell", "Cuts", "Refinement",
    "clopper_pearson_lower", "confirmation_plan", "fit_together", "joint_plans", "next_plans",
    "partition", "pass_chances", "pass_counts", "plan_cells", "replay_rounds", "shared_refinements",
    "spread", "stable_key",
]
