"""Predict and diagnose one release against the simulation and the learned safe region.

``predict`` answers "what happens if the robot releases here?"; ``diagnose``
answers "the release failed: why, and where should it have released instead?".
Both re-simulate the release in a fresh world, abstract its end state with
the vocabulary, and check the operator's postcondition; ``diagnose`` then
names the parameters outside the safe region (most important first, by the
WEIGHT-INDEXES weights), proposes repaired releases and estimates their
success rate on jittered copies, as a robot's real release never hits a pose
exactly.
"""
from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from clingo import Function, Number, parse_term

from sbaes.describe import VOCABULARY, Description, describe, read_description, sentences
from sbaes.errors import InputError
from sbaes.io.experiments import Setup
from sbaes.io.safe_region import REGION_NAMES, SafeRegionFile, load_safe_region
from sbaes.labeller import LabelConfig, label_states
from sbaes.learn.region import Box, Region
from sbaes.learn.validation import wilson
from sbaes.model.experiment import PARAMETERS, Release
from sbaes.model.world import SIZE_CATEGORIES
from sbaes.pipeline import postcondition
from sbaes.sim.example import simulate_release
from sbaes.units import to_fact

ANGLES = ("roll", "pitch", "yaw")
# A robot places within a few millimetres and hundredths of a radian.
JITTER = {p: (0.02 if p in ANGLES else 0.002) for p in PARAMETERS}
# How far a repaired parameter goes inside its interval: several jitters, so
# the jittered copies stay inside too.
MARGIN = {p: (0.05 if p in ANGLES else 0.01) for p in PARAMETERS}
DEFAULT_TRIALS = 200
LEARN_HINT = "sbaes run {simulation} --samples 60000"
_TOL = 1e-9


# -- parsing command-line values -------------------------------------------------------

def parse_release(text: str, option: str = "--release") -> Release:
    """``x=0.35,y=0,z=0.8[,roll=..,pitch=..,yaw=..]``; missing angles are 0."""
    values: dict[str, float] = {}
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep:
            raise InputError(f"expected name=value, got {item!r}", key=option)
        if key not in PARAMETERS:
            raise InputError(f"unknown parameter; expected one of {', '.join(PARAMETERS)}",
                             key=f"{option} {key}")
        if key in values:
            raise InputError("given twice", key=f"{option} {key}")
        try:
            value = float(raw)
        except ValueError:
            raise InputError(f"expected a number (metres or radians), got {raw.strip()!r}",
                             key=f"{option} {key}") from None
        if not math.isfinite(value):
            raise InputError(f"expected a finite number, got {raw.strip()!r}",
                             key=f"{option} {key}")
        values[key] = value
    for key in ("x", "y", "z"):
        if key not in values:
            raise InputError("missing; the position x, y, z is required (angles default to 0)",
                             key=f"{option} {key}")
    return Release.from_mapping(values)


def parse_size(text: str, option: str = "--size") -> str | float:
    """A size category, or the object's largest extent in metres."""
    if text in SIZE_CATEGORIES:
        return text
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"expected {', '.join(SIZE_CATEGORIES)} or an edge length in metres, "
                         f"got {text!r}", key=option) from None
    if not (math.isfinite(value) and 0 < value < 1):
        raise InputError(f"expected an edge length in metres in (0, 1), got {text!r}", key=option)
    return value


def _vocabulary() -> frozenset[str]:
    return frozenset(re.findall(r"holds\(S,\s*(\w+)\(", VOCABULARY.read_text(encoding="utf-8")))


def parse_atoms(text: str, option: str = "--observed") -> tuple[str, ...]:
    """Comma-separated ground atoms of the vocabulary, e.g. ``on_floor(die),at_rest(die)``."""
    atoms, depth, start = [], 0, 0
    for i, ch in enumerate(text + ","):
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
        elif ch == "," and depth == 0:
            if text[start:i].strip():
                atoms.append(text[start:i].strip())
            start = i + 1
    if depth != 0:
        raise InputError(f"unbalanced parentheses in {text!r}", key=option)
    known = _vocabulary()
    out = []
    for atom in atoms:
        try:
            term = parse_term(atom)
        except RuntimeError:
            raise InputError(f"not a ground atom: {atom!r}", key=option) from None
        if term.name not in known:
            raise InputError(f"unknown predicate {term.name!r}; the vocabulary has "
                             f"{', '.join(sorted(known))}", key=option)
        out.append(str(term))
    return tuple(out)


