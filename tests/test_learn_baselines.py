"""Baselines: N-Bins, enclosing ellipsoid, KDE success probability."""
import numpy as np
import pytest

from sbaes.learn import EnclosingEllipsoid, FindHist, KDESuccess, NBins
from sbaes.learn.synthetic import SyntheticTask

P4 = ("x", "y", "z", "roll")
TASK = SyntheticTask(parameters=P4, coupling=True)
X, Y = TASK.sample(60_000, np.random.default_rng(30))
PTS = TASK.draw(20_000, np.random.default_rng(31))
TRUE = TASK.truth(PTS)


def test_nbins_is_one_small_box_over_all_parameters():
    est = NBins(parameters=P4).fit(X, Y, TASK.limits)
    assert est.region_.dims == P4 and len(est.region_.boxes) == 1
    assert set(est.rates_) == set(P4)
    assert TASK.truth(np.array([[est.best_state_[p] for p in P4]]))[0]


def test_ellipsoid_only_positives_and_tolerance_grows_it():
    strict = EnclosingEllipsoid(parameters=P4).fit(X, Y, TASK.limits)
    loose = EnclosingEllipsoid(parameters=P4, tolerance=0.1).fit(X, Y, TASK.limits)
    assert "roll" not in strict.dims_
    inside = strict.predict(X)
    assert np.all(Y[inside] == 1)                    # touches, never contains, a negative
    assert loose.predict(PTS).sum() > strict.predict(PTS).sum()
    assert TRUE[loose.predict(PTS)].mean() > 0.9


def test_kde_region_mostly_truly_safe():
    est = KDESuccess(parameters=P4).fit(X, Y, TASK.limits)
    assert set(est.dims_) == {"x", "y", "z"}
    pred = est.predict(PTS)
    assert pred.any() and TRUE[pred].mean() > 0.9
    assert np.nanmax(est.probability_) <= 1.0


def test_findhist_covers_more_of_the_truth_than_nbins():
    fh = FindHist(parameters=P4).fit(X, Y, TASK.limits).predict(PTS)
    nb = NBins(parameters=P4).fit(X, Y, TASK.limits).predict(PTS)
    assert (fh & TRUE).sum() > 10 * (nb & TRUE).sum()
    assert TRUE[fh].mean() > 0.9


@pytest.mark.parametrize("cls, kwargs, message", [
    (NBins, {"min_count": -1}, r"The 'min_count' parameter of NBins must be an int"),
    (EnclosingEllipsoid, {"tolerance": 1.0}, r"The 'tolerance' parameter of EnclosingEllipsoid must be a float in \[0, 1\)\. Got 1\.0 instead\."),
    (KDESuccess, {"bandwidth": 0.0}, r"The 'bandwidth' parameter of KDESuccess must be None or a float in the range \(0, inf\)"),
    (KDESuccess, {"grid_points": 1}, r"The 'grid_points' parameter of KDESuccess must be None or an int in the range \[2, inf\)"),
])
def test_bad_parameters(cls, kwargs, message):
    with pytest.raises(ValueError, match=message):
        cls(parameters=P4, **kwargs).fit(X, Y, TASK.limits)
