"""A region's promise is an average over each box: a release inside it, in a part that
fails more often, is a weak spot of the region, not a changed world; a world that really
changed is still told apart, by simulating the run's own releases near it again."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from hostile._edit import edit

from sbaes.diagnosis import diagnose, diagnosis_text
from sbaes.io.experiments import load_setup
from sbaes.model.experiment import Release
from sbaes.sim.engine import EngineSettings
from sbaes.sim.scene_spec import scene_block
from sbaes.stages import Run, label_step
from support.documents import region_document

pytestmark = pytest.mark.slow

# The box reaches the table's edge (at x = -0.3 m), where a tumbling die falls off often.
EDGE_BOX = {"x": [-0.29, 0.29], "y": [-0.25, 0.25]}
TILTED_AT_EDGE = Release(-0.28, 0.05, 0.95, 1.0, 0.5, 0.0)


@pytest.fixture(scope="module")
def labelled(setups, tmp_path_factory):
    """A small real run of die_on_table whose region is a hand-made box up to the edge."""
    setup = setups["die_on_table"]
    run_dir = tmp_path_factory.mktemp("weak")
    run = Run(setup, run_dir)
    label_step(run, budget=1200, seed=1, workers=2, progress=False)
    doc = region_document(boxes=(EDGE_BOX,))
    doc["scene"] = scene_block(setup, run.frame, {"required": [], "forbidden": []},
                               EngineSettings(), {})
    (run_dir / "safe_region.json").write_text(json.dumps(doc))
    return setup, run_dir


def test_a_release_in_the_weak_edge_strip_is_a_weak_spot_not_a_changed_world(labelled):
    setup, run_dir = labelled
    d = diagnose(Run(setup, run_dir, writable=False), TILTED_AT_EDGE, "large", trials=40)
    assert d.region.inside
    assert d.local is not None and d.local.n == 200 and d.local.relabelled == 0
    assert d.local.wilson95[1] < d.threshold          # the run's own labels fail here
    # 1,200 releases per size: the nearest 200 lie more than a tenth of the span away, too
    # far to speak for the pose; the copies (failing too) make it a weak spot all the same
    assert d.local.reach > 0.1 and not d.local.near
    assert d.given.wilson95[1] < d.threshold
    assert d.verdict == "weak_spot" and d.world_reasons == ()
    text = diagnosis_text(d)
    assert "weak spot" in text and "average over its box" in text
    assert d.to_json()["local"]["sample_set"] == "large"


def test_releases_drawn_from_the_weak_strip_never_say_changed_world(labelled):
    setup, run_dir = labelled
    run = Run(setup, run_dir, writable=False)
    rng = np.random.default_rng(3)
    verdicts = []
    for _ in range(6):
        release = Release(rng.uniform(-0.29, -0.26), rng.uniform(-0.2, 0.2),
                          rng.uniform(0.76, 1.0), *rng.uniform(-1.5, 1.5, 3))
        verdicts.append(diagnose(run, release, "large", trials=20).verdict)
    assert "changed_world" not in verdicts and "weak_spot" in verdicts


@pytest.mark.parametrize("old, new, changed, shift", [
    ("lateral_friction: 0.5          # lacquered wood", "lateral_friction: 0.02",
     "lateral_friction", 0.0),
    # moved by 0.2 m: the same place on the table, now 0.2 m further along x in the world
    ("top_centre: [0.0, 0.0, 0.74]   # the paper's", "top_centre: [0.2, 0.0, 0.74]   #",
     "position", 0.2),
])
def test_a_slippery_or_moved_table_is_still_a_changed_world(labelled, project_copy, old, new,
                                                             changed, shift):
    setup, run_dir = labelled
    edit(project_copy / "domain" / "surfaces.yaml", old, new)
    today = load_setup(project_copy / "simulations" / "die_on_table.yaml")
    release = dataclasses.replace(TILTED_AT_EDGE, x=TILTED_AT_EDGE.x + shift)
    d = diagnose(Run(today, run_dir, writable=False), release, "large", trials=40)
    assert d.verdict == "changed_world"
    assert any(changed in r for r in d.world_reasons), d.world_reasons
    if changed == "lateral_friction":     # the releases near it, simulated again, say so too
        assert any("otherwise than they were labelled" in r for r in d.world_reasons)
