"""Which experiment and configuration a run directory belongs to (``run.json``).

Every step reads what earlier steps left in the run directory; a directory made
for another experiment, or before the world or the operator was edited, would
silently mix the two (the old description's end atoms with the new postcondition,
the old labels learned as if they were new).  The first step that writes into a
run directory records its identity; every later step compares and refuses,
naming what changed.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from sbaes.errors import StoreError
from sbaes.io.canonical import config_changes, config_hash, plain
from sbaes.io.files import write_json
from sbaes.logic.vocabulary import check_operator
from sbaes.model.setup import Setup

FORMAT = "sbaes.run/1"
RUN_FILE = "run.json"
_NOT_IDENTITY = ("description", "source")   # free text and where the file lies


def identity(setup: Setup) -> dict[str, Any]:
    """Everything of the setup that decides a run's description, limits and labels."""
    exp, world, op = setup.experiment, setup.world, setup.operator
    experiment = {f.name: getattr(exp, f.name) for f in dataclasses.fields(exp)
                  if f.name not in _NOT_IDENTITY}
    operator = {f.name: getattr(op, f.name) for f in dataclasses.fields(op)
                if f.name not in ("source", "spans")}
    bodies = {name: world.body(name) for name in exp.scene}
    target = world.objects[exp.object]
    # Only the range this object is sized by: adding another object to the domain's
    # robot.graspable must not make every existing run another configuration.
    robot = dataclasses.replace(world.robot, graspable={
        "object": world.robot.graspable_range(exp.object, target.geometry.shape)})
    return plain({
        "experiment": experiment,
        "operator": operator,
        "object": target,
        "clutter": {c.name: world.objects[c.object] for c in exp.clutter},
        "scene": bodies,
        "floor": world.floor,
        "physics": world.physics,
        "robot": robot,
        "limits": world.limits,
    })


def _legacy_owner(run_dir: Path) -> str | None:
    """The experiment a run directory made before ``run.json`` names in its description."""
    try:
        first = (run_dir / "description.lp").read_text(encoding="utf-8").split("\n", 1)[0]
    except (OSError, UnicodeDecodeError):
        return None
    prefix = "% Description of the example simulation of "
    return first[len(prefix):].rstrip(".") if first.startswith(prefix) else None


def claim_run(setup: Setup, run_dir: str | Path, *, create: bool = True,
              same_configuration: bool = True) -> None:
    """Refuse ``run_dir`` if it belongs to another experiment or (``same_configuration``)
    another configuration (``StoreError``: exit status 2), and a setup whose operator the
    vocabulary cannot evaluate (``InputError``); record this setup's identity if none is
    recorded and ``create``."""
    check_operator(setup.operator)   # no run is made for effects the labeller cannot evaluate
    run_dir = Path(run_dir)
    name = setup.experiment.name
    if run_dir.exists() and not run_dir.is_dir():
        raise StoreError(f"run directory {run_dir} is a file, not a directory")
    path = run_dir / RUN_FILE
    current = identity(setup)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        text = None
    except (OSError, UnicodeDecodeError) as exc:
        raise StoreError(f"cannot read {path} ({exc}); delete it to adopt the run directory")
    if text is None:
        owner = _legacy_owner(run_dir)
        if owner is not None and owner != name:
            raise StoreError(f"run directory {run_dir} belongs to experiment {owner!r}, not "
                             f"{name!r}; use another --run")
        if create:
            write_json(path, {"format": FORMAT, "experiment": name,
                              "identity_hash": config_hash(current), "identity": current})
        return
    try:
        recorded = json.loads(text)
        owner, old = recorded["experiment"], recorded["identity"]
        if recorded.get("format") != FORMAT or not isinstance(old, dict):
            raise ValueError("unexpected format")
    except (ValueError, KeyError, TypeError) as exc:
        raise StoreError(f"{path} is unreadable ({exc}); delete it to adopt the run "
                         f"directory") from None
    if owner != name:
        raise StoreError(f"run directory {run_dir} belongs to experiment {owner!r}, not "
                         f"{name!r}; use another --run")
    changed = config_changes(old, current) if same_configuration else []
    if changed:
        shown = ", ".join(changed[:6]) + (f", and {len(changed) - 6} more" if len(changed) > 6 else "")
        raise StoreError(f"run directory {run_dir} was made with another configuration of "
                         f"{name} (changed: {shown}); use a new --run, or delete {run_dir} "
                         f"to start over")
