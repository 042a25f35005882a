"""The SBAES pipeline over a run directory: describe -> limits -> label -> learn -> export.

Each step reads what the step before it left in the run directory and writes
its own artifact atomically, so any step can be re-run alone and an
interrupted run keeps everything it completed.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sbaes.describe import Description, describe, read_description, write_description
from sbaes.errors import InputError
from sbaes.io.experiments import Setup
from sbaes.labeller import LabelConfig, label_chunk
from sbaes.learn.findhist import FindHist
from sbaes.learn.region import intersect_all, regions_to_dict
from sbaes.logic.limits import Limits, derive_limits
from sbaes.logic.postconditions import Postcondition, required_end_atoms
from sbaes.sampling.executors import make_executor
from sbaes.model.experiment import PARAMETERS
from sbaes.model.frame import frame_of
from sbaes.model.world import SIZE_CATEGORIES
from sbaes.safe_region import FORMAT, report, scene_block
from sbaes.sampling.labelling import LabelSummary, label_run
from sbaes.sampling.store import SampleStore
from sbaes.sim.engine import EngineSettings
from sbaes.validate import held_out_extents, pooled, size_key, validate

DEFAULT_CHUNK = 2000
LABELLER_VERSION = "sbaes.engine/1"


def run_dir_for(setup: Setup, out: str | Path | None) -> Path:
    return Path(out) if out else Path("runs") / setup.experiment.name


def _strict(value: Any) -> Any:
    """NaN and infinities as null: strict JSON, readable by any third party."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    return value


