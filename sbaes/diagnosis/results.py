"""What ``predict`` and ``diagnose`` answer: outcomes, estimates, violations, proposals."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sbaes.model.constants import ANGLES
from sbaes.model.experiment import Release

NEAR = 0.1     # a local rate speaks for a pose while its labels lie within this share of the span

# A robot places within a few millimetres and hundredths of a radian.
JITTER_LENGTH = 0.002
JITTER_ANGLE = 0.02


VERDICTS = {
    "no_region": "no learned safe region to hold the release against",
    "outside_region": "the release lies outside the safe region: the region never promised "
                      "it would succeed; the violated parameters are the cause",
    "bad_luck": "the release lies inside the safe region and its copies still succeed as "
                "the region promises: a failure within the 1 - threshold share the region "
                "allows (bad luck); retry, or raise the threshold",
    "weak_spot": "the release lies inside the safe region, in a part that fails more often "
                 "than the region's average, in the world the region was learned in (today's "
                 "simulation labels the run's own releases near it as they were labelled): "
                 "the region promises an average over each of its boxes, not a rate at every "
                 "point; move deeper inside (the proposals below)",
    "changed_world": "the release lies inside the safe region, but the world is not the one "
                     "the region was learned in: re-learn the region in today's world",
}


def _release_json(release: Release) -> dict[str, float]:
    return {k: round(v, 6) for k, v in release.as_dict().items()}


def size_label(size: str | float) -> str:
    return size if isinstance(size, str) else f"{size * 1000:.4g} mm"


@dataclass(frozen=True, slots=True)
class Outcome:
    """One simulated release: how it ended, its end sentence, the postcondition's verdict."""

    release: Release
    size: str | float
    status: str                              # at_rest, timeout or overlap (not simulated)
    settle_time: float
    final_position: tuple[float, float, float]
    final_rpy: tuple[float, float, float]
    end: tuple[str, ...]
    required: tuple[str, ...]
    forbidden: tuple[str, ...]

    @property
    def failed_atoms(self) -> tuple[str, ...]:
        """Required end atoms that did not hold."""
        return tuple(a for a in self.required if a not in self.end)

    @property
    def forbidden_held(self) -> tuple[str, ...]:
        return tuple(a for a in self.forbidden if a in self.end)

    @property
    def holds(self) -> bool:
        return self.status == "at_rest" and not self.failed_atoms and not self.forbidden_held

    def to_json(self) -> dict[str, Any]:
        return {"release": _release_json(self.release), "size": self.size,
                "status": self.status, "settle_time": round(self.settle_time, 4),
                "final_pose": {**dict(zip(("x", "y", "z"), map(float, self.final_position))),
                               **dict(zip(ANGLES, map(float, self.final_rpy)))},
                "end": list(self.end), "required": list(self.required),
                "forbidden": list(self.forbidden), "postcondition_holds": self.holds,
                "failed_atoms": list(self.failed_atoms),
                "forbidden_held": list(self.forbidden_held)}


@dataclass(frozen=True, slots=True)
class Estimate:
    """Success rate of ``n`` releases jittered uniformly within ``jitter`` of one release."""

    n: int
    successes: int
    wilson95: tuple[float, float]

    @property
    def rate(self) -> float:
        return self.successes / self.n if self.n else math.nan

    def to_json(self) -> dict[str, Any]:
        return {"n": self.n, "successes": self.successes, "success_rate": self.rate,
                "wilson95": list(self.wilson95),
                "jitter": {"length": JITTER_LENGTH, "angle": JITTER_ANGLE}}


