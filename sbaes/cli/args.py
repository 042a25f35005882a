"""The command line's vocabulary: the verb registry, argument types and shared options.

Verb modules register themselves with :func:`verb`; values a user types are
parsed here into model values, with one message shape for every mistake.
"""
from __future__ import annotations

import argparse
import math
import os
from typing import Callable

from clingo import SymbolType, parse_term

from sbaes.errors import InputError
from sbaes.io.fields import identifier_problem
from sbaes.logic.vocabulary import predicates
from sbaes.model.constants import ANGLES, PARAMETERS, REGION_NAMES, SIZES
from sbaes.model.experiment import Release

Handler = Callable[[argparse.Namespace], int]
Arguments = Callable[[argparse.ArgumentParser], None]
VERBS: dict[str, tuple[str, Arguments, Handler]] = {}


def verb(name: str, help_: str, arguments: Arguments):
    """Register ``handler`` as the verb ``name`` with its arguments."""
    def register(handler: Handler) -> Handler:
        VERBS[name] = (help_, arguments, handler)
        return handler
    return register


# -- argument types ---------------------------------------------------------------------

def _whole_number(minimum: int, what: str, maximum: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        shown = text if len(text) <= 30 else f"{text[:20]}... ({len(text)} characters)"
        if len(text.strip()) > 30:
            raise argparse.ArgumentTypeError(f"expected {what} <= {maximum}, got {shown!r}")
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {shown!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected {what} >= {minimum}, got {value}")
        if value > maximum:
            raise argparse.ArgumentTypeError(f"expected {what} <= {maximum}, got {value}")
        return value
    return parse


# Bounded so that a typo cannot ask for a run of centuries or an allocation of petabytes.
positive_int = _whole_number(1, "a number", 10**8)
seed = _whole_number(0, "a seed", 2**63 - 1)


def probability(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {text!r}") from None
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {value:g}")
    return value


# -- shared options -----------------------------------------------------------------------

def simulation(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("simulation", metavar="SIMULATION",
                        help="a file in simulations/ or its bare name, e.g. die_on_table")


def _directory(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a directory, got an empty path")
    return text


def run_option(parser: argparse.ArgumentParser) -> None:
    """``--run DIR``, the one name of the run directory in every verb (``--out`` is an alias)."""
    parser.add_argument("--run", "--out", dest="run", metavar="DIR", type=_directory,
                        help="run directory (default runs/<experiment>/)")


def json_option(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--json", action="store_true", help=f"print {what} as JSON")


def workers_option(parser: argparse.ArgumentParser, what: str = "") -> None:
    parser.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1,
                        help=f"{what}worker processes (default: one per core)")


def executor_options(parser: argparse.ArgumentParser, what: str = "chunks") -> None:
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help=f"where {what} run: a local process pool or a Ray cluster")
    parser.add_argument("--address", help="address of a running Ray cluster (with --executor ray)")


BEST = "best"      # --threshold best: the highest the labels allow (docs/learning.md)


def threshold(text: str) -> float | str:
    """A probability in (0, 1), or ``best``."""
    if text == BEST:
        return BEST
    try:
        return probability(text)
    except argparse.ArgumentTypeError:
        shown = text if len(text) <= 30 else f"{text[:20]}... ({len(text)} characters)"
        raise argparse.ArgumentTypeError(
            f"expected a number in (0, 1) or 'best', got {shown!r}") from None


def threshold_option(parser: argparse.ArgumentParser) -> None:
    """``--threshold``: the average success a region must reach (labelling's adaptive
    rounds certify it, learning keeps the cells that reach it), or ``best``."""
    parser.add_argument("--threshold", type=threshold, default=0.9,
                        help="desired average success of fresh releases inside the region, "
                             "per size (default 0.9; not a rate at every pose); "
                             "with --strategy adaptive the rounds certify it while labelling, "
                             "so learn with the same; 'best': learn at the highest threshold "
                             "at which the labels give a non-empty intersection, found on the "
                             "learner's own statistics (report.md; still validated on fresh "
                             "releases)")


def open_run(args: argparse.Namespace, *, writable: bool = True, create: bool = True):
    """The run of the command line's SIMULATION and ``--run DIR`` (``create=False``: a verb
    that only consumes a learned run, and makes none)."""
    from sbaes.stages import Run
    return Run.open(args.simulation, args.run, writable=writable, create=create)


def region_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--region", choices=REGION_NAMES, default="all",
                        help="which learned region to hold the release against (default all: "
                             "the intersection the planner gets)")


# -- values typed by a user ---------------------------------------------------------------

# A release is a robot's pose near its world: far beyond these no fact fits in clingo's integers.
POSITION_BOUND = 1000.0     # m
ANGLE_BOUND = 100.0         # rad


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
        bound = ANGLE_BOUND if key in ANGLES else POSITION_BOUND
        if abs(value) > bound:
            unit = "rad" if key in ANGLES else "m"
            raise InputError(f"expected a value within ±{bound:g} {unit}, got {raw.strip()!r}",
                             key=f"{option} {key}")
        values[key] = value
    for key in ("x", "y", "z"):
        if key not in values:
            raise InputError("missing; the position x, y, z is required (angles default to 0)",
                             key=f"{option} {key}")
    return Release.from_mapping(values)


def parse_size(text: str, option: str = "--size") -> str | float:
    """A size category, or the object's largest extent in metres."""
    if text in SIZES:
        return text
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"expected {', '.join(SIZES)} or an edge length in metres, "
                         f"got {text!r}", key=option) from None
    if not (math.isfinite(value) and 0 < value < 1):
        raise InputError(f"expected an edge length in metres in (0, 1), got {text!r}", key=option)
    return value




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
    known = predicates()
    out = []
    for atom in atoms:
        try:
            term = parse_term(atom)
        except RuntimeError:
            raise InputError(f"not a ground atom: {atom!r}", key=option) from None
        if term.type != SymbolType.Function or term.name not in known:
            raise InputError(f"unknown predicate in {atom!r}; the vocabulary has "
                             f"{', '.join(sorted(known))}", key=option)
        if len(term.arguments) != known[term.name]:
            raise InputError(f"{term.name} takes {known[term.name]} argument(s), got "
                             f"{len(term.arguments)} in {atom!r}", key=option)
        for arg in term.arguments:
            if arg.type != SymbolType.Function or arg.arguments or identifier_problem(arg.name):
                raise InputError(f"expected names of bodies as arguments, got {str(arg)!r} "
                                 f"in {atom!r}", key=option)
        out.append(str(term))
    return tuple(out)
