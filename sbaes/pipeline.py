"""The SBAES pipeline over a run directory: describe -> limits -> label -> learn -> export.

Each step reads what the step before it left in the run directory and writes
its own artifact atomically, so any step can be re-run alone and an
interrupted run keeps everything it completed.
"""
from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

from sbaes.describe import Description, describe, read_description, write_description
from sbaes.errors import InputError
from sbaes.io.experiments import Setup
from sbaes.labeller import LabelConfig, label_chunk
from sbaes.logic.limits import Limits, derive_limits
from sbaes.logic.postconditions import Postcondition
from sbaes.sampling.executors import make_executor
from sbaes.sampling.labelling import LabelSummary, label_run
from sbaes.sim.engine import EngineSettings

DEFAULT_CHUNK = 2000
LABELLER_VERSION = "sbaes.engine/1"


def run_dir_for(setup: Setup, out: str | Path | None) -> Path:
    return Path(out) if out else Path("runs") / setup.experiment.name


def write_json(path: Path, data: Any) -> Path:
    """Write JSON atomically: a reader never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path


def ensure_description(setup: Setup, run_dir: Path) -> Description:
    """The example's description from the run directory, made if missing."""
    path = run_dir / "description.lp"
    if path.exists():
        start, end = read_description(path)
        return Description(setup.experiment.name, start, end)
    description = describe(setup)
    write_description(description, run_dir)
    return description


def limits_step(setup: Setup, run_dir: Path) -> Limits:
    description = ensure_description(setup, run_dir)
    limits = derive_limits(setup, description.end)
    write_json(run_dir / "limits.json", {size: {p: list(v) for p, v in per.items()}
                                         for size, per in limits.items()})
    return limits


def postcondition(setup: Setup, description: Description) -> Postcondition:
    exp = setup.experiment
    return Postcondition.compile(setup.operator, exp.object, exp.target, description.end,
                                 setup.world.physics)


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return _jsonable(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and value == float("inf"):
        return "inf"
    return value


def label_config_hash(setup: Setup, post: Postcondition, engine: EngineSettings) -> dict:
    """Everything besides limits and seed that changes a label."""
    world, exp = setup.world, setup.experiment
    return _jsonable({
        "labeller": LABELLER_VERSION,
        "physics": world.physics,
        "object": world.objects[exp.object],
        "sizes": world.sizes(exp.object),
        "scene": {name: world.body(name) for name in exp.scene},
        "floor": world.floor,
        "target": exp.target,
        "max_time": exp.max_time,
        "postcondition": {"required": post.required, "forbidden": post.forbidden},
        "engine": engine,
    })


def label_step(setup: Setup, run_dir: Path, *, samples: int, seed: int = 0, workers: int = 1,
               executor: str = "local", address: str | None = None,
               chunk_size: int = DEFAULT_CHUNK, engine: EngineSettings = EngineSettings(),
               progress: bool | None = None) -> LabelSummary:
    description = ensure_description(setup, run_dir)
    limits = limits_step(setup, run_dir)
    post = postcondition(setup, description)
    config = LabelConfig(simulation=str(Path(setup.experiment.source).resolve()),
                         end_atoms=description.end, engine=engine)
    with make_executor(executor, workers, address) as pool:
        return label_run(run_dir, run_id=setup.experiment.name, experiment=setup.experiment.name,
                         limits_by_size=limits, samples_per_size=samples, seed=seed,
                         chunk_size=min(chunk_size, max(1, samples)), labeller=label_chunk,
                         labeller_config=config,
                         config_for_hash=label_config_hash(setup, post, engine),
                         executor=pool, progress=progress)
