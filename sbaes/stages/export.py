"""SBAES step 5 for planners: the run's safe region as ASP facts and PDDL files."""
from __future__ import annotations

from pathlib import Path

from sbaes.errors import InputError
from sbaes.io.safe_region import SafeRegionDocument, load_safe_region
from sbaes.model.setup import Setup
from sbaes.planning import ExportResult, SafeRelease, export_release


def load_run_region(setup: Setup, run_dir: str | Path) -> SafeRegionDocument:
    """The run's safe_region.json; refuses one learned for another experiment."""
    from sbaes.stages.identity import claim_run
    claim_run(setup, run_dir, create=False)
    path = Path(run_dir) / "safe_region.json"
    document = load_safe_region(path)
    if document.experiment != setup.experiment.name:
        raise InputError(f"belongs to experiment {document.experiment!r}, not "
                         f"{setup.experiment.name!r}", path=path, key="experiment")
    return document


def load_release(setup: Setup, run_dir: str | Path) -> SafeRelease:
    """The run's safe region, quantised, with the example release as reference pose."""
    return SafeRelease.from_document(load_run_region(setup, run_dir), setup.operator,
                                     setup.experiment.release.as_dict())


def export_step(setup: Setup, run_dir: str | Path, **options) -> ExportResult:
    """Write every planner-facing file of the run's safe region into the run directory."""
    return export_release(load_release(setup, run_dir), run_dir, **options)
