"""bench/fidelity.py: it measures the engine that labels the training releases, and with
--json its JSON document is the only thing on stdout."""
from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sbaes.logic.postconditions import required_end_atoms
from sbaes.labeller import LabelConfig, label_states
from sbaes.stages.describe import describe

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location("fidelity", ROOT / "bench" / "fidelity.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["fidelity"] = module              # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_fidelity_json_is_the_only_output_and_counts_every_release():
    out = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "fidelity.py"), "--releases", "8", "--drops", "2",
         "--sizes", "middle", "--steps", "1000,2000", "--steps-only", "--json", "--quiet",
         "--processes", "1"],
        capture_output=True, text=True, timeout=300, cwd=ROOT, check=True)
    doc = json.loads(out.stdout)                      # nothing but the document
    assert doc["summary"] in out.stderr
    size = doc["sizes"]["middle"]
    assert sorted(r["rate"] for r in size["variants"].values()) == [1000, 2000]
    row = size["variants"][size["reference"]]
    assert row["agree_all"] == 100.0 and 0 <= row["success"] <= 100
    assert size["simulated_releases"] <= doc["releases"]


def test_at_the_chosen_settings_the_bench_labels_as_the_labeller_does():
    """The success rates it reports are those of the labels a training run stores."""
    fidelity = _bench()
    setup, _ = fidelity._context("die_on_table")
    phys, middle = setup.world.physics, setup.world.sizes("die")["middle"]
    chosen = fidelity.Variant("middle", round(1 / phys.time_step(middle)), phys.collision_margin,
                              phys.solver_iterations)
    releases = fidelity.releases(setup, 40, 7, middle.half_extents[2])
    rows = fidelity._success_chunk(fidelity.Task("success", chosen, 0, len(releases),
                                                 "die_on_table", releases=releases))
    config = LabelConfig(simulation=str(setup.experiment.source),
                         end_atoms=required_end_atoms(setup.experiment, describe(setup).end))
    labelled = label_states(config, "middle", releases, world=True)
    assert [r.index for r in rows] == list(range(len(releases)))
    assert [r.success for r in rows] == list(labelled.labels == 1)
    assert [r.status for r in rows] == labelled.result.status
    assert np.array_equal([r.settle_time for r in rows], labelled.result.settle_time)
    successes = sum(r.success for r in rows)
    assert 0 < successes < len(rows)                  # a mix: the comparison can tell
    # Below the top means through it: no release at the chosen step ends there.
    assert not any(r.below_top for r in rows)
