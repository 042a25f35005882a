"""SBAES step 2: the limits of the releasing state per size, and the postcondition check."""
from __future__ import annotations

from pathlib import Path

from sbaes.io.files import write_json
from sbaes.logic.limits import Limits, derive_limits
from sbaes.logic.postconditions import Postcondition, required_end_atoms
from sbaes.model.setup import Setup
from sbaes.stages.describe import Description, ensure_description


def limits_step(setup: Setup, run_dir: Path) -> Limits:
    """Derive the limits by clingo and write ``limits.json`` (SI units, per size)."""
    description = ensure_description(setup, run_dir)
    limits = derive_limits(setup, description.end)
    write_json(run_dir / "limits.json", {size: {p: list(v) for p, v in per.items()}
                                         for size, per in limits.items()})
    return limits


def postcondition(setup: Setup, description: Description) -> Postcondition:
    """The check a release's end state must pass: the operator's effects and the example's end."""
    exp = setup.experiment
    return Postcondition.compile(setup.operator, exp.object, exp.target,
                                 required_end_atoms(exp, description.end),
                                 setup.world.physics)
