"""SBAES step 4: WEIGHT-INDEXES + FIND-HIST per size (or the adaptive rounds' regions),
the intersection, validation.

Reads the labelled samples of the run directory, runs Algorithm 1
(:func:`sbaes.learn.safe_space.find_safe_state_space`) over them, validates
every region on fresh releases, and writes ``safe_region.json`` and ``report.md``.
A continuous-size run has one sample set, ``range``, over every size; its region
is the one exported as ``all`` (and stands for each size category, all in the range).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sbaes.errors import InputError
from sbaes.io.files import write_text
from sbaes.io.safe_region import SafeRegionDocument
from sbaes.learn.advice import GridFacts, advice, explain
from sbaes.learn.best_threshold import BestThresholds, adaptive_search, find_hist_search
from sbaes.learn.findhist import FindHist
from sbaes.learn.safe_space import find_safe_state_space
from sbaes.learn.validation import pooled
from sbaes.model.constants import PARAMETERS, RANGE, SIZES
from sbaes.model.region import intersect_all
from sbaes.sampling.executors import make_executor
from sbaes.sampling.store import SampleStore
from sbaes.sim.engine import EngineSettings
from sbaes.stages.label import (check_store, label_config, sample_limits, shared_limits, size_mode_of,
                                size_range)
from sbaes.sim.scene_spec import scene_block
from sbaes.stages.report import report
from sbaes.stages.rounds import adaptive_learners, strategy_of
from sbaes.stages.run import Run
from sbaes.io.stamps import Stamps
from sbaes.stages.validate import STRIP_WIDTH, Request, held_out_extents, size_key, validate_many


#: ``LearnOptions.threshold`` asking for the highest threshold the labels allow
#: (``sbaes.learn.best_threshold``).
BEST = "best"


@dataclass(frozen=True, slots=True)
class LearnOptions:
    threshold: float | str = 0.9      # a probability, or BEST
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
    document: SafeRegionDocument
    passed: bool            # the exported intersection passed at every size, held-out included
    why: tuple[str, ...] = ()   # why each empty or failing region is so (sbaes.learn.advice)
    advice: str = ""            # what to do about it ('' when every region passed)
    strips: dict = field(default_factory=dict)   # per region and size: its boundary strip measured
    best: BestThresholds | None = None    # the best thresholds these labels allow
    asked_best: bool = False              # learned at best.all.threshold (--threshold best)

    @property
    def failing_sizes(self) -> tuple[str, ...]:
        """The per-size regions that failed their own validation (a continuous-size run
        validates only its one region, ``all``)."""
        validation = self.document.validation
        return tuple(s for s in SIZES if s in validation and not validation[s]["passed"])


def chunk_source(store: SampleStore, size: str):
    """A re-iterable source of ``(X, y)`` chunks of one size, for streaming learners."""
    def source():
        yield from store.iter_xy(size)
    return source


def _recall(region, successes: dict[str, np.ndarray], sets=SIZES) -> dict[str, float]:
    """Share of each size's successful training releases (``_successes``) the region
    contains."""
    recall = {}
    for size in sets:
        positives = len(successes[size])
        inside = int(region.contains(successes[size], PARAMETERS).sum())
        recall[size] = inside / positives if positives else float("nan")
    return recall


def _successes(store: SampleStore, adaptive, sets) -> dict[str, np.ndarray]:
    """Each set's successful uniform releases: the recall is measured on them. Of an
    adaptive run only the initial round's releases count: the only uniform ones."""
    out = {}
    for size in sets:
        chunks = adaptive[size].uniform_chunks() if adaptive else chunk_source(store, size)()
        parts = [X[y == 1] for X, y in chunks]
        out[size] = np.concatenate(parts) if parts else np.zeros((0, len(PARAMETERS)))
    return out


