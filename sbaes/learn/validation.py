"""Checking a learned region on fresh simulations.

A region claims "success rate > threshold inside me".  The honest check is to
draw new releasing states uniformly inside it, simulate them, and look at the
Wilson score interval of the observed success rate: the region passes when
the interval's lower bound reaches the threshold.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from sbaes.errors import SbaesValueError
from sbaes.learn.base import check_limits
from sbaes.model.constants import PARAMETERS
from sbaes.model.region import Region


def wilson(successes, n, z: float = 1.96):
    """Wilson score interval ``(lo, hi)`` for ``successes`` out of ``n``.

    Works elementwise on arrays; ``n == 0`` gives the uninformative (0, 1).
    Preferred over the normal interval because it stays inside [0, 1] and is
    well behaved for rates near 0 or 1, which is where safe cells live.
    """
    s = np.asarray(successes, dtype=np.float64)
    nn = np.asarray(n, dtype=np.float64)
    if np.any(s < 0) or np.any(s > nn):
        raise SbaesValueError("wilson needs 0 <= successes <= n.")
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.where(nn > 0, s / nn, 0.0)
        z2 = z * z
        denom = 1.0 + z2 / nn
        centre = (p + z2 / (2.0 * nn)) / denom
        half = z * np.sqrt(p * (1.0 - p) / nn + z2 / (4.0 * nn * nn)) / denom
        lo = np.where(nn > 0, np.clip(centre - half, 0.0, 1.0), 0.0)
        hi = np.where(nn > 0, np.clip(centre + half, 0.0, 1.0), 1.0)
    if lo.ndim == 0:
        return float(lo), float(hi)
    return lo, hi


ALPHA = 0.025          # one-sided: the lower side of a two-sided 95 % interval
EARLY_ALPHA = 0.001    # spent by each look before the last
LOOK_SHARES = (8, 4, 2, 1)


def looks(planned: int) -> list[int]:
    """The release counts at which a staged validation of ``planned`` releases looks."""
    return sorted({max(1, -(-planned // k)) for k in LOOK_SHARES})


def look_z(n: int, planned: int) -> float:
    """The Wilson z of the look at ``n`` of ``planned`` releases (the last look spends the rest)."""
    early = len(looks(planned)) - 1
    alpha = ALPHA - early * EARLY_ALPHA if n >= planned else EARLY_ALPHA
    return float(stats.norm.isf(alpha))


def decided(successes: int, n: int, planned: int, threshold: float) -> bool:
    """Whether a staged validation stops at this look (always at the last)."""
    if n >= planned:
        return True
    lo, hi = wilson(successes, n, look_z(n, planned))
    return lo >= threshold or hi < threshold


@dataclass(frozen=True, slots=True)
class ValidationResult:
    """Fresh-sample check of a region: ``passed`` iff the Wilson lower bound at the level
    of the look it stopped at reaches the threshold (``planned`` None: one look, 95 %)."""

    n: int
    successes: int
    success_rate: float
    wilson95: tuple[float, float]
    threshold: float
    passed: bool
    planned: int | None = None    # a staged validation: the releases it could have used

    def to_dict(self) -> dict:
        """The ``validation`` entry of ``safe_region.json``."""
        out = {"n": self.n, "success_rate": self.success_rate,
               "wilson95": list(self.wilson95), "threshold": self.threshold,
               "passed": self.passed}
        if self.planned is not None:
            out["planned"] = self.planned
        return out


def from_counts(successes: int, n: int, threshold: float) -> ValidationResult:
    """The verdict on ``successes`` out of ``n`` fresh releases; ``n == 0`` never passes
    and has the uninformative interval (0, 1)."""
    lo, hi = wilson(successes, n) if n else (0.0, 1.0)
    rate = successes / n if n else math.nan
    return ValidationResult(n, successes, rate, (float(lo), float(hi)), threshold,
                            bool(n > 0 and lo >= threshold))


def from_looks(successes: int, n: int, planned: int, threshold: float) -> ValidationResult:
    """The verdict of a staged validation that stopped at ``n`` of ``planned`` releases."""
    if not n:
        return ValidationResult(0, 0, math.nan, (0.0, 1.0), threshold, False, planned)
    lo95, hi95 = wilson(successes, n)
    lo = wilson(successes, n, look_z(n, planned))[0]
    return ValidationResult(n, successes, successes / n, (float(lo95), float(hi95)), threshold,
                            bool(lo >= threshold), planned)


def _summarise(labels, n: int, threshold: float) -> ValidationResult:
    lab = np.asarray(labels)
    if lab.shape != (n,):
        raise SbaesValueError(f"simulate must return {n} labels; got shape {lab.shape}.")
    ok = lab if lab.dtype == np.bool_ else (lab == 1)
    return from_counts(int(np.count_nonzero(ok)), n, threshold)


def pooled(results: Mapping[str, ValidationResult], threshold: float) -> dict:
    """Several sizes' results together, with each size's entry; passed only if every
    size passed (the ``validation`` entry of one region in safe_region.json)."""
    n = sum(r.n for r in results.values())
    s = sum(r.successes for r in results.values())
    total = from_counts(s, n, threshold)
    return {"n": n, "success_rate": total.success_rate, "wilson95": list(total.wilson95),
            "threshold": threshold, "passed": bool(n) and all(r.passed for r in results.values()),
            "by_size": {k: r.to_dict() for k, r in results.items()}}


def validate_region(region: Region, simulate: Callable[[np.ndarray], np.ndarray], n: int,
                    rng: np.random.Generator, *, threshold: float = 0.9,
                    parameters: Sequence[str] = PARAMETERS) -> ValidationResult:
    """Draw ``n`` states uniformly inside ``region`` and simulate them.

    ``simulate(states)`` gets an (n, len(parameters)) array and returns labels
    (+1/-1 or bools).  An empty region yields ``n = 0`` and ``passed = False``.
    """
    if region.is_empty():
        return from_counts(0, 0, threshold)
    states = region.sample(n, rng, parameters)
    return _summarise(simulate(states), n, threshold)


def validate_predicate(predict: Callable[[np.ndarray], np.ndarray],
                       limits: Mapping[str, Sequence[float]],
                       simulate: Callable[[np.ndarray], np.ndarray], n: int,
                       rng: np.random.Generator, *, threshold: float = 0.9,
                       parameters: Sequence[str] = PARAMETERS,
                       max_draws: int = 50_000_000) -> ValidationResult:
    """As :func:`validate_region` for any learned set given by ``predict``.

    States are drawn uniformly in ``limits`` and kept where ``predict`` is
    true (rejection sampling), so sets that are not unions of boxes (an
    ellipsoid, a KDE level set) are validated the same way.
    """
    parameters = tuple(parameters)
    lim = check_limits(limits, parameters)
    lo = np.array([lim[p][0] for p in parameters])
    hi = np.array([lim[p][1] for p in parameters])
    kept, drawn = [], 0
    have = 0
    batch = max(10_000, 4 * n)
    while have < n and drawn < max_draws:
        pts = lo + rng.random((batch, len(parameters))) * (hi - lo)
        drawn += batch
        sel = pts[np.asarray(predict(pts), dtype=bool)]
        kept.append(sel)
        have += sel.shape[0]
    if have == 0:
        return from_counts(0, 0, threshold)
    states = np.concatenate(kept)[:n]
    return _summarise(simulate(states), states.shape[0], threshold)
