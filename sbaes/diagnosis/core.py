"""Predict and diagnose one release against the simulation and the learned safe region.

``predict`` answers "what happens if the robot releases here?"; ``diagnose``
answers "the release failed: why, and where should it have released instead?".
Both re-simulate the release in a fresh world, abstract its end state with
the vocabulary, and check the operator's postcondition; ``diagnose`` then
names the parameters outside the safe region (most important first, by the
WEIGHT-INDEXES weights), proposes repaired releases and estimates their
success rate on jittered copies, as a robot's real release never hits a pose
exactly.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from sbaes.diagnosis.repair import (
    _TOL,
    ALONG,
    JITTER,
    ExportedRegions,
    check_region,
    containing_box,
    repair_nearest,
    safest,
)
from sbaes.diagnosis.results import Diagnosis, Estimate, LocalRate, Outcome, Prediction, Suggestion
from sbaes.diagnosis.world import world_changes
from sbaes.learn.validation import wilson
from sbaes.model.constants import PARAMETERS, RANGE, SIZES
from sbaes.model.experiment import Release
from sbaes.errors import InputError, SbaesValueError
from sbaes.labeller import LabelConfig, label_states, perturbations_for
from sbaes.model.streams import DIAGNOSIS_STREAM
from sbaes.model.uncertainty import PERTURBATION, Uncertainty
from sbaes.sampling.schema import EXTENT
from sbaes.sim.example import simulate_release
from sbaes.stages.describe import sentences
from sbaes.stages.label import label_config as labelling_config
from sbaes.stages.run import Run

DEFAULT_TRIALS = 200
NEIGHBOURS = 200                  # labelled releases nearest a pose that estimate its success
REPLAYED = 40                     # of them, simulated again to see if the world is the same
LEARN_HINT = "sbaes run {simulation} --samples 60000"


def _rpy(q: Sequence[float]) -> tuple[float, float, float]:
    """Euler angles of a quaternion (x, y, z, w), pybullet's convention."""
    x, y, z, w = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def simulate_outcome(run: Run, release: Release, size: str | float) -> Outcome:
    """Re-simulate one release and abstract its end state."""
    setup, post = run.setup, run.postcondition
    tr = simulate_release(setup, release, size)
    end = sentences({"end": tr.end}, setup.world.physics)["end"]
    body = tr.end.body(setup.experiment.object)
    return Outcome(release, size, tr.status, tr.settle_time, tuple(body.position),
                   _rpy(body.orientation), tuple(end), post.required, post.forbidden)


def no_region_hint(run: Run, learn_option: bool = False) -> str:
    """How to get a region; ``learn_option`` for ``diagnose``, which has ``--learn``."""
    return (f"no learned safe region in {run.dir}; make one with '"
            + LEARN_HINT.format(simulation=run.name)
            + ("' (or pass --learn)" if learn_option else "'"))


def estimate(config: LabelConfig, size: str | float, release: Release, n: int,
             rng: np.random.Generator) -> Estimate:
    """Simulate ``n`` copies of ``release`` jittered uniformly within ``JITTER`` (and,
    under the config's uncertainty model, each with a fresh perturbation)."""
    jitter = np.array([JITTER[p] for p in PARAMETERS])
    states = np.asarray(release.as_tuple())[None, :] + rng.uniform(-1, 1, (n, len(PARAMETERS))) * jitter
    perturbation = None
    if config.uncertainty is not None:
        key = (DIAGNOSIS_STREAM, int(rng.integers(2**31)))
        perturbation = perturbations_for(config, 0, key, np.arange(n))
    labels = label_states(config, size, states, perturbation=perturbation, world=True).labels
    k = int(np.sum(labels == 1))
    return Estimate(n, k, wilson(k, n))


def label_config(run: Run, uncertainty: Uncertainty | None = None) -> LabelConfig:
    """The labeller's configuration for the run's releases under ``uncertainty`` (the
    region's model, not the experiment's: the copies face what the region was learned
    under)."""
    return dataclasses.replace(labelling_config(run), uncertainty=uncertainty)


def _sample_set(run: Run, size: str | float, present) -> str | None:
    """Whose labels speak for ``size``: the continuous range, the category, or the category
    nearest in largest extent."""
    if RANGE in present:
        return RANGE
    if isinstance(size, str):
        return size if size in present else None
    sizes = run.world.sizes(run.experiment.object)
    return min((s for s in SIZES if s in present),
               key=lambda s: abs(sizes[s].largest_extent - size), default=None)


