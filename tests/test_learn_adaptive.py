"""The adaptive refinement's statistics on synthetic labels: cells, splits, rounds, confirmation."""
from __future__ import annotations

import numpy as np
import pytest

from sbaes.errors import SbaesValueError
from sbaes.learn.adaptive import (OPEN, SAFE, UNSAFE, AdaptiveLearner, AdaptiveOptions, Cuts, Refinement,
                                  clopper_pearson_lower, confirmation_plan, joint_plans, partition, pass_chances,
                                  pass_counts, spread)
from sbaes.model.region import Box, Region
from sbaes.learn.synthetic import SyntheticTask
from sbaes.model.streams import ROUND_STREAM, STRIP_ROUND_STREAM
from sbaes.sampling.rounds import part_states

OPTIONS = AdaptiveOptions()
T = 0.9                               # the threshold


def drive(refinement: Refinement, label, seed: int = 0, rows: list | None = None) -> Refinement:
    """Run a refinement to its end, drawing each block as the store would and labelling with
    ``label``; each round's ``(X, y)`` appended to ``rows`` if given."""
    rng = np.random.default_rng(seed)
    while blocks := refinement.plan():
        X = np.concatenate([part_states(seed, 1, (b.round, b.key, 0, b.count, b.box, b.stream)) for b in blocks])
        y = label(X, rng)
        refinement.add(X, y)
        if rows is not None:
            rows.append((X, y))
    assert refinement.done
    return refinement


def test_a_sharp_boundary_is_cut_where_the_rate_changes():
    rng = np.random.default_rng(1)
    U = rng.random((4000, 2))
    positive = U[:, 0] < 0.5          # the second parameter does not matter
    splits: dict = {}
    leaves = partition(U, positive, T, OPTIONS, splits)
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
    options = AdaptiveOptions()
    leaves = partition(U, positive, 0.8, options)
    safe = [c for c in leaves if c.status == SAFE]
    assert safe and all(c.hi[0] <= 0.9 + options.min_width for c in safe)
    assert max(c.hi[0] for c in safe) > 0.85


def test_a_mixed_cell_is_split_not_thrown_away():
    rng = np.random.default_rng(3)
    U = rng.random((3000, 2))
    positive = (U[:, 0] < 0.5) & (U[:, 1] < 0.6)   # a safe corner: 30 % of the cube
    leaves = partition(U, positive, T, OPTIONS)
    assert any(c.status == SAFE for c in leaves)
    # A 9 % corner is kept too (the root gives up only below min_safe_volume of the box) ...
    small = (U[:, 0] < 0.3) & (U[:, 1] < 0.3)
    assert any(c.status == SAFE for c in partition(U, small, T, OPTIONS))
    # ... a 0.25 % corner is not worth splitting for.
    tiny = (U[:, 0] < 0.05) & (U[:, 1] < 0.05)
    assert [c.status for c in partition(U, tiny, T, OPTIONS)] == [UNSAFE]


def test_few_releases_leave_a_cell_open():
    U = np.random.default_rng(4).random((OPTIONS.min_samples - 1, 2))
    leaves = partition(U, np.ones(len(U), bool), T, OPTIONS)
    assert [c.status for c in leaves] == [OPEN]


def test_a_well_sampled_cell_without_structure_is_judged_on_its_whole():
    # At 0.96 everywhere some slice looks low by chance; with few releases the cell stays
    # open, but once it has max_cell_samples and still no informative cut, its bound decides.
    statuses = {}
    for n in (300, OPTIONS.max_cell_samples + 50):
        statuses[n] = []
        for seed in range(20):
            rng = np.random.default_rng(seed)
            leaves = partition(rng.random((n, 2)), rng.random(n) < 0.96, T, OPTIONS)
            statuses[n].append(tuple(c.status for c in leaves))
    assert (OPEN,) in statuses[300]
    assert all(s == (SAFE,) for s in statuses[OPTIONS.max_cell_samples + 50])


