"""The Python API for planners: contains, the lower bound, certified draws, PDDLStream streams."""
from __future__ import annotations

import re

import numpy as np
import pytest

from sbaes.errors import InputError, SbaesValueError
from sbaes.model.frame import frame_of
from sbaes.planning.certified import CertifiedRegion
from sbaes.io.experiments import PROJECT_ROOT
from sbaes.labeller import LabelConfig, label_states
from sbaes.sim.engine import EngineSettings
from sbaes.sim.scene_spec import scene_block
from support.export import die_document, write_run
from support.frames import experiment_frame

CENTRE = {"x": 0.0, "y": 0.0, "z": 0.76, "roll": 0.0, "pitch": 0.0, "yaw": 0.0}


def _document(setup):
    doc = die_document()
    doc["scene"] = scene_block(setup, experiment_frame(setup),
                               {"required": ["on(die,table)"], "forbidden": []},
                               EngineSettings(), {})
    by_size = {s: {"n": 500, "success_rate": r, "wilson95": [lo, 1.0], "passed": True}
               for s, r, lo in (("small", 0.97, 0.95), ("middle", 0.99, 0.975),
                                ("large", 0.96, 0.94), ("0.0075", 0.98, 0.96))}
    doc["validation"] = {"all": {"n": 2000, "success_rate": 0.975, "wilson95": [0.968, 0.98],
                                 "passed": True, "by_size": by_size}}
    return doc


@pytest.fixture(scope="module")
def region(setups, tmp_path_factory):
    run = write_run(tmp_path_factory.mktemp("run") / "die_on_table", _document(setups["die_on_table"]))
    return CertifiedRegion.load(run / "safe_region.json")


def test_contains_asks_world_pose_and_size(region):
    assert region.contains(CENTRE, 0.01) is True
    assert region.contains(CENTRE, "small") and region.contains(CENTRE, 0.0123)
    assert region.contains({**CENTRE, "x": 0.3}, 0.01) is False          # past every box
    assert region.contains({**CENTRE, "z": 0.81}, 0.01) is False         # above every box
    assert region.contains(CENTRE, 0.02) is False                        # not graspable: no promise
    many = region.contains(np.array([[0, 0, 0.76, 0, 0, 0], [0.22, 0.05, 0.78, 0, 0, 0],
                                     [0.22, 0.15, 0.78, 0, 0, 0]]), "middle")
    assert many.tolist() == [True, True, False]


def test_lower_bound_is_the_validated_one_and_zero_outside(region):
    assert region.lower_bound(CENTRE, "middle") == 0.975
    assert region.lower_bound(CENTRE, region.extents["large"]) == 0.94
    assert region.lower_bound(CENTRE, 0.011) == 0.94        # between categories: the smallest
    assert region.lower_bound({**CENTRE, "x": 0.3}, "middle") == 0.0
    assert region.lower_bound(CENTRE, 0.02) == 0.0


def test_draws_are_certified_seeded_and_succeed_when_simulated(region, setups):
    poses = region.draw(0.01, 40, seed=3)
    assert poses.shape == (40, 6) and region.contains(poses, 0.01).all()
    assert np.array_equal(poses, region.draw(0.01, 40, seed=3))
    assert not np.array_equal(poses, region.draw(0.01, 40, seed=4))
    with pytest.raises(SbaesValueError, match="graspable"):
        region.draw(0.05, 1)
    setup = setups["die_on_table"]
    exp = setup.experiment
    # draws are world poses; the labeller takes the experiment's own (target-frame) parameters
    params = frame_of(setup.world, exp.target, exp.frame).from_world(
        poses[:20], setup.world.geometry("die", 0.01))
    labels = label_states(LabelConfig(simulation=exp.source, end_atoms=("on(die,table)", "at_rest(die)")),
                          0.01, params).labels
    assert np.mean(labels == 1) >= 0.9


def test_streams_follow_pddlstream_conventions(region):
    gen = region.stream_generator("middle", seed=1)("die", "table")
    outputs = [next(gen) for _ in range(5)]
    for batch in outputs:                           # a list of output tuples, one output: ?p
        assert isinstance(batch, list) and len(batch) == 1 and len(batch[0]) == 1
        pose = batch[0][0]
        assert isinstance(pose, tuple) and len(pose) == 6
        assert region.contains(np.array(pose), "middle")
    assert len({b[0][0] for b in outputs}) == 5
    test = region.stream_test("middle")
    assert test.p_success == region.lower_bound(CENTRE, "middle")
    assert test("die", "table", outputs[0][0][0]) is True
    assert test("die", "table", (0.3, 0.0, 0.76, 0.0, 0.0, 0.0)) is False
    with pytest.raises(SbaesValueError, match="pencil"):
        next(region.stream_generator("middle")("pencil", "table"))
    assert region.stream_test(0.05).p_success == 0.0


def test_bad_poses_and_files_are_refused(region, tmp_path):
    with pytest.raises(SbaesValueError, match="six"):
        region.contains([0.0, 0.0, 0.76], 0.01)
    with pytest.raises(SbaesValueError, match="missing"):
        region.contains({"x": 0.0}, 0.01)
    with pytest.raises(SbaesValueError, match="size"):
        region.contains(CENTRE, -1.0)
    (tmp_path / "safe_region.json").write_text("{not json")
    with pytest.raises(InputError, match="safe_region.json"):
        CertifiedRegion.load(tmp_path / "safe_region.json")


def test_the_documented_example_runs(setups, tmp_path, monkeypatch):
    text = (PROJECT_ROOT / "docs" / "planning.md").read_text(encoding="utf-8")
    block = re.search(r"```python certified\n(.*?)```", text, re.S).group(1)
    write_run(tmp_path / "runs" / "die_on_table", _document(setups["die_on_table"]))
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(block, "docs/planning.md", "exec"), scope)
    assert scope["region"].contains(scope["pose"], 0.01)
    assert scope["p"] == scope["region"].lower_bound(scope["pose"], 0.01) > 0.9


def test_a_target_frame_document_is_asked_in_world_poses(setups, tmp_path):
    from support.export import pencil_document
    setup = setups["pencil_into_box"]
    exp = setup.experiment
    assert exp.frame == "target"
    doc = pencil_document(frame=experiment_frame(setup))   # the frame and the scene agree
    doc["scene"] = scene_block(setup, experiment_frame(setup),
                               {"required": ["inside(pencil,box)"], "forbidden": []},
                               EngineSettings(), {})
    region = CertifiedRegion.load(write_run(tmp_path / "p", doc) / "safe_region.json")
    frame = frame_of(setup.world, exp.target, exp.frame)
    for size in ("small", "large"):
        geometry = setup.world.geometry("pencil", size)
        poses = region.draw(size, 30, seed=2)
        params = frame.from_world(poses, geometry)
        assert np.allclose(frame.to_world(params, geometry), poses)
        assert region.document.all.contains(params).all()    # the region's own parameters
        assert region.contains(poses, size).all()
        assert (poses[:, 2] > frame.origin[2]).all()          # world heights, not clearances
    # the same parameters are another world pose for another size: the pencil's centre rises
    small = frame.to_world(params[:1], setup.world.geometry("pencil", "small"))
    large = frame.to_world(params[:1], setup.world.geometry("pencil", "large"))
    assert large[0, 2] > small[0, 2]
