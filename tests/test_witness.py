"""The MuJoCo witness: the same releases end the same way in both engines, the mapping
rebounds as Bullet does, and a hostile scene block is refused with one line."""
from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from sbaes.errors import InputError  # noqa: E402
from sbaes.io.experiments import load_setup  # noqa: E402
from sbaes.labeller import LabelConfig, label_states  # noqa: E402
from sbaes.logic.postconditions import Postcondition, required_end_atoms  # noqa: E402
from sbaes.model.constants import PARAMETERS  # noqa: E402
from sbaes.sim.engine import EngineSettings  # noqa: E402
from sbaes.sim.scene_spec import scene_block  # noqa: E402
from sbaes.stages.describe import describe  # noqa: E402
from sbaes.witness.block import read_scene  # noqa: E402
from sbaes.witness.engine import WitnessEngine  # noqa: E402
from sbaes.witness.mapping import (Options, bullet_target, calibrate, combine,  # noqa: E402
                                   mean_bullet_rebound, mean_mujoco_rebound)
from sbaes.witness.mjcf import scene_model, touching_pairs  # noqa: E402

from support.frames import experiment_frame  # noqa: E402


class Die:
    """die_on_table's scene block (as learn writes it) and Bullet's labeller for it."""

    def __init__(self) -> None:
        setup = load_setup("die_on_table")
        exp = setup.experiment
        end = required_end_atoms(exp, describe(setup).end)
        post = Postcondition.compile(setup.operator, exp.object, exp.target, end, setup.world.physics)
        success = {"required": list(post.required), "forbidden": list(post.forbidden)}
        self.block = json.loads(json.dumps(scene_block(setup, experiment_frame(setup), success,
                                                       EngineSettings(), {})))
        self.config = LabelConfig(str(exp.source), end, EngineSettings(cells=1))

    def both(self, states, size="middle"):
        states = np.asarray(states, dtype=float)
        bullet = label_states(self.config, size, states).labels
        witness = WitnessEngine(read_scene(self.block), size).run(states)
        return bullet, witness


@pytest.fixture(scope="module")
def die() -> Die:
    return Die()


def test_a_die_released_low_at_the_tables_centre_succeeds_in_both_engines(die):
    # target frame: x, y from the top's centre, z the clearance of the lowest point
    states = [[0.0, 0.0, 0.005, 0.0, 0.0, 0.0], [0.02, -0.01, 0.01, 0.1, -0.05, 0.4]]
    bullet, witness = die.both(states)
    assert list(bullet) == [1, 1]
    assert list(witness.labels) == [1, 1], witness.status
    assert witness.status == ["ok", "ok"]
    assert max(witness.penetration) < 0.001


def test_a_die_released_past_the_edge_fails_in_both_engines(die):
    # 5 mm past the table's edge (0.3 m): near enough to be simulated, not skipped
    states = [[0.305, 0.0, 0.01, 0.0, 0.0, 0.0], [0.0, -0.306, 0.02, 0.0, 0.0, 0.0]]
    bullet, witness = die.both(states)
    assert list(bullet) == [-1, -1]
    assert list(witness.labels) == [-1, -1]
    assert "skipped" not in witness.status
    end = witness.end_states[0]
    assert end is None or not any(c.other == "table" and c.normal_z > 0.5 for c in end.contacts)


def test_a_release_inside_the_table_is_an_overlap_in_the_witness(die):
    _, witness = die.both([[0.0, 0.0, -0.02, 0.0, 0.0, 0.0]])
    assert witness.status == ["overlap"] and list(witness.labels) == [-1]


@pytest.mark.parametrize("surface", ["table", "mat"])
def test_the_mapping_reproduces_bullets_flat_drop_rebound(die, surface):
    """Calibrated on the mean of Bullet's drops at 0.5-1.5 m/s; checked at other speeds."""
    setup = load_setup("die_on_table")
    world = setup.world
    obj = world.objects["die"]
    other = world.surfaces["table" if surface == "table" else "inclined_table"].material
    geometry = world.geometry("die", "middle")
    mass, dt = obj.mass(geometry), world.physics.time_step(geometry)
    gravity, iterations = world.physics.gravity, world.physics.solver_iterations
    margin = world.physics.collision_margin
    opts = Options()
    pair = combine(obj.material, other)
    target = bullet_target(obj.material, other, geometry, mass, dt, iterations, margin, gravity)
    damp = calibrate(pair, target, geometry, mass, opts.time_step(dt), opts.timeconst(dt), gravity)
    speeds = tuple(0.55 + 0.1 * k for k in range(10))       # between the calibration's
    bullet = mean_bullet_rebound(obj.material, other, geometry, mass, dt, iterations, margin,
                                 gravity, speeds)
    witness = mean_mujoco_rebound(pair, geometry, mass, opts.time_step(dt), opts.timeconst(dt),
                                  damp, gravity, speeds=speeds)
    assert 0.02 < bullet < 0.5          # it does bounce
    assert abs(witness - bullet) <= 0.03, (witness, bullet)


