"""One contract for every learner in LEARNERS (as scikit-learn's estimator_checks)."""
import copy
import functools
from dataclasses import dataclass

import numpy as np
import pytest

from sbaes.errors import NotFittedError, SbaesValueError
from sbaes.learn import LEARNERS
from sbaes.learn.adaptive import Refinement
from sbaes.model.region import Region
from sbaes.learn.synthetic import SyntheticTask

P4 = ("x", "y", "z", "roll")
TASK = SyntheticTask(parameters=P4)
UNIFORM = TASK.sample(30_000, np.random.default_rng(20))
PTS = TASK.draw(2_000, np.random.default_rng(21))
ADAPTIVE_BUDGET = 6000


@functools.cache
def rounds_releases() -> tuple[np.ndarray, np.ndarray]:
    """The releases the adaptive learner's rounds draw on the task, in the order they were
    labelled (what a store holds of a sample set): the data its ``fit`` replays."""
    est = LEARNERS["adaptive"](budget=ADAPTIVE_BUDGET, parameters=P4)
    refinement = Refinement(TASK.limits, est.budget, est.threshold, est.options)
    rng = np.random.default_rng(22)
    Xs, ys = [], []
    while blocks := refinement.plan():
        X = np.concatenate([[lo for _, lo, _ in b.box] + rng.random((b.count, len(P4)))
                            * [hi - lo for _, lo, hi in b.box] for b in blocks])
        y = TASK.label(X, rng)
        refinement.add(X, y)
        Xs.append(X)
        ys.append(y)
    return np.concatenate(Xs), np.concatenate(ys)


@dataclass(frozen=True)
class Case:
    """A learner with what its fit needs: the adaptive one the releases of its own rounds
    and the budget that sized them, every other one uniform labelled releases."""

    cls: type
    required: dict

    def __call__(self, **params):
        return self.cls(**self.required, **params)

    @property
    def data(self) -> tuple[np.ndarray, np.ndarray]:
        return rounds_releases() if self.required else UNIFORM


@pytest.fixture(params=sorted(LEARNERS))
def learner(request):
    required = {"budget": ADAPTIVE_BUDGET} if request.param == "adaptive" else {}
    return Case(LEARNERS[request.param], required)


def test_fit_returns_self_and_learned_attributes(learner):
    est = learner(parameters=P4)
    assert est.fit(*learner.data, TASK.limits) is est
    assert isinstance(est.region_, Region)
    assert set(est.best_state_) == set(P4)
    assert est.best_state_ is not None and np.all(np.isfinite(list(est.best_state_.values())))
    # the best state is safe by the ground truth on this easy task
    best = np.array([[est.best_state_[p] for p in P4]])
    assert TASK.truth(best)[0]


def test_predict_before_fit_raises(learner):
    with pytest.raises(NotFittedError, match=f"This {learner.cls.__name__} instance is not fitted yet"):
        learner(parameters=P4).predict(PTS)


def test_hyperparameters_unchanged_by_fit(learner):
    est = learner(parameters=P4)
    before = copy.deepcopy(est.get_params())
    est.fit(*learner.data, TASK.limits)
    assert est.get_params() == before
    assert all(not k.endswith("_") for k in before)


def test_init_stores_only(learner):
    # no validation in __init__: a bad value is accepted there and rejected by fit
    name = next(iter(learner.cls._parameter_constraints))
    est = learner(**{name: "bad", "parameters": P4}) if name != "parameters" else learner(parameters="bad")
    with pytest.raises(SbaesValueError, match=rf"The '{name}' parameter of {learner.cls.__name__} must be"):
        est.fit(*learner.data, TASK.limits)


def test_deterministic(learner):
    a = learner(parameters=P4).fit(*learner.data, TASK.limits)
    b = learner(parameters=P4).fit(*learner.data, TASK.limits)
    np.testing.assert_array_equal(a.predict(PTS), b.predict(PTS))
    assert a.region_.to_dict() == b.region_.to_dict()
    assert a.best_state_ == b.best_state_


def test_predict_shape_and_dtype(learner):
    est = learner(parameters=P4).fit(*learner.data, TASK.limits)
    out = est.predict(PTS)
    assert out.shape == (PTS.shape[0],) and out.dtype == np.bool_
    assert est.predict(PTS[:0]).shape == (0,)
    with pytest.raises(SbaesValueError, match="4 columns"):
        est.predict(PTS[:, :2])


def test_region_inside_learned_set(learner):
    # exported region_ never claims states predict rejects
    est = learner(parameters=P4).fit(*learner.data, TASK.limits)
    assert not np.any(est.region_.contains(PTS, P4) & ~est.predict(PTS))
