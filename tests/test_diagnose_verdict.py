"""diagnose tells a failure outside the region from bad luck and from a changed world inside it."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from sbaes.diagnosis import diagnose, diagnosis_text
from sbaes.model.experiment import Release
from sbaes.model.region import Region
from sbaes.sim.engine import EngineSettings
from sbaes.sim.scene_spec import scene_block
from sbaes.stages import Run
from support.documents import document, region_document, write_run
from support.frames import experiment_frame

INSIDE = Release(0.0, 0.0, 0.8)
OUTSIDE = Release(0.35, 0.0, 0.8)


@pytest.fixture()
def run(setups, tmp_path):
    doc = region_document()
    setup = setups["die_on_table"]
    doc["scene"] = json.loads(json.dumps(scene_block(
        setup, experiment_frame(setup), {"required": ["on(die,table)"], "forbidden": []},
        EngineSettings(), {})))
    return write_run(tmp_path / "run", doc)


def _changed_table(setup):
    table = setup.world.surfaces["table"]
    slippery = dataclasses.replace(table, material=dataclasses.replace(table.material,
                                                                        lateral_friction=0.05))
    world = dataclasses.replace(setup.world, surfaces={**setup.world.surfaces, "table": slippery})
    return dataclasses.replace(setup, world=world)


def test_outside_the_region_says_so(setups, run):
    d = diagnose(Run(setups["die_on_table"], run, writable=False), OUTSIDE, "middle", trials=40)
    assert d.verdict == "outside_region" and d.world_reasons == ()
    assert "outside the safe region" in diagnosis_text(d)
    assert d.to_json()["verdict"] == "outside_region"


def test_inside_the_region_in_the_same_world_is_bad_luck(setups, run):
    d = diagnose(Run(setups["die_on_table"], run, writable=False), INSIDE, "middle", trials=40,
                 observed=("on_floor(die)",))
    assert d.region.inside and not d.reproduced
    # the robot saw the die on the floor, which this release never does in simulation:
    assert d.verdict == "changed_world"
    plain = diagnose(Run(setups["die_on_table"], run, writable=False), INSIDE, "middle", trials=40)
    assert plain.verdict == "bad_luck" and plain.world_reasons == ()
    assert "bad luck" in diagnosis_text(plain)


def test_inside_the_region_in_another_world_is_a_changed_world(setups, run):
    d = diagnose(Run(_changed_table(setups["die_on_table"]), run, writable=False), INSIDE, "middle", trials=40)
    assert d.verdict == "changed_world"
    assert any("table" in r and "lateral_friction" in r for r in d.world_reasons)
    assert "changed_world" == d.to_json()["verdict"] and d.to_json()["world_reasons"]
    assert "re-learn" in diagnosis_text(d)


def test_the_box_named_is_the_one_fewest_parameters_reach():
    limits = {p: (-1.0, 1.0) for p in ("x", "y", "z", "roll", "pitch", "yaw")}
    region = Region.from_dict({"dims": ["x", "y"], "boxes": [
        {"x": [0.0, 0.5], "y": [0.0, 0.5]},        # geometrically nearer, needs x and y
        {"x": [-1.0, -0.8], "y": [-0.05, 0.05]}]}, limits)
    nearest = region.distance(np.array([-0.1, -0.03, 0, 0, 0, 0]), fewest_changes=True)
    assert nearest.box == 1 and sum(v != 0 for v in nearest.shift.values()) == 1
    assert nearest.shift["x"] == pytest.approx(-0.7)
    assert region.distance(np.array([-0.1, -0.03, 0, 0, 0, 0])).box == 0   # the nearer one


INCLINED_LIMITS = {"x": [-0.312, 0.312], "y": [-0.4, 0.4], "z": [0.6, 1.256],
                   "roll": [0.515, 0.715], "pitch": [0.424, 0.624], "yaw": [0.855, 1.055]}


def _slope_run(tmp_path, box):
    """A run holding one inclined-table region over (x, y, z): ``box``."""
    doc = document("die_on_inclined_table", "release_on", "die", "inclined_table",
                   INCLINED_LIMITS, (("x", "y", "z"), [box]), passed=False, n=0,
                   weights={"x": 0.16, "y": 0.06, "z": 0.23, "roll": 0.24, "pitch": 0.25,
                            "yaw": 0.07})
    return write_run(tmp_path / "run", doc)


def test_a_margin_inside_a_box_on_the_slope_is_not_enough_the_middle_is(setups, tmp_path):
    """The box (as FIND-HIST learns them on the 45 degree slope) reaches below the slope
    at its low x: a die 1 cm above the box's floor there starts inside the incline.
    The margin repair fails its copies, so z alone goes to the middle of the box."""
    box = {"x": [-0.104, 0.104], "y": [-0.133, 0.133], "z": [0.819, 1.256]}
    run = _slope_run(tmp_path, box)
    example = setups["die_on_inclined_table"].experiment.release
    release = dataclasses.replace(example, x=-0.10, z=0.70)        # inside the slope
    d = diagnose(Run(setups["die_on_inclined_table"], run, writable=False), release, "small", trials=40)
    assert d.verdict == "outside_region" and d.reproduced
    assert [v.parameter for v in d.region.violations] == ["z"]
    kinds = [s.kind for s in d.suggestions]
    assert kinds == ["nearest", "middle", "safest"]
    nearest, middle = d.suggestions[0], d.suggestions[1]
    assert nearest.release.z == pytest.approx(0.829)               # 1 cm above the floor
    assert nearest.estimate.rate < d.threshold
    assert middle.changed == ("z",) and middle.release.z == pytest.approx((0.819 + 1.256) / 2)
    assert middle.estimate.rate >= d.threshold
    assert d.suggestion is middle                 # the smallest change that is good enough
    assert d.to_json()["suggestion"]["kind"] == "middle"
    assert "middle" in diagnosis_text(d)


def test_the_middle_is_not_tried_when_the_margin_is_enough(setups, run):
    d = diagnose(Run(setups["die_on_table"], run, writable=False), OUTSIDE, "middle", trials=40)
    assert [s.kind for s in d.suggestions] == ["nearest", "safest"]
    assert d.suggestion.kind == "nearest"


def test_the_repair_goes_on_to_the_far_face_when_the_middle_is_not_enough(setups, tmp_path):
    """A box whose releases succeed only near its top (a made-up one: below 0.85 m
    the die starts inside the slope at x = -0.1): z alone is repaired up to a
    margin inside the far face, x and the angles untouched."""
    box = {"x": [-0.104, -0.09], "y": [-0.133, 0.133], "z": [0.70, 0.87]}
    run = _slope_run(tmp_path, box)
    example = setups["die_on_inclined_table"].experiment.release
    release = dataclasses.replace(example, x=-0.10, z=0.65)
    d = diagnose(Run(setups["die_on_inclined_table"], run, writable=False), release, "small", trials=40)
    assert [s.kind for s in d.suggestions] == ["nearest", "middle", "far", "safest"]
    nearest, middle, far = d.suggestions[:3]
    assert (nearest.release.z, middle.release.z, far.release.z) == pytest.approx((0.71, 0.785, 0.86))
    assert nearest.estimate.rate < d.threshold and middle.estimate.rate < d.threshold
    assert far.changed == ("z",) and far.estimate.rate >= d.threshold
    assert d.suggestion is far
