"""The pipeline over a run directory: label (reproducible, resumable) and learn."""
from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pytest

from sbaes.cli import main
from sbaes.io.safe_region import load_safe_region
from sbaes.model.constants import PARAMETERS
from sbaes.sampling.store import SampleStore
from sbaes.stages import LearnOptions, Run, label_step, learn_step


def _table(run_dir):
    store = SampleStore(run_dir)
    return pa.concat_tables([store.read(s) for s in ("small", "middle", "large")])


@pytest.mark.slow
def test_one_seed_gives_identical_samples_with_one_and_two_workers(setups, tmp_path):
    setup = setups["die_on_table"]
    label_step(Run(setup, tmp_path / "one"), budget=240, seed=4, workers=1, chunk_size=80)
    label_step(Run(setup, tmp_path / "two"), budget=240, seed=4, workers=2, chunk_size=80)
    one, two = _table(tmp_path / "one"), _table(tmp_path / "two")
    assert one.num_rows == 720
    assert one.equals(two)
    labels = one.column("label").to_numpy()
    assert 0.2 < np.mean(labels == 1) < 0.9


@pytest.mark.slow
@pytest.mark.ray
def test_ray_gives_the_same_samples(setups, tmp_path):
    pytest.importorskip("ray")
    setup = setups["die_on_table"]
    label_step(Run(setup, tmp_path / "local"), budget=120, seed=9, workers=1, chunk_size=60)
    label_step(Run(setup, tmp_path / "ray"), budget=120, seed=9, workers=2, executor="ray",
               chunk_size=60)
    assert _table(tmp_path / "local").equals(_table(tmp_path / "ray"))


def test_label_rerun_does_nothing_and_says_so(tmp_path, capsys):
    args = ["label", "die_on_table", "--samples", "60", "--seed", "1", "--workers", "1",
            "--out", str(tmp_path)]
    assert main(args) == 0
    capsys.readouterr()
    assert main(args) == 0
    assert "nothing to do" in capsys.readouterr().out


def test_limits_json_prints_si_limits_per_size(tmp_path, capsys):
    assert main(["limits", "die_on_table", "--json", "--out", str(tmp_path)]) == 0
    limits = json.loads(capsys.readouterr().out)
    assert set(limits) == {"small", "middle", "large"}
    for size, per in limits.items():
        assert per["x"][0] < -0.3 and per["x"][1] > 0.3      # reaches past the table edge
        assert per["z"][0] == 0.0 < per["z"][1]             # clearance: from touching the top up
    # In the target frame the clearance is the same whatever the die's size.
    assert limits["small"]["z"] == limits["middle"]["z"] == limits["large"]["z"]


@pytest.fixture(scope="module")
def learned(setups, tmp_path_factory):
    setup = setups["die_on_table"]
    run_dir = tmp_path_factory.mktemp("learned")
    label_step(Run(setup, run_dir), budget=4000, seed=3, workers=2)
    result = learn_step(Run(setup, run_dir), LearnOptions(validation_samples=300, workers=2))
    return run_dir, result


@pytest.mark.slow
def test_learned_region_excludes_the_edge_and_includes_the_centre(learned):
    run_dir, result = learned
    region = load_safe_region(run_dir / "safe_region.json")
    assert set(region.all.dims) >= {"x", "y"}
    probe = {"x": np.array([0.0, 0.35, -0.35, 0.0]), "y": np.array([0.0, 0.0, 0.0, 0.36]),
             "z": np.full(4, 0.03), "roll": np.zeros(4), "pitch": np.zeros(4), "yaw": np.zeros(4)}
    assert list(region.all.contains(probe)) == [True, False, False, False]


@pytest.mark.slow
def test_learned_document_follows_the_contract(learned):
    run_dir, result = learned
    doc = json.loads((run_dir / "safe_region.json").read_text())
    assert doc["format"] == "sbaes.safe_region/2"
    assert doc["frame"] == {"name": "target", "origin": [0.0, 0.0, 0.74], "height": "clearance"}
    assert doc["parameters"] == ["x", "y", "z", "roll", "pitch", "yaw"]
    assert set(doc["regions"]) == {"small", "middle", "large", "all"}
    assert doc["regions"]["all"]["boxes"]
    assert doc["weights"]["roll"] == 0.0 and doc["weights"]["x"] > doc["weights"]["z"]
    assert set(doc["validation"]["all"]["by_size"]) == {"small", "middle", "large",
                                                         "0.0075", "0.0125", "range"}
    assert doc["validation"]["all"]["passed"] == result.passed
    scene = doc["scene"]
    assert {b["name"] for b in scene["bodies"]} == {"floor", "table"}
    assert set(scene["object"]["sizes"]) >= {"small", "middle", "large"}
    assert "on(die,table)" in scene["success"]["required"]
    text = (run_dir / "report.md").read_text()
    assert "Validation" in text and "Connected pieces" in text and "all 1" in text
    # the boundary strips are measured beside the validation, for the intersection too
    assert "## The boundary strips" in text and "| all | middle (10 mm) |" in text
    assert result.strips["all"]["middle"].n > 0


@pytest.mark.slow
def test_the_written_scene_block_reproduces_the_stored_labels(learned):
    """The run's own safe_region.json and sample store: plain pybullet from the JSON alone
    gives the stored label of each of the first 100 samples of every size."""
    from support import resimulate
    run_dir, _ = learned
    scene = json.loads((run_dir / "safe_region.json").read_text())["scene"]
    store = SampleStore(run_dir)
    for size in ("small", "middle", "large"):
        table = next(store.iter_chunks(size, [*PARAMETERS, "label"])).slice(0, 100)
        states = np.column_stack([table.column(p).to_numpy() for p in PARAMETERS])
        again = resimulate.labels(scene, size, states)
        assert again == table.column("label").to_pylist(), size


def test_learn_without_samples_is_a_clear_error(tmp_path, capsys):
    code = main(["learn", "die_on_table", "--run", str(tmp_path)])
    assert code == 2
    assert "holds no labelled samples" in capsys.readouterr().err


@pytest.mark.slow
def test_diagnose_prints_exactly_the_facts_export_writes(learned, capsys):
    """One writer: every fact diagnose proposes is a line of safe_region.lp, and the
    proposed release lies inside the region as exported (rounded inward)."""
    run_dir, _ = learned
    assert main(["export", "die_on_table", "--run", str(run_dir)]) == 0
    exported = set((run_dir / "safe_region.lp").read_text().splitlines())
    capsys.readouterr()
    code = main(["diagnose", "die_on_table", "--run", str(run_dir), "--release",
                 "x=0.35,y=0.1,z=0.8", "--trials", "20", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 1 and result["facts"]
    assert set(result["facts"]) <= exported
    from sbaes.io.experiments import load_setup
    from sbaes.model.frame import frame_of
    from sbaes.stages import load_release
    setup = load_setup("die_on_table")
    quantised = load_release(Run(setup, run_dir)).region
    # The proposal is a world pose; the region holds the target frame's clearance.
    proposal = result["suggestion"]["release"]
    pose = np.array([[proposal[p] for p in PARAMETERS]])
    params = frame_of(setup.world, "table", "target").from_world(
        pose, setup.world.geometry("die", "middle"))[0]
    assert quantised.contains({p: round(v * 1000) for p, v in zip(PARAMETERS, params)})
