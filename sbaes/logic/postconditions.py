"""The postcondition check: which end states count as a successful release.

Compiled by ``programs/postconditions.lp`` from the operator's effects and the
example's end sentence, and evaluated with the vocabulary over whole batches:
one ground-and-solve for thousands of releases, the sample id the first
argument of every atom.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from clingo import Function, Symbol, parse_term

from sbaes.logic import PROGRAMS
from sbaes.logic.facts import observation_facts, parameter_facts, scene_facts
from sbaes.logic.solver import solve
from sbaes.logic.vocabulary import check_operator
from sbaes.model.operator import Operator
from sbaes.model.world import Physics
from sbaes.model.state import SimState

POSTCONDITIONS = PROGRAMS / "postconditions.lp"
VOCABULARY = PROGRAMS / "vocabulary.lp"


def required_end_atoms(experiment, end: Sequence[str]) -> tuple[str, ...]:
    """The example's end atoms a release must reproduce; ``keep_others: false``
    drops the clutter's ``stays/1`` from them."""
    if experiment.keep_others:
        return tuple(end)
    return tuple(a for a in end if not a.startswith("stays("))


def _literal_term(predicate: str, args: Sequence[str]) -> Symbol:
    return Function(predicate, [Function(a) for a in args])


@dataclass(frozen=True, slots=True)
class Postcondition:
    """The end atoms that must hold (and must not) after a successful release."""

    required: tuple[str, ...]
    forbidden: tuple[str, ...]
    facts: tuple[Symbol, ...]
    physics: Physics

    @classmethod
    def compile(cls, operator: Operator, obj: str, target: str, end_atoms: Sequence[str],
                physics: Physics) -> "Postcondition":
        check_operator(operator)
        binding = operator.bind(obj, target)
        facts = []
        for literal in operator.effect:
            ground = literal.ground(binding)
            name = "effect" if ground.positive else "effect_not"
            facts.append(Function(name, [_literal_term(ground.predicate, ground.args)]))
        facts += [Function("end", [parse_term(a)]) for a in end_atoms]
        shown = solve([POSTCONDITIONS, VOCABULARY], facts + parameter_facts(physics))
        required = sorted(str(s.arguments[0]) for s in shown if s.name == "required")
        forbidden = sorted(str(s.arguments[0]) for s in shown if s.name == "forbidden")
        return cls(tuple(required), tuple(forbidden), tuple(facts), physics)

    def mentions(self, relation: str, obj: str, target: str) -> bool:
        return f"{relation}({obj},{target})" in self.required

    def check(self, states: Sequence[SimState | None], scene: SimState,
              ids: Sequence[int] | None = None, *, explain: bool = False
              ) -> tuple[np.ndarray, dict[int, list[str]]]:
        """Labels (+1 / -1) of end states in one solve; None (not simulated) is -1.

        With ``explain``, also, per failed sample id, the atoms that broke it.
        A state's window must be complete or it counts as moving (the engine
        ends plainly failed releases early, while they still move)."""
        ids = list(range(len(states))) if ids is None else list(ids)
        facts = list(self.facts) + parameter_facts(self.physics) + scene_facts(scene)
        if explain:
            facts.append(("explain",))
        for sid, state in zip(ids, states):
            if state is None:
                continue
            sid = int(sid)
            facts.append(("sample", sid))
            facts.extend(observation_facts(state, sid))
        labels = np.full(len(states), -1, dtype=np.int8)
        position = {sid: k for k, sid in enumerate(ids)}
        failures: dict[int, list[str]] = {}
        for sym in solve([POSTCONDITIONS, VOCABULARY], facts):
            if sym.name == "success":
                labels[position[sym.arguments[0].number]] = 1
            elif sym.name == "failed":
                failures.setdefault(sym.arguments[0].number, []).append(str(sym.arguments[1]))
        return labels, failures


SATISFIABLE = PROGRAMS / "satisfiable.lp"


def refuse_unsatisfiable(setup, end_atoms: Sequence[str]) -> None:
    """Refuse (``InputError`` naming the operator file and the conflicting literals) a
    postcondition no end state can meet: labelling would report 0 successes and
    learn nothing."""
    from sbaes.errors import InputError
    from sbaes.logic.facts import to_symbol
    from sbaes.logic.solver import satisfiable
    from sbaes.units import to_fact

    exp, world = setup.experiment, setup.world
    check_operator(setup.operator)
    binding = setup.operator.bind(exp.object, exp.target)
    goals = [(Function("effect" if g.positive else "effect_not",
                       [_literal_term(g.predicate, g.args)]), str(g))
             for g in (literal.ground(binding) for literal in setup.operator.effect)]
    goals += [(Function("end", [parse_term(a)]), a)
              for a in required_end_atoms(exp, end_atoms)]
    base = [("released_object", exp.object), ("kind", exp.object, "object"),
            ("kind", "floor", "floor")]
    for name in exp.scene:
        base.append(("kind", name, "container" if name in world.containers else "surface"))
        if name in world.containers:
            cavity = world.containers[name].cavity
            base.append(("cavity", name, *(to_fact(b[i]) for i in (0, 1) for b in cavity)))
    for item in exp.clutter:
        base += [("kind", item.name, "object"), ("clutter", item.name)]
    base = [to_symbol(f) for f in base + parameter_facts(world.physics)]
    programs = [SATISFIABLE, POSTCONDITIONS, VOCABULARY]
    if satisfiable(programs, base + [g for g, _ in goals]):
        return
    core = list(goals)   # drop what is not needed for the conflict: name only the culprits
    for goal in list(core):
        rest = [g for g in core if g is not goal]
        if not satisfiable(programs, base + [g for g, _ in rest]):
            core = rest
    shown = ", ".join(text for _, text in core)
    raise InputError(f"the postcondition of {setup.operator.name}({exp.object}, {exp.target}) "
                     f"can never hold: no end state has {shown}",
                     path=setup.operator.source or None, key=":effect")
