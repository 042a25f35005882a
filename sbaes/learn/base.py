"""What every sbaes learner shares: parameter checks, input checks, fitted checks.

The learners follow scikit-learn's contract: hyperparameters are keywords of
``__init__`` stored unchanged, ``fit`` validates them and returns ``self``,
learned attributes end in ``_``, and ``predict`` refuses to run before ``fit``.
"""
from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sbaes.errors import NotFittedError, SbaesValueError

# --------------------------------------------------------------------------
# Hyperparameter constraints (one message shape, as scikit-learn's
# ``_param_validation``: "The 'p' parameter of C must be ... Got v instead.")
# --------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Constraint:
    """A named check on one hyperparameter value."""

    description: str
    check: Callable[[Any], bool]


def _is_real(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def open_unit_float() -> Constraint:
    return Constraint("a float in (0, 1)",
                      lambda v: _is_real(v) and math.isfinite(v) and 0.0 < float(v) < 1.0)


def unit_float_closed_open() -> Constraint:
    return Constraint("a float in [0, 1)",
                      lambda v: _is_real(v) and math.isfinite(v) and 0.0 <= float(v) < 1.0)


def nonneg_float() -> Constraint:
    return Constraint("a float in the range [0, inf)",
                      lambda v: _is_real(v) and math.isfinite(v) and float(v) >= 0.0)


def positive_float_or_none() -> Constraint:
    return Constraint("None or a float in the range (0, inf)",
                      lambda v: v is None or (_is_real(v) and math.isfinite(v) and float(v) > 0.0))


def int_at_least(lo: int) -> Constraint:
    return Constraint(f"an int in the range [{lo}, inf)", lambda v: _is_int(v) and int(v) >= lo)


def int_at_least_or_none(lo: int) -> Constraint:
    return Constraint(f"None or an int in the range [{lo}, inf)",
                      lambda v: v is None or (_is_int(v) and int(v) >= lo))


def boolean() -> Constraint:
    return Constraint("a bool", lambda v: isinstance(v, (bool, np.bool_)))


def bins_spec() -> Constraint:
    """``None``, an int >= 2, or a mapping parameter -> int >= 2."""
    def ok(v: Any) -> bool:
        if v is None:
            return True
        if _is_int(v):
            return int(v) >= 2
        if isinstance(v, Mapping):
            return all(isinstance(k, str) and _is_int(b) and int(b) >= 2 for k, b in v.items())
        return False
    return Constraint("None, an int in the range [2, inf) or a dict of such ints by parameter", ok)


def one_of(*choices: str) -> Constraint:
    """One of the given strings."""
    return Constraint(" or ".join(repr(c) for c in choices), lambda v: v in choices)


def parameter_names() -> Constraint:
    def ok(v: Any) -> bool:
        return (isinstance(v, (tuple, list)) and len(v) > 0
                and all(isinstance(p, str) and p for p in v) and len(set(v)) == len(v))
    return Constraint("a non-empty tuple of distinct parameter names", ok)


class LearnerMixin:
    """``get_params`` / ``set_params`` / fitted check / parameter validation.

    Subclasses declare ``_parameter_constraints`` (name -> :class:`Constraint`)
    and call ``self._validate_params()`` at the start of ``fit``.
    """

    _parameter_constraints: dict[str, Constraint] = {}

    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [p.name for p in sig.parameters.values()
                if p.name != "self" and p.kind is not p.VAR_KEYWORD]

    def get_params(self) -> dict[str, Any]:
        """The hyperparameters as given to ``__init__``."""
        return {name: getattr(self, name) for name in self._param_names()}

    def set_params(self, **params: Any):
        valid = set(self._param_names())
        for key, value in params.items():
            if key not in valid:
                raise SbaesValueError(
                    f"Invalid parameter {key!r} for {type(self).__name__}. "
                    f"Valid parameters are: {sorted(valid)}.")
            setattr(self, key, value)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    def _validate_params(self) -> None:
        for name, constraint in self._parameter_constraints.items():
            value = getattr(self, name)
            if not constraint.check(value):
                raise SbaesValueError(
                    f"The {name!r} parameter of {type(self).__name__} must be "
                    f"{constraint.description}. Got {value!r} instead.")

    def _fit_input(self, X: Any, y: Any, limits: Mapping[str, Sequence[float]]):
        """The checks every ``fit`` starts with: hyperparameters, limits, X, y, X in limits.

        Returns ``(parameters, limits, X, positive)``."""
        self._validate_params()
        params = tuple(self.parameters)
        lim = check_limits(limits, params)
        X = check_X(X, params)
        positive = check_y(y, X.shape[0])
        check_in_limits(X, lim, params)
        return params, lim, X, positive

    def predict(self, X: Any):
        """True where a state lies in the learned ``region_``."""
        self._check_is_fitted()
        X = check_X(X, tuple(self.parameters))
        return self.region_.contains(X, tuple(self.parameters))

    def _check_is_fitted(self) -> None:
        if not getattr(self, "_fitted", False):
            raise NotFittedError(
                f"This {type(self).__name__} instance is not fitted yet. Call 'fit' "
                "with appropriate arguments before using this estimator.")


def clone(learner: LearnerMixin) -> LearnerMixin:
    """A new, unfitted learner with the same hyperparameters."""
    return type(learner)(**learner.get_params())


# --------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------

def check_limits(limits: Mapping[str, Sequence[float]],
                 parameters: Sequence[str]) -> dict[str, tuple[float, float]]:
    """Limits as ``{name: (lo, hi)}`` floats with ``lo < hi`` for every parameter."""
    if not isinstance(limits, Mapping):
        raise SbaesValueError(
            f"limits must be a dict parameter -> (lo, hi); got {type(limits).__name__}.")
    out: dict[str, tuple[float, float]] = {}
    for p in parameters:
        if p not in limits:
            raise SbaesValueError(f"limits has no entry for parameter {p!r}; "
                                  f"it has {sorted(limits)}.")
        try:
            lo, hi = (float(v) for v in limits[p])
        except (TypeError, ValueError):
            raise SbaesValueError(
                f"limits[{p!r}] must be a pair (lo, hi) of numbers; got {limits[p]!r}.") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise SbaesValueError(
                f"limits[{p!r}] must satisfy lo < hi with finite numbers; got ({lo}, {hi}).")
        out[p] = (lo, hi)
    return out


def check_X(X: Any, parameters: Sequence[str], *, name: str = "X") -> np.ndarray:
    """A finite float64 (m, n) array with one column per parameter."""
    arr = np.asarray(X, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != len(parameters):
        raise SbaesValueError(
            f"{name} must be a 2-D array with {len(parameters)} columns "
            f"({', '.join(parameters)}); got shape {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise SbaesValueError(f"{name} contains NaN or infinite values.")
    return arr


def check_y(y: Any, m: int) -> np.ndarray:
    """Labels as a bool array (True = positive); accepts {-1, +1} or bools."""
    arr = np.asarray(y)
    if arr.ndim != 1 or arr.shape[0] != m:
        raise SbaesValueError(f"y must be a 1-D array of {m} labels; got shape {arr.shape}.")
    if arr.dtype == np.bool_:
        return arr.copy()
    bad = ~np.isin(arr, (-1, 1))
    if np.any(bad):
        found = np.unique(arr[bad])[:5]
        raise SbaesValueError(
            f"y must contain only the labels -1 and +1; got also {found.tolist()}.")
    return arr == 1


def check_in_limits(X: np.ndarray, limits: Mapping[str, tuple[float, float]],
                    parameters: Sequence[str]) -> None:
    """Training samples must lie in the sampling box (the paper samples inside it)."""
    for j, p in enumerate(parameters):
        lo, hi = limits[p]
        tol = 1e-9 * (hi - lo)
        col = X[:, j]
        if col.size and (col.min() < lo - tol or col.max() > hi + tol):
            raise SbaesValueError(
                f"X column {p!r} has values in [{col.min():.6g}, {col.max():.6g}] "
                f"outside its limits [{lo:.6g}, {hi:.6g}].")