# -- results ---------------------------------------------------------------------------

def _release_json(release: Release) -> dict[str, float]:
    return {k: round(v, 6) for k, v in release.as_dict().items()}


def size_label(size: str | float) -> str:
    return size if isinstance(size, str) else f"{size * 1000:.4g} mm"


@dataclass(frozen=True, slots=True)
class Outcome:
    """One simulated release: how it ended, its end sentence, the postcondition's verdict."""

    release: Release
    size: str | float
    status: str                              # at_rest or timeout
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
                "jitter": {"length": JITTER["x"], "angle": JITTER["roll"]}}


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

    kind: str                        # nearest | safest | as_given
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

    def to_json(self) -> dict[str, Any]:
        return {"path": str(self.path), "name": self.name, "inside": self.inside,
                "membership": self.membership, "distance": self.distance}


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
        """The proposal to act on: the smallest change if it is good enough, else the best."""
        if not self.suggestions:
            return None
        first = self.suggestions[0]
        if first.estimate.rate >= self.threshold:
            return first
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
            "hint": self.hint,
            "exit_code": self.exit_code,
        }


# -- the steps -------------------------------------------------------------------------

def expected_end(setup: Setup, run_dir: Path) -> tuple[str, ...]:
    """The example's end sentence: from the run directory, else by simulating the example.

    Nothing is written: diagnosing must not change a run someone else made."""
    path = run_dir / "description.lp"
    if path.exists():
        return read_description(path)[1]
    return describe(setup).end


def _rpy(q: Sequence[float]) -> tuple[float, float, float]:
    """Euler angles of a quaternion (x, y, z, w), pybullet's convention."""
    x, y, z, w = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def simulate_outcome(setup: Setup, release: Release, size: str | float,
                     end_atoms: Sequence[str]) -> Outcome:
    """Re-simulate one release and abstract its end state."""
    post = postcondition(setup, Description(setup.experiment.name, (), tuple(end_atoms)))
    tr = simulate_release(setup, release, size)
    end = sentences({"end": tr.end}, setup.world.physics)["end"]
    body = tr.end.body(setup.experiment.object)
    return Outcome(release, size, tr.status, tr.settle_time, tuple(body.position),
                   _rpy(body.orientation), tuple(end), post.required, post.forbidden)


def load_region(setup: Setup, run_dir: Path) -> SafeRegionFile | None:
    """The run's safe region, or None if none was learned; refuses another experiment's."""
    path = run_dir / "safe_region.json"
    if not path.exists():
        return None
    file = load_safe_region(path)
    if file.document.get("experiment") != setup.experiment.name:
        raise InputError(f"belongs to experiment {file.document.get('experiment')!r}, "
                         f"not {setup.experiment.name!r}", path=path, key="experiment")
    return file


def no_region_hint(setup: Setup, run_dir: Path) -> str:
    return (f"no learned safe region in {run_dir}; make one with '"
            + LEARN_HINT.format(simulation=setup.experiment.name)
            + "' (or pass --learn)")


def _interval(region: Region, box: Box, p: str) -> tuple[float, float]:
    return box[p] if p in region.dims else region.limits[p]