@dataclass(frozen=True, slots=True)
class LocalRate:
    """Success of the run's own labelled releases nearest a pose (the training labels)."""

    n: int
    successes: int
    wilson95: tuple[float, float]
    sample_set: str              # whose labels: a size category, or the continuous range
    radius: dict[str, float]     # how far the farthest of them lies, per region parameter
    replayed: int = 0            # the nearest of them simulated again today
    relabelled: int = 0          # ... whose label today's simulation changes
    reach: float = 0.0           # the largest radius as a share of its parameter's limits

    @property
    def near(self) -> bool:
        """The labels lie close enough to speak for the pose (within a tenth of every
        region parameter's span); a small run's nearest 200 may lie far off."""
        return self.reach <= NEAR

    @property
    def world_kept(self) -> bool:
        """Today's simulation labels the run's releases here as they were labelled
        (one flip in 20 allowed: another pybullet build may round a contact otherwise)."""
        return self.relabelled * 20 <= self.replayed

    @property
    def rate(self) -> float:
        return self.successes / self.n if self.n else math.nan

    def to_json(self) -> dict[str, Any]:
        return {"n": self.n, "successes": self.successes, "success_rate": self.rate,
                "wilson95": list(self.wilson95), "sample_set": self.sample_set,
                "radius": self.radius, "reach": self.reach, "near": self.near,
                "replayed": self.replayed, "relabelled": self.relabelled}


@dataclass(frozen=True, slots=True)
class Violation:
    """A parameter outside the interval the nearest safe box allows."""

    parameter: str
    value: float
    interval: tuple[float, float]
    shift: float           # signed change that reaches the interval (SI)
    weight: float

    @property
    def distance(self) -> float:
        return abs(self.shift)

    def to_json(self) -> dict[str, Any]:
        return {"parameter": self.parameter, "value": self.value,
                "interval": list(self.interval), "distance": self.distance,
                "shift": self.shift, "weight": self.weight}


@dataclass(frozen=True, slots=True)
class Suggestion:
    """A proposed release inside the region, the box it lies in, its estimated success."""

    kind: str                        # nearest | middle | far | safest | as_given
    release: Release
    box: int                         # 0-based index into the region's boxes (JSON: 1-based)
    changed: tuple[str, ...]
    estimate: Estimate

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "release": _release_json(self.release),
                "box": self.box + 1, "changed": list(self.changed),
                "success_rate": self.estimate.rate, "estimate": self.estimate.to_json()}


@dataclass(frozen=True, slots=True)
class RegionCheck:
    """Where a release stands against a learned safe region file."""

    path: Path
    name: str                        # which region: small, middle, large or all
    inside: bool
    membership: dict[str, bool]      # inside each of small, middle, large, all
    distance: float                  # normalised by the limit spans; 0 inside
    violations: tuple[Violation, ...]
    frame: str = "world"             # the violations' values are in this frame
    box: int = -1                    # the box the violations are measured against (0-based)

    def to_json(self) -> dict[str, Any]:
        return {"path": str(self.path), "name": self.name, "inside": self.inside,
                "membership": self.membership, "distance": self.distance, "frame": self.frame,
                "box": self.box + 1 if self.box >= 0 else None}


@dataclass(frozen=True, slots=True)
class Prediction:
    experiment: str
    outcome: Outcome
    region: RegionCheck | None
    hint: str | None

    @property
    def exit_code(self) -> int:
        return 0 if self.outcome.holds else 1

    def to_json(self) -> dict[str, Any]:
        return {"experiment": self.experiment, **self.outcome.to_json(),
                "in_region": None if self.region is None else self.region.inside,
                "region": None if self.region is None else self.region.to_json(),
                "hint": self.hint}


