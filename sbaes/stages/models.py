"""The run keeps a copy of every model file it used, so that safe_region.json's scene block
(which names each by run-relative path and content hash) re-simulates from the run alone."""
from __future__ import annotations

from pathlib import Path

from sbaes.io.model_files import copy_model
from sbaes.model.setup import Setup
from sbaes.model.world import body_file


def keep_models(setup: Setup, run_dir: str | Path) -> list[str]:
    """Copy the URDF files of the experiment's scene bodies into ``run_dir``; their
    run-relative paths."""
    world = setup.world
    kept = []
    for name in setup.experiment.scene:
        model = body_file(world.body(name))
        if model is not None:
            kept.append(copy_model(model.model, run_dir))
    return kept
