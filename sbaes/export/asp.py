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

from sbaes.export.model import SafeRelease
from sbaes.logic import PROGRAMS

RULES = PROGRAMS / "safe_release.lp"


def _c(name: str) -> Symbol:
    return Function(name)


def box_id(release: SafeRelease, region: str, index: int) -> Symbol:
    """A box name unique across operators, objects, targets and regions."""
    return Function("box", [_c(release.operator.name), _c(release.object), _c(release.target),
                            _c(region), Number(index)])


def facts(release: SafeRelease) -> list[Symbol]:
    """All facts of one safe region: boxes, intervals, dims, limits, status."""
    op, o, s = _c(release.operator.name), _c(release.object), _c(release.target)
    out = [Function("safe_threshold", [op, o, s, Number(round(release.threshold * 1000))]),
           Function("safe_region_status", [op, o, s, _c("passed" if release.passed else "failed")])]
    for name, region in release.regions.items():
        rg = _c(name)
        for d in region.dims:
            out.append(Function("safe_dim", [op, o, s, rg, _c(d)]))
        for p in release.parameters:
            lo, hi = region.limits[p]
            args = [op, o, s, _c(p), Number(lo), Number(hi)]
            out.append(Function("release_limit", args) if name == "all"
                       else Function("release_limit_size", [op, o, s, rg, *args[3:]]))
        for i, box in enumerate(region.boxes, 1):
            b = box_id(release, name, i)
            out.append(Function("safe_box", [op, o, s, b]) if name == "all"
                       else Function("safe_box_size", [op, o, s, rg, b]))
            for d in region.dims:
                lo, hi = box[d]
                out.append(Function("safe_interval", [b, _c(d), Number(lo), Number(hi)]))
    return out


def _write(out: TextIO, releases: Iterable[SafeRelease]) -> None:
    for release in releases:
        for line in release.header():
            out.write(f"% {line}\n")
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
    from sbaes.export.files import write_text
    return write_text(Path(path), get_asp(releases))
