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
from pathlib import Path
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
from sbaes.diagnosis.results import Diagnosis, Estimate, Outcome, Prediction, Suggestion
from sbaes.diagnosis.world import world_changes
from sbaes.learn.validation import wilson
from sbaes.model.constants import PARAMETERS
from sbaes.model.experiment import Release
from sbaes.model.frame import frame_of
from sbaes.model.setup import Setup
from sbaes.model.streams import DIAGNOSIS_STREAM
from sbaes.model.uncertainty import Uncertainty
from sbaes.labeller import LabelConfig, label_states, perturbations_for
from sbaes.sim.example import simulate_release
from sbaes.stages.describe import Description, describe, read_description, sentences
from sbaes.stages.limits import postcondition

DEFAULT_TRIALS = 200
LEARN_HINT = "sbaes run {simulation} --samples 60000"


def expected_end(setup: Setup, run_dir: Path) -> tuple[str, ...]:
    """The example's end sentence: from the run directory, else by simulating the example.

    Nothing is written: diagnosing must not change a run someone else made."""
    path = run_dir / "description.lp"
    if path.exists():
        return read_description(path)[1]
    return describe(setup).end


def _rpy(q: Sequence[float]) -> tuple[float, float, float]:
    """Euler angles of a quaternion (x, y, z, w), pybullet's convention."""
    x, y, z, w = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def simulate_outcome(setup: Setup, release: Release, size: str | float,
                     end_atoms: Sequence[str]) -> Outcome:
    """Re-simulate one release and abstract its end state."""
    post = postcondition(setup, Description(setup.experiment.name, (), tuple(end_atoms)))
    tr = simulate_release(setup, release, size)
    end = sentences({"end": tr.end}, setup.world.physics)["end"]
    body = tr.end.body(setup.experiment.object)
    return Outcome(release, size, tr.status, tr.settle_time, tuple(body.position),
                   _rpy(body.orientation), tuple(end), post.required, post.forbidden)


def no_region_hint(setup: Setup, run_dir: Path, learn_option: bool = False) -> str:
    """How to get a region; ``learn_option`` for ``diagnose``, which has ``--learn``."""
    return (f"no learned safe region in {run_dir}; make one with '"
            + LEARN_HINT.format(simulation=setup.experiment.name)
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


def label_config(setup: Setup, end_atoms: Sequence[str],
                 uncertainty: Uncertainty | None = None) -> LabelConfig:
    return LabelConfig(simulation=str(Path(setup.experiment.source).resolve()),
                       end_atoms=tuple(end_atoms), uncertainty=uncertainty)


def _region_model(scene: dict) -> Uncertainty | None:
    """The uncertainty model the region was learned under (None: nominal)."""
    block = scene.get("uncertainty") if scene else None
    return Uncertainty.from_dict(block) if block else None


def _frame(setup: Setup, size: str | float):
    """World pose <-> the region's parameters for the object at ``size``."""
    exp = setup.experiment
    frame = frame_of(setup.world, exp.target, exp.frame)
    geometry = setup.world.geometry(exp.object, size)

    def to_frame(release: Release) -> Release:
        return Release(*frame.from_world(np.array([release.as_tuple()]), geometry)[0])

    def to_world(params: Release) -> Release:
        return Release(*frame.to_world(np.array([params.as_tuple()]), geometry)[0])
    return to_frame, to_world


def predict(setup: Setup, release: Release, size: str | float, run_dir: Path,
            region_name: str = "all") -> Prediction:
    """The simulated outcome of one release and whether it lies in the safe region."""
    end_atoms = expected_end(setup, run_dir)
    outcome = simulate_outcome(setup, release, size, end_atoms)
    file = ExportedRegions.load(setup, run_dir)
    to_frame, _ = _frame(setup, size)
    check = None if file is None else check_region(file, region_name, to_frame(release))
    return Prediction(setup.experiment.name, outcome, check,
                      no_region_hint(setup, run_dir) if file is None else None)


def diagnose(setup: Setup, release: Release, size: str | float, run_dir: Path, *,
             observed: Sequence[str] = (), region_name: str = "all",
             trials: int = DEFAULT_TRIALS, seed: int = 0) -> Diagnosis:
    """Explain a failed release by the safe region and propose repaired ones.

    Parameters
    ----------
    release, size:
        The release that failed and the object's size (category or edge in metres).
    run_dir:
        Where ``safe_region.json`` (and ``description.lp``) are.
    observed:
        Atoms the robot observed after the failure, checked against the expectation.
    region_name:
        Which learned region to hold the release against; ``all`` (the
        intersection) is the one exported to the planner.
    trials:
        Jittered simulations per success-rate estimate.
    """
    end_atoms = expected_end(setup, run_dir)
    outcome = simulate_outcome(setup, release, size, end_atoms)
    file = ExportedRegions.load(setup, run_dir)
    # The copies face what the region was learned under: its uncertainty model, if any.
    config = label_config(setup, end_atoms, None if file is None else _region_model(file.scene))
    rng = np.random.default_rng(seed)
    given = estimate(config, size, release, trials, rng)
    if file is None:
        return Diagnosis(setup.experiment.name, outcome, tuple(observed), None, given, (), (),
                         no_region_hint(setup, run_dir, learn_option=True))
    # The region speaks the experiment's frame; the robot, and every printed pose, the world's.
    to_frame, to_world = _frame(setup, size)
    params = to_frame(release)
    check = check_region(file, region_name, params)
    region = file.regions[region_name]
    threshold = file.threshold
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
    diagnosis = Diagnosis(setup.experiment.name, outcome, tuple(observed), check, given,
                          tuple(suggestions), (), hint, threshold,
                          world_changes(setup, file.scene))
    chosen = diagnosis.suggestion
    if chosen is None:
        return diagnosis
    return dataclasses.replace(diagnosis, facts=file.facts(region_name, chosen.box))