def test_bullets_combination_rules():
    from sbaes.model.world import Material
    pair = combine(Material(1.0, 0.5, 0.0001, 0.0002), Material(1.2, 0.1, 0.002, 0.003))
    assert pair.sliding == pytest.approx(1.2)
    assert pair.restitution == pytest.approx(0.05)
    assert pair.rolling == pytest.approx(0.0001 * 1.2 + 0.002 * 1.0)
    assert pair.spinning == pytest.approx(0.0002 * 1.2 + 0.003 * 1.0)
    assert pair.condim == 6
    assert combine(Material(20.0, 0.0), Material(1.0, 0.0)).sliding == 10.0   # Bullet's clamp
    assert combine(Material(0.5, 0.0), Material(0.5, 0.0)).condim == 3


def test_the_model_holds_only_explicit_pairs_with_the_combined_friction(die):
    spec = read_scene(die.block)
    engine = WitnessEngine(spec, "middle")
    m = engine.model
    assert set(m.geom_contype) == {0} and set(m.geom_conaffinity) == {0}
    assert m.npair == len(touching_pairs(spec)) == 2     # die-floor, die-table
    table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table.0")
    k = next(i for i in range(m.npair) if table in (m.pair_geom1[i], m.pair_geom2[i]))
    assert m.pair_friction[k][:3] == pytest.approx([0.5, 0.5, 0.0001 * 0.5])
    assert m.pair_dim[k] == 6
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def _fail_line(block) -> str:
    with pytest.raises(InputError) as err:
        read_scene(block)
    text = str(err.value)
    assert "\n" not in text
    return text


def test_a_hostile_scene_block_is_refused_with_one_line(die):
    bad = copy.deepcopy(die.block)
    bad["bodies"][1]["name"] = 'table"/><geom name="x'
    assert "scene.bodies[1].name" in _fail_line(bad)
    bad = copy.deepcopy(die.block)
    bad["bodies"][1]["half_extents"][0] = math.nan
    assert "scene.bodies[1].half_extents" in _fail_line(bad)
    bad = copy.deepcopy(die.block)
    bad["object"]["sizes"]["middle"]["half_extents"] = [0.005, 0.005]
    assert "scene.object.sizes.middle.half_extents" in _fail_line(bad)
    bad = copy.deepcopy(die.block)
    bad["success"]["required"].append("on(die,table).\n#show x")
    assert "scene.success.required" in _fail_line(bad)
    bad = copy.deepcopy(die.block)
    del bad["settle"]
    assert "scene.settle" in _fail_line(bad)
    bad = copy.deepcopy(die.block)
    bad["bodies"][1]["kind"] = "mesh"
    assert "scene.bodies[1].kind" in _fail_line(bad)


def test_the_mjcf_carries_no_text_but_checked_names_and_numbers(die):
    spec = read_scene(die.block)
    engine = WitnessEngine(spec, "middle")
    xml = scene_model(spec, "middle", engine.contacts, time_step=0.001, timeconst=0.004)
    names = set()
    import re
    for attr in re.findall(r'(?:name|geom1|geom2)="([^"]*)"', xml):
        names.add(attr.split(".")[0])
    assert names == {"floor", "table", "die"}


def test_a_witness_run_is_deterministic_for_its_seed(die):
    spec = read_scene(die.block)
    from sbaes.model.region import Region
    region = Region.from_dict({"dims": ["x", "y", "z"],
                               "boxes": [{"x": [-0.1, 0.1], "y": [-0.1, 0.1], "z": [0.0, 0.05]}]},
                              {p: (-3.0, 3.0) for p in PARAMETERS})
    states = region.sample(6, np.random.default_rng(5), PARAMETERS)
    a = WitnessEngine(spec, "small").run(states)
    b = WitnessEngine(spec, "small").run(states)
    assert list(a.labels) == list(b.labels) and a.status == b.status
    assert np.array_equal(a.settle_time, b.settle_time)


def test_only_the_witness_imports_mujoco():
    import ast
    from pathlib import Path
    root = Path(__file__).resolve().parents[1] / "sbaes"
    importers = set()
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            if any(n.split(".")[0] == "mujoco" for n in names):
                importers.add(path.relative_to(root).parts[0])
    assert importers == {"witness"}


def test_validate_without_mujoco_is_one_clear_line(monkeypatch, tmp_path, capsys):
    import sys
    from sbaes.cli import main
    monkeypatch.setitem(sys.modules, "mujoco", None)
    assert main(["validate", str(tmp_path), "--engine", "mujoco"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'sbaes[mujoco]'" in err