def check_region(file: SafeRegionFile, name: str, release: Release) -> RegionCheck:
    """Membership in every region, and the violations against region ``name``."""
    point = release.as_tuple()
    membership = {n: point_in(file.regions[n], release) for n in REGION_NAMES}
    region = file.regions[name]
    weights = file.weights
    if region.is_empty():
        return RegionCheck(file.path, name, False, membership, math.inf, ())
    dist = region.distance(point, PARAMETERS)
    box = region.boxes[dist.box]
    violations = []
    for p in PARAMETERS:
        shift = dist.shift.get(p, 0.0)
        if abs(shift) > _TOL:
            violations.append(Violation(p, getattr(release, p), _interval(region, box, p), shift,
                                        float(weights.get(p, 0.0))))
    # Most important first (WEIGHT-INDEXES), then the larger miss.
    violations.sort(key=lambda v: (-v.weight, -v.distance))
    inside = membership[name]
    return RegionCheck(file.path, name, inside, membership, 0.0 if inside else dist.distance,
                       tuple(violations))


def point_in(region: Region, release: Release) -> bool:
    return bool(region.contains(np.asarray([release.as_tuple()]), PARAMETERS)[0])


def _containing_box(region: Region, release: Release) -> int:
    v = release.as_dict()
    for i, box in enumerate(region.boxes):
        if all(box[d][0] <= v[d] <= box[d][1] for d in region.dims):
            return i
    return -1


def repair_nearest(region: Region, release: Release, check: RegionCheck) -> tuple[Release, int]:
    """Move only the violated parameters, a margin inside the nearest box."""
    dist = region.distance(release.as_tuple(), PARAMETERS)
    box = region.boxes[dist.box]
    values = release.as_dict()
    for v in check.violations:
        lo, hi = _interval(region, box, v.parameter)
        margin = min(MARGIN[v.parameter], (hi - lo) / 2)
        values[v.parameter] = lo + margin if v.shift > 0 else hi - margin
    return Release.from_mapping(values), dist.box


def safest(region: Region, release: Release) -> tuple[Release, int] | None:
    """The centre of the largest box inside the region; free parameters kept (inside limits)."""
    big = region.largest_box()
    if big is None:
        return None
    values = release.as_dict()
    for p, c in big.centre().items():
        values[p] = c
    for p in PARAMETERS:
        if p not in region.dims and p in region.limits:
            lo, hi = region.limits[p]
            margin = min(MARGIN[p], (hi - lo) / 2)
            values[p] = min(max(values[p], lo + margin), hi - margin)
    moved = Release.from_mapping(values)
    return moved, _containing_box(region, moved)


def estimate(config: LabelConfig, size: str | float, release: Release, n: int,
             rng: np.random.Generator) -> Estimate:
    """Simulate ``n`` copies of ``release`` jittered uniformly within ``JITTER``."""
    jitter = np.array([JITTER[p] for p in PARAMETERS])
    states = np.asarray(release.as_tuple())[None, :] + rng.uniform(-1, 1, (n, len(PARAMETERS))) * jitter
    labels, _, _ = label_states(config, size, states, world=True)
    k = int(np.sum(labels == 1))
    return Estimate(n, k, wilson(k, n))


def box_name(file: SafeRegionFile, region_name: str, box: int) -> str:
    """The box's name as ``sbaes export`` writes it: box(Op, O, S, Region, Index), 1-based."""
    doc = file.document
    return str(Function("box", [Function(str(doc.get("operator"))), Function(str(doc.get("object"))),
                                Function(str(doc.get("target"))), Function(region_name),
                                Number(box + 1)]))


def facts_for(file: SafeRegionFile, region_name: str, box: int) -> tuple[str, ...]:
    """ASP precondition facts (mm, mrad) of one box, in the shape of ``safe_region.lp``.

    With ``sbaes/logic/programs/safe_release.lp`` they make a planner's
    ``safe_release/8`` accept exactly the states of this box; parameters not
    among the region's dims are bounded by ``release_limit`` facts."""
    doc = file.document
    region = file.regions[region_name]
    op, obj, target = (Function(str(doc.get(k))) for k in ("operator", "object", "target"))
    b = parse_term(box_name(file, region_name, box))
    sized = region_name != "all"
    out = [Function("safe_box_size", [op, obj, target, Function(region_name), b]) if sized
           else Function("safe_box", [op, obj, target, b])]
    for d in region.dims:
        lo, hi = region.boxes[box][d]
        out.append(Function("safe_interval", [b, Function(d), Number(to_fact(lo)),
                                              Number(to_fact(hi))]))
    for p in PARAMETERS:
        if p in region.limits:
            lo, hi = region.limits[p]
            args = [Function(p), Number(to_fact(lo)), Number(to_fact(hi))]
            out.append(Function("release_limit_size", [op, obj, target, Function(region_name), *args])
                       if sized else Function("release_limit", [op, obj, target, *args]))
    return tuple(f"{f}." for f in out)


