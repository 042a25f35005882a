"""SBAES step 5 for planners: the run's safe region as ASP facts and PDDL files."""
from __future__ import annotations

from pathlib import Path

import dataclasses

import numpy as np

from sbaes.errors import InputError
from sbaes.io.safe_region import SafeRegionDocument, load_safe_region
from sbaes.model.constants import PARAMETERS
from sbaes.model.frame import frame_of
from sbaes.model.setup import Setup
from sbaes.planning import ExportResult, QuantisedRegion, SafeRelease, export_release
from sbaes.planning.world_form import world_region


def load_run_region(setup: Setup, run_dir: str | Path) -> SafeRegionDocument:
    """The run's safe_region.json; refuses one learned for another experiment."""
    from sbaes.stages.identity import claim_run
    claim_run(setup, run_dir, create=False)
    path = Path(run_dir) / "safe_region.json"
    document = load_safe_region(path)
    if document.experiment != setup.experiment.name:
        raise InputError(f"belongs to experiment {document.experiment!r}, not "
                         f"{setup.experiment.name!r}", path=path, key="experiment")
    # A target-frame region moves with its target, so only the frame's name must agree.
    if document.frame.name != setup.experiment.frame:
        raise InputError(f"was learned in the {document.frame.name} frame, but "
                         f"{setup.experiment.source} now uses the {setup.experiment.frame} "
                         "frame; learn it again", path=path, key="frame")
    return document


def reference_pose(setup: Setup) -> dict[str, float]:
    """The example release in the experiment's frame (its YAML gives it as a world pose)."""
    exp = setup.experiment
    frame = frame_of(setup.world, exp.target, exp.frame)
    params = frame.from_world(np.array([exp.release.as_tuple()]),
                              setup.world.geometry(exp.object, exp.size))[0]
    return dict(zip(PARAMETERS, (float(v) for v in params)))


def load_release(setup: Setup, run_dir: str | Path) -> SafeRelease:
    """The run's safe region, quantised, with the example release as reference pose.

    A target-frame region also gets, per size category, its world-frame form
    ``<size>_world`` for the object at that size (``sbaes.planning.world_form``)."""
    document = load_run_region(setup, run_dir)
    release = SafeRelease.from_document(document, setup.operator, reference_pose(setup))
    if document.frame.is_world:
        return release
    exp = setup.experiment
    frame = frame_of(setup.world, exp.target, exp.frame)   # the target where it stands now
    regions = dict(release.regions)
    for size, geometry in setup.world.sizes(exp.object).items():
        regions[f"{size}_world"] = QuantisedRegion.from_region(
            world_region(document.all, frame, geometry), document.parameters)
    return dataclasses.replace(release, regions=regions, frame=frame)


def export_step(setup: Setup, run_dir: str | Path, **options) -> ExportResult:
    """Write every planner-facing file of the run's safe region into the run directory."""
    return export_release(load_release(setup, run_dir), run_dir, **options)
