"""The batched engine and the batched postcondition check against the one-at-a-time path."""
from __future__ import annotations

import numpy as np
import pytest

from sbaes.errors import SbaesValueError
from sbaes.model.experiment import Release
from sbaes.labeller import LabelConfig, label_states
from sbaes.sim.engine import BatchEngine, EngineSettings
from sbaes.sim.example import simulate_release
from sbaes.stages.describe import sentences
from sbaes.stages import Run


def _triple(out):
    return out.labels, out.result, out.failures


def _releases(n, seed=5, spread=0.38):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-spread, spread, n), rng.uniform(-spread, spread, n),
                            rng.uniform(0.76, 1.0, n), rng.uniform(-3, 3, (n, 3))])


@pytest.fixture(scope="module")
def die(setups, tmp_path_factory):
    setup = setups["die_on_table"]
    run = Run(setup, tmp_path_factory.mktemp("run"))
    return setup, run.description, run.postcondition


def test_a_release_ends_the_same_in_any_cell_and_after_any_history(die):
    setup, _, _ = die
    states = _releases(60, spread=0.25)
    with BatchEngine(setup.world, setup.experiment.scene, "die", "middle",
                     EngineSettings(cells=6), target="table") as engine:
        many = engine.run(states)
    for i in (0, 29, 59):
        with BatchEngine(setup.world, setup.experiment.scene, "die", "middle",
                         EngineSettings(cells=1), target="table") as engine:
            alone = engine.run(states[i:i + 1])
        assert np.array_equal(alone.final[0], many.final[i])
        assert alone.settle_time[0] == many.settle_time[i]


def test_batched_labels_equal_per_state_description(die):
    """One clingo solve over the batch gives what describing each end state alone gives."""
    setup, description, post = die
    states = _releases(120)
    with BatchEngine(setup.world, setup.experiment.scene, "die", "middle",
                     EngineSettings(skip_misses=False), target="table") as engine:
        result = engine.run(states)
        scene = engine.scene_state()
    labels, _ = post.check(result.end_states, scene)
    physics = setup.world.physics
    per_state = []
    for state in result.end_states:
        atoms = set(sentences({"s": state}, physics, scene)["s"])
        ok = set(post.required) <= atoms and not (set(post.forbidden) & atoms)
        per_state.append(1 if ok else -1)
    assert list(labels) == per_state
    assert 0.2 < np.mean(labels == 1) < 0.9        # a mixed set of successes and failures


def test_engine_agrees_with_the_example_simulation_on_clear_cases(die):
    setup, description, _ = die
    config = LabelConfig(simulation=setup.experiment.source, end_atoms=description.end)
    clear = np.array([[0.0, 0.0, 0.76, 0.0, 0.0, 0.0],      # low over the centre
                      [0.1, -0.1, 0.77, 0.2, 0.1, 0.0],
                      [0.36, 0.0, 0.8, 0.0, 0.0, 0.0],       # past the edge
                      [0.0, -0.39, 0.9, 1.0, 0.5, 0.2]])
    labels = label_states(config, "middle", clear).labels
    assert list(labels) == [1, 1, -1, -1]
    for row, label in zip(clear, labels):
        tr = simulate_release(setup, Release(*row))
        atoms = set(sentences({"e": tr.end}, setup.world.physics)["e"])
        assert ("on(die,table)" in atoms) == (label == 1)


def test_free_fall_shortcut_keeps_the_outcome(die):
    setup, _, _ = die
    states = _releases(20, spread=0.2)
    finals = []
    for free_fall in (True, False):
        with BatchEngine(setup.world, setup.experiment.scene, "die", "middle",
                         EngineSettings(free_fall=free_fall), target="table") as engine:
            finals.append(engine.run(states))
    fast, slow = finals
    # The hand-over state is Bullet's own, so contacts start identically; only the
    # phase of the rest checks differs.
    assert np.allclose(fast.final[:, :3], slow.final[:, :3], atol=2e-3)