def label_config(setup: Setup, end_atoms: Sequence[str]) -> LabelConfig:
    return LabelConfig(simulation=str(Path(setup.experiment.source).resolve()),
                       end_atoms=tuple(end_atoms))


def predict(setup: Setup, release: Release, size: str | float, run_dir: Path,
            region_name: str = "all") -> Prediction:
    """The simulated outcome of one release and whether it lies in the safe region."""
    end_atoms = expected_end(setup, run_dir)
    outcome = simulate_outcome(setup, release, size, end_atoms)
    file = load_region(setup, run_dir)
    check = None if file is None else check_region(file, region_name, release)
    return Prediction(setup.experiment.name, outcome, check,
                      no_region_hint(setup, run_dir) if file is None else None)


def diagnose(setup: Setup, release: Release, size: str | float, run_dir: Path, *,
             observed: Sequence[str] = (), region_name: str = "all",
             trials: int = DEFAULT_TRIALS, seed: int = 0) -> Diagnosis:
    """Explain a failed release by the safe region and propose repaired ones.

    Parameters
    ----------
    release, size:
        The release that failed and the object's size (category or edge in metres).
    run_dir:
        Where ``safe_region.json`` (and ``description.lp``) are.
    observed:
        Atoms the robot observed after the failure, checked against the expectation.
    region_name:
        Which learned region to hold the release against; ``all`` (the
        intersection) is the one exported to the planner.
    trials:
        Jittered simulations per success-rate estimate.
    """
    end_atoms = expected_end(setup, run_dir)
    outcome = simulate_outcome(setup, release, size, end_atoms)
    config = label_config(setup, end_atoms)
    rng = np.random.default_rng(seed)
    given = estimate(config, size, release, trials, rng)
    file = load_region(setup, run_dir)
    if file is None:
        return Diagnosis(setup.experiment.name, outcome, tuple(observed), None, given, (), (),
                         no_region_hint(setup, run_dir))
    check = check_region(file, region_name, release)
    region = file.regions[region_name]
    threshold = float(file.document.get("threshold", 0.9))
    candidates: list[tuple[str, Release, int]] = []
    if region.is_empty():
        hint = f"the learned {region_name} region is empty: no release is safe enough"
    else:
        hint = None
        if check.inside:
            candidates.append(("as_given", release, _containing_box(region, release)))
        else:
            moved, box = repair_nearest(region, release, check)
            candidates.append(("nearest", moved, box))
        best = safest(region, release)
        if best is not None and best[1] >= 0:
            candidates.append(("safest", *best))
    suggestions = []
    for kind, moved, box in candidates:
        changed = tuple(p for p in PARAMETERS if abs(getattr(moved, p) - getattr(release, p)) > _TOL)
        est = given if kind == "as_given" else estimate(config, size, moved, trials, rng)
        suggestions.append(Suggestion(kind, moved, box, changed, est))
    diagnosis = Diagnosis(setup.experiment.name, outcome, tuple(observed), check, given,
                          tuple(suggestions), (), hint, threshold)
    chosen = diagnosis.suggestion
    if chosen is None:
        return diagnosis
    return dataclasses.replace(diagnosis, facts=facts_for(file, region_name, chosen.box))


# -- text for people ---------------------------------------------------------------------

def _num(value: float, digits: int = 3) -> str:
    text = f"{value:.{digits}f}"
    return text.lstrip("-") if float(text) == 0 else text     # no "-0.000"


def _fmt_release(release: Release, only: Sequence[str] | None = None) -> str:
    names = PARAMETERS if only is None else only
    return " ".join(f"{p}={_num(getattr(release, p))}" for p in names)


