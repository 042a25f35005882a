"""SBAES step 3: simulate random releases inside the limits and label them, into the store."""
from __future__ import annotations

from pathlib import Path

from sbaes.errors import SbaesValueError, StoreError
from sbaes.io.canonical import config_changes, plain
from sbaes.learn.adaptive import AdaptiveOptions
from sbaes.model.constants import PARAMETERS, RANGE, SAMPLE_SETS, SIZES
from sbaes.model.setup import Setup
from sbaes.model.size_range import SizeRange
from sbaes.sampling.executors import make_executor
from sbaes.sampling.labelling import LabelSummary, label_run, run_config
from sbaes.labeller import LabelConfig, label_chunk
from sbaes.sampling.store import SampleStore
from sbaes.sim.engine import EngineSettings
from sbaes.stages.rounds import label_adaptive
from sbaes.stages.run import Run

# Fixed, not derived from the number of samples: a run grows by appending chunks, and
# a sample's id alone decides its chunk, so the same seed gives the same samples
# whatever numbers a run grows through.
DEFAULT_CHUNK = 2000
LABELLER_VERSION = "sbaes.engine/1"
SIZE_MODES = ("categories", "continuous")


def size_mode_of(store: SampleStore) -> str:
    """``continuous`` for a store whose releases each drew their size, else ``categories``."""
    return "continuous" if store.exists and "size_range" in store.config else "categories"


def size_range(setup: Setup, mode: str) -> SizeRange | None:
    """The graspable range a continuous-size run draws from (None: the size categories)."""
    if mode not in SIZE_MODES:
        raise SbaesValueError(f"the size mode must be one of {list(SIZE_MODES)}; got {mode!r}")
    return SizeRange.graspable(setup.world, setup.experiment.object) if mode == "continuous" else None


def shared_limits(limits) -> dict:
    """The limits every size category shares (where their intersection can lie)."""
    return {p: (max(limits[s][p][0] for s in SIZES), min(limits[s][p][1] for s in SIZES))
            for p in PARAMETERS}


def sample_limits(limits, mode: str, sizes: tuple[str, ...] = SIZES) -> dict:
    """The sampling box of each sample set: a size category's own limits, or for the range
    the hull of the three (every size's releases fall inside it)."""
    if mode != "continuous":
        return {s: limits[s] for s in sizes}
    return {RANGE: {p: (min(limits[s][p][0] for s in SIZES), max(limits[s][p][1] for s in SIZES))
                    for p in PARAMETERS}}


def label_config(run: Run, engine: EngineSettings = EngineSettings(),
                 mode: str = "categories") -> LabelConfig:
    """What a worker needs to simulate and label releases of this experiment."""
    exp = run.experiment
    return LabelConfig(simulation=str(Path(exp.source).resolve()),
                       end_atoms=run.end_atoms,
                       engine=engine, uncertainty=exp.uncertainty,
                       sizes=size_range(run.setup, mode), frame=run.frame)


def label_config_hash(run: Run, engine: EngineSettings, mode: str = "categories") -> dict:
    """Everything besides limits and seed that changes a label (the uncertainty model
    only when there is one, the size range only in a continuous-size run, so older
    stores keep their hash)."""
    world, exp, post = run.world, run.experiment, run.postcondition
    extra = {} if exp.uncertainty is None else {"uncertainty": exp.uncertainty.to_dict()}
    sized = size_range(run.setup, mode)
    if sized is not None:
        extra["size_range"] = sized.to_dict()
    return plain({
        **extra,
        "labeller": LABELLER_VERSION,
        "physics": world.physics,
        "object": world.objects[exp.object],
        "sizes": world.sizes(exp.object),
        "scene": {name: world.body(name) for name in exp.scene},
        "floor": world.floor,
        "target": exp.target,
        "frame": run.frame.to_dict(),
        "max_time": exp.max_time,
        "postcondition": {"required": post.required, "forbidden": post.forbidden},
        "engine": engine.identity(),
    })


def check_store(run: Run, engine: EngineSettings = EngineSettings()) -> None:
    """Refuse (``StoreError``, naming what changed) samples labelled under another
    experiment or configuration than the one at hand: learning from them would be
    learning another world."""
    store = run.store
    mode = size_mode_of(store)
    per_set = sample_limits(run.limits, mode)
    sizes = [s for s in SAMPLE_SETS if s in store.samples_per_size]
    if any(s not in per_set for s in sizes):
        raise StoreError(f"the samples in {store.root} hold sets {sizes}, not those of a "
                         f"{mode} run; label again into a new --run")
    expected = run_config(run_id=run.name, experiment=run.name,
                          limits_by_size={s: per_set[s] for s in sizes}, seed=store.seed,
                          chunk_size=store.chunk_size,
                          config_for_hash=label_config_hash(run, engine, mode))
    # Keys only the store has (an adaptive strategy's settings) are its own business.
    changed = [c for c in config_changes(store.config, expected) if c.split(".")[0] in expected]
    if changed:
        shown = ", ".join(changed[:6]) + (f", and {len(changed) - 6} more" if len(changed) > 6 else "")
        raise StoreError(f"the samples in {store.root} were labelled with another configuration "
                         f"(changed: {shown}); label again into a new --run")


def label_step(run: Run, *, budget: int, seed: int = 0, workers: int = 1,
               executor: str = "local", address: str | None = None,
               chunk_size: int | None = None, engine: EngineSettings = EngineSettings(),
               progress: bool | None = None, sizes: tuple[str, ...] = SIZES,
               strategy: str = "uniform", threshold: float = 0.9,
               adaptive: AdaptiveOptions = AdaptiveOptions(),
               size_mode: str = "categories") -> LabelSummary:
    """Label each sample set into the run's store within its ``budget``, resuming what exists.

    ``budget`` (the command line's ``--samples``): the releases each sample set is labelled
    with. ``strategy="uniform"``: exactly that many, uniform in the set's limits (a larger
    budget grows a run). ``strategy="adaptive"``: at most that many, every round included
    (``sbaes.stages.rounds``), the rounds aiming at ``threshold`` (the learn step's, which
    must be the same) with ``adaptive``'s settings; the uniform strategy uses neither.
    The sample sets: one per size category in ``sizes``, or with ``size_mode="continuous"``
    one, ``range``, each release of its own size drawn uniformly in the graspable range
    (``sbaes.model.size_range``); ``sizes`` is then not used.
    ``chunk_size`` None keeps the store's own (a store made before it was fixed keeps
    growing in its chunks), else ``DEFAULT_CHUNK``.
    """
    if chunk_size is None:
        store = run.store
        chunk_size = store.chunk_size if store.exists else DEFAULT_CHUNK
    limits = sample_limits(run.limits, size_mode, sizes)
    config = label_config(run, engine, size_mode)
    hashed = label_config_hash(run, engine, size_mode)
    with make_executor(executor, workers, address) as pool:
        if strategy == "adaptive":
            return label_adaptive(run.dir, run_id=run.name, experiment=run.name,
                                  limits_by_size=limits, budget=budget, threshold=threshold,
                                  seed=seed, chunk_size=min(chunk_size, budget),
                                  labeller=label_chunk, labeller_config=config,
                                  config_for_hash=hashed,
                                  executor=pool, options=adaptive, progress=progress)[0]
        return label_run(run.dir, run_id=run.name, experiment=run.name,
                         limits_by_size=limits, budget=budget, seed=seed,
                         chunk_size=chunk_size, labeller=label_chunk, labeller_config=config,
                         config_for_hash=hashed, executor=pool, progress=progress)
