"""SBAES step 1: abstract the example simulation into two logical sentences.

Also where a run lives: every step reads and writes one run directory."""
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
    return Description(setup.experiment.name, tuple(atoms["start"]), tuple(atoms["end"]), trajectory)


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


def run_dir_for(setup: Setup, run: str | Path | None) -> Path:
    """The run directory: ``--run DIR``, else ``runs/<experiment>/``."""
    return Path(run) if run else Path("runs") / setup.experiment.name


def ensure_description(setup: Setup, run_dir: Path) -> Description:
    """The example's description from the run directory, made if missing; refuses a run
    directory of another experiment or configuration (``run.json``)."""
    from sbaes.stages.identity import claim_run
    claim_run(setup, run_dir)
    path = run_dir / "description.lp"
    if path.exists():
        start, end = read_description(path)
        return Description(setup.experiment.name, start, end)
    description = describe(setup)
    write_description(description, run_dir)
    return description
