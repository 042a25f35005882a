"""A third party re-simulates a mesh object in a URDF container from the run directory alone.

A small mug_into_tray run is made; its directory is copied elsewhere and the
original deleted.  From the copy, with plain pybullet and the scene block of its
safe_region.json (``support/resimulate.py``: no sbaes), the tray is loaded from
the URDF the run kept and the mug from the collision pieces it kept, both named by
run-relative path and checked by their sha256; the releases come out as sbaes
labels them.
"""
from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sbaes.io.experiments import load_setup
from sbaes.labeller import LabelConfig, label_states
from sbaes.logic.postconditions import required_end_atoms
from sbaes.sim.engine import EngineSettings
from sbaes.stages.describe import describe

from support import resimulate

SIZES = ("small", "middle", "large")
PER_SIZE = 12


def _sbaes(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sbaes", *argv], capture_output=True,
                          text=True, timeout=600)


def _strings(value):
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for v in value.values():
            yield from _strings(v)
    elif isinstance(value, list):
        for v in value:
            yield from _strings(v)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.slow
def test_the_run_directory_alone_resimulates_the_mug_in_the_tray(tmp_path):
    run = tmp_path / "run"
    done = _sbaes("label", "mug_into_tray", "--samples", "30", "--workers", "1", "--run", str(run))
    assert done.returncode == 0, done.stderr
    done = _sbaes("learn", "mug_into_tray", "--validation-samples", "16", "--workers", "1",
                  "--run", str(run))
    assert done.returncode in (0, 1), done.stderr        # 1: a small run may not validate
    copy = tmp_path / "elsewhere"
    shutil.copytree(run, copy)
    shutil.rmtree(run)

    scene = json.loads((copy / "safe_region.json").read_text(encoding="utf-8"))["scene"]
    # Every model file the block names is in the copy, with the content it names; no path
    # leads out of the run directory.
    assert not any(s.startswith("/") for s in _strings(scene))
    tray = next(b for b in scene["bodies"] if b["name"] == "tray")
    mug = scene["object"]
    assert tray["shape"] == "urdf" and mug["shape"] == "mesh"
    main = next(r for r in tray["files"] if tray["file"].endswith("/" + r))
    folder = copy / tray["file"][:-len(main)]          # the model's own copy, by its digest
    for relative, digest in tray["files"].items():
        assert _sha256(folder / relative) == digest
    assert _sha256(copy / mug["model"]["collision"]["file"]) == mug["model"]["collision"]["sha256"]

    setup = load_setup("mug_into_tray")
    end = required_end_atoms(setup.experiment, describe(setup).end)
    config = LabelConfig(str(setup.experiment.source), end, EngineSettings(cells=1))
    limits = json.loads((copy / "safe_region.json").read_text(encoding="utf-8"))["limits_by_size"]
    rng = np.random.default_rng(5)
    pooled = []
    for size in SIZES:
        box = limits[size]
        states = np.column_stack([rng.uniform(*box[p], PER_SIZE)
                                  for p in ("x", "y", "z", "roll", "pitch", "yaw")])
        stored = label_states(config, size, states).labels
        again = resimulate.labels(scene, size, states, run_dir=copy)
        assert list(again) == list(stored), size
        pooled += list(stored)
    # Both outcomes occur: the agreement is not "everything succeeds".
    assert 0 < pooled.count(-1) < len(pooled)