def _best_threshold(best: BestThresholds, run_dir: Path) -> float:
    """The intersection's best common threshold, or the reason there is none."""
    if best.all.threshold is None:
        shown = ", ".join(f"{s} {'none' if b.threshold is None else f'{b.threshold:.2f}'}"
                          for s, b in best.sizes.items())
        raise InputError("holds labels on which no threshold from 0.01 to 0.99 gives a non-empty "
                         f"intersection (best per size: {shown}); label more releases "
                         "(a larger --samples) or learn with a number for --threshold",
                         path=run_dir / "samples")
    return best.all.threshold


def learn_step(run: Run, options: LearnOptions = LearnOptions(),
               engine: EngineSettings = EngineSettings()) -> LearnResult:
    """Learn, validate and write the run's safe region."""
    setup, exp, world, store, run_dir = run.setup, run.experiment, run.world, run.store, run.dir
    if not store.exists:
        raise InputError("holds no labelled samples; run 'sbaes label' (or 'sbaes run') first",
                         path=run_dir)
    limits, post = run.limits, run.postcondition
    check_store(run, engine)
    mode = size_mode_of(store)
    sets = (RANGE,) if mode == "continuous" else SIZES
    set_limits = sample_limits(limits, mode)
    counts = store.counts()
    for size in sets:
        if not counts.get(size):
            raise InputError(f"holds no samples of the {size} size", path=run_dir / "samples")
    strategy = strategy_of(store)
    asked_best = options.threshold == BEST
    adaptive = None
    if strategy == "adaptive":
        # The rounds decided the regions while labelling; replaying them reads it back.
        adaptive = adaptive_learners(store, store.config["adaptive"]["threshold"] if asked_best
                                     else options.threshold)
        successes = _successes(store, adaptive, sets)
        best, cells = adaptive_search({s: adaptive[s] for s in sets}, successes)
        threshold = _best_threshold(best, run_dir) if asked_best else options.threshold
        # At the best threshold the region is the cells' (docs/learning.md): the confirmed
        # boxes were tested at the labelling threshold.
        regions = {s: cells[s](threshold) if asked_best else adaptive[s].region_ for s in sets}
        regions["all"] = intersect_all(regions[s] for s in sets)
        weights = {s: adaptive[s].weights_ for s in sets}
        history = {}
        learning = {"strategy": strategy, "adaptive": {s: adaptive[s].summary() for s in sets}}
    else:
        learner = FindHist(threshold=0.9 if asked_best else options.threshold,
                           certified=options.certified, grid=options.grid,
                           samples_per_bin=options.samples_per_bin, min_count=options.min_count)
        space = find_safe_state_space({s: chunk_source(store, s) for s in sets}, set_limits,
                                      threshold=learner.threshold, learner=learner, sizes=sets)
        successes = _successes(store, None, sets)
        best = find_hist_search(space.learners, successes)
        threshold = options.threshold
        regions, weights, history = space.regions, space.weights, space.history
        if asked_best:
            # Learned again at the threshold found, from the same statistics (as a fit at it
            # would): the regions region_at gave, with FIND-HIST's steps at that threshold.
            threshold = _best_threshold(best, run_dir)
            for s in sets:
                space.learners[s].refit_at(threshold)
            regions = {s: space.learners[s].region_ for s in sets}
            regions["all"] = intersect_all(regions[s] for s in sets)
            history = {s: [(tuple(h.dims), h.max_rate) for h in space.learners[s].history_]
                       for s in sets}
        learning = {"certified": options.certified, "grid": options.grid,
                    "samples_per_bin": options.samples_per_bin, "min_count": options.min_count}
    learning = {"size_mode": mode, **learning}
    if asked_best:
        learning["best_threshold"] = best.to_json()

    geometries = world.sizes(exp.object)
    extents = held_out_extents(*(geometries[s].largest_extent for s in SIZES))
    config = label_config(run, engine)
    graspable = size_range(setup, "continuous")
    # Every region at once, so each look of the staged validation keeps the workers busy.
    names = [*(sets if mode == "categories" else ()), "all"]
    requests = [Request(regions[size], (size,), options.seed) for size in names[:-1]]
    requests.append(Request(regions["all"], (*SIZES, *extents, RANGE), options.seed + 1, graspable))
    with make_executor(options.executor, options.workers, options.address) as pool:
        results = validate_many(requests, config, n=options.validation_samples,
                                threshold=threshold, executor=pool,
                                desc="validating the regions" if mode == "categories"
                                else "validating the range")
        # The boundary strips: measured (report.md), not a verdict.  A region that
        # constrains no parameter has no face inside the limits, an empty one none at all.
        bounded = [name for name in names
                   if regions[name].dims and not regions[name].is_empty() and regions[name].volume() > 0]
        strip_sizes = {name: req.sizes if name != "all" else SIZES for name, req in zip(names, requests)}
        # Seeds as the validation's: the intersection's strip draws apart from the sizes'.
        strips = dict(zip(bounded, validate_many(
            [Request(regions[name], strip_sizes[name],
                     options.seed + (name == "all"), strip=STRIP_WIDTH) for name in bounded],
            config, n=max(100, options.validation_samples // 4), threshold=threshold,
            executor=pool, desc="measuring the boundary strips"))) if bounded else {}
    validation = {name: pooled(r, threshold) for name, r in zip(names, results)}
    recall = _recall(regions["all"], successes, sets)
    if mode == "continuous":
        # The range's certificate covers every size in it, the three categories among them:
        # consumers that read a region per size get the range's (docs/formats.md).
        regions.update({s: regions[RANGE] for s in SIZES})
        weights.update({s: weights[RANGE] for s in SIZES})

    common = shared_limits(limits) if mode == "categories" else dict(set_limits[RANGE])
    extra = {size_key(e): world.geometry(exp.object, e) for e in extents}
    document = SafeRegionDocument(
        experiment=exp.name, operator=exp.operator, object=exp.object, target=exp.target,
        threshold=threshold, regions=regions, limits=common, parameters=PARAMETERS,
        limits_by_size={**{s: dict(limits[s]) for s in SIZES},
                        **({RANGE: dict(set_limits[RANGE])} if mode == "continuous" else {})},
        weights=weights["middle"], weights_by_size=weights, learning=learning,
        recall=recall, samples=counts, validation=validation,
        frame=run.frame,
        scene=scene_block(setup, run.frame, {"required": list(post.required),
                                  "forbidden": list(post.forbidden),
                                  "vocabulary": "sbaes/logic/programs/vocabulary.lp "
                                                "(docs/formats.md)",
                                  "contact_tolerance": world.physics.contact_tolerance,
                                  "upright_tolerance": world.physics.upright_tolerance,
                                  "support_normal": world.physics.support_normal},
                          engine, extra, graspable if mode == "continuous" else None))
    facts = {} if adaptive else {s: GridFacts.of(s, space.learners[s]) for s in sets}
    verdicts = {**validation, RANGE: validation["all"]} if mode == "continuous" else validation
    why = tuple(line for line in explain(regions, verdicts, facts, threshold, sets)
                # One region, nothing intersected: what explains the range explains all.
                if mode == "categories" or not line.startswith("all (the intersection)"))
    hint = advice(facts) if why else ""
    path = document.write(run_dir / "safe_region.json")
    Stamps(run_dir).record("region", {}, [path])     # so a hand-edited region is refused
    pieces = {name: len(r.components()) for name, r in regions.items()}
    text = report(document.to_json(), history, recall, pieces, seed=store.seed,
                  validation_seed=options.seed, why=why, advice=hint,
                  extents={s: geometries[s].largest_extent for s in SIZES}, strips=strips,
                  best=best, asked_best=asked_best)
    report_path = write_text(run_dir / "report.md", text)
    # The verdict is the exported intersection's (what planners assert); a failing per-size
    # region is reported beside it (docs/learning.md, "The verdict").
    return LearnResult(path, report_path, document, document.passed, why, hint, strips, best,
                       asked_best)