def test_a_split_stays_split_when_one_child_gets_more_releases():
    rng = np.random.default_rng(5)
    U = rng.random((600, 2))
    positive = (U[:, 0] < 0.37) ^ (rng.random(len(U)) < 0.08)
    splits: dict = {}
    first = partition(U, positive, T, OPTIONS, splits)
    before = dict(splits)
    # More releases in one open cell only: its ancestors must not be judged on the skewed mix.
    cell = next(c for c in first if c.status == OPEN)
    extra = np.asarray(cell.lo) + rng.random((500, 2)) * (np.asarray(cell.hi) - cell.lo)
    U2 = np.concatenate([U, extra])
    second = partition(U2, np.concatenate([positive, extra[:, 0] < 0.37]), T, OPTIONS, splits)
    assert all(splits[path] == cut for path, cut in before.items())
    decided = {c.path: c.status for c in first if c.status != OPEN}
    assert all(c.status == decided[c.path] for c in second if c.path in decided)


def test_refinement_recovers_the_synthetic_region_within_its_budget():
    task = SyntheticTask(noise=0.02)
    refinement = drive(Refinement(task.limits, 6000, T), task.label)
    assert refinement.used <= 6000
    assert set(refinement.dims) == {"x", "y"}
    region = refinement.region()
    X = task.draw(50_000, np.random.default_rng(9))
    truth, inside = task.truth(X), region.contains(X, task.parameters)
    assert (inside & truth).sum() / truth.sum() >= 0.8          # recall
    assert truth[inside].mean() >= 0.97                         # hardly anything outside the square
    reach = max(max(abs(lo), abs(hi)) for b in region.boxes for lo, hi in b.bounds.values())
    assert reach <= task.half_width + 2 * OPTIONS.min_width * 0.8
    again = drive(Refinement(task.limits, 6000, T), task.label)
    assert again.region() == region and again.summary() == refinement.summary()


def test_the_coupled_synthetic_task_needs_the_height_too():
    task = SyntheticTask(noise=0.02, coupling=True)
    refinement = drive(Refinement(task.limits, 8000, T), task.label, seed=1)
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
            refinement = Refinement(limits, 3000, T)
            drive(refinement, labeller(refinement, truth), seed=seed)
            assert refinement.boxes                    # the rounds certified something
            kept[truth] += not refinement.region().is_empty()
    assert kept[0.85] <= 2 and kept[0.97] >= 18


def test_a_box_whose_face_strip_fails_is_cut_back_and_a_good_box_is_kept_as_is():
    # Success at 0.98 on x in (-1.5, -0.5) and (0.5, 1.0), except the 1 cm inside the
    # right interval's upper face (x in (0.99, 1.0)), which succeeds 0.3 of the time. The
    # rounds cannot cut 1 cm out of a 4 m range (min_width: 6.25 cm), so the box they
    # propose ends at 1.0 and passes on average; its face strip must not be kept.
    limits = {**SyntheticTask().limits, "x": (-2.0, 2.0)}

    def label(X, rng):
        x = X[:, 0]
        p = np.where(((x > -1.5) & (x < -0.5)) | ((x > 0.5) & (x < 1.0)), 0.98, 0.0)
        p = np.where((x > 0.99) & (x < 1.0), 0.3, p)
        return np.where(rng.random(len(X)) < p, 1, -1)

    refinement = drive(Refinement(limits, 4000, 0.8), label, seed=0)
    region = refinement.region()
    strips = refinement.summary()["strips"]
    proposed = {(e["box"]["x"][0], e["box"]["x"][1]): e for e in strips if e["round"] == 0}
    assert (0.5, 1.0) in {(round(lo, 1), hi) for lo, hi in proposed}       # the failing face, proposed
    right = next(e for (lo, hi), e in proposed.items() if hi == 1.0)
    cut = next(e for e in strips if e["box"] == right["box"] and e["verdict"] != "undecided")
    assert cut["verdict"] == "shrunk" and cut["to"]["x"][1] == pytest.approx(0.99)
    assert [f["side"] for f in cut["faces"] if f["shown_below"]] == ["upper"]
    left = next(e for (lo, hi), e in proposed.items() if hi < 0)
    looks = [e for e in strips if e["box"] == left["box"]]                   # its first and second look
    assert [e["verdict"] for e in looks][-1] == "kept" and "shrunk" not in [e["verdict"] for e in looks]
    assert not any(f["shown_below"] for e in looks for f in e["faces"])
    assert Box({"x": tuple(left["box"]["x"])}) in region.boxes               # unchanged
    # The region holds the right interval up to the strip, not the strip.
    probe = lambda x: np.array([[x, 0, 1.0, 0, 0, 0]])                       # noqa: E731
    assert region.contains(probe(0.985))[0] and not region.contains(probe(0.995))[0]
    # Every kept box's last strip round found no face below the threshold.
    for box in region.boxes:
        record = next(e for e in reversed(strips) if e["box"] == box.to_dict())
        assert record["verdict"] == "kept"


