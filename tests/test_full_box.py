"""Clutter inside a container: put in tilted, settled once, restored for every release."""
from __future__ import annotations

import math

import pytest

from sbaes.errors import InputError
from sbaes.io.experiments import load_setup
from sbaes.sim.clutter import _poses, clutter_poses


def test_the_pencils_in_the_holder_are_settled_leaning_and_stay_so(setups):
    setup = setups["pencil_into_full_box"]
    world, exp = setup.world, setup.experiment
    poses = clutter_poses(world, exp.scene, exp.clutter)
    assert [name for name, _, _ in poses] == ["pencil_a", "pencil_b", "pencil_c"]
    box = world.containers["box"]
    (x1, x2), (y1, y2), (floor, rim) = box.cavity
    for (name, position, rpy), item in zip(poses, exp.clutter):
        tilt = math.acos(math.cos(rpy[0]) * math.cos(rpy[1]))
        assert 0.05 < tilt < 0.35                      # leaning against the walls, not lying
        assert x1 < position[0] < x2 and y1 < position[1] < y2 and floor < position[2] < rim
        # Settling moved them off the pose they were put in.
        assert math.dist(position[:2], item.position) > 1e-4
    # Settled means at rest: settling again from there moves nothing noticeably.
    again = {n: p for n, p, _ in _poses(world, exp.scene, tuple(
        type(c)(c.name, c.object, c.on, (p[0], p[1]), r[2], r[0], r[1])
        for c, (_, p, r) in zip(exp.clutter, poses)))}
    for name, position, _ in poses:
        assert math.dist(again[name], position) < 0.003


def test_clutter_outside_the_opening_is_refused(project_copy):
    sim = project_copy / "simulations" / "pencil_into_full_box.yaml"
    sim.write_text(sim.read_text().replace("position: [0.012, 0.012]", "position: [0.2, 0.012]"))
    with pytest.raises(InputError) as err:
        load_setup(sim)
    assert "clutter.0.position" in str(err.value) and "opening" in str(err.value)
