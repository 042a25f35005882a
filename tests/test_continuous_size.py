"""Certification over the continuous graspable range: every release draws its own size.

The engine simulates each release at its own size; a release's size comes from its
own seeded stream whatever the workers or executor; the store keeps it and its hash
keeps continuous and categorical samples apart; plain pybullet re-simulates the
labels from the scene block; validation draws releases at random sizes.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sbaes.errors import StoreError
from sbaes.io.experiments import PROJECT_ROOT
from sbaes.logic.postconditions import required_end_atoms
from sbaes.model.constants import PARAMETERS, RANGE
from sbaes.model.frame import WORLD, Frame
from sbaes.model.region import Box, Region
from sbaes.model.size_range import SizeRange
from sbaes.model.streams import SIZE_STREAM
from sbaes.sampling import LocalExecutor, SampleStore
from sbaes.labeller import LabelConfig, label_states
from sbaes.sim.engine import BatchEngine, EngineSettings
from sbaes.sim.scene_spec import scene_block
from sbaes.stages.label import label_step
from sbaes.stages.learn import LearnOptions, learn_step
from sbaes.stages.validate import validate
from sbaes.stages import Run

from support import resimulate

TOP = 0.74          # the table's top (world z)


@pytest.fixture(scope="module")
def die(setups, tmp_path_factory):
    setup = setups["die_on_table"]
    run = tmp_path_factory.mktemp("describe")
    description = Run(setup, run).description
    end = required_end_atoms(setup.experiment, description.end)
    return setup, LabelConfig(str(setup.experiment.source), end), description


@pytest.fixture(scope="module")
def world_die(die, tmp_path_factory):
    """die_on_table in the world frame, where z is the centre's height: there a release's
    size decides whether the die starts inside the table (the target frame's clearance
    never does)."""
    setup, config, _ = die
    text = Path(setup.experiment.source).read_text().replace("frame: target", "frame: world")
    assert "frame: world" in text
    path = tmp_path_factory.mktemp("world") / "die_on_table.yaml"
    path.write_text(f"{text}domain: {PROJECT_ROOT / 'domain'}\n"
                    f"operators: {PROJECT_ROOT / 'operators'}\n")
    return LabelConfig(str(path), config.end_atoms, sizes=SizeRange(0.005, 0.015))


def _releases(n, seed=3, spread=0.32):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-spread, spread, n), rng.uniform(-spread, spread, n),
                            rng.uniform(0.75, 0.95, n), rng.uniform(-3, 3, (n, 3))])


def _engine(setup, cells=4):
    return BatchEngine(setup.world, setup.experiment.scene, "die", "middle",
                       EngineSettings(cells=cells), target="table")


def test_a_large_die_fails_where_only_a_small_one_is_safe(die):
    setup, config, _ = die
    # Centre 3 mm above the top, flat: the 5 mm die rests there, the 15 mm one is in the table.
    low = np.array([0.05, -0.02, TOP + 0.003, 0.0, 0.0, 0.3])
    states = np.array([low, low, low, low])
    sizes = np.array([0.005, 0.015, 0.005, 0.015])
    labels = label_states(config, "middle", states, world=True, extents=sizes).labels
    assert labels.tolist() == [1, -1, 1, -1]
    with _engine(setup) as engine:
        result = engine.run(states, sizes=sizes)
    assert result.status == ["ok", "overlap", "ok", "overlap"]
    # Each die ends resting on its own face: the centre half its edge above the top.
    assert result.final[0, 2] == pytest.approx(TOP + 0.0025, abs=4e-4)


def test_each_release_ends_as_in_an_engine_of_its_own_size(die):
    setup, _, _ = die
    states = _releases(40)
    sizes = np.random.default_rng(4).uniform(0.005, 0.015, 40)
    sizes[5:9] = 0.01      # repeated sizes reuse the cell's body
    with _engine(setup) as engine:
        mixed = engine.run(states, sizes=sizes)
        again = engine.run(states)                   # the engine's own size afterwards
    with _engine(setup) as engine:
        fixed = engine.run(states)
    assert np.array_equal(again.final, fixed.final) and again.status == fixed.status
    for i in (0, 6, 17, 39):
        with BatchEngine(setup.world, setup.experiment.scene, "die", float(sizes[i]),
                         EngineSettings(cells=1), target="table") as engine:
            alone = engine.run(states[i:i + 1])
        assert np.array_equal(alone.final[0], mixed.final[i])
        assert alone.settle_time[0] == mixed.settle_time[i]
    # The same run without sizes and with the engine's own size for each release agree.
    with _engine(setup) as engine:
        own = engine.run(states, sizes=np.full(40, 0.01))
    assert np.array_equal(own.final, fixed.final)
    with _engine(setup) as engine, pytest.raises(Exception, match="sizes must be"):
        engine.run(states, sizes=np.full(39, 0.01))


def test_the_clearance_is_that_of_each_release_own_size(setups):
    world = setups["die_on_table"].world
    frame = Frame("target", (0.0, 0.0, TOP))
    middle = world.geometry("die", "middle")
    params = _releases(30, spread=0.2)
    params[:, 2] = np.random.default_rng(1).uniform(0.0, 0.2, 30)
    extents = np.random.default_rng(2).uniform(0.005, 0.015, 30)
    poses = frame.to_world(params, middle, extents)
    for i in (0, 11, 29):
        alone = frame.to_world(params[i:i + 1], world.geometry("die", float(extents[i])))
        assert poses[i] == pytest.approx(alone[0], abs=1e-15)
    assert np.allclose(frame.from_world(poses, middle, extents), params, atol=1e-15)
    # A flat die at clearance 0 has its centre half its edge above the top, whatever its size.
    flat = np.zeros((2, 6))
    assert frame.to_world(flat, middle, np.array([0.005, 0.015]))[:, 2] == \
        pytest.approx([TOP + 0.0025, TOP + 0.0075])


def test_a_release_size_depends_only_on_seed_key_and_id():
    r = SizeRange(0.005, 0.015)
    whole = r.draw(7, (SIZE_STREAM, 3), np.arange(100))
    parts = np.concatenate([r.draw(7, (SIZE_STREAM, 3), np.arange(0, 37)),
                            r.draw(7, (SIZE_STREAM, 3), np.arange(37, 100))])
    assert np.array_equal(whole, parts)
    assert whole.min() >= 0.005 and whole.max() <= 0.015
    assert 0.3 < np.mean(whole < 0.01) < 0.7          # uniform, not constant
    assert not np.array_equal(whole, r.draw(8, (SIZE_STREAM, 3), np.arange(100)))
    with pytest.raises(Exception, match="size range"):
        SizeRange(0.015, 0.005)


def _label(setup, run, *, workers=1, executor="local", samples=90):
    return label_step(Run(setup, run), budget=samples, seed=5, workers=workers, executor=executor,
                      chunk_size=40, progress=False, size_mode="continuous")


def _table(run):
    return SampleStore(run).read(RANGE)


@pytest.fixture(scope="module")
def continuous_run(die, tmp_path_factory):
    setup, _, _ = die
    run = tmp_path_factory.mktemp("continuous")
    _label(setup, run)
    return run


def test_the_store_holds_each_release_size(continuous_run, die):
    table = _table(continuous_run)
    assert table.num_rows == 90
    extents = table.column("extent").to_numpy()
    ids = table.column("sample_id").to_numpy()
    assert np.array_equal(extents, SizeRange(0.005, 0.015).draw(5, (SIZE_STREAM, 3), ids))
    assert set(table.column("size").to_pylist()) == {RANGE}
    labels = table.column("label").to_numpy()
    assert 0 < (labels == 1).sum() < len(labels)


@pytest.mark.slow
def test_two_workers_give_the_same_store(continuous_run, die, tmp_path):
    setup, _, _ = die
    _label(setup, tmp_path, workers=2)
    assert _table(tmp_path).equals(_table(continuous_run))


@pytest.mark.slow
@pytest.mark.ray
def test_ray_gives_the_same_store(continuous_run, die, tmp_path):
    setup, _, _ = die
    _label(setup, tmp_path, workers=2, executor="ray")
    assert _table(tmp_path).equals(_table(continuous_run))


def test_the_store_refuses_samples_of_the_other_size_mode(continuous_run, die, tmp_path):
    setup, _, _ = die
    with pytest.raises(StoreError, match="another configuration"):
        label_step(Run(setup, continuous_run), budget=90, seed=5, chunk_size=40, progress=False)
    label_step(Run(setup, tmp_path), budget=40, seed=5, chunk_size=40, progress=False,
               sizes=("middle",))
    with pytest.raises(StoreError, match="another configuration"):
        _label(setup, tmp_path)


@pytest.mark.slow
def test_plain_pybullet_reproduces_the_labels_of_a_continuous_run(continuous_run, die, world_die):
    setup, config, description = die
    run = Run(setup, continuous_run)
    post = run.postcondition
    success = {"required": list(post.required), "forbidden": list(post.forbidden)}
    scene = json.loads(json.dumps(scene_block(setup, run.frame, success, EngineSettings(), {},
                                              SizeRange.graspable(setup.world, "die")),
                                  allow_nan=False))
    table = _table(continuous_run)
    states = np.column_stack([table.column(p).to_numpy() for p in PARAMETERS])[:60]
    extents = table.column("extent").to_numpy()[:60]
    stored = table.column("label").to_numpy()[:60]
    again = np.array(resimulate.labels(scene, "middle", states, extents))
    assert np.mean(again == stored) >= 0.97
    assert (stored == 1).sum() >= 10
    # Releases whose outcome the size decides (world frame): flat, the centre 2.6-7.4 mm
    # above the top.
    rng = np.random.default_rng(8)
    low = np.column_stack([rng.uniform(-0.25, 0.25, (30, 2)), TOP + rng.uniform(0.0026, 0.0074, 30),
                           np.zeros((30, 2)), rng.uniform(-3, 3, 30)])
    sizes = SizeRange.graspable(setup.world, "die").draw(5, (SIZE_STREAM, 3), np.arange(30))
    labelled = label_states(world_die, "middle", low, extents=sizes).labels
    assert 5 <= (labelled == 1).sum() <= 25
    world_scene = {**scene, "release": {**scene["release"], "frame": WORLD.to_dict()}}
    assert np.array_equal(resimulate.labels(world_scene, "middle", low, sizes), labelled)
    assert not np.array_equal(resimulate.labels(world_scene, "middle", low), labelled)


def test_validation_at_random_sizes_fails_a_region_safe_only_for_small_dice(world_die):
    sized = world_die
    limits = {"x": (-0.4, 0.4), "y": (-0.4, 0.4), "z": (0.74, 1.2),
              "roll": (-0.001, 0.001), "pitch": (-0.001, 0.001), "yaw": (-3.14, 3.14)}
    # Flat, centre 2.6-3.4 mm above the top: only dice under about 6.8 mm fit there.
    region = Region(("x", "y", "z", "roll", "pitch"),
                    [Box({"x": (-0.1, 0.1), "y": (-0.1, 0.1), "z": (TOP + 0.0026, TOP + 0.0034),
                          "roll": (-0.001, 0.001), "pitch": (-0.001, 0.001)})], limits)
    with LocalExecutor(1) as pool:
        out = validate(region, ["small", RANGE], sized, n=60, threshold=0.9, seed=2,
                       executor=pool, size_range=sized.sizes)
    assert out["small"].passed
    assert not out[RANGE].passed and out[RANGE].success_rate < 0.5


@pytest.mark.slow
def test_a_continuous_run_learns_one_region_validated_at_random_sizes(die, tmp_path):
    setup, _, _ = die
    label_step(Run(setup, tmp_path), budget=1200, seed=0, chunk_size=400, workers=2,
               progress=False, size_mode="continuous")
    result = learn_step(Run(setup, tmp_path), LearnOptions(validation_samples=150, workers=2))
    doc = json.loads(result.path.read_text())
    assert doc["size_mode"] == "continuous"
    assert doc["samples"] == {RANGE: 1200}
    assert doc["regions"]["all"] == doc["regions"][RANGE] == doc["regions"]["small"]
    assert doc["regions"]["all"]["boxes"], "1200 releases over the range learn a region"
    by_size = doc["validation"]["all"]["by_size"]
    assert set(by_size) == {"small", "middle", "large", "0.0075", "0.0125", RANGE}
    assert by_size[RANGE]["n"] == 150
    assert doc["scene"]["size_range"]["extent"] == [0.005, 0.015]
    assert "random in 5-15 mm" in result.report_path.read_text()


@pytest.mark.slow
def test_adaptive_rounds_learn_the_range_as_one_set(die, tmp_path):
    setup, _, _ = die
    label_step(Run(setup, tmp_path), budget=800, seed=0, workers=2, progress=False,
               strategy="adaptive", size_mode="continuous")
    table = _table(tmp_path)
    rows = table.num_rows
    assert 600 <= rows <= 800          # the confirmation spends only what raises the kept mass
    ids = table.column("sample_id").to_numpy()
    assert np.array_equal(table.column("extent").to_numpy(),
                          SizeRange(0.005, 0.015).draw(0, (SIZE_STREAM, 3), ids))
    result = learn_step(Run(setup, tmp_path), LearnOptions(validation_samples=60, workers=2))
    doc = json.loads(result.path.read_text())
    assert doc["strategy"] == "adaptive" and set(doc["adaptive"]) == {RANGE}
    assert doc["samples"] == {RANGE: rows}
    assert doc["regions"]["all"] == doc["regions"][RANGE]
    assert RANGE in doc["validation"]["all"]["by_size"]


def test_a_target_frame_release_converts_with_its_own_size(setups, tmp_path):
    setup = setups["can_on_table"]
    description = Run(setup, tmp_path).description
    end = required_end_atoms(setup.experiment, description.end)
    config = LabelConfig(str(setup.experiment.source), end)
    # Upright, 2 mm clearance: the smallest and the largest graspable can both stand; with
    # the actual can's height instead of their own the largest would start inside the table.
    states = np.array([[0.0, 0.0, 0.002, 0.0, 0.0, 0.0]] * 2)
    out = label_states(config, "middle", states, extents=np.array([0.12, 0.25]))
    assert out.result.status == ["ok", "ok"]
    assert out.labels.tolist() == [1, 1]
    tops = out.result.final[:, 2] - TOP
    assert tops == pytest.approx([0.06, 0.125], abs=2e-3)      # resting on its base


@pytest.mark.parametrize("extent, match", [(-0.01, "finite extents > 0"),
                                           (float("nan"), "finite extents > 0")])
def test_the_store_refuses_a_bad_extent_column(extent, match):
    from sbaes.sampling.sampler import ChunkTask
    from sbaes.sampling.schema import result_table, validate_result
    limits = {p: (-1.0, 1.0) for p in PARAMETERS}
    task = ChunkTask(run_id="r", experiment="e", size=RANGE, size_index=3, chunk_index=0,
                     start_id=0, count=4, seed=1, limits=limits)
    states = task.states()
    good = result_table(task, states, np.ones(4), np.zeros((4, 7)), np.zeros(4), ["ok"] * 4,
                        extents=np.full(4, 0.01))
    assert validate_result(good, "f.parquet", task).column_names[-1] == "extent"
    bad = result_table(task, states, np.ones(4), np.zeros((4, 7)), np.zeros(4), ["ok"] * 4,
                       extents=np.array([0.01, extent, 0.01, 0.01]))
    with pytest.raises(StoreError, match="column 'extent' must hold " + match):
        validate_result(bad, "f.parquet", task)