def _unit(p: str) -> str:
    return "rad" if p in ANGLES else "m"


def _outcome_lines(o: Outcome) -> list[str]:
    pos = " ".join(f"{k}={_num(v)}" for k, v in zip("xyz", o.final_position))
    rpy = " ".join(f"{k}={_num(v, 2)}" for k, v in zip(ANGLES, o.final_rpy))
    return [f"  simulated: {o.status.replace('_', ' ')} after {o.settle_time:.2f} s, "
            f"final pose {pos} {rpy}",
            "  end:       " + ", ".join(o.end)]


def _region_line(check: RegionCheck | None, hint: str | None) -> str:
    if check is None:
        return f"  safe region: {hint}"
    where = "inside" if check.inside else "OUTSIDE"
    others = ", ".join(f"{n} {'in' if v else 'out'}" for n, v in check.membership.items()
                       if n != check.name)
    return f"  safe region ({check.name}, {check.path}): {where}  [{others}]"


def prediction_text(p: Prediction) -> str:
    o = p.outcome
    lines = [f"{p.experiment}: release {_fmt_release(o.release)} ({size_label(o.size)})"]
    lines += _outcome_lines(o)
    if o.holds:
        lines.append("  postcondition: holds (" + ", ".join(o.required) + ")")
    else:
        broken = list(o.failed_atoms) + [f"not {a}" for a in o.forbidden_held]
        if o.status != "at_rest":
            broken.append(f"status {o.status}")
        lines.append("  postcondition: FAILS: " + ", ".join(broken))
    lines.append(_region_line(p.region, p.hint))
    return "\n".join(lines)


def _estimate_text(e: Estimate) -> str:
    lo, hi = e.wilson95
    return f"{e.successes}/{e.n} = {e.rate:.3f} (Wilson 95% [{lo:.3f}, {hi:.3f}])"


def diagnosis_text(d: Diagnosis) -> str:
    o = d.outcome
    lines = [f"{d.experiment}: diagnosing release {_fmt_release(o.release)} ({size_label(o.size)})"]
    lines += _outcome_lines(o)
    if d.reproduced:
        lines.append("  fault reproduced: " + ", ".join(
            [f"expected {a} did not hold" for a in o.failed_atoms]
            + [f"forbidden {a} held" for a in o.forbidden_held]
            + ([f"status {o.status}"] if o.status != "at_rest" else [])))
    else:
        lines.append("  fault NOT reproduced: the simulated release meets its postcondition")
    if d.observed:
        lines.append("  observed:  " + ", ".join(d.observed))
        if d.contradicting:
            lines.append("    contradicting the expectation: " + ", ".join(d.contradicting))
        if d.unsimulated:
            lines.append("    not in the simulated end: " + ", ".join(d.unsimulated))
    lines.append(f"  jittered copies of this release succeed {_estimate_text(d.given)}")
    lines.append(_region_line(d.region, d.hint))
    if d.region is not None:
        for v in d.region.violations:
            lo, hi = v.interval
            lines.append(f"    {v.parameter} = {v.value:.3f} is outside [{lo:.3f}, {hi:.3f}] by "
                         f"{v.distance:.3f} {_unit(v.parameter)} (weight {v.weight:.2f})")
    if d.hint and d.region is not None:
        lines.append(f"  {d.hint}")
    if d.suggestions:
        lines.append(f"  proposed releases (each simulated {d.given.n} times, jittered "
                     f"±{JITTER['x'] * 1000:g} mm / ±{JITTER['roll']:g} rad):")
        chosen = d.suggestion
        for s in d.suggestions:
            what = _fmt_release(s.release, s.changed or None) if s.kind != "as_given" else "as given"
            mark = "*" if s is chosen else " "
            lines.append(f"   {mark}{s.kind:<8} {what:<36} box {s.box + 1}, success "
                         f"{_estimate_text(s.estimate)}")
    if d.facts:
        lines.append(f"  precondition facts to assert (box of the * proposal, mm / mrad):")
        lines += [f"    {f}" for f in d.facts]
    return "\n".join(lines)
