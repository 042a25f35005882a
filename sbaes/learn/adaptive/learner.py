"""The adaptive refinement as a learner, under the batch learners' contract (``sbaes.learn.base``).

The rounds choose their own releases, so ``fit`` cannot learn from just any labelled
set: it replays rounds that were labelled (``sbaes.stages.rounds.label_adaptive``),
handing each round the releases it drew, in the order they were labelled (what the
sample store holds of a set, in sample-id order). A plan is a pure function of the
labels before it, so the replay makes the same plans and the same region as the
labelling did; it refuses rows that do not lie in the boxes their round drew from, or
that end before (or after) the rounds do.
"""
from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.learn.adaptive.options import AdaptiveOptions
from sbaes.learn.adaptive.refinement import Block, Refinement, next_plans, shared_refinements
from sbaes.learn.base import Constraint, LearnerMixin, int_at_least, open_unit_float, parameter_names
from sbaes.model.constants import PARAMETERS


class AdaptiveLearner(LearnerMixin):
    """The safe region of boundary-focused rounds of releases (``docs/learning.md``).

    Parameters
    ----------
    budget:
        The releases a sample set may be labelled with, every round included (the rounds
        are sized by it, so it is the one the set was labelled with).
    threshold:
        The success probability every confirmed item of the region must reach.
    options:
        How the rounds are sized and their cells decided (:class:`AdaptiveOptions`).
    parameters:
        The columns of ``X``.

    Learned: ``region_`` (the confirmed boxes), ``weights_`` (WEIGHT-INDEXES on the
    uniform round), ``best_state_`` (the centre of the region's largest box, the
    parameters it leaves free at the middle of their limits; None if empty) and
    ``refinement_`` (the replayed :class:`Refinement`).
    """

    _parameter_constraints = {
        "threshold": open_unit_float(),
        "budget": int_at_least(1),
        "options": Constraint("an AdaptiveOptions", lambda v: isinstance(v, AdaptiveOptions)),
        "parameters": parameter_names(),
    }

    def __init__(self, budget: int, threshold: float = 0.9,
                 options: AdaptiveOptions = AdaptiveOptions(),
                 parameters: Sequence[str] = PARAMETERS) -> None:
        self.budget = budget
        self.threshold = threshold
        self.options = options
        self.parameters = parameters

    def fit(self, X: Any, y: Any, limits: Mapping[str, Sequence[float]]) -> "AdaptiveLearner":
        """Replay the rounds of one sample set on its releases ``X`` (in labelling order)."""
        fit_together({"": self}, {"": (X, y, limits)})
        return self

    def _learned(self, refinement: Refinement, limits: Mapping[str, tuple[float, float]]) -> None:
        self.refinement_ = refinement
        self.region_ = refinement.region()
        self.weights_ = dict(refinement.weights.weights)
        box = self.region_.largest_box()
        centre = None if box is None else box.centre()
        self.best_state_ = None if centre is None else {
            p: centre.get(p, 0.5 * (limits[p][0] + limits[p][1])) for p in self.parameters}
        self._fitted = True

    def uniform_chunks(self) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """The initial round's releases, the only uniform ones (recall is measured on them)."""
        self._check_is_fitted()
        r = self.refinement_
        yield r.X[:r.uniform_rows], np.where(r.y[:r.uniform_rows], 1, -1)

    def summary(self) -> dict:
        """What safe_region.json records of the rounds."""
        self._check_is_fitted()
        return self.refinement_.summary()


def fit_together(learners: Mapping[str, AdaptiveLearner],
                 data: Mapping[str, tuple[Any, Any, Mapping[str, Sequence[float]]]]
                 ) -> dict[str, AdaptiveLearner]:
    """Fit one learner per sample set on ``data[set] = (X, y, limits)``, the sets replayed
    together on one shared partition, in the given order, as ``label_adaptive`` ran them.

    The learners must share their hyperparameters (the sets were labelled in one run).
    """
    names = list(data)
    if not names or set(learners) != set(names):
        raise SbaesValueError(f"fit_together needs one learner per sample set; got learners for "
                              f"{sorted(learners)} and data for {sorted(names)}.")
    first = learners[names[0]]
    if any(learners[n].get_params() != first.get_params() for n in names):
        raise SbaesValueError("The learners fitted together must share their hyperparameters.")
    checked = {n: learners[n]._fit_input(*data[n]) for n in names}    # params, limits, X, positive
    refinements = shared_refinements({n: checked[n][1] for n in names}, first.budget,
                                     first.threshold, first.options)
    replay_rounds(refinements, {n: (checked[n][2], checked[n][3]) for n in names})
    for n in names:
        learners[n]._learned(refinements[n], checked[n][1])
    return {n: learners[n] for n in names}


def replay_rounds(refinements: Mapping[str, Refinement],
                  rows: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """Step the refinements through their rounds, each round given the next rows of its
    set's releases ``(X, positive)``; raise ``SbaesValueError`` if they are not the
    rounds' releases."""
    start = dict.fromkeys(refinements, 0)
    while plans := next_plans(refinements):
        for name, blocks in plans.items():
            X, positive = rows[name]
            a = start[name]
            b = a + sum(block.count for block in blocks)
            if b > len(X):
                raise SbaesValueError(
                    f"{_of(name)}X holds {len(X)} releases; round {blocks[0].round} of the adaptive "
                    f"rounds draws releases {a} to {b - 1}: fit replays the rounds of a finished "
                    "adaptive labelling")
            offset = a
            for block in blocks:
                _check_drawn_in(X[offset:offset + block.count], block, name, offset)
                offset += block.count
            refinements[name].add(X[a:b], positive[a:b])
            start[name] = b
    for name, (X, _) in rows.items():
        if start[name] != len(X):
            raise SbaesValueError(f"{_of(name)}X holds {len(X)} releases; the adaptive rounds drew "
                                  f"{start[name]}: fit replays the rounds' releases and no others")


def _check_drawn_in(X: np.ndarray, block: Block, name: str, offset: int) -> None:
    lo = np.array([lo for _, lo, _ in block.box])
    hi = np.array([hi for _, _, hi in block.box])
    outside = np.flatnonzero(np.any((X < lo) | (X > hi), axis=1))
    if outside.size:
        raise SbaesValueError(
            f"{_of(name)}row {offset + int(outside[0])} of X lies outside the box round {block.round} "
            "drew it from: X is not the releases of the adaptive rounds, in the order they were "
            "labelled")


def _of(name: str) -> str:
    return f"sample set {name!r}: " if name else ""
