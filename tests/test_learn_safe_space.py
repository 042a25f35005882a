"""FIND-SAFE-STATE-SPACE (Algorithm 1) and validation on fresh draws."""
import json

import numpy as np
import pytest

from sbaes.errors import SbaesValueError
from sbaes.learn import (
    FindHist,
    NBins,
    find_safe_state_space,
    validate_predicate,
    validate_region,
    wilson,
)
from sbaes.learn.synthetic import SyntheticTask
from sbaes.model.region import Region

P4 = ("x", "y", "z", "roll")


def _sized(half_width, seed, m=60_000):
    task = SyntheticTask(parameters=P4, half_width=half_width)
    return task, task.sample(m, np.random.default_rng(seed))


@pytest.fixture(scope="module")
def per_size():
    # a larger object falls off sooner: its safe square is smaller
    small, s = _sized(0.3, 40)
    middle, m = _sized(0.3, 41)
    large, l_ = _sized(0.2, 42)
    return {"small": s, "middle": m, "large": l_}, small.limits, large


def test_intersection_is_the_smallest_square(per_size):
    samples, limits, large = per_size
    res = find_safe_state_space(samples, limits, threshold=0.9,
                                learner=FindHist(parameters=P4, bins=8))
    assert set(res.regions) == {"small", "middle", "large", "all"}
    assert res.weights["small"]["roll"] == 0.0
    pts = large.draw(20_000, np.random.default_rng(43))
    inside = {k: r.contains(pts, P4) for k, r in res.regions.items()}
    np.testing.assert_array_equal(inside["all"], inside["small"] & inside["middle"] & inside["large"])
    assert res.all.fraction() == pytest.approx(large.true_fraction())
    # the serial shape, JSON-serialisable and read back
    doc = json.loads(json.dumps({name: r.to_dict() for name, r in res.regions.items()}))
    assert set(doc["all"]) == {"dims", "boxes"}
    assert Region.from_dict(doc["all"], limits).fraction() == pytest.approx(res.all.fraction())
    assert res.samples == {"small": 60_000, "middle": 60_000, "large": 60_000}
    assert res.learners["large"].threshold == 0.9
    # FIND-HIST grows one dimension at a time (Algorithm 2): the first step is 1-D
    assert all(len(res.history[s][0][0]) == 1 for s in ("small", "middle", "large"))


def test_per_size_limits_and_other_learners(per_size):
    samples, limits, _ = per_size
    lims = {s: limits for s in samples}
    res = find_safe_state_space(samples, lims, learner=NBins(parameters=P4))
    assert res.all.dims == P4


def test_errors(per_size):
    samples, limits, _ = per_size
    with pytest.raises(SbaesValueError, match="at least one size"):
        find_safe_state_space({}, limits)
    with pytest.raises(SbaesValueError, match="no samples for size 'huge'"):
        find_safe_state_space(samples, limits, sizes=["small", "huge"],
                              learner=FindHist(parameters=P4))


def test_wilson_known_values():
    lo, hi = wilson(81, 100)
    assert lo == pytest.approx(0.7222, abs=1e-4) and hi == pytest.approx(0.8749, abs=1e-4)
    assert wilson(0, 0) == (0.0, 1.0)
    lo, hi = wilson(np.array([0, 10]), np.array([10, 10]))
    assert lo[0] == 0.0 and hi[1] == 1.0
    with pytest.raises(SbaesValueError, match="successes <= n"):
        wilson(5, 4)


def test_validation_on_fresh_draws():
    task = SyntheticTask(parameters=P4, coupling=True)
    X, y = task.sample(150_000, np.random.default_rng(50))
    est = FindHist(parameters=P4, bins=8, certified=True).fit(X, y, task.limits)
    lab_rng = np.random.default_rng(51)
    res = validate_region(est.region_, lambda s: task.label(s, lab_rng), 5_000,
                          np.random.default_rng(52), threshold=0.9, parameters=P4)
    assert res.n == 5_000 and res.passed
    assert res.wilson95[0] <= res.success_rate <= res.wilson95[1]
    assert res.success_rate == pytest.approx(0.95, abs=0.015)
    same = validate_predicate(est.predict, task.limits, lambda s: task.label(s, lab_rng), 5_000,
                              np.random.default_rng(53), threshold=0.9, parameters=P4)
    assert same.n == 5_000 and same.passed
    # a region that is too large fails: the whole box succeeds ~41 % of the time
    whole = validate_region(Region.whole(task.limits), lambda s: task.label(s, lab_rng), 2_000,
                            np.random.default_rng(54), threshold=0.9, parameters=P4)
    assert not whole.passed and whole.success_rate < 0.6
    empty = validate_region(Region.empty(task.limits), lambda s: s, 10, np.random.default_rng(0))
    assert empty.n == 0 and not empty.passed
    assert set(res.to_dict()) >= {"n", "success_rate", "wilson95"}
