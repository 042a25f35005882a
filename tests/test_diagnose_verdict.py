"""diagnose tells a failure outside the region from bad luck and from a changed world inside it."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from sbaes.diagnosis import diagnose, diagnosis_text
from sbaes.diagnosis.repair import fewest_changes
from sbaes.model.experiment import Release
from sbaes.model.region import Region
from sbaes.sim.engine import EngineSettings
from sbaes.sim.scene_spec import scene_block
from support.documents import region_document, write_run

INSIDE = Release(0.0, 0.0, 0.8)
OUTSIDE = Release(0.35, 0.0, 0.8)


@pytest.fixture()
def run(setups, tmp_path):
    doc = region_document()
    doc["scene"] = json.loads(json.dumps(scene_block(
        setups["die_on_table"], {"required": ["on(die,table)"], "forbidden": []},
        EngineSettings(), {})))
    return write_run(tmp_path / "run", doc)


def _changed_table(setup):
    table = setup.world.surfaces["table"]
    slippery = dataclasses.replace(table, material=dataclasses.replace(table.material,
                                                                        lateral_friction=0.05))
    world = dataclasses.replace(setup.world, surfaces={**setup.world.surfaces, "table": slippery})
    return dataclasses.replace(setup, world=world)


def test_outside_the_region_says_so(setups, run):
    d = diagnose(setups["die_on_table"], OUTSIDE, "middle", run, trials=40)
    assert d.verdict == "outside_region" and d.world_reasons == ()
    assert "outside the safe region" in diagnosis_text(d)
    assert d.to_json()["verdict"] == "outside_region"


def test_inside_the_region_in_the_same_world_is_bad_luck(setups, run):
    d = diagnose(setups["die_on_table"], INSIDE, "middle", run, trials=40,
                 observed=("on_floor(die)",))
    assert d.region.inside and not d.reproduced
    # the robot saw the die on the floor, which this release never does in simulation:
    assert d.verdict == "changed_world"
    plain = diagnose(setups["die_on_table"], INSIDE, "middle", run, trials=40)
    assert plain.verdict == "bad_luck" and plain.world_reasons == ()
    assert "bad luck" in diagnosis_text(plain)


def test_inside_the_region_in_another_world_is_a_changed_world(setups, run):
    d = diagnose(_changed_table(setups["die_on_table"]), INSIDE, "middle", run, trials=40)
    assert d.verdict == "changed_world"
    assert any("table" in r and "lateral_friction" in r for r in d.world_reasons)
    assert "changed_world" == d.to_json()["verdict"] and d.to_json()["world_reasons"]
    assert "re-learn" in diagnosis_text(d)


def test_the_box_named_is_the_one_fewest_parameters_reach():
    limits = {p: (-1.0, 1.0) for p in ("x", "y", "z", "roll", "pitch", "yaw")}
    region = Region.from_dict({"dims": ["x", "y"], "boxes": [
        {"x": [0.0, 0.5], "y": [0.0, 0.5]},        # geometrically nearer, needs x and y
        {"x": [-1.0, -0.8], "y": [-0.05, 0.05]}]}, limits)
    box, shift, _ = fewest_changes(region, np.array([-0.1, -0.03, 0, 0, 0, 0]))
    assert box == 1 and np.count_nonzero(shift) == 1 and shift[0] == pytest.approx(-0.7)
