"""SBAES step 5 for planners: the run's safe region as ASP facts and PDDL files."""
from __future__ import annotations

import dataclasses

import numpy as np

from sbaes.model.constants import PARAMETERS
from sbaes.planning import ExportResult, QuantisedRegion, SafeRelease, export_release
from sbaes.planning.world_form import world_region
from sbaes.stages.run import Run


def reference_pose(run: Run) -> dict[str, float]:
    """The example release in the experiment's frame (its YAML gives it as a world pose)."""
    exp = run.experiment
    params = run.frame.from_world(np.array([exp.release.as_tuple()]),
                                  run.world.geometry(exp.object, exp.size))[0]
    return dict(zip(PARAMETERS, (float(v) for v in params)))


def load_release(run: Run) -> SafeRelease:
    """The run's safe region, quantised, with the example release as reference pose.

    A target-frame region also gets, per size category, its world-frame form
    ``<size>_world`` for the object at that size (``sbaes.planning.world_form``), at
    the target where it stands now."""
    document = run.region()
    release = SafeRelease.from_document(document, run.setup.operator, reference_pose(run))
    if document.frame.is_world:
        return release
    regions = dict(release.regions)
    for size, geometry in run.world.sizes(run.experiment.object).items():
        regions[f"{size}_world"] = QuantisedRegion.from_region(
            world_region(document.all, run.frame, geometry), document.parameters)
    return dataclasses.replace(release, regions=regions, frame=run.frame)


def export_step(run: Run, **options) -> ExportResult:
    """Write every planner-facing file of the run's safe region into the run directory."""
    return export_release(load_release(run), run.dir, **options)
