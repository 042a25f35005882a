"""Primitive facts of simulator states, as clingo symbols (integers only)."""
from __future__ import annotations

import math
from typing import Iterable

from clingo import Function, Number, Symbol

from sbaes.model.world import Physics
from sbaes.sim.state import SimState
from sbaes.units import to_fact


def _f(name: str, *args) -> Symbol:
    return Function(name, [a if isinstance(a, Symbol) else
                           Number(a) if isinstance(a, int) else Function(a) for a in args])


def parameter_facts(physics: Physics) -> list[Symbol]:
    """The vocabulary's thresholds, from domain/physics.yaml."""
    return [_f("rest_speed", to_fact(physics.rest_speed)),
            _f("upright_tolerance", to_fact(physics.upright_tolerance)),
            _f("support_normal", to_fact(physics.support_normal)),
            _f("right_angle", to_fact(math.pi / 2))]


def scene_facts(state: SimState) -> list[Symbol]:
    """Facts that are the same in every state of one scene: kinds and cavities."""
    out = [_f("kind", body.name, body.kind) for body in state.bodies]
    for name, ((x1, x2), (y1, y2), (z1, z2)) in state.cavities.items():
        out.append(_f("cavity", name, *(to_fact(v) for v in (x1, y1, z1, x2, y2, z2))))
    return out


def state_facts(state: SimState, sid: Symbol | str) -> list[Symbol]:
    """The primitive facts of one state, every atom tagged with the state id ``sid``."""
    s = sid if isinstance(sid, Symbol) else Function(sid)
    o = state.object
    out = [_f("state", s), _f("released", s, o), _f("tilt", s, o, to_fact(state.tilt))]
    for body in state.bodies:
        out.append(_f("pos", s, body.name, *(to_fact(v) for v in body.position)))
    for contact in state.contacts:
        out.append(_f("contact", s, o, contact.other, to_fact(contact.normal_z)))
    if state.support is not None:
        out.append(_f("support", s, o, state.support[0], to_fact(state.support[1])))
    for k, speed in enumerate(state.window_speeds):
        out.append(_f("speed", s, o, k, to_fact(speed)))
    if state.held:
        out.append(_f("grasped", s, o))
    return out


def atoms_by_state(symbols: Iterable[Symbol]) -> dict[str, list[str]]:
    """Group ``holds(S, P)`` atoms by state, as sorted clingo text of P."""
    out: dict[str, list[str]] = {}
    for sym in symbols:
        if sym.name == "holds" and len(sym.arguments) == 2:
            out.setdefault(str(sym.arguments[0]), []).append(str(sym.arguments[1]))
    return {k: sorted(v) for k, v in out.items()}
