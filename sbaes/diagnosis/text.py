"""``predict`` and ``diagnose`` for people: the results as a few lines of text."""
from __future__ import annotations

from typing import Sequence

from sbaes.diagnosis.repair import JITTER
from sbaes.diagnosis.results import (
    VERDICTS,
    Diagnosis,
    Estimate,
    Outcome,
    Prediction,
    RegionCheck,
    size_label,
)
from sbaes.model.constants import ANGLES, PARAMETERS
from sbaes.model.experiment import Release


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
    if o.status == "overlap":
        return ["  simulated: not at all: the object starts inside another body (overlap, "
                "a failure, as the labeller counts it)"]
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
    if d.local is not None and d.local.n:
        lo, hi = d.local.wilson95
        near = ", ".join(f"{p} ±{r:.3g}" for p, r in d.local.radius.items())
        lines.append(f"  the run's own {d.local.n} labelled releases nearest it ({d.local.sample_set}; "
                     f"{near}) succeed {d.local.rate:.3f} (Wilson 95% [{lo:.3f}, {hi:.3f}]); "
                     f"the region's bound is an average over its box, not this rate"
                     + ("" if d.local.near else "; they lie too far off to speak for this "
                        "pose (a larger run brings them closer)"))
    lines.append(_region_line(d.region, d.hint))
    if d.region is not None:
        if d.region.frame == "target" and d.region.violations:
            lines.append("    (in the target frame: x, y from the target's origin, z the clearance "
                         "of the lowest point)")
        for v in d.region.violations:
            lo, hi = v.interval
            lines.append(f"    {v.parameter} = {v.value:.3f} is outside [{lo:.3f}, {hi:.3f}] by "
                         f"{v.distance:.3f} {_unit(v.parameter)} (weight {v.weight:.2f})")
    if d.hint and d.region is not None:
        lines.append(f"  {d.hint}")
    lines.append(f"  verdict: {d.verdict.replace('_', ' ')}: {VERDICTS[d.verdict]}")
    lines += [f"    {reason}" for reason in d.world_reasons]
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
        lines.append("  precondition facts to assert (box of the * proposal, mm / mrad):")
        lines += [f"    {f}" for f in d.facts]
    return "\n".join(lines)
