"""The witness builds mesh objects and URDF scene bodies from the run directory alone:
the same releases end the same way in both engines, and a model file changed after the
run is refused with one line."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from sbaes.errors import InputError  # noqa: E402
from sbaes.io.experiments import load_setup  # noqa: E402
from sbaes.labeller import LabelConfig, label_states  # noqa: E402
from sbaes.logic.postconditions import Postcondition, required_end_atoms  # noqa: E402
from sbaes.sim.engine import EngineSettings  # noqa: E402
from sbaes.sim.scene_spec import scene_block  # noqa: E402
from sbaes.stages.describe import describe  # noqa: E402
from sbaes.stages.models import keep_models  # noqa: E402
from sbaes.witness.block import read_scene  # noqa: E402
from sbaes.witness.engine import WitnessEngine  # noqa: E402

from support.frames import experiment_frame  # noqa: E402
from support.scenes import write_die_into_tray  # noqa: E402



class RunScene:
    """An experiment's scene block as learn writes it, with the run directory's copies of
    its models, and Bullet's labeller for it."""

    def __init__(self, experiment, run_dir: Path) -> None:
        setup = load_setup(experiment)
        exp = setup.experiment
        end = required_end_atoms(exp, describe(setup).end)
        post = Postcondition.compile(setup.operator, exp.object, exp.target, end, setup.world.physics)
        success = {"required": list(post.required), "forbidden": list(post.forbidden)}
        self.block = json.loads(json.dumps(scene_block(setup, experiment_frame(setup), success,
                                                       EngineSettings(), {})))
        keep_models(setup, run_dir)
        self.path = run_dir / "safe_region.json"      # read_scene takes the run from it
        self.config = LabelConfig(str(exp.source), end, EngineSettings(cells=1))

    def both(self, states, size="middle"):
        states = np.asarray(states, dtype=float)
        bullet = label_states(self.config, size, states).labels
        witness = WitnessEngine(read_scene(self.block, self.path), size).run(states)
        return bullet, witness


@pytest.fixture(scope="module")
def lego(tmp_path_factory) -> RunScene:
    return RunScene("lego_on_table", tmp_path_factory.mktemp("lego"))


@pytest.fixture()
def tray(project_copy: Path, tmp_path: Path) -> RunScene:
    return RunScene(write_die_into_tray(project_copy), tmp_path / "run")


def test_the_brick_is_its_convex_pieces_with_the_blocks_mass_and_inertia(lego):
    spec = read_scene(lego.block, lego.path)
    engine = WitnessEngine(spec, "large")
    body = engine.object_id
    assert len(engine.object_geoms) == lego.block["object"]["model"]["collision"]["pieces"]
    assert engine.model.body_mass[body] == pytest.approx(lego.block["object"]["mass"]["large"])
    assert np.allclose(engine.model.body_inertia[body],
                       lego.block["object"]["inertia_diagonal"]["large"], rtol=1e-9)
    assert np.allclose(engine.model.body_ipos[body], 0.0)
    # the pieces are scaled to the size: in the body's axes the geom's box is the block's
    # hull box at "large" (MuJoCo keeps a mesh in its own principal axes, geom_quat turns it)
    geom = engine.object_geoms[0]
    turn = np.zeros(9)
    mujoco.mju_quat2Mat(turn, engine.model.geom_quat[geom])
    half = np.abs(turn.reshape(3, 3)) @ engine.model.geom_aabb[geom][3:]
    assert np.allclose(half, lego.block["object"]["sizes"]["large"]["half_extents"], rtol=1e-6)


def test_a_brick_released_low_at_the_tables_centre_succeeds_in_both_engines(lego):
    states = [[0.0, 0.0, 0.005, 0.0, 0.0, 0.0], [0.03, -0.02, 0.01, 0.1, -0.05, 0.4]]
    bullet, witness = lego.both(states)
    assert list(bullet) == [1, 1]
    assert list(witness.labels) == [1, 1], witness.status
    assert max(witness.penetration) < 0.001


def test_a_brick_released_past_the_edge_fails_in_both_engines(lego):
    # the centre 20 mm past the table's edge (0.3 m), the brick 16 mm wide each side of it:
    # near enough to be simulated, not skipped; it falls past the table
    states = [[0.32, 0.0, 0.01, 0.0, 0.0, 0.0], [0.0, -0.322, 0.02, 0.0, 0.0, 0.0]]
    bullet, witness = lego.both(states)
    assert list(bullet) == [-1, -1]
    assert list(witness.labels) == [-1, -1]
    assert "skipped" not in witness.status


@pytest.mark.slow          # the tray's calibration drops: about 10 s
def test_a_die_released_over_the_tray_centre_lands_inside_in_both_engines(tray):
    states = [[0.0, 0.0, 0.01, 0.0, 0.0, 0.0], [0.02, -0.03, 0.03, 0.2, 0.1, 0.5]]
    bullet, witness = tray.both(states)
    assert list(bullet) == [1, 1]
    assert list(witness.labels) == [1, 1], witness.status
    end = witness.end_states[0]
    assert any(c.other == "tray" and c.normal_z > 0.9 for c in end.contacts)


@pytest.mark.slow          # the tray's calibration drops: about 10 s
def test_a_die_released_past_the_trays_rim_fails_in_both_engines(tray):
    spec = read_scene(tray.block, tray.path)
    (_, x2), _, _ = spec.body("tray").cavity
    # target frame: x from the cavity floor's centre; 10 cm beyond the rim, over the table
    states = [[x2 + 0.1, 0.0, 0.05, 0.0, 0.0, 0.0]]
    bullet, witness = tray.both(states)
    assert list(bullet) == [-1] and list(witness.labels) == [-1]


def _tampered(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    path.write_text(text.replace("0.", "0.9", 1), encoding="utf-8")


def test_a_changed_collision_file_of_the_object_is_refused_with_its_key(lego, tmp_path):
    run = tmp_path / "run"
    keep_models(load_setup("lego_on_table"), run)
    _tampered(run / lego.block["object"]["model"]["collision"]["file"])
    with pytest.raises(InputError) as caught:
        read_scene(lego.block, run / "safe_region.json")
    message = str(caught.value)
    assert "scene.object.model.collision.file" in message and "changed after the run" in message
    assert "\n" not in message


def test_a_changed_urdf_of_a_scene_body_is_refused(tray):
    body = next(b for b in tray.block["bodies"] if b["name"] == "tray")
    _tampered(tray.path.parent / body["file"])
    with pytest.raises(InputError, match=r"bodies\[\d\]\.file.*changed after the run"):
        read_scene(tray.block, tray.path)


def test_a_mesh_block_without_its_run_directory_is_refused(lego):
    with pytest.raises(InputError, match="run directory"):
        read_scene(lego.block)


def test_a_model_path_leaving_the_runs_models_folder_is_refused(lego):
    block = json.loads(json.dumps(lego.block))
    block["object"]["model"]["collision"]["file"] = "models/../../etc/passwd"
    with pytest.raises(InputError, match=r"object\.model\.collision\.file.*under models/"):
        read_scene(block, lego.path)