def test_the_strip_rounds_share_one_verdict_and_draw_from_their_own_stream():
    limits = {**SyntheticTask().limits, "x": (-2.0, 2.0)}
    refinement = Refinement(limits, 4000, 0.8)
    seen = set()

    def label(X, rng):
        seen.update(b.stream for b in refinement._pending)
        return np.where((X[:, 0] > 0.5) & (X[:, 0] < 1.0) & (rng.random(len(X)) < 0.98), 1, -1)

    drive(refinement, label)
    assert seen == {ROUND_STREAM, STRIP_ROUND_STREAM}


def test_clopper_pearson_and_the_power_aware_confirmation_plan():
    assert clopper_pearson_lower(50, 50, 0.05) == pytest.approx(0.05 ** (1 / 50))
    assert clopper_pearson_lower(0, 50, 0.05) == 0.0
    ns = [1, 10, 29, 30, 100, 235, 1000]
    brute = [next((s for s in range(1, n + 1) if clopper_pearson_lower(s, n, 0.005) >= 0.9), n + 1) for n in ns]
    assert pass_counts(ns, 0.005, 0.9).tolist() == brute
    # A box deep inside passes with few releases, a close call needs many: the plan gives
    # the close call more and leaves out a box below the threshold. It stops where more
    # releases would not raise the expected kept mass: a larger budget is not spent either.
    counts = confirmation_plan([4.0, 1.0, 1.0], [0.995, 0.95, 0.85], 2000, T, OPTIONS)
    assert counts[2] == 0 and 0 < counts[0] < counts[1] and sum(counts) < 2000
    assert sum(confirmation_plan([4.0, 1.0, 1.0], [0.995, 0.95, 0.85], 4000, T, OPTIONS)) < 2000
    kept = (np.array([4.0, 1.0, 1.0]) * [0.995, 0.95, 0.85]
            * pass_chances(counts, [0.995, 0.95, 0.85], T, OPTIONS)).sum()
    assert kept >= 0.99 * (4.0 * 0.995 + 0.95)
    # Too small a budget for the close call: it is not tested (and not counted by Bonferroni);
    # with enough, it gets most of it.
    deep, close = confirmation_plan([4.0, 1.0], [0.995, 0.93], 60, T, OPTIONS)
    assert 0 < deep <= 60 and close == 0
    deep, close = confirmation_plan([4.0, 1.0], [0.995, 0.93], 3000, T, OPTIONS)
    assert deep + close <= 3000 and close > 10 * deep
    assert confirmation_plan([4.0], [0.995], 10, T, OPTIONS) == [0]      # 10 can never pass at 0.9
    assert confirmation_plan([1.0], [0.9], 5000, T, OPTIONS) == [0]      # no margin, no test