@dataclass(frozen=True, slots=True)
class Diagnosis:
    experiment: str
    outcome: Outcome
    observed: tuple[str, ...]
    region: RegionCheck | None
    given: Estimate                  # the failed release itself, jittered
    suggestions: tuple[Suggestion, ...]
    facts: tuple[str, ...]
    hint: str | None
    threshold: float = 0.9           # the region's desired success probability
    world_changes: tuple[str, ...] = ()   # how today's world differs from the region's
    local: LocalRate | None = None   # the run's own labels near the release (None: no store)

    @property
    def verdict(self) -> str:
        """What kind of failure this is (``VERDICTS``).

        Outside the region nothing was promised.  Inside it the promise is an
        average success of at least the threshold over each box, in the world the
        region was learned in.  If the run's own labels near the release fail as
        today's simulation does, the release sits in a weak part of a box: the
        world is the same, the average simply does not hold there.  If today's
        world or simulation departs from what the region was learned from (other
        bodies, copies failing more than the labels near them say, an observed end
        the simulation does not know), the world has changed.  Otherwise the
        failure is one of the 1 - threshold the region allows."""
        if self.region is None:
            return "no_region"
        if not self.region.inside:
            return "outside_region"
        if self.world_reasons:
            return "changed_world"
        return "weak_spot" if self.weak_spot else "bad_luck"

    @property
    def weak_spot(self) -> bool:
        """In the region's own world, the release's copies or the run's labels near it
        fail more often than the threshold."""
        if self.region is None or not self.region.inside or self.local is None or not self.local.n:
            return False
        return (self.local.near and self.local.wilson95[1] < self.threshold) or \
            (self.given.n > 0 and self.given.wilson95[1] < self.threshold)

    @property
    def world_reasons(self) -> tuple[str, ...]:
        """Why the world is not the region's (empty: it still is)."""
        if self.region is None or not self.region.inside:
            return ()
        out = [f"the world model changed since the region was learned: {c}"
               for c in self.world_changes]
        local = self.local if self.local is not None and self.local.n else None
        if local is not None:
            # The run's own releases near this one, simulated again, decide (not the
            # region's average, which a weak part of a box falls short of).
            if not local.world_kept:
                out.append(f"today's simulation labels {local.relabelled} of the run's own "
                           f"{local.replayed} releases nearest this one otherwise than they "
                           "were labelled")
        elif self.given.n and self.given.wilson95[1] < self.threshold:
            out.append(f"today's simulation fails this release more often than the region "
                       f"allows: copies succeed {self.given.rate:.3f}, upper bound "
                       f"{self.given.wilson95[1]:.3f} < {self.threshold:g}")
        if self.observed and not self.reproduced and self.unsimulated:
            out.append("the robot observed " + ", ".join(self.unsimulated)
                       + ", which the simulated release does not end with")
        return tuple(out)

    @property
    def reproduced(self) -> bool:
        """The re-simulated release fails its postcondition too."""
        return not self.outcome.holds

    @property
    def contradicting(self) -> tuple[str, ...]:
        """Observed atoms the expected end excludes: forbidden, or not in the required end."""
        return tuple(a for a in self.observed
                     if a in self.outcome.forbidden or a not in self.outcome.required)

    @property
    def unsimulated(self) -> tuple[str, ...]:
        """Observed atoms the re-simulation did not end with (the model and the world differ)."""
        return tuple(a for a in self.observed if a not in self.outcome.end)

    @property
    def not_observed(self) -> tuple[str, ...]:
        return tuple(a for a in self.outcome.required if self.observed and a not in self.observed)

    @property
    def suggestion(self) -> Suggestion | None:
        """The proposal to act on: the smallest change that is good enough (the
        proposals go from the smallest change to the largest), else the best."""
        if not self.suggestions:
            return None
        for s in self.suggestions:
            if s.estimate.rate >= self.threshold:
                return s
        return max(self.suggestions, key=lambda s: s.estimate.rate)

    @property
    def exit_code(self) -> int:
        """0: inside the region and it succeeds; 1: a fault explained (or risked)."""
        if self.region is None:
            return 1 if self.reproduced else 0
        return 0 if self.region.inside and self.outcome.holds else 1

    def to_json(self) -> dict[str, Any]:
        s = self.suggestion
        return {
            "experiment": self.experiment,
            "reproduced": self.reproduced,
            "failed_atoms": list(self.outcome.failed_atoms),
            "forbidden_held": list(self.outcome.forbidden_held),
            "observed": list(self.observed),
            "contradicting": list(self.contradicting),
            "not_observed": list(self.not_observed),
            "observed_not_simulated": list(self.unsimulated),
            "violations": [] if self.region is None else [v.to_json() for v in self.region.violations],
            "suggestion": None if s is None else s.to_json(),
            "suggestions": [x.to_json() for x in self.suggestions],
            "facts": list(self.facts),
            "outcome": self.outcome.to_json(),
            "given": self.given.to_json(),
            "in_region": None if self.region is None else self.region.inside,
            "region": None if self.region is None else self.region.to_json(),
            "threshold": self.threshold,
            "verdict": self.verdict,
            "explanation": VERDICTS[self.verdict],
            "world_reasons": list(self.world_reasons),
            "local": None if self.local is None else self.local.to_json(),
            "hint": self.hint,
            "exit_code": self.exit_code,
        }
