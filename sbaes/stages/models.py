"""A run keeps a copy of every model file it simulates (``models/`` in the run directory).

The scene block of safe_region.json names each model by its content hash and its
path relative to the run, so a third party re-simulates the region from the run
directory alone: the model's own files (``sbaes.io.model_files.copy_model``) and the
convex collision pieces sbaes made of them, and the URDF of every static scene body
loaded from one (a tray).  Runs of primitive objects in box scenes copy nothing.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

from sbaes.errors import InputError
from sbaes.io.files import atomic_write
from sbaes.io.model_files import copy_model
from sbaes.model.setup import Setup
from sbaes.model.world import body_file


def mesh_objects(setup: Setup) -> list:
    """The mesh shapes of the released object and the clutter, each once."""
    world, exp = setup.world, setup.experiment
    names = [exp.object, *(c.object for c in exp.clutter)]
    shapes = {}
    for name in names:
        mesh = getattr(world.objects[name].geometry, "mesh", None)
        if mesh is not None:
            shapes[mesh.collision_sha256] = mesh
    return list(shapes.values())


def keep_models(setup: Setup, run_dir: str | Path) -> None:
    """Copy the models of ``setup`` into ``run_dir`` (atomically; what is there and right
    is left alone)."""
    run_dir = Path(run_dir)
    for mesh in mesh_objects(setup):
        copy_model(mesh.source, run_dir)
        _copy_collision(mesh, run_dir)
    for name in setup.experiment.scene:
        body = body_file(setup.world.body(name))
        if body is not None:
            copy_model(body.model, run_dir)


def _copy_collision(mesh, run_dir: Path) -> None:
    target = run_dir / mesh.collision_run_path
    root = os.path.realpath(run_dir)
    if os.path.commonpath([root, os.path.realpath(target)]) != root:
        raise InputError(f"{target} leads outside the run directory {run_dir}; remove the link",
                         path=target)
    if target.is_file() and not target.is_symlink() and \
            hashlib.sha256(target.read_bytes()).hexdigest() == mesh.collision_sha256:
        return
    data = Path(mesh.collision_file).read_bytes()
    if hashlib.sha256(data).hexdigest() != mesh.collision_sha256:
        raise InputError("the cached collision pieces changed; delete the file and run again",
                         path=mesh.collision_file)
    atomic_write(target, data)