def test_release_starting_inside_the_table_is_an_overlap_failure(die):
    setup, description, _ = die
    config = LabelConfig(simulation=setup.experiment.source, end_atoms=description.end)
    # die_on_table's parameters are in the target frame: z is the clearance, here 5 mm below the top.
    labels, result, _ = _triple(label_states(config, "middle", np.array([[0.0, 0.0, -0.005, 0, 0, 0]])))
    assert result.status == ["overlap"] and labels[0] == -1


def test_release_missing_every_body_is_skipped_as_a_failure(die):
    setup, description, _ = die
    config = LabelConfig(simulation=setup.experiment.source, end_atoms=description.end)
    labels, result, _ = _triple(label_states(config, "middle", np.array([[0.39, 0.39, 0.9, 0, 0, 0]])))
    assert result.status == ["skipped"] and labels[0] == -1


@pytest.fixture(scope="module")
def cluttered(tmp_path_factory):
    from sbaes.io.experiments import load_setup
    setup = load_setup("die_on_cluttered_table")
    run = Run(setup, tmp_path_factory.mktemp("clutter"))
    return run, run.description


def test_cluttered_table_needs_the_can_to_stay(cluttered):
    run, description = cluttered
    assert "stays(crisp_can)" in description.end
    assert "stays(crisp_can)" in run.postcondition.required


def test_die_released_over_the_can_fails_and_beside_it_succeeds(cluttered):
    run, description = cluttered
    setup = run.setup
    config = LabelConfig(simulation=setup.experiment.source, end_atoms=description.end)
    can_x, can_y = setup.experiment.clutter[0].position
    states = np.array([[can_x, can_y, 1.0, 0.3, 0.2, 0.1],        # onto the can's top
                       [can_x + 0.02, can_y, 1.0, 0.0, 0.0, 0.0],  # onto its rim
                       [-0.15, -0.1, 0.77, 0.0, 0.0, 0.0]])        # well beside it
    labels, result, failures = _triple(label_states(config, "middle", states, np.arange(3)))
    assert list(labels) == [-1, -1, 1]


def test_keep_others_false_drops_stays(cluttered, tmp_path):
    import dataclasses
    run, description = cluttered
    loose = dataclasses.replace(run.setup, experiment=dataclasses.replace(run.setup.experiment,
                                                                          keep_others=False))
    post = Run(loose, tmp_path, writable=False).postcondition_for(description.end)
    assert "stays(crisp_can)" not in post.required


@pytest.mark.parametrize("cells", [0, 31])
def test_a_cell_count_out_of_range_is_refused_by_name(cells):
    with pytest.raises(SbaesValueError, match="'cells' parameter of EngineSettings"):
        EngineSettings(cells=cells)


def test_a_nominal_batch_after_a_perturbed_one_ends_as_in_a_fresh_engine(setups):
    from sbaes.model.uncertainty import Nominal, draw
    setup = setups["die_on_table"]
    exp, world = setup.experiment, setup.world
    rng = np.random.default_rng(1)
    states = np.column_stack([rng.uniform(-0.2, 0.2, (8, 2)), rng.uniform(0.76, 0.8, 8),
                              np.zeros((8, 3))])
    perturbation = draw(world.uncertainty, Nominal.of(world, exp.object, exp.target), 3, (9, 1),
                        np.arange(2))

    def engine():
        return BatchEngine(world, exp.scene, exp.object, "middle", EngineSettings(cells=8),
                           max_time=exp.max_time, target=exp.target)
    with engine() as fresh:
        want = fresh.run(states)
    with engine() as used:
        used.run(states[:2], perturbation)       # cells 2..7 never run a release
        got = used.run(states)
    assert got.status == want.status and all(s == "ok" for s in got.status)
    assert np.array_equal(got.final, want.final) and np.array_equal(got.settle_time, want.settle_time)


