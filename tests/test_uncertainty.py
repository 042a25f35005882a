"""Physical uncertainty: the model, its per-release streams, the engine applying it, the store."""
from __future__ import annotations

import dataclasses

import numpy as np
import pyarrow as pa
import pytest

from sbaes.errors import InputError, SbaesValueError, StoreError
from sbaes.io.experiments import load_setup
from sbaes.model.uncertainty import PERTURBATION, Nominal, Uncertainty, draw, uniforms
from sbaes.sim.scene_spec import scene_block
from sbaes.stages import Run, label_step
from sbaes.sampling.store import SampleStore
from sbaes.sim.engine import BatchEngine, EngineSettings
from support.frames import experiment_frame

NO_SPIN = Uncertainty(target_friction=(-0.2, 0.2), object_restitution=(-0.05, 0.05),
                      object_density=(-0.1, 0.1), position=(-0.002, 0.002),
                      orientation=(-0.03, 0.03), linear_velocity=(-0.3, 0.3))


def _nominal(setup):
    exp = setup.experiment
    return Nominal.of(setup.world, exp.object, exp.target)


def _engine(setup, cells=8, **settings):
    exp = setup.experiment
    return BatchEngine(setup.world, exp.scene, exp.object, "middle",
                       EngineSettings(cells=cells, **settings), max_time=exp.max_time,
                       target=exp.target, clutter=exp.clutter)


def _over_table(n, seed=2):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-0.25, 0.25, (n, 2)), rng.uniform(0.76, 0.85, n),
                            rng.uniform(-3, 3, (n, 3))])


# -- the model and its streams ------------------------------------------------------

def test_each_release_owns_its_stream_whatever_the_batching(setups):
    model, nominal = setups["die_on_table"].world.uncertainty, _nominal(setups["die_on_table"])
    whole = draw(model, nominal, 3, (8_000_000, 1), np.arange(20))
    parts = np.vstack([draw(model, nominal, 3, (8_000_000, 1), np.arange(a, b))
                       for a, b in ((0, 7), (7, 8), (8, 20))])
    assert np.array_equal(whole, parts)
    assert np.array_equal(draw(model, nominal, 3, (8_000_000, 1), [11])[0], whole[11])
    assert not np.array_equal(whole, draw(model, nominal, 3, (8_000_000, 2), np.arange(20)))
    assert not np.array_equal(whole, draw(model, nominal, 4, (8_000_000, 1), np.arange(20)))
    # never the states' stream: SeedSequence(seed, spawn_key=(size, chunk))
    states_stream = np.random.default_rng(np.random.SeedSequence(3, spawn_key=(1, 0))).random(17)
    assert not np.isin(uniforms(3, (8_000_000, 1), np.arange(50)), states_stream).any()


def test_applied_values_stay_in_their_intervals(setups):
    setup = setups["die_on_table"]
    model, nominal = setup.world.uncertainty, _nominal(setup)
    p = draw(model, nominal, 0, (1,), np.arange(2000))
    assert p.shape == (2000, len(PERTURBATION))
    col = dict(zip(PERTURBATION, p.T))
    mu = nominal.target_friction
    assert mu * 0.8 <= col["u_target_friction"].min() < mu * 0.82
    assert mu * 1.18 < col["u_target_friction"].max() <= mu * 1.2
    assert np.all(np.abs(p[:, 5:8]) <= 0.002) and np.all(np.abs(p[:, 14:17]) <= 0.3)
    assert np.all((0 <= col["u_object_restitution"]) & (col["u_object_restitution"] <= 1))
    still = draw(Uncertainty(), nominal, 0, (1,), np.arange(3))
    assert np.array_equal(still[:, :5], np.tile(list(dataclasses.astuple(nominal)), (3, 1)))
    assert not still[:, 5:].any()


def test_intervals_are_checked():
    with pytest.raises(SbaesValueError, match="object_density"):
        Uncertainty(object_density=(-1.0, 0.1))
    with pytest.raises(SbaesValueError, match="lo <= hi"):
        Uncertainty(position=(0.01, -0.01))
    assert Uncertainty.from_dict(NO_SPIN.to_dict()) == NO_SPIN


# -- the experiment file ------------------------------------------------------------

def _with(project, text):
    path = project / "simulations" / "die_on_table.yaml"
    path.write_text(path.read_text() + text)
    return path


