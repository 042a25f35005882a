"""SBAES step 3, inside a worker: simulate releases and label them by the postcondition.

``label_chunk`` is the labeller the sample store's orchestration calls for each
chunk (in-process, in a process pool or on Ray).  It reloads the experiment
once per process, draws the chunk's states from its seed (and, under an
uncertainty model, each release's perturbation from its own stream; in a
continuous-size run, each release's size from its own stream), runs them
through a fresh batched engine, and labels the end states with one clingo solve.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import pyarrow as pa

from sbaes.errors import SbaesValueError
from sbaes.io.experiments import load_setup
from sbaes.logic.postconditions import Postcondition
from sbaes.model.constants import RANGE
from sbaes.model.frame import Frame, frame_of
from sbaes.model.setup import Setup
from sbaes.model.size_range import SizeRange
from sbaes.model.streams import PERTURBATION_STREAM, SIZE_STREAM
from sbaes.model.uncertainty import Nominal, Uncertainty, draw
from sbaes.sampling.sampler import ChunkTask
from sbaes.sampling.schema import result_table
from sbaes.sim.engine import BatchEngine, BatchResult, EngineSettings


@dataclass(frozen=True, slots=True)
class LabelConfig:
    """What a worker needs besides the chunk: the experiment and how to simulate it."""

    simulation: str                       # path of simulations/<experiment>.yaml
    end_atoms: tuple[str, ...]            # the example's end sentence
    engine: EngineSettings = field(default_factory=EngineSettings)
    uncertainty: Uncertainty | None = None   # None: the nominal world
    object: str | None = None             # release this object instead (a shape transfer)
    sizes: SizeRange | None = None        # the range a continuous-size run's releases draw from
    frame: Frame | None = None            # the run's frame (plain data); None: derived from the world


@lru_cache(maxsize=8)
def _context(simulation: str, end_atoms: tuple[str, ...],
             other: str | None = None) -> tuple[Setup, Postcondition]:
    setup = load_setup(simulation)
    if other is not None:
        setup = dataclasses.replace(
            setup, experiment=dataclasses.replace(setup.experiment, object=other))
    exp = setup.experiment
    post = Postcondition.compile(setup.operator, exp.object, exp.target, end_atoms,
                                 setup.world.physics)
    return setup, post


@dataclass(frozen=True, slots=True)
class Labelled:
    """Labelled releases: +1/-1 per state, the engine's result, the failed atoms, timings."""

    labels: np.ndarray
    result: BatchResult
    failures: list
    simulate_seconds: float
    check_seconds: float


def perturbations_for(config: LabelConfig, seed: int, key: tuple[int, ...],
                      ids: np.ndarray) -> np.ndarray | None:
    """The applied perturbations of releases ``ids`` of stream ``(seed, key)`` (None: nominal)."""
    if config.uncertainty is None:
        return None
    setup, _ = _context(config.simulation, config.end_atoms, config.object)
    exp = setup.experiment
    return draw(config.uncertainty, Nominal.of(setup.world, exp.object, exp.target), seed, key, ids)


def extents_for(config: LabelConfig, seed: int, key: tuple[int, ...], ids: np.ndarray) -> np.ndarray:
    """The largest extents of releases ``ids`` of stream ``(seed, key)`` in the run's range."""
    if config.sizes is None:
        raise SbaesValueError("a release of the range needs a configuration with a size range")
    return config.sizes.draw(seed, key, ids)


def label_states(config: LabelConfig, size: str | float, states: np.ndarray,
                 ids: np.ndarray | None = None, perturbation: np.ndarray | None = None,
                 *, world: bool = False, extents: np.ndarray | None = None) -> Labelled:
    """Simulate releasing states in the batched engine (each with its perturbation, if
    given) and label their end states.

    ``states`` are in the experiment's frame (``sbaes.model.frame``), converted to world
    poses just before the engine; ``world=True`` says they are world poses already.
    ``extents``: each release's own size (largest extent, m); ``size`` is then ignored."""
    setup, post = _context(config.simulation, config.end_atoms, config.object)
    exp = setup.experiment
    frame = config.frame if config.frame is not None else frame_of(setup.world, exp.target, exp.frame)
    settings = config.engine
    if settings.skip_misses and not (post.mentions("on", exp.object, exp.target)
                                     or post.mentions("inside", exp.object, exp.target)):
        # Skipping releases that miss every body is sound only if success needs the target.
        settings = EngineSettings(**{**_asdict(settings), "skip_misses": False})
    t0 = time.perf_counter()
    if extents is not None:
        size = "middle"        # the object's own geometry, which every size scales
    with BatchEngine(setup.world, exp.scene, exp.object, size, settings,
                     max_time=exp.max_time, target=exp.target, clutter=exp.clutter) as engine:
        result = engine.run(states if world else frame.to_world(states, engine.geometry, extents),
                            perturbation, extents)
        scene = engine.scene_state()
    t1 = time.perf_counter()
    labels, failures = post.check(result.end_states, scene,
                                  ids=None if ids is None else [int(i) for i in ids])
    ok = np.array([s == "ok" for s in result.status])
    labels = np.where(ok, labels, -1).astype(np.int8)   # a timeout is a failure
    return Labelled(labels, result, failures, t1 - t0, time.perf_counter() - t1)


def _asdict(settings: EngineSettings) -> dict:
    return {name: getattr(settings, name) for name in settings.__dataclass_fields__}


def label_chunk(task: ChunkTask) -> pa.Table:
    """The labeller for one chunk: the store's result table."""
    config: LabelConfig = task.config
    states = task.states()
    ids = task.sample_ids()
    perturbation = perturbations_for(config, task.seed, (PERTURBATION_STREAM, task.size_index), ids)
    extents = extents_for(config, task.seed, (SIZE_STREAM, task.size_index), ids) \
        if task.size == RANGE else None
    out = label_states(config, task.size, states, ids, perturbation, extents=extents)
    r = out.result
    return result_table(task, states, out.labels, r.final, r.settle_time, r.status,
                        perturbation, extents)