def nearest_labels(X: np.ndarray, point: np.ndarray, span: np.ndarray, k: int,
                   sized: tuple[np.ndarray, float, float] | None = None) -> np.ndarray:
    """Indices of the ``k`` rows of ``X`` nearest ``point``: the largest distance over the
    columns, each a share of its ``span``; ties in row order. ``sized = (extents, target,
    extent_span)`` makes the release's size one more such coordinate (a continuous run)."""
    distance = np.max(np.abs(X - point) / span, axis=1)
    if sized is not None:
        extents, target, extent_span = sized
        distance = np.maximum(distance, np.abs(extents - target) / extent_span)
    return np.argsort(distance, kind="stable")[:k]


def local_rate(run: Run, params: Release, size: str | float, region,
               config: LabelConfig) -> LocalRate | None:
    """The run's ``NEIGHBOURS`` labelled releases nearest ``params`` over the region's
    parameters (each distance a share of its limits' span, the largest one counting; in a
    continuous-size run the release's size too, as a share of the labelled sizes' span): their
    success, and how many of the nearest ``REPLAYED`` today's simulation labels otherwise
    (0 in the world they were labelled in: the engine is deterministic).  None when the
    run holds no labels for the size."""
    store = run.store
    counts = store.counts() if store.exists else {}
    name = _sample_set(run, size, {s for s, n in counts.items() if n})
    if name is None or region.is_empty() or not region.dims:
        return None         # no labels, or a region that bounds no parameter: nothing near
    dims = list(region.dims)
    point = np.array([getattr(params, d) for d in dims])
    span = np.array([max(region.limits[d][1] - region.limits[d][0], 1e-12) for d in dims])
    # Only the columns needed: the states and labels, and what replays a release (its
    # perturbation, its own size), if the store holds them.
    first = store.records(name)[0]
    held = set(store.read_chunk(name, first.index).column_names)
    extras = [c for c in (*PERTURBATION, EXTENT) if c in held]
    table = store.read(name, [*PARAMETERS, "label", *extras])
    X = np.column_stack([table.column(d).to_numpy() for d in dims])
    y = table.column("label").to_numpy()
    sized = None
    if EXTENT in held:
        # Each release of a continuous run has its own size: a large die's pose is judged
        # by releases of about its size, not by a small die's labels at the same pose.
        extent = table.column(EXTENT).to_numpy()
        target = run.world.geometry(run.experiment.object, size).largest_extent
        sized = (extent, target, max(float(extent.max() - extent.min()), 1e-12))
    nearest = nearest_labels(X, point, span, NEIGHBOURS, sized)
    successes = int(np.sum(y[nearest] == 1))
    radius = {d: float(np.max(np.abs(X[nearest, j] - point[j]))) for j, d in enumerate(dims)}
    shares = [radius[d] / s for d, s in zip(dims, span)]
    if sized is not None:
        extent, target, extent_span = sized
        radius["extent"] = float(np.max(np.abs(extent[nearest] - target)))
        shares.append(radius["extent"] / extent_span)
    replayed = nearest[:REPLAYED]
    states = np.column_stack([table.column(p).to_numpy()[replayed] for p in PARAMETERS])
    perturbed = [c for c in PERTURBATION if c in held]
    perturbation = (np.column_stack([table.column(c).to_numpy()[replayed] for c in PERTURBATION])
                    if len(perturbed) == len(PERTURBATION) else None)
    extents = table.column(EXTENT).to_numpy()[replayed] if EXTENT in held else None
    today = label_states(config, name if name in SIZES else "middle", states,
                         perturbation=perturbation, extents=extents).labels
    differ = int(np.sum(today != y[replayed]))
    reach = max(shares)
    return LocalRate(len(nearest), successes, wilson(successes, len(nearest)), name, radius,
                     len(replayed), differ, float(reach))


def _region_model(scene: dict, path) -> Uncertainty | None:
    """The uncertainty model the region was learned under (None: nominal); one held to
    the physical ranges of every model (``InputError`` naming the document)."""
    block = scene.get("uncertainty") if scene else None
    if not block:
        return None
    try:
        return Uncertainty.from_dict(block)
    except SbaesValueError as exc:
        raise InputError(str(exc), path=path, key="scene.uncertainty") from None