def write_json(path: Path, data: Any) -> Path:
    """Write strict JSON atomically: a reader never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(_strict(data), indent=2, allow_nan=False) + "\n", encoding="utf-8")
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
    return Postcondition.compile(setup.operator, exp.object, exp.target,
                                 required_end_atoms(exp, description.end),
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
    """Everything besides limits and seed that changes a label (the uncertainty model
    only when there is one, so nominal stores keep their hash)."""
    world, exp = setup.world, setup.experiment
    extra = {} if exp.uncertainty is None else {"uncertainty": exp.uncertainty.to_dict()}
    return _jsonable({
        **extra,
        "labeller": LABELLER_VERSION,
        "physics": world.physics,
        "object": world.objects[exp.object],
        "sizes": world.sizes(exp.object),
        "scene": {name: world.body(name) for name in exp.scene},
        "floor": world.floor,
        "target": exp.target,
        "frame": frame_of(world, exp.target, exp.frame).to_dict(),
        "max_time": exp.max_time,
        "postcondition": {"required": post.required, "forbidden": post.forbidden},
        "engine": engine,
    })


def label_step(setup: Setup, run_dir: Path, *, samples: int, seed: int = 0, workers: int = 1,
               executor: str = "local", address: str | None = None,
               chunk_size: int = DEFAULT_CHUNK, engine: EngineSettings = EngineSettings(),
               progress: bool | None = None,
               sizes: tuple[str, ...] = SIZE_CATEGORIES) -> LabelSummary:
    description = ensure_description(setup, run_dir)
    limits = {size: per for size, per in limits_step(setup, run_dir).items() if size in sizes}
    post = postcondition(setup, description)
    config = LabelConfig(simulation=str(Path(setup.experiment.source).resolve()),
                         end_atoms=required_end_atoms(setup.experiment, description.end),
                         engine=engine, uncertainty=setup.experiment.uncertainty)
    with make_executor(executor, workers, address) as pool:
        return label_run(run_dir, run_id=setup.experiment.name, experiment=setup.experiment.name,
                         limits_by_size=limits, samples_per_size=samples, seed=seed,
                         chunk_size=min(chunk_size, max(1, samples)), labeller=label_chunk,
                         labeller_config=config,
                         config_for_hash=label_config_hash(setup, post, engine),
                         executor=pool, progress=progress)


# -- step 4: learn ---------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class LearnOptions:
    threshold: float = 0.9
    certified: bool = False
    grid: str = "relevant"
    samples_per_bin: int = 50
    min_count: int = 30
    validation_samples: int = 2000
    seed: int = 0
    workers: int = 1
    executor: str = "local"
    address: str | None = None


@dataclass(frozen=True, slots=True)
class LearnResult:
    path: Path
    report_path: Path
    document: dict
    passed: bool


def _chunks(store, size: str):
    columns = list(PARAMETERS) + ["label"]

    def source():
        for table in store.iter_chunks(size, columns):
            X = np.column_stack([table.column(p).to_numpy() for p in PARAMETERS])
            yield X, table.column("label").to_numpy()
    return source


def learn_step(setup: Setup, run_dir: Path, options: LearnOptions = LearnOptions(),
               engine: EngineSettings = EngineSettings()) -> LearnResult:
    """WEIGHT-INDEXES + FIND-HIST per size, the intersection, validation, the documents."""
    exp, world = setup.experiment, setup.world
    store = SampleStore(run_dir)
    if not store.exists:
        raise InputError("holds no labelled samples; run 'sbaes label' (or 'sbaes run') first",
                         path=run_dir)
    description = ensure_description(setup, run_dir)
    limits = limits_step(setup, run_dir)
    post = postcondition(setup, description)
    counts = store.counts()
    learners, regions, history = {}, {}, {}
    for size in SIZE_CATEGORIES:
        if not counts.get(size):
            raise InputError(f"holds no samples of the {size} size", path=run_dir / "samples")
        learner = FindHist(threshold=options.threshold, certified=options.certified,
                           grid=options.grid, samples_per_bin=options.samples_per_bin,
                           min_count=options.min_count)
        learner.fit_chunks(_chunks(store, size), limits[size])   # Algorithm 1, lines 2-7
        learners[size], regions[size] = learner, learner.region_
        history[size] = [(s.dims, s.max_rate) for s in learner.history_]
    regions["all"] = intersect_all(regions[s] for s in SIZE_CATEGORIES)   # Algorithm 1, line 9

    geometries = world.sizes(exp.object)
    extents = held_out_extents(*(geometries[s].largest_extent for s in SIZE_CATEGORIES))
    config = LabelConfig(simulation=str(Path(exp.source).resolve()),
                         end_atoms=required_end_atoms(exp, description.end), engine=engine,
                         uncertainty=exp.uncertainty)
    validation = {}
    with make_executor(options.executor, options.workers, options.address) as pool:
        for size in SIZE_CATEGORIES:
            validation[size] = pooled(validate(
                regions[size], [size], config, n=options.validation_samples,
                threshold=options.threshold, seed=options.seed, executor=pool,
                desc=f"validating {size}"), options.threshold)
        validation["all"] = pooled(validate(
            regions["all"], [*SIZE_CATEGORIES, *extents], config, n=options.validation_samples,
            threshold=options.threshold, seed=options.seed + 1, executor=pool,
            desc="validating the intersection"), options.threshold)

    recall = {}
    for size in SIZE_CATEGORIES:
        inside = positives = 0
        for X, y in _chunks(store, size)():
            pos = y == 1
            positives += int(pos.sum())
            inside += int(regions["all"].contains(X[pos], PARAMETERS).sum())
        recall[size] = inside / positives if positives else float("nan")

    common = {p: (max(limits[s][p][0] for s in SIZE_CATEGORIES),
                  min(limits[s][p][1] for s in SIZE_CATEGORIES)) for p in PARAMETERS}
    box = regions["all"].largest_box()
    extra = {size_key(e): world.geometry(exp.object, e) for e in extents}
    doc = {
        "format": FORMAT,
        "experiment": exp.name, "operator": exp.operator, "object": exp.object,
        "target": exp.target, "threshold": options.threshold,
        "certified": options.certified, "grid": options.grid,
        "samples_per_bin": options.samples_per_bin, "min_count": options.min_count,
        "parameters": list(PARAMETERS),
        "limits": {p: list(v) for p, v in common.items()},
        "limits_by_size": {s: {p: list(v) for p, v in limits[s].items()} for s in SIZE_CATEGORIES},
        "weights": learners["middle"].weights_,
        "weights_by_size": {s: learners[s].weights_ for s in SIZE_CATEGORIES},
        "regions": regions_to_dict(regions),
        "coverage": {name: r.fraction() for name, r in regions.items()},
        "largest_box": None if box is None else {d: list(v) for d, v in box.bounds.items()},
        "recall": recall,
        "samples": counts,
        "validation": validation,
        "scene": scene_block(setup, post, engine, extra),
    }
    path = write_json(run_dir / "safe_region.json", doc)
    report_path = run_dir / "report.md"
    tmp = report_path.with_name(".report.md.tmp")
    tmp.write_text(report(doc, history, recall), encoding="utf-8")
    tmp.replace(report_path)
    # Every region, not just the exported intersection: a failing one is reported.
    return LearnResult(path, report_path, doc, all(v["passed"] for v in validation.values()))
