"""SBAES step 1: abstract the example simulation into two logical sentences.

``Run.description`` (sbaes.stages.run) reads them back or makes them."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sbaes.errors import InputError
from sbaes.io.files import write_text
from sbaes.logic import PROGRAMS
from sbaes.logic.facts import atoms_by_state, parameter_facts, scene_facts, state_facts
from sbaes.logic.solver import solve
from sbaes.model.setup import Setup
from sbaes.sim.example import simulate_release
from sbaes.model.state import SimState, Trajectory

VOCABULARY = PROGRAMS / "vocabulary.lp"
SHOW = PROGRAMS / "describe.lp"
SHOW_DESCRIPTION = PROGRAMS / "description_show.lp"


@dataclass(frozen=True, slots=True)
class Description:
    """Description(start, end): the ground atoms of the first and last state."""

    experiment: str
    start: tuple[str, ...]
    end: tuple[str, ...]
    trajectory: Trajectory | None = None

    def to_json(self) -> dict:
        return {"experiment": self.experiment, "start": list(self.start), "end": list(self.end)}

    def to_lp(self) -> str:
        lines = [f"% Description of the example simulation of {self.experiment}.",
                 "% start(P): P holds when the object is released; end(P): when it has settled."]
        lines += [f"start({a})." for a in self.start]
        lines += [f"end({a})." for a in self.end]
        return "\n".join(lines) + "\n"


def sentences(states: dict[str, SimState], physics,
              scene: SimState | None = None) -> dict[str, list[str]]:
    """The vocabulary's atoms for each named state, in one solve.

    ``scene`` supplies the static facts (kinds, cavities) when the states carry
    only the object, as the batched engine's end states do."""
    facts = parameter_facts(physics)
    sources = [*states.values(), *([scene] if scene is not None else [])]
    facts += sorted(set().union(*(scene_facts(s) for s in sources)))
    for sid, state in states.items():
        facts.extend(state_facts(state, sid))
    found = atoms_by_state(solve([VOCABULARY, SHOW], facts))
    return {sid: found.get(sid, []) for sid in states}


def describe(setup: Setup) -> Description:
    trajectory = simulate_release(setup)
    if trajectory.status == "overlap":
        raise InputError("the example release starts inside another body; move it clear",
                         path=setup.experiment.source, key="release")
    atoms = sentences({"start": trajectory.start, "end": trajectory.end}, setup.world.physics)
    description = Description(setup.experiment.name, tuple(atoms["start"]), tuple(atoms["end"]),
                              trajectory)
    refuse_failed_example(setup, description)
    return description


def refuse_failed_example(setup: Setup, description: Description, path=None) -> None:
    """Refuse (``InputError``) an example whose start breaks the operator's precondition or
    whose end breaks its effects: its ending would become the success condition of a
    release that, by the operator, failed."""
    exp, op = setup.experiment, setup.operator
    before, after = op.unmet((exp.object, exp.target), description.start, description.end)
    if not (before or after):
        return
    broken = []
    if before:
        broken.append(f"at its start {', '.join(before)} does not hold (it starts in "
                      f"{', '.join(description.start) or 'nothing'})")
    if after:
        broken.append(f"at its end {', '.join(after)} does not hold (it ends in "
                      f"{', '.join(description.end) or 'nothing'})")
    where = {"path": path} if path is not None else {"path": exp.source, "key": "release"}
    raise InputError(f"the example release does not do what {op.name} promises: "
                     + "; ".join(broken) + "; give an example release that succeeds", **where)


def write_description(description: Description, out_dir: Path) -> Path:
    """Write ``description.lp`` atomically, so an interrupted run leaves no half file."""
    return write_text(out_dir / "description.lp", description.to_lp())


def read_description(path: Path) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The start and end atoms of a ``description.lp`` (parsed by clingo, scripts refused)."""
    shown = solve([path, SHOW_DESCRIPTION])
    start = sorted(str(s.arguments[0]) for s in shown if s.name == "start")
    end = sorted(str(s.arguments[0]) for s in shown if s.name == "end")
    if not end:
        raise InputError("the description has no end(...) facts; run 'sbaes describe' again",
                         path=path)
    return tuple(start), tuple(end)