def test_an_experiment_opts_into_the_default_or_overrides_it(project_copy):
    path = _with(project_copy, "uncertainty: default\n")
    setup = load_setup(path)
    assert setup.experiment.uncertainty == setup.world.uncertainty
    path = _with(project_copy, "")
    path.write_text(path.read_text().replace("uncertainty: default\n",
                                             "uncertainty:\n  position: 0.004\n  angular_velocity: [0, 0.5]\n"))
    model = load_setup(path).experiment.uncertainty
    assert model.position == (-0.004, 0.004) and model.angular_velocity == (0.0, 0.5)
    assert model.target_friction == setup.world.uncertainty.target_friction
    assert load_setup(project_copy / "simulations" / "die_on_inclined_table.yaml").experiment.uncertainty is None


@pytest.mark.parametrize("text, key", [
    ("uncertainty:\n  friction: 0.1\n", "uncertainty.friction"),
    ("uncertainty:\n  position: -0.1\n", "uncertainty.position"),
    ("uncertainty:\n  position: [0.1, -0.1]\n", "uncertainty.position"),
    ("uncertainty:\n  object_density: [-2, 0]\n", "uncertainty"),
    ("uncertainty: sometimes\n", "uncertainty"),
    # physical ranges: a 1 km placing error or a 100 km/s jerk is no uncertainty of a release
    ("uncertainty:\n  linear_velocity: 100000.0\n", "uncertainty"),
    ("uncertainty:\n  position: 1000\n", "uncertainty"),
    ("uncertainty:\n  object_restitution: [0, 3]\n", "uncertainty"),
])
def test_bad_uncertainty_names_file_and_key(project_copy, text, key):
    path = _with(project_copy, text)
    with pytest.raises(InputError) as err:
        load_setup(path)
    assert "die_on_table.yaml" in str(err.value) and key in str(err.value)


# -- the engine -----------------------------------------------------------------------

def test_the_fall_computed_ahead_is_bullets_own_with_an_initial_velocity(setups):
    setup = setups["die_on_table"]
    with _engine(setup, cells=1) as engine:
        ph, body = engine.physics, engine.slots[0].cell.object
        for start, velocity in (((0.01, 0.02, 0.9), (0.13, -0.07, 0.05)),
                                ((-0.2, 0.1, 0.8), (-0.02, 0.3, -0.4))):
            s, v = np.array([start]), np.array([velocity])
            k, xy, z, vz = engine._free_fall(s[:, :2], s[:, 2], v, np.array([0.74]))
            assert k[0] > 10
            ph.reset_pose(body, start, (0, 0, 0, 1), velocity)
            ph.step(int(k[0]))
            pos, _ = ph.pose(body)
            lin, _ = ph.velocity(body)
            assert pos == (*xy[0], z[0]) and lin == (velocity[0], velocity[1], vz[0])


def test_a_perturbed_release_ends_the_same_in_any_cell_and_after_any_history(setups):
    setup = setups["die_on_table"]
    states = _over_table(24)
    p = draw(setup.world.uncertainty, _nominal(setup), 0, (1,), np.arange(24))
    with _engine(setup, cells=5) as engine:
        many = engine.run(states, p)
        nominal_after = engine.run(states[:6])
    for i in (0, 13, 23):
        with _engine(setup, cells=1) as engine:
            alone = engine.run(states[i:i + 1], p[i:i + 1])
        assert np.array_equal(alone.final[0], many.final[i])
    with _engine(setup, cells=5) as engine:        # materials restored after a perturbed run
        fresh = engine.run(states[:6])
    assert np.array_equal(fresh.final, nominal_after.final)


def test_friction_and_velocity_reach_the_simulation(setups):
    """On the 45 degree mat a die stays only because mu > 1: halve it and it slides off."""
    setup = setups["die_on_inclined_table"]
    exp = setup.experiment
    state = np.array([[*exp.release.as_tuple()]])
    nominal = _nominal(setup)
    base = draw(Uncertainty(), nominal, 0, (1,), [0])
    slippery = base.copy()
    slippery[0, 0] = nominal.target_friction * 0.4
    with _engine(setup, cells=1) as engine:
        stays = engine.run(state, base)
        slides = engine.run(state, slippery)
        plain = engine.run(state)
    assert np.array_equal(stays.final, plain.final)           # zero perturbation: nominal world
    assert slides.final[0, 2] < stays.final[0, 2] - 0.1
    table = setups["die_on_table"]
    pushed = draw(Uncertainty(), _nominal(table), 0, (1,), [0])
    pushed[0, 11] = 0.5                                        # 0.5 m/s towards +x
    with _engine(table, cells=1) as engine:
        still = engine.run(np.array([[0.0, 0.0, 0.8, 0, 0, 0]]))
        moved = engine.run(np.array([[0.0, 0.0, 0.8, 0, 0, 0]]), pushed)
    assert moved.final[0, 0] > still.final[0, 0] + 0.03


