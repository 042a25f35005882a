"""The adaptive refinement's statistics on synthetic labels: cells, splits, rounds, confirmation."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sbaes.errors import SbaesValueError
from sbaes.learn.adaptive import (OPEN, SAFE, UNSAFE, AdaptiveOptions, Refinement, clopper_pearson_lower,
                                  confirmation_plan, merge_boxes, partition)
from sbaes.model.region import Box
from sbaes.learn.synthetic import SyntheticTask
from sbaes.sampling.rounds import part_states

OPTIONS = AdaptiveOptions()


def drive(refinement: Refinement, label, seed: int = 0) -> Refinement:
    """Run a refinement to its end, drawing each block as the store would and labelling with ``label``."""
    rng = np.random.default_rng(seed)
    while blocks := refinement.plan():
        X = np.concatenate([part_states(seed, 1, (b.round, b.key, 0, b.count, b.box)) for b in blocks])
        refinement.add(X, label(X, rng))
    assert refinement.done
    return refinement


def test_a_sharp_boundary_is_cut_where_the_rate_changes():
    rng = np.random.default_rng(1)
    U = rng.random((4000, 2))
    positive = U[:, 0] < 0.5          # the second parameter does not matter
    splits: dict = {}
    leaves = partition(U, positive, OPTIONS, splits)
    assert splits[()] == (0, 4)       # the first cut: the first parameter, at its middle
    assert {c.status for c in leaves} == {SAFE, UNSAFE}
    assert all(c.hi[0] <= 0.5 for c in leaves if c.status == SAFE)
    assert all(c.lo[0] >= 0.5 for c in leaves if c.status == UNSAFE)
    assert sum(c.n for c in leaves) == len(U)
    assert sum(c.volume for c in leaves) == pytest.approx(1.0)


def test_a_failing_strip_is_not_averaged_into_a_safe_cell():
    rng = np.random.default_rng(2)
    U = rng.random((6000, 1))
    positive = U[:, 0] < 0.9          # 10 % fail: the mean (0.9) would pass at threshold 0.8
    options = AdaptiveOptions(threshold=0.8)
    leaves = partition(U, positive, options)
    safe = [c for c in leaves if c.status == SAFE]
    assert safe and all(c.hi[0] <= 0.9 + options.min_width for c in safe)
    assert max(c.hi[0] for c in safe) > 0.85


def test_a_mixed_cell_is_split_not_thrown_away():
    rng = np.random.default_rng(3)
    U = rng.random((3000, 2))
    positive = (U[:, 0] < 0.5) & (U[:, 1] < 0.6)   # a safe corner: 30 % of the cube
    leaves = partition(U, positive, OPTIONS)
    assert any(c.status == SAFE for c in leaves)
    # A 9 % corner is kept too (the root gives up only below min_safe_volume of the box) ...
    small = (U[:, 0] < 0.3) & (U[:, 1] < 0.3)
    assert any(c.status == SAFE for c in partition(U, small, OPTIONS))
    # ... a 0.25 % corner is not worth splitting for.
    tiny = (U[:, 0] < 0.05) & (U[:, 1] < 0.05)
    assert [c.status for c in partition(U, tiny, OPTIONS)] == [UNSAFE]


def test_few_releases_leave_a_cell_open():
    U = np.random.default_rng(4).random((OPTIONS.min_samples - 1, 2))
    leaves = partition(U, np.ones(len(U), bool), OPTIONS)
    assert [c.status for c in leaves] == [OPEN]


def test_a_split_stays_split_when_one_child_gets_more_releases():
    rng = np.random.default_rng(5)
    U = rng.random((600, 2))
    positive = (U[:, 0] < 0.37) ^ (rng.random(len(U)) < 0.08)
    splits: dict = {}
    first = partition(U, positive, OPTIONS, splits)
    before = dict(splits)
    # More releases in one open cell only: its ancestors must not be judged on the skewed mix.
    cell = next(c for c in first if c.status == OPEN)
    extra = np.asarray(cell.lo) + rng.random((500, 2)) * (np.asarray(cell.hi) - cell.lo)
    U2 = np.concatenate([U, extra])
    second = partition(U2, np.concatenate([positive, extra[:, 0] < 0.37]), OPTIONS, splits)
    assert all(splits[path] == cut for path, cut in before.items())
    decided = {c.path: c.status for c in first if c.status != OPEN}
    assert all(c.status == decided[c.path] for c in second if c.path in decided)


def test_refinement_recovers_the_synthetic_region_within_its_budget():
    task = SyntheticTask(noise=0.02)
    refinement = drive(Refinement(task.limits, 6000), task.label)
    assert refinement.used <= 6000
    assert set(refinement.dims) == {"x", "y"}
    region = refinement.region()
    X = task.draw(50_000, np.random.default_rng(9))
    truth, inside = task.truth(X), region.contains(X, task.parameters)
    assert (inside & truth).sum() / truth.sum() >= 0.8          # recall
    assert truth[inside].mean() >= 0.97                         # hardly anything outside the square
    reach = max(max(abs(lo), abs(hi)) for b in region.boxes for lo, hi in b.bounds.values())
    assert reach <= task.half_width + 2 * OPTIONS.min_width * 0.8
    again = drive(Refinement(task.limits, 6000), task.label)
    assert again.region() == region and again.summary() == refinement.summary()


def test_the_coupled_synthetic_task_needs_the_height_too():
    task = SyntheticTask(noise=0.02, coupling=True)
    refinement = drive(Refinement(task.limits, 8000), task.label, seed=1)
    assert "z" in refinement.dims
    region = refinement.region()
    X = task.draw(50_000, np.random.default_rng(9))
    truth, inside = task.truth(X), region.contains(X, task.parameters)
    assert inside.any() and truth[inside].mean() >= 0.97


def test_the_confirmation_round_drops_boxes_the_rounds_were_wrong_about():
    # The rounds see a success rate of 0.99 on the left half; fresh releases in the
    # confirmation round see the truth. Boxes below the threshold must be dropped (the
    # family-wise error is 5 %), boxes well above it kept.
    limits = SyntheticTask().limits

    def labeller(refinement, truth):
        def label(X, rng):
            p = np.where(X[:, 0] < 0, truth if refinement.phase == "confirm" else 0.99, 0.05)
            return np.where(rng.random(len(X)) < p, 1, -1)
        return label

    kept = {}
    for truth in (0.85, 0.97):
        kept[truth] = 0
        for seed in range(20):
            refinement = Refinement(limits, 3000)
            drive(refinement, labeller(refinement, truth), seed=seed)
            assert refinement.boxes                    # the rounds certified something
            kept[truth] += not refinement.region().is_empty()
    assert kept[0.85] <= 2 and kept[0.97] >= 18


def test_clopper_pearson_and_the_bonferroni_floor():
    assert clopper_pearson_lower(50, 50, 0.05) == pytest.approx(0.05 ** (1 / 50))
    assert clopper_pearson_lower(0, 50, 0.05) == 0.0
    counts = confirmation_plan([4.0, 1.0, 1.0], 600, OPTIONS)
    floor = math.ceil(3 * math.log(0.05 / 3) / math.log(0.9))
    assert min(counts) >= floor and sum(counts) <= 600 and counts == [200, 200, 200]
    # Too small a budget: the smallest boxes are left out, the correction counts only the rest.
    assert confirmation_plan([4.0, 1.0, 0.5], 250, OPTIONS)[2] == 0
    assert confirmation_plan([4.0, 1.0, 0.5], 150, OPTIONS) == [150, 0, 0]
    assert confirmation_plan([4.0], 10, OPTIONS) == [0]


def test_boxes_sharing_a_face_merge_and_the_union_is_kept():
    boxes = [Box({"x": (0, 1), "y": (0, 1)}), Box({"x": (1, 2), "y": (0, 1)}),
             Box({"x": (0, 2), "y": (1, 3)}), Box({"x": (5, 6), "y": (0, 1)})]
    merged = merge_boxes(boxes, ("x", "y"))
    assert sorted(b.to_dict()["x"] + b.to_dict()["y"] for b in merged) == [[0, 2, 0, 3], [5, 6, 0, 1]]


def test_bad_options_are_refused():
    with pytest.raises(SbaesValueError, match="threshold"):
        AdaptiveOptions(threshold=1.5)
    with pytest.raises(SbaesValueError, match="initial_fraction"):
        AdaptiveOptions(initial_fraction=0.9, confirm_fraction=0.2)
    with pytest.raises(SbaesValueError, match="budget"):
        Refinement(SyntheticTask().limits, 0)