def test_a_runaway_upward_jerk_times_out_within_max_time(setups):
    import time
    from sbaes.model.uncertainty import LINEAR_VELOCITY, PERTURBATION, Nominal
    setup = setups["die_on_table"]
    exp, world = setup.experiment, setup.world
    nominal = Nominal.of(world, exp.object, exp.target)
    row = np.zeros((1, len(PERTURBATION)))
    row[0, :5] = (nominal.target_friction, nominal.target_restitution, nominal.object_friction,
                  nominal.object_restitution, nominal.object_density)
    row[0, LINEAR_VELOCITY] = (0.0, 0.0, 1.0e5)            # 100 km/s upwards
    start = time.perf_counter()
    with BatchEngine(world, exp.scene, exp.object, "middle", EngineSettings(cells=1),
                     max_time=exp.max_time, target=exp.target) as engine:
        result = engine.run(np.array([[0.0, 0.0, 0.76, 0.0, 0.0, 0.0]]), row)
    assert time.perf_counter() - start < 30
    assert result.status[0] in ("timeout", "diverged")      # a failure either way


LEVERS_ON = dict(contact_processing_threshold=0.001, split_impulse=False,
                 restitution_velocity_threshold=0.5, object_margin=0.001, stall_window=0.3,
                 stall_tolerance=0.002, tip_angle=1.0, clutter_sleep=True, energy_decision=0.5)


def test_the_throughput_levers_are_off_by_default_and_out_of_the_hash():
    default = EngineSettings()
    assert all(getattr(default, k) in (None, False) for k in LEVERS_ON if k != "stall_tolerance")
    assert set(default.identity()) == {"cells", "time_step", "solver_iterations",
                                       "check_interval", "free_fall", "skip_misses"}
    assert EngineSettings(tip_angle=1.0).identity()["tip_angle"] == 1.0


def test_with_every_lever_on_the_die_lands_at_the_centre_and_falls_past_the_edge(die):
    setup, description, _ = die
    config = LabelConfig(simulation=setup.experiment.source, end_atoms=description.end,
                         engine=EngineSettings(**LEVERS_ON))
    clear = np.array([[0.0, 0.0, 0.005, 0.0, 0.0, 0.0],      # 5 mm over the centre
                      [0.36, 0.0, 0.05, 0.0, 0.0, 0.0]])     # past the edge
    out = label_states(config, "middle", clear)
    assert list(out.labels) == [1, -1]


def test_with_sleeping_clutter_the_die_over_the_can_still_fails_and_beside_it_lands(cluttered):
    run, description = cluttered
    setup = run.setup
    config = LabelConfig(simulation=setup.experiment.source, end_atoms=description.end,
                         engine=EngineSettings(clutter_sleep=True))
    can_x, can_y = setup.experiment.clutter[0].position
    states = np.array([[can_x, can_y, 1.0, 0.3, 0.2, 0.1],
                       [can_x + 0.02, can_y, 1.0, 0.0, 0.0, 0.0],
                       [-0.15, -0.1, 0.77, 0.0, 0.0, 0.0]])
    assert list(label_states(config, "middle", states, np.arange(3)).labels) == [-1, -1, 1]


def test_with_the_energy_decision_a_can_still_stands_at_the_centre_and_falls_past_the_edge(setups,
                                                                                          tmp_path):
    setup = setups["can_on_table"]
    run = Run(setup, tmp_path)
    states = np.array([[0.0, 0.0, 0.005, 0.05, 0.0, 0.0],     # low over the centre, a little tilted
                       [0.36, 0.0, 0.05, 0.0, 0.0, 0.0],      # past the edge
                       [0.0, 0.0, 0.005, 0.45, 0.0, 0.0]])    # past its tipping angle
    labels = []
    for engine in (EngineSettings(), EngineSettings(energy_decision=0.8, tip_angle=0.6)):
        config = LabelConfig(simulation=setup.experiment.source, end_atoms=run.end_atoms,
                             engine=engine)
        labels.append(list(label_states(config, "middle", states).labels))
    assert labels[0] == labels[1] == [1, -1, -1]