def test_small_boxes_not_worth_a_test_alone_are_tested_pooled():
    # One large box and ten slivers at the rim, all well above the threshold: alone each
    # sliver costs a Bonferroni share and a minimum of releases, so a small budget tests
    # few of them; pooled into one item all are tested, with fewer releases. Two sizes.
    volumes = [[4.0] + [0.05] * 10] * 2
    rates = [[0.995] + [0.99] * 10] * 2
    alone = joint_plans([[j] for j in range(11)], volumes, rates, [300, 300], T, OPTIONS)
    assert all(plan[0] > 0 and sum(n > 0 for n in plan[1:]) <= 5 for plan in alone)
    pooled = joint_plans([[0], list(range(1, 11))], volumes, rates, [300, 300], T, OPTIONS)
    assert all(plan[0] > 0 and plan[1] > 0 and sum(plan) < sum(a) for plan, a in zip(pooled, alone))
    # A pooled item's releases are spread over its boxes in proportion to their volumes.
    assert spread(10, [1.0, 1.0, 2.0]) == [3, 2, 5] and sum(spread(7, [0.1] * 10)) == 7
    assert spread(5, [0.0, 0.0]) == [3, 2]


def test_a_pooled_item_at_the_threshold_passes_no_more_often_than_alpha():
    # A pool of a sliver at 0.99 and one at 0.81, equal volumes: on average exactly at the
    # threshold. Its releases spread by volume (a stratified draw) must pass the
    # Clopper-Pearson test at alpha 0.05 at most 5 % of the time, as a uniform draw would.
    rng = np.random.default_rng(11)
    counts = spread(300, [1.0, 1.0])
    need = int(pass_counts([300], 0.05, 0.9)[0])
    successes = rng.binomial(counts[0], 0.99, 20000) + rng.binomial(counts[1], 0.81, 20000)
    assert (successes >= need).mean() <= 0.05


def test_a_parameter_that_matters_only_at_the_edge_is_added_from_the_undecided_cells():
    # The height matters in a strip 2 cm wide at the table's edge only: the initial round's
    # WEIGHT-INDEXES (all successes against all failures, mostly off the table) can miss
    # it; the test on the undecided cells finds it.
    task = SyntheticTask(noise=0.02, coupling=True, inner=0.28)
    widened = 0
    for seed in range(3):
        refinement = drive(Refinement(task.limits, 6000, T), task.label, seed=seed)
        assert "z" in refinement.dims
        assert not set(refinement.dims) & {"roll", "pitch", "yaw"}
        widened += any(w["parameter"] == "z" for w in refinement.widened)
    assert widened >= 1


def test_sizes_share_one_partition_and_a_cell_one_size_fails_is_not_safe():
    limits = SyntheticTask().limits
    other = {**limits, "z": (limits["z"][0] + 0.01, limits["z"][1] + 0.01)}   # a larger object
    cuts = Cuts.union({"a": limits, "b": other})
    a, b = Refinement(limits, 4000, T, cuts=cuts), Refinement(other, 4000, T, cuts=cuts)
    rng = np.random.default_rng(0)
    truth = {id(a): lambda X: np.abs(X[:, 0]) < 0.3,
             id(b): lambda X: (np.abs(X[:, 0]) < 0.3) & ~((X[:, 0] > 0.1) & (X[:, 1] > 0.1))}
    while plans := {id(r): (r, r.plan()) for r in (a, b) if r.plan()}:
        for key, (r, blocks) in plans.items():
            X = np.concatenate([part_states(0, 1 + (r is b), (bl.round, bl.key, 0, bl.count, bl.box, bl.stream))
                                for bl in blocks])
            r.add(X, np.where(truth[key](X) ^ (rng.random(len(X)) < 0.01), 1, -1))
    assert a.dims == b.dims
    ra, rb = a.region(), b.region()
    assert not ra.is_empty()
    # One partition: both sizes' boxes are unions of the same cells, so their faces in x
    # and y are the cells' faces (each size covers the cells it keeps in its own way).
    frame = cuts.frame
    faces = {d: {round(frame[d][0] + (frame[d][1] - frame[d][0]) * v, 9)
                 for c in a.leaves for v in (c.lo[a.dims.index(d)], c.hi[a.dims.index(d)])}
             for d in ("x", "y")}
    for r in (ra, rb):
        for bx in r.boxes:
            assert all(round(v, 9) in faces[d] for d in ("x", "y") for v in bx[d])
    # Where size b fails, neither size keeps anything (the cells are judged on both).
    probe = np.array([[0.2, 0.2, 0.9, 0, 0, 0]])
    assert not ra.contains(probe, tuple(limits)).any() and not rb.contains(probe, tuple(limits)).any()
    assert ra.contains(np.array([[-0.1, -0.1, 0.9, 0, 0, 0]]), tuple(limits)).all()


