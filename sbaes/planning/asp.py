"""ASP facts of safe regions (``safe_region.lp``), for planners that include
``sbaes/logic/programs/safe_release.lp``.

Facts are clingo symbols rendered by clingo itself, so names are quoted or
refused by clingo's own rules and no float ever reaches a fact.
"""
from __future__ import annotations

import io
from collections.abc import Iterable
from pathlib import Path
from typing import TextIO

from clingo import Function, Number, Symbol

from sbaes.io.files import write_text
from sbaes.logic import PROGRAMS
from sbaes.planning.model import SafeRelease, comment_text
from sbaes.units import to_fact

RULES = PROGRAMS / "safe_release.lp"


def _c(name: str) -> Symbol:
    return Function(name)


def box_id(release: SafeRelease, region: str, index: int) -> Symbol:
    """A box name unique across operators, objects, targets and regions."""
    return Function("box", [_c(release.operator.name), _c(release.object), _c(release.target),
                            _c(region), Number(index)])


def _limit_facts(release: SafeRelease, name: str) -> list[Symbol]:
    op, o, s = _c(release.operator.name), _c(release.object), _c(release.target)
    out = []
    for p in release.parameters:
        lo, hi = release.regions[name].limits[p]
        args = [_c(p), Number(lo), Number(hi)]
        out.append(Function("release_limit", [op, o, s, *args]) if name == "all"
                   else Function("release_limit_size", [op, o, s, _c(name), *args]))
    return out


def box_facts(release: SafeRelease, name: str, index: int) -> list[Symbol]:
    """The facts of box ``index`` (1-based, as exported) of region ``name``."""
    op, o, s = _c(release.operator.name), _c(release.object), _c(release.target)
    region = release.regions[name]
    box = region.boxes[index - 1]
    b = box_id(release, name, index)
    out = [Function("safe_box", [op, o, s, b]) if name == "all"
           else Function("safe_box_size", [op, o, s, _c(name), b])]
    for d in region.dims:
        lo, hi = box[d]
        out.append(Function("safe_interval", [b, _c(d), Number(lo), Number(hi)]))
    return out


def facts(release: SafeRelease) -> list[Symbol]:
    """All facts of one safe region: boxes, intervals, dims, limits, status."""
    op, o, s = _c(release.operator.name), _c(release.object), _c(release.target)
    out = [Function("safe_threshold", [op, o, s, Number(to_fact(release.threshold))]),
           Function("safe_region_status", [op, o, s, _c("passed" if release.passed else "failed")]),
           Function("safe_frame", [op, o, s, _c(release.frame.name),
                                   *(Number(to_fact(v)) for v in release.frame.origin)])]
    for name, passed in release.size_passed.items():
        out.append(Function("safe_region_size_status",
                            [op, o, s, _c(name), _c("passed" if passed else "failed")]))
    for name, region in release.regions.items():
        out += [Function("safe_dim", [op, o, s, _c(name), _c(d)]) for d in region.dims]
        out += _limit_facts(release, name)
        for i in range(1, len(region.boxes) + 1):
            out += box_facts(release, name, i)
    return out


def region_box_facts(release: SafeRelease, name: str, index: int) -> list[Symbol]:
    """What a planner needs to assert one box of region ``name``: the box and the limits
    of the parameters it leaves free (every fact also stands in ``safe_region.lp``)."""
    return box_facts(release, name, index) + _limit_facts(release, name)


def _write(out: TextIO, releases: Iterable[SafeRelease]) -> None:
    for release in releases:
        for line in release.header():
            out.write(f"% {comment_text(line)}\n")
        out.write(f"% Units: mm and mrad. Include {RULES.relative_to(RULES.parents[3])} for "
                  "safe_release/8.\n")
        for fact in facts(release):
            out.write(f"{fact}.\n")
        out.write("\n")


def print_asp(releases: Iterable[SafeRelease]) -> None:
    import sys
    _write(sys.stdout, releases)


def get_asp(releases: Iterable[SafeRelease]) -> str:
    buf = io.StringIO()
    _write(buf, releases)
    return buf.getvalue()


def write_asp(releases: Iterable[SafeRelease], path: str | Path) -> Path:
    return write_text(Path(path), get_asp(releases))
