"""WEIGHT-INDEXES (Algorithm 2): KS gate, moments, streaming equals in-memory."""
import numpy as np
import pytest
from scipy import stats

from sbaes.errors import SbaesValueError
from sbaes.learn.synthetic import SyntheticTask
from sbaes.learn.weights import (
    MomentAccumulator,
    WeightAccumulator,
    binned_ks,
    normalise,
    weight_indexes,
)

P4 = ("x", "y", "z", "roll")


@pytest.fixture(scope="module")
def data():
    task = SyntheticTask(parameters=P4)
    X, y = task.sample(60_000, np.random.default_rng(1))
    return task, X, y == 1


def test_irrelevant_parameter_gets_zero_weight(data):
    task, X, pos = data
    wi = weight_indexes(X, pos, task.limits, P4)
    assert wi.weights["roll"] == 0.0
    assert wi.weights["z"] == 0.0           # no coupling: z does not matter either
    assert set(wi.order()[:2]) == {"x", "y"}
    assert wi.nonzero() == 2
    assert sum(wi.weights.values()) == pytest.approx(1.0)
    assert wi.method == "exact"


def test_coupling_makes_z_important(data):
    task = SyntheticTask(parameters=P4, coupling=True)
    X, y = task.sample(60_000, np.random.default_rng(2))
    wi = weight_indexes(X, y == 1, task.limits, P4)
    assert wi.weights["roll"] == 0.0
    assert wi.weights["z"] > 0.0
    assert min(wi.weights["x"], wi.weights["y"]) > 0.0


def test_min_effect_gates_tiny_but_significant_differences():
    rng = np.random.default_rng(3)
    m = 400_000
    X = rng.random((m, 1))
    # success slightly more likely for larger u: significant, but a small effect
    pos = rng.random(m) < 0.5 + 0.03 * (X[:, 0] - 0.5)
    lim = {"u": (0.0, 1.0)}
    loose = weight_indexes(X, pos, lim, ("u",), min_effect=0.0)
    strict = weight_indexes(X, pos, lim, ("u",), min_effect=0.02)
    assert loose.ks_pvalue["u"] < 1e-3 and loose.weights["u"] == 1.0
    assert strict.ks_statistic["u"] < 0.02 and strict.weights["u"] == 0.0


def test_one_class_only_gives_zero_weights():
    X = np.random.default_rng(4).random((500, 2))
    wi = weight_indexes(X, np.ones(500, bool), {"a": (0, 1), "b": (0, 1)}, ("a", "b"))
    assert wi.weights == {"a": 0.0, "b": 0.0} and wi.nonzero() == 0


def test_moment_accumulator_matches_scipy_across_chunks():
    rng = np.random.default_rng(5)
    X = rng.gamma(2.0, size=(10_001, 3))
    acc = MomentAccumulator(3)
    for chunk in np.array_split(X, 7):
        acc.update(chunk)
    other = MomentAccumulator(3).update(X[:10]).merge(MomentAccumulator(3).update(X[10:]))
    for a in (acc, other):
        mo = a.moments()
        np.testing.assert_allclose(mo.mean, X.mean(axis=0))
        np.testing.assert_allclose(mo.std, X.std(axis=0))
        np.testing.assert_allclose(mo.skew, stats.skew(X, axis=0))
        np.testing.assert_allclose(mo.kurt, stats.kurtosis(X, axis=0))


def test_binned_ks_close_to_exact(data):
    task, X, pos = data
    U = normalise(X, task.limits, P4)
    acc = WeightAccumulator(4)
    for chunk, p in zip(np.array_split(U, 5), np.array_split(pos, 5)):
        acc.update(chunk, p)
    binned = acc.result(P4)
    exact = weight_indexes(X, pos, task.limits, P4)
    assert binned.method == "binned"
    for p in P4:
        d_exact = stats.ks_2samp(U[pos, P4.index(p)], U[~pos, P4.index(p)]).statistic
        assert binned.ks_statistic[p] <= d_exact + 1e-12
        assert d_exact - binned.ks_statistic[p] < 2e-3
        assert binned.weights[p] == pytest.approx(exact.weights[p], abs=1e-9)


def test_exact_max_switches_to_binned(data):
    task, X, pos = data
    wi = weight_indexes(X, pos, task.limits, P4, exact_max=100)
    assert wi.method == "binned"


def test_binned_ks_of_identical_histograms_is_zero():
    h = np.array([3, 4, 5])
    assert binned_ks(h, h) == 0.0
    assert binned_ks(h, np.zeros(3)) == 0.0


def test_bad_alpha():
    with pytest.raises(SbaesValueError, match="alpha must be in"):
        weight_indexes(np.zeros((2, 1)), np.array([True, False]), {"a": (0, 1)}, ("a",), alpha=2)
