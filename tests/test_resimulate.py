"""safe_region.json's scene block is enough to re-simulate the region with plain pybullet.

For every experiment in simulations/, a few hundred releases across the sizes
are labelled by sbaes's own labeller; then ``support/resimulate.py``, which
knows nothing of sbaes, rebuilds the world from the JSON text of the block
alone, simulates the same releases and decides success by the block's rule.
Measured agreement (100 releases per size, 50 at a held-out extent): 1.000
for every experiment and size against a one-cell engine; against the default
eight-cell engine 1.000 as well, except pencil_into_box small 0.99 (cells that
share a world are not quite independent for the pencil in its box; the
constraint solver batches them).
"""
from __future__ import annotations

import functools
import json
import math
import tempfile

import numpy as np
import pytest

from sbaes.stages.describe import describe
from sbaes.io.experiments import PROJECT_ROOT, load_setup
from sbaes.labeller import LabelConfig, label_states
from sbaes.logic.limits import derive_limits
from sbaes.logic.postconditions import Postcondition, required_end_atoms
from sbaes.sampling.sampler import chunk_rng, sample_uniform
from sbaes.sim.engine import BatchEngine, EngineSettings
from sbaes.sim.scene_spec import scene_block
from sbaes.stages.models import keep_models

from support import resimulate  # noqa: E402
from support.frames import experiment_frame

EXPERIMENTS = sorted(p.stem for p in (PROJECT_ROOT / "simulations").glob("*.yaml"))
SIZES = ("small", "middle", "large")
PER_SIZE = 100
HELD_OUT = "held_out"          # an extent between small and middle, as validation uses
AGREEMENT = 0.97               # against the default engine (its cells share one world)


class Case:
    """One experiment: its scene block as JSON text, releases and their stored labels."""

    def __init__(self, name: str) -> None:
        setup = load_setup(name)
        exp, world = setup.experiment, setup.world
        description = describe(setup)
        end = required_end_atoms(exp, description.end)
        post = Postcondition.compile(setup.operator, exp.object, exp.target, end, world.physics)
        sizes = world.sizes(exp.object)
        extent = math.sqrt(sizes["small"].largest_extent * sizes["middle"].largest_extent)
        extra = {HELD_OUT: world.geometry(exp.object, extent)}
        success = {"required": list(post.required), "forbidden": list(post.forbidden)}
        self.text = json.dumps(scene_block(setup, experiment_frame(setup), success,
                                           EngineSettings(), extra),
                               allow_nan=False)
        limits = derive_limits(setup, experiment_frame(setup), description.end)
        config = LabelConfig(str(exp.source), end)
        single = LabelConfig(str(exp.source), end, EngineSettings(cells=1))
        self.setup, self.extent = setup, extent
        # A mesh object's files, where a run directory keeps them (nothing for primitives).
        self.run_dir = tempfile.mkdtemp(prefix="sbaes-resimulate-")
        keep_models(setup, self.run_dir)
        self.states, self.labels, self.single = {}, {}, {}
        for k, size in enumerate((*SIZES, HELD_OUT)):
            n = PER_SIZE if size != HELD_OUT else PER_SIZE // 2
            states = sample_uniform(limits[size if size != HELD_OUT else "small"], n,
                                    chunk_rng(7, k, 0))
            engine_size = extent if size == HELD_OUT else size
            self.states[size] = states
            self.labels[size] = label_states(config, engine_size, states).labels
            self.single[size] = label_states(single, engine_size, states).labels

    def block(self) -> dict:
        return json.loads(self.text)


@functools.lru_cache(maxsize=None)
def _case(name: str) -> Case:
    return Case(name)


@pytest.fixture(params=EXPERIMENTS)
def case(request) -> Case:
    return _case(request.param)


def _agreement(block: dict, case: Case, stored: dict) -> dict[str, float]:
    return {size: float(np.mean(np.asarray(resimulate.labels(block, size, states,
                                                             run_dir=case.run_dir))
                                == stored[size]))
            for size, states in case.states.items()}


@pytest.mark.slow
def test_the_block_alone_reproduces_the_stored_labels(case):
    block = case.block()
    exact = _agreement(block, case, case.single)
    assert exact == {size: 1.0 for size in case.states}, exact
    batched = _agreement(block, case, case.labels)
    assert min(batched.values()) >= AGREEMENT, batched
    # Both outcomes occur, so agreement is not the trivial "everything fails".
    pooled = np.concatenate(list(case.labels.values()))
    assert 0.05 < np.mean(pooled == 1) < 0.95


@pytest.mark.slow
def test_without_the_rolling_friction_of_the_slope_the_labels_are_not_reproduced():
    case = _case("die_on_inclined_table")
    block = case.block()
    for body in block["bodies"]:
        body["dynamics"].pop("rollingFriction")
        body["dynamics"].pop("spinningFriction")
    assert np.mean(list(_agreement(block, case, case.single).values())) < 0.9


@pytest.mark.slow
def test_the_crisp_can_is_in_the_block_and_must_stay():
    case = _case("die_on_cluttered_table")
    block = case.block()
    can = next(b for b in block["bodies"] if b["name"] == "crisp_can")
    world = case.setup.world
    assert can["kind"] == "obstacle" and can["free"] and can["must_stay"]
    assert can["mass"] == pytest.approx(world.objects["crisp_can"].mass())
    assert "stays(crisp_can)" in block["success"]["required"]
    # Without it, nothing that needs it to stay can succeed.
    block["bodies"] = [b for b in block["bodies"] if b["name"] != "crisp_can"]
    assert np.mean(list(_agreement(block, case, case.single).values())) < 0.7


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_the_block_holds_what_pybullet_holds_in_the_engine(name):
    """Every body's mass, friction, restitution and margin as the engine's world has them."""
    import pybullet as p
    setup = load_setup(name)
    exp = setup.experiment
    block = json.loads(json.dumps(scene_block(setup, experiment_frame(setup), {"required": [], "forbidden": []},
                                              EngineSettings(), {})))
    for size in SIZES:
        with BatchEngine(setup.world, exp.scene, exp.object, size, EngineSettings(cells=1),
                         target=exp.target, clutter=exp.clutter) as engine:
            client = engine.physics.client
            ids = engine.slots[0].cell.ids
            assert set(ids) == {b["name"] for b in block["bodies"]} | {block["object"]["name"]}
            assert p.getPhysicsEngineParameters(physicsClientId=client)["fixedTimeStep"] == \
                block["time_step"][size]
            for body in (*block["bodies"], block["object"]):
                info = p.getDynamicsInfo(ids[body["name"]], -1, physicsClientId=client)
                mass = body["mass"][size] if isinstance(body["mass"], dict) else body["mass"]
                assert info[0] == pytest.approx(mass, rel=1e-12)
                # Single precision inside pybullet.  (Its getDynamicsInfo does not report
                # the restitution of maximal-coordinate bodies; the bounce shows it is set.)
                held = {"lateralFriction": info[1], "rollingFriction": info[6],
                        "spinningFriction": info[7]}
                assert held == pytest.approx({k: body["dynamics"][k] for k in held}, rel=1e-6)
                assert held == pytest.approx(dict(zip(held, (
                    body["lateral_friction"], body["rolling_friction"],
                    body["spinning_friction"]))), rel=1e-6)
                assert body["dynamics"]["restitution"] == body["restitution"]
                if body["collision_margin"] is not None:
                    assert info[11] == pytest.approx(body["collision_margin"])