def _frame(run: Run, size: str | float):
    """World pose <-> the region's parameters for the object at ``size``."""
    frame = run.frame
    geometry = run.world.geometry(run.experiment.object, size)

    def to_frame(release: Release) -> Release:
        return Release(*frame.from_world(np.array([release.as_tuple()]), geometry)[0])

    def to_world(params: Release) -> Release:
        return Release(*frame.to_world(np.array([params.as_tuple()]), geometry)[0])
    return to_frame, to_world


def predict(run: Run, release: Release, size: str | float,
            region_name: str = "all") -> Prediction:
    """The simulated outcome of one release and whether it lies in the safe region.

    Nothing is written: ``run`` may be opened read-only (someone else's run)."""
    outcome = simulate_outcome(run, release, size)
    file = ExportedRegions.load(run)
    to_frame, _ = _frame(run, size)
    check = None if file is None else check_region(file, region_name, to_frame(release))
    return Prediction(run.name, outcome, check, no_region_hint(run) if file is None else None)


def diagnose(run: Run, release: Release, size: str | float, *,
             observed: Sequence[str] = (), region_name: str = "all",
             trials: int = DEFAULT_TRIALS, seed: int = 0) -> Diagnosis:
    """Explain a failed release by the safe region and propose repaired ones.

    Parameters
    ----------
    release, size:
        The release that failed and the object's size (category or edge in metres).
    run:
        The run with ``safe_region.json`` (and ``description.lp``); nothing is written
        into it.
    observed:
        Atoms the robot observed after the failure, checked against the expectation.
    region_name:
        Which learned region to hold the release against; ``all`` (the
        intersection) is the one exported to the planner.
    trials:
        Jittered simulations per success-rate estimate.
    """
    outcome = simulate_outcome(run, release, size)
    file = ExportedRegions.load(run)
    # The copies face what the region was learned under: its uncertainty model, if any.
    config = label_config(run, None if file is None else _region_model(file.scene, file.path))
    rng = np.random.default_rng(seed)
    given = estimate(config, size, release, trials, rng)
    if file is None:
        return Diagnosis(run.name, outcome, tuple(observed), None, given, (), (),
                         no_region_hint(run, learn_option=True))
    # The region speaks the experiment's frame; the robot, and every printed pose, the world's.
    to_frame, to_world = _frame(run, size)
    params = to_frame(release)
    check = check_region(file, region_name, params)
    region = file.regions[region_name]
    threshold = file.threshold
    local = local_rate(run, params, size, region, config) if check.inside else None
    candidates: list[tuple[str, Release, int]] = []
    if region.is_empty():
        hint = f"the learned {region_name} region is empty: no release is safe enough"
    else:
        hint = None
        if check.inside:
            candidates.append(("as_given", release, containing_box(region, params)))
        else:
            # A box is kept because its releases succeed on average, so the success
            # can fall towards a face (on the slope: with the height). If a margin
            # inside is not enough, the same parameters, and only those, go deeper:
            # to the box's middle, then a margin inside its far face.
            for depth in ALONG:
                moved, box = repair_nearest(region, params, check, depth)
                candidates.append((depth, to_world(moved), box))
        best = safest(region, params)
        if best is not None and best[1] >= 0:
            candidates.append(("safest", to_world(best[0]), best[1]))
    suggestions: list[Suggestion] = []
    for kind, moved, box in candidates:
        if kind in ALONG[1:] and (suggestions[-1].estimate.rate >= threshold
                                  or moved == suggestions[-1].release):
            continue                          # shallower was enough, or it is the same release
        changed = tuple(p for p in PARAMETERS if abs(getattr(moved, p) - getattr(release, p)) > _TOL)
        est = given if kind == "as_given" else estimate(config, size, moved, trials, rng)
        suggestions.append(Suggestion(kind, moved, box, changed, est))
    diagnosis = Diagnosis(run.name, outcome, tuple(observed), check, given,
                          tuple(suggestions), (), hint, threshold,
                          world_changes(run, file.scene), local)
    chosen = diagnosis.suggestion
    if chosen is None:
        return diagnosis
    return dataclasses.replace(diagnosis, facts=file.facts(region_name, chosen.box))
