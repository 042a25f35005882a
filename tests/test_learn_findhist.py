"""FindHist (Algorithm 3) on synthetic ground truth, streaming, and parameter errors."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sbaes.errors import NotFittedError, SbaesValueError
from sbaes.learn import FindHist
from sbaes.learn.synthetic import SyntheticTask

P4 = ("x", "y", "z", "roll")


@pytest.fixture(scope="module")
def plain():
    task = SyntheticTask(parameters=P4)
    X, y = task.sample(100_000, np.random.default_rng(10))
    return task, X, y


@pytest.fixture(scope="module")
def coupled():
    task = SyntheticTask(parameters=P4, coupling=True)
    X, y = task.sample(150_000, np.random.default_rng(11))
    return task, X, y


def _points(**cols):
    m = len(next(iter(cols.values())))
    base = {"x": 0.0, "y": 0.0, "z": 0.8, "roll": 0.0}
    return np.column_stack([np.broadcast_to(np.asarray(cols.get(p, base[p]), float), (m,))
                            for p in P4])


def test_weights_order_and_dims(plain):
    task, X, y = plain
    est = FindHist(parameters=P4, bins=8).fit(X, y, task.limits)
    assert est.weights_["roll"] == 0.0
    assert set(est.order_[:2]) == {"x", "y"}
    assert set(est.dims_) == {"x", "y"}
    # the loop ran twice: one dim was not enough, two dims crossed the threshold
    assert [len(s.dims) for s in est.history_] == [1, 2]
    assert est.history_[0].max_rate <= 0.9 < est.history_[1].max_rate
    assert est.counts_.shape == (8, 8) and est.positives_.shape == (8, 8)
    assert est.counts_.sum() == X.shape[0]
    np.testing.assert_allclose(est.rate_, est.positives_ / est.counts_)


def test_region_excludes_edge_includes_centre(plain):
    task, X, y = plain
    for bins in (None, 8):
        est = FindHist(parameters=P4, bins=bins).fit(X, y, task.limits)
        edge = est.predict(_points(x=[0.35, -0.35, 0.0, 0.0], y=[0.0, 0.0, 0.35, -0.35]))
        assert not edge.any()
        assert est.predict(_points(x=[0.0, 0.1], y=[0.0, -0.1])).all()
    # with aligned bins the learned region is the true square
    est = FindHist(parameters=P4, bins=8).fit(X, y, task.limits)
    assert est.region_.fraction() == pytest.approx(task.true_fraction())
    assert len(est.region_.boxes) == 1
    assert est.best_state_["x"] == pytest.approx(0.0, abs=1e-9)


def test_coupled_task_needs_z(coupled):
    task, X, y = coupled
    est = FindHist(parameters=P4, bins=8).fit(X, y, task.limits)
    assert est.weights_["roll"] == 0.0 and est.weights_["z"] > 0
    assert set(est.dims_) == {"x", "y", "z"}
    # near the edge only low releases are safe; in the middle any height is
    low, high = 0.8, 1.15
    assert est.predict(_points(x=[0.25], z=[low])).all()
    assert not est.predict(_points(x=[0.25], z=[high])).any()
    assert est.predict(_points(x=[0.0], z=[high])).all()
    assert not est.predict(_points(x=[0.35], z=[low])).any()
    assert est.region_.fraction() == pytest.approx(task.true_fraction())


def test_certified_subset_of_uncertified(coupled):
    task, X, y = coupled
    loose = FindHist(parameters=P4).fit(X, y, task.limits)
    cert = FindHist(parameters=P4, certified=True).fit(X, y, task.limits)
    assert cert.dims_ == loose.dims_
    assert not np.any(cert.safe_ & ~loose.safe_)
    pts = task.draw(50_000, np.random.default_rng(12))
    assert not np.any(cert.predict(pts) & ~loose.predict(pts))
    assert cert.region_.volume() <= loose.region_.volume() + 1e-12


def test_threshold_monotone(coupled):
    task, X, y = coupled
    pts = task.draw(40_000, np.random.default_rng(13))
    fits = [FindHist(parameters=P4, bins=6, threshold=t).fit(X, y, task.limits)
            for t in (0.5, 0.7, 0.9, 0.95)]
    same = [f for f in fits if f.dims_ == fits[-1].dims_]
    for a, b in zip(same, same[1:]):
        assert not np.any(b.predict(pts) & ~a.predict(pts))


_SMALL = SyntheticTask(parameters=P4)
_SX, _SY = _SMALL.sample(30_000, np.random.default_rng(15))
_SPTS = _SMALL.draw(5_000, np.random.default_rng(16))


@settings(max_examples=25, deadline=None)
@given(st.floats(0.05, 0.98), st.floats(0.0, 0.5), st.booleans())
def test_region_only_shrinks_as_threshold_rises(t1, dt, certified):
    t2 = min(0.99, t1 + dt)
    a = FindHist(parameters=P4, bins=8, threshold=t1, certified=certified).fit(_SX, _SY, _SMALL.limits)
    b = FindHist(parameters=P4, bins=8, threshold=t2, certified=certified).fit(_SX, _SY, _SMALL.limits)
    # a higher threshold keeps Algorithm 3's loop running at least as long ...
    assert len(b.dims_) >= len(a.dims_)
    # ... and on the same dims it can only drop cells.  (Across a change of
    # dims the paper's algorithm is not monotone: a partial 1-D strip can be
    # replaced by a 2-D square that is not inside it.)
    if a.dims_ == b.dims_:
        assert not np.any(b.safe_ & ~a.safe_)
        assert not np.any(b.predict(_SPTS) & ~a.predict(_SPTS))
        assert b.region_.volume() <= a.region_.volume() + 1e-12


def test_min_count_untrusted_cells_never_safe(plain):
    task, X, y = plain
    est = FindHist(parameters=P4, bins=8, min_count=10 ** 6).fit(X, y, task.limits)
    assert not est.trusted_.any() and est.region_.is_empty()
    assert len(est.dims_) == 2          # loop ran through every non-zero weight
    assert est.best_state_ is None


def test_no_relevant_parameter_gives_whole_or_empty():
    rng = np.random.default_rng(14)
    X = rng.random((5000, 2))
    lim = {"a": (0, 1), "b": (0, 1)}
    always = FindHist(parameters=("a", "b")).fit(X, np.ones(5000, int), lim)
    assert always.dims_ == () and always.region_.fraction() == 1.0
    never = FindHist(parameters=("a", "b")).fit(X, -np.ones(5000, int), lim)
    assert never.region_.is_empty()
    assert not never.predict(X).any() and always.predict(X).all()


def test_fit_chunks_matches_fit(plain):
    task, X, y = plain
    chunks = [(X[i:i + 20_000], y[i:i + 20_000]) for i in range(0, X.shape[0], 20_000)]
    ref = FindHist(parameters=P4, grid="paper").fit(X, y, task.limits)
    relevant = FindHist(parameters=P4).fit(X, y, task.limits)
    for est, want in ((FindHist(parameters=P4, grid="paper").fit_chunks(chunks, task.limits), ref),
                      (FindHist(parameters=P4, grid="paper").fit_chunks(iter(chunks), task.limits,
                                                                        n_samples=X.shape[0]), ref),
                      (FindHist(parameters=P4).fit_chunks(chunks, task.limits), relevant),
                      (FindHist(parameters=P4).fit_chunks(lambda: iter(chunks), task.limits),
                       relevant)):
        ref = want
        assert est.dims_ == ref.dims_
        np.testing.assert_array_equal(est.counts_, ref.counts_)
        np.testing.assert_array_equal(est.positives_, ref.positives_)
        assert est.region_.to_dict() == ref.region_.to_dict()
        for p in P4:
            assert est.weights_[p] == pytest.approx(ref.weights_[p], abs=1e-6)


def test_partial_fit_accumulates(plain):
    task, X, y = plain
    est = FindHist(parameters=P4, bins=8)
    for i in range(0, X.shape[0], 25_000):
        est.partial_fit(X[i:i + 25_000], y[i:i + 25_000], task.limits)
    assert est.n_samples_ == X.shape[0]
    ref = FindHist(parameters=P4, bins=8).fit(X, y, task.limits)
    np.testing.assert_array_equal(est.counts_, ref.counts_)
    assert est.region_.to_dict() == ref.region_.to_dict()


def test_streaming_errors(plain):
    task, X, y = plain
    with pytest.raises(SbaesValueError, match="one-shot iterator"):
        FindHist(parameters=P4).fit_chunks(iter([(X, y)]), task.limits)
    with pytest.raises(SbaesValueError, match="partial_fit needs bins="):
        FindHist(parameters=P4, grid="paper").partial_fit(X, y, task.limits)
    with pytest.raises(SbaesValueError, match="partial_fit cannot use grid='relevant'"):
        FindHist(parameters=P4).partial_fit(X, y, task.limits)
    est = FindHist(parameters=P4, bins=4).partial_fit(X[:100], y[:100], task.limits)
    other = dict(task.limits, x=(-1.0, 1.0))
    with pytest.raises(SbaesValueError, match="limits that differ"):
        est.partial_fit(X[:100], y[:100], other)


def test_success_rate_per_state(plain):
    task, X, y = plain
    est = FindHist(parameters=P4, bins=8).fit(X, y, task.limits)
    r = est.success_rate(_points(x=[0.0, 0.35, 5.0]))
    assert r[0] > 0.9 and r[1] < 0.5 and np.isnan(r[2])


@pytest.mark.parametrize("kwargs, message", [
    ({"threshold": 1.5}, r"The 'threshold' parameter of FindHist must be a float in \(0, 1\)\. "
                         r"Got 1\.5 instead\."),
    ({"threshold": "0.9"}, r"'threshold' parameter of FindHist must be a float in \(0, 1\)"),
    ({"bins": 1}, r"The 'bins' parameter of FindHist must be None, an int in the range \[2, inf\)"),
    ({"bins": {"x": 0}}, r"'bins' parameter of FindHist"),
    ({"min_count": 0}, r"The 'min_count' parameter of FindHist must be an int in the range \[1, inf\)\. Got 0"),
    ({"certified": "yes"}, r"The 'certified' parameter of FindHist must be a bool\. Got 'yes'"),
    ({"alpha": 0.0}, r"The 'alpha' parameter of FindHist must be a float in \(0, 1\)"),
    ({"min_effect": -1}, r"The 'min_effect' parameter of FindHist must be a float in the range \[0, inf\)"),
    ({"parameters": ("x", "x")}, r"'parameters' parameter of FindHist must be a non-empty tuple"),
])
def test_bad_parameters(plain, kwargs, message):
    task, X, y = plain
    est = FindHist(**{"parameters": P4, **kwargs})
    with pytest.raises(SbaesValueError, match=message):
        est.fit(X, y, task.limits)


@pytest.mark.parametrize("mutate, message", [
    (lambda X, y, L: (X[:, :3], y, L), r"X must be a 2-D array with 4 columns"),
    (lambda X, y, L: (X, y[:-1], L), r"y must be a 1-D array of"),
    (lambda X, y, L: (X, np.where(y > 0, 1, 0), L), r"only the labels -1 and \+1"),
    (lambda X, y, L: (X, y, {k: v for k, v in L.items() if k != "z"}), r"limits has no entry for parameter 'z'"),
    (lambda X, y, L: (X, y, dict(L, x=(0.4, -0.4))), r"limits\['x'\] must satisfy lo < hi"),
    (lambda X, y, L: (X * 2, y, L), r"X column 'x' has values .* outside its limits"),
    (lambda X, y, L: (np.where(X == X[0, 0], np.nan, X), y, L), r"NaN or infinite"),
])
def test_bad_inputs(plain, mutate, message):
    task, X, y = plain
    X, y, L = mutate(X[:1000].copy(), y[:1000], dict(task.limits))
    with pytest.raises(SbaesValueError, match=message):
        FindHist(parameters=P4).fit(X, y, L)


def test_predict_before_fit():
    with pytest.raises(NotFittedError, match="not fitted yet"):
        FindHist().predict(np.zeros((1, 6)))


def test_relevant_grid_bins_only_the_parameters_that_matter(plain):
    """x and y matter, z and roll do not: 'relevant' applies the 50-per-cell rule in 2-D."""
    task, X, y = plain
    paper = FindHist(parameters=P4, grid="paper").fit(X, y, task.limits)
    relevant = FindHist(parameters=P4).fit(X, y, task.limits)
    nonzero = sum(w > 0 for w in relevant.weights_.values())
    assert paper.grid_.bins[0] == int((len(y) / 50) ** (1 / 4))
    assert relevant.grid_.bins[0] == int((len(y) / 50) ** (1 / nonzero)) > paper.grid_.bins[0]
    assert set(relevant.dims_) == {"x", "y"}
    # Finer cells hug the edge: more of the truly safe square, still not the edge itself.
    centre_edge = _points(x=[0.0, 0.35, 0.27], y=[0.0, 0.0, 0.0])
    assert list(relevant.predict(centre_edge)[:2]) == [True, False]
    assert relevant.region_.volume() > paper.region_.volume()


def test_relevant_grid_needs_all_samples_first(plain):
    task, X, y = plain
    with pytest.raises(SbaesValueError, match="cannot use grid='relevant'"):
        FindHist(parameters=P4, grid="relevant").partial_fit(X[:1000], y[:1000], task.limits,
                                                             n_samples=len(y))
