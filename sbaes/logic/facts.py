"""Primitive facts of simulator states (integers only).

Facts are built once as plain tuples ``(name, arg, ...)`` (ints and constant
names) and rendered either as clingo symbols or, for batches of thousands of
states, as fact text that clingo parses in C: building one CFFI symbol per
argument costs more than grounding the whole batch.
"""
from __future__ import annotations

import math
import re
from functools import lru_cache
from typing import Iterable, Iterator

from clingo import Function, Number, Symbol

from sbaes.errors import SbaesValueError
from sbaes.model.world import Physics
from sbaes.model.state import SimState
from sbaes.units import to_fact

Fact = tuple  # (name, *args): args are int or a constant name


def parameter_facts(physics: Physics) -> list[Fact]:
    """The vocabulary's thresholds, from domain/physics.yaml."""
    return [("rest_speed", to_fact(physics.rest_speed)),
            ("upright_tolerance", to_fact(physics.upright_tolerance)),
            ("support_normal", to_fact(physics.support_normal)),
            ("right_angle", to_fact(math.pi / 2)),
            ("stay_tolerance", to_fact(physics.stay_tolerance))]


def scene_facts(state: SimState) -> list[Fact]:
    """Facts that are the same in every state of one scene: kinds and cavities."""
    out: list[Fact] = [("kind", body.name, body.kind) for body in state.bodies]
    for name, ((x1, x2), (y1, y2), (z1, z2)) in state.cavities.items():
        out.append(("cavity", name, *(to_fact(v) for v in (x1, y1, z1, x2, y2, z2))))
    return out


def state_facts(state: SimState, sid: int | str) -> Iterator[Fact]:
    """The primitive facts of one state, every atom tagged with the state id ``sid``."""
    o = state.object
    yield ("state", sid)
    yield ("released", sid, o)
    yield ("tilt", sid, o, to_fact(state.tilt))
    for body in state.bodies:
        yield ("pos", sid, body.name, *(to_fact(v) for v in body.position))
    for contact in state.contacts:
        yield ("contact", sid, o, contact.other, to_fact(contact.normal_z))
    if state.support is not None:
        yield ("support", sid, o, state.support[0], to_fact(state.support[1]))
    for k, speed in enumerate(state.window_speeds):
        yield ("speed", sid, o, k, to_fact(speed))
    if state.held:
        yield ("grasped", sid, o)
    for name, distance in state.displacements:
        yield ("moved", sid, name, to_fact(distance))


def observation_facts(state: SimState, sid: int) -> Iterator[Fact]:
    """A settled sample in the compact form: one ``observed/7`` fact plus its
    contacts and support (the vocabulary derives the rest)."""
    o = state.object
    x, y, z = state.bodies[0].position
    peak = max(state.window_speeds) if state.window_speeds else 0.0
    yield ("observed", sid, o, to_fact(x), to_fact(y), to_fact(z), to_fact(state.tilt),
           to_fact(peak))
    for contact in state.contacts:
        yield ("contact", sid, o, contact.other, to_fact(contact.normal_z))
    if state.support is not None:
        yield ("support", sid, o, state.support[0], to_fact(state.support[1]))
    for name, distance in state.displacements:
        yield ("moved", sid, name, to_fact(distance))


def to_symbol(fact: Fact) -> Symbol:
    name, *args = fact
    return Function(name, [a if isinstance(a, Symbol) else Number(a) if isinstance(a, int)
                           else Function(a) for a in args])


_CONSTANT = re.compile(r"[a-z][a-z0-9_]*")


@lru_cache(maxsize=4096)
def _constant(name: str) -> str:
    if not _CONSTANT.fullmatch(name):
        raise SbaesValueError(f"A fact argument must be an integer or a name of lower-case "
                              f"letters, digits and '_'. Got {name!r} instead.")
    return name


def _argument(value) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, str)):
        raise SbaesValueError(f"A fact argument must be an integer or a name. Got {value!r}.")
    return str(value) if isinstance(value, int) else _constant(value)


def to_text(facts: Iterable[Fact]) -> str:
    """Facts as ASP text; every argument is an integer or a checked name, so no text
    can add a rule."""
    return "".join(f"{_constant(f[0])}({','.join(map(_argument, f[1:]))}).\n" if len(f) > 1
                   else f"{_constant(f[0])}.\n" for f in facts)


def atoms_by_state(symbols: Iterable[Symbol]) -> dict[str, list[str]]:
    """Group ``holds(S, P)`` atoms by state, as sorted clingo text of P."""
    out: dict[str, list[str]] = {}
    for sym in symbols:
        if sym.name == "holds" and len(sym.arguments) == 2:
            out.setdefault(str(sym.arguments[0]), []).append(str(sym.arguments[1]))
    return {k: sorted(v) for k, v in out.items()}