def test_a_release_drifting_onto_the_table_is_not_skipped(setups):
    setup = setups["die_on_table"]
    state = np.array([[0.33, 0.0, 1.0, 0, 0, 0]])            # 3 cm past the edge
    towards = draw(Uncertainty(), _nominal(setup), 0, (1,), [0])
    towards[0, 11] = -0.3                                      # drifting back over the table
    with _engine(setup, cells=1) as engine:
        assert engine.run(state).status == ["skipped"]
        result = engine.run(state, towards)
    assert result.status == ["ok"] and result.final[0, 2] > 0.74


def test_a_malformed_perturbation_is_refused(setups):
    with _engine(setups["die_on_table"], cells=1) as engine:
        with pytest.raises(SbaesValueError, match="perturbation"):
            engine.run(np.zeros((2, 6)), np.zeros((2, 5)))


# -- labelling, the store, the document --------------------------------------------

def _uncertain(setup, model):
    return dataclasses.replace(setup, experiment=dataclasses.replace(setup.experiment,
                                                                     uncertainty=model))


@pytest.mark.slow
def test_labels_under_uncertainty_are_stored_with_their_perturbation(setups, tmp_path):
    setup = _uncertain(setups["die_on_table"], setups["die_on_table"].world.uncertainty)
    label_step(Run(setup, tmp_path / "one"), budget=60, seed=4, workers=1, chunk_size=30,
               sizes=("middle",))
    label_step(Run(setup, tmp_path / "two"), budget=60, seed=4, workers=2, chunk_size=30,
               sizes=("middle",))
    one = SampleStore(tmp_path / "one").read("middle")
    assert one.equals(SampleStore(tmp_path / "two").read("middle"))
    assert set(PERTURBATION) <= set(one.column_names)
    ids = one.column("sample_id").to_numpy()
    expected = draw(setup.experiment.uncertainty, _nominal(setup), 4, (8_000_000, 1), ids)
    stored = np.column_stack([one.column(c).to_numpy() for c in PERTURBATION])
    assert np.array_equal(stored, expected)
    nominal = tmp_path / "nominal"
    label_step(Run(setups["die_on_table"], nominal), budget=60, seed=4, workers=1, chunk_size=30,
               sizes=("middle",))
    plain = SampleStore(nominal).read("middle")
    assert not set(PERTURBATION) & set(plain.column_names)
    assert np.array_equal(plain.column("x").to_numpy(), one.column("x").to_numpy())
    # another model is another configuration: the store refuses to mix them
    other = _uncertain(setup, dataclasses.replace(setup.experiment.uncertainty, position=(0, 0)))
    with pytest.raises(StoreError):
        label_step(Run(other, tmp_path / "one"), budget=60, seed=4, workers=1, chunk_size=30,
                   sizes=("middle",))


def test_a_chunk_with_part_of_the_perturbation_is_refused(setups, tmp_path):
    from sbaes.sampling.schema import validate_result
    setup = _uncertain(setups["die_on_table"], NO_SPIN)
    label_step(Run(setup, tmp_path), budget=20, seed=1, workers=1, chunk_size=20, sizes=("middle",))
    table = SampleStore(tmp_path).read("middle")
    assert validate_result(table, "c.parquet").equals(table)
    with pytest.raises(StoreError, match="u_wz"):
        validate_result(table.drop(["u_wz"]), "c.parquet")
    bad = table.set_column(table.column_names.index("u_dx"), "u_dx",
                           pa.array(np.full(len(table), np.nan)))
    with pytest.raises(StoreError, match="u_dx"):
        validate_result(bad, "c.parquet")


def test_safe_region_scene_carries_the_model(setups):
    setup = setups["die_on_table"]
    post = {"required": ["on(die,table)"], "forbidden": []}
    assert scene_block(setup, experiment_frame(setup), post, EngineSettings(), {})["uncertainty"] is None
    block = scene_block(_uncertain(setup, NO_SPIN), experiment_frame(setup), post,
                        EngineSettings(), {})["uncertainty"]
    assert Uncertainty.from_dict(block) == NO_SPIN
    assert block["nominal"]["target_friction"] == setup.world.surfaces["table"].material.lateral_friction
    assert block["columns"] == list(PERTURBATION)