def test_the_safe_cells_become_few_disjoint_boxes_of_the_same_union():
    # A 4 x 4 grid of cells, all safe but one corner: merging shared faces keeps a
    # staircase; the cover is two boxes.
    cells = [Box({"x": (i, i + 1), "y": (j, j + 1)}) for i in range(4) for j in range(4)
             if (i, j) != (3, 3)]
    limits = {"x": (0.0, 4.0), "y": (0.0, 4.0)}
    union = Region(("x", "y"), tuple(cells), limits)
    cover = union.cover()
    assert len(cover) == 2
    assert sorted(b.to_dict()["x"] + b.to_dict()["y"] for b in cover) == [[0, 3, 0, 4], [3, 4, 0, 3]]
    assert Region(("x", "y"), tuple(cover), limits).volume() == pytest.approx(union.volume())
    assert sum(b.volume() for b in cover) == pytest.approx(union.volume())      # disjoint


def test_bad_options_are_refused():
    with pytest.raises(SbaesValueError, match="'threshold' parameter of Refinement"):
        Refinement(SyntheticTask().limits, 100, 1.5)
    with pytest.raises(SbaesValueError, match="initial_fraction"):
        AdaptiveOptions(initial_fraction=0.9, confirm_fraction=0.2)
    with pytest.raises(SbaesValueError, match="budget"):
        Refinement(SyntheticTask().limits, 0, T)


def test_fit_replays_the_rounds_and_refuses_releases_that_are_not_theirs():
    task = SyntheticTask(noise=0.02)
    rows: list = []
    refinement = drive(Refinement(task.limits, 3000, T), task.label, rows=rows)
    X, y = np.concatenate([r[0] for r in rows]), np.concatenate([r[1] for r in rows])
    learner = AdaptiveLearner(budget=3000, threshold=T).fit(X, y, task.limits)
    assert learner.region_ == refinement.region() and learner.summary() == refinement.summary()
    assert learner.weights_ == refinement.weights.weights
    assert learner.predict(X).sum() > 0
    with pytest.raises(SbaesValueError, match="fit replays the rounds of a finished"):
        AdaptiveLearner(budget=3000).fit(X[:-1], y[:-1], task.limits)
    with pytest.raises(SbaesValueError, match="the adaptive rounds drew"):
        AdaptiveLearner(budget=3000).fit(np.concatenate([X, X[:1]]), np.concatenate([y, y[:1]]), task.limits)
    # Uniform releases (the batch learners' data) are not the rounds': refused, not learnt.
    uniform, labels = task.sample(len(X), np.random.default_rng(3))
    with pytest.raises(SbaesValueError, match="outside the box round"):
        AdaptiveLearner(budget=3000).fit(uniform, labels, task.limits)
    # Another budget sizes other rounds: the same releases do not fit them.
    with pytest.raises(SbaesValueError, match="adaptive rounds"):
        AdaptiveLearner(budget=2000).fit(X, y, task.limits)


def test_the_confirmation_plan_never_spends_more_than_its_budget():
    # Each item's share is rounded to whole releases; the roundings used to add up to a
    # release or two over the budget (10,001 of 10,000 in a run of the inclined table).
    rng = np.random.default_rng(0)
    for _ in range(60):
        k, budget = int(rng.integers(2, 9)), int(rng.integers(300, 3000))
        plan = confirmation_plan(list(rng.random(k)), list(rng.uniform(0.92, 1.0, k)), budget, T, OPTIONS)
        assert sum(plan) <= budget
