"""A target-frame region belongs to the target: moving the table moves it and changes nothing else."""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from sbaes.io.experiments import load_setup
from sbaes.labeller import LabelConfig, label_states
from sbaes.learn.findhist import FindHist
from sbaes.logic.limits import derive_limits
from sbaes.model.experiment import PARAMETERS
from sbaes.model.frame import frame_of
from sbaes.sampling.sampler import sample_uniform
from support.frames import experiment_frame

MOVE = (0.03, -0.02, 0.06)


def _use_frame(sim, frame: str) -> None:
    text = sim.read_text().replace("frame: world", f"frame: {frame}")
    sim.write_text(text)


def _move_table(project) -> None:
    path = project / "domain" / "surfaces.yaml"
    text = path.read_text()
    old = "  table:\n    top_centre: [0.0, 0.0, 0.74]"
    assert old in text
    new = f"  table:\n    top_centre: [{MOVE[0]}, {MOVE[1]}, {0.74 + MOVE[2]:.2f}]"
    path.write_text(text.replace(old, new))


def _labels(sim, size, states, end):
    labels = label_states(LabelConfig(simulation=str(sim), end_atoms=end), size, states).labels
    return labels


@pytest.fixture()
def moved(project_copy):
    sim = project_copy / "simulations" / "die_on_table.yaml"
    _use_frame(sim, "target")
    before = load_setup(sim)
    moved_copy = project_copy / "moved"
    for folder in ("domain", "operators", "simulations"):
        shutil.copytree(project_copy / folder, moved_copy / folder)
    _move_table(moved_copy)
    after = load_setup(moved_copy / "simulations" / "die_on_table.yaml")
    return before, after


def test_moving_the_table_keeps_limits_and_moves_the_origin(moved):
    before, after = moved
    end = ("on(die,table)", "at_rest(die)")
    assert derive_limits(before, experiment_frame(before), end) == \
        derive_limits(after, experiment_frame(after), end)
    o1 = frame_of(before.world, "table", "target").origin
    o2 = frame_of(after.world, "table", "target").origin
    np.testing.assert_allclose(np.subtract(o2, o1), MOVE, atol=1e-12)


@pytest.mark.slow
def test_a_region_learned_at_one_table_position_holds_after_moving_it(moved):
    before, after = moved
    end = ("on(die,table)", "at_rest(die)", "upright(die)")
    limits = derive_limits(before, experiment_frame(before), end)["middle"]
    rng = np.random.default_rng(11)
    train = sample_uniform(limits, 3000, rng)
    y = _labels(before.experiment.source, "middle", train, end)
    learner = FindHist(threshold=0.9, grid="relevant").fit(train, y, limits)
    region = learner.region_
    assert not region.is_empty()
    probe = region.sample(400, np.random.default_rng(12), PARAMETERS)
    here = _labels(before.experiment.source, "middle", probe, end)
    there = _labels(after.experiment.source, "middle", probe, end)
    assert np.mean(here == 1) >= 0.9 and np.mean(there == 1) >= 0.9
    # The same releases relative to the table: the labels barely differ (only rounding
    # of the moved coordinates, which a tumbling die can amplify).
    assert np.mean(here == there) >= 0.97
    # The world poses the engine simulated did move with the table.
    geometry = before.world.geometry("die", "middle")
    w1 = frame_of(before.world, "table", "target").to_world(probe, geometry)
    w2 = frame_of(after.world, "table", "target").to_world(probe, geometry)
    np.testing.assert_allclose(w2[:, :3] - w1[:, :3], np.broadcast_to(MOVE, (len(probe), 3)),
                               atol=1e-12)
