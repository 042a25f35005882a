"""Real physics: where a released die or pencil ends, and that it is repeatable."""
from __future__ import annotations

import pytest

from sbaes.model.experiment import Release
from sbaes.sim.example import simulate_release
from sbaes.stages.describe import describe, sentences

EXPECTED_END = {
    "die_on_table": {"on(die,table)", "at_rest(die)"},
    "die_on_inclined_table": {"on(die,inclined_table)", "at_rest(die)"},
    "pencil_into_box": {"inside(pencil,box)", "at_rest(pencil)", "upright(pencil)"},
    "can_on_table": {"on(crisp_can,table)", "at_rest(crisp_can)", "upright(crisp_can)"},
    "pencil_into_full_box": {"inside(pencil,box)", "at_rest(pencil)", "upright(pencil)",
                             "stays(pencil_a)", "stays(pencil_b)", "stays(pencil_c)"},
}


def _end_atoms(setup, release, size="middle"):
    tr = simulate_release(setup, release, size)
    return set(sentences({"end": tr.end}, setup.world.physics)["end"]), tr


@pytest.mark.parametrize("name", sorted(EXPECTED_END))
def test_example_simulations_give_their_expected_sentences(setups, name):
    d = describe(setups[name])
    assert EXPECTED_END[name] <= set(d.end)
    assert "held(" + setups[name].experiment.object + ")" in d.start
    assert d.trajectory.status == "at_rest"


@pytest.mark.parametrize("size", ["small", "middle", "large"])
def test_die_released_low_over_the_centre_lands_on_the_table(setups, size):
    release = Release(0.05, -0.05, 0.77, 0.3, 0.2, 0.1)
    atoms, tr = _end_atoms(setups["die_on_table"], release, size)
    assert {"on(die,table)", "at_rest(die)"} <= atoms
    assert "on_floor(die)" not in atoms
    assert abs(tr.end.body("die").position[0] - 0.05) < 0.05


@pytest.mark.parametrize("size", ["small", "middle", "large"])
def test_die_released_past_the_edge_ends_on_the_floor(setups, size):
    atoms, tr = _end_atoms(setups["die_on_table"], Release(0.36, 0.0, 0.8), size)
    assert "on_floor(die)" in atoms
    assert not any(a.startswith("on(die,") for a in atoms)
    assert tr.end.body("die").position[2] < 0.05


@pytest.mark.parametrize("size", ["small", "middle", "large"])
def test_gently_placed_die_stays_on_the_inclined_top(setups, size):
    setup = setups["die_on_inclined_table"]
    geometry = setup.world.sizes("die")[size]
    surface = setup.world.surfaces["inclined_table"]
    centre = [c + n * (geometry.half_extents[0] + 0.001)
              for c, n in zip(surface.top_centre, surface.normal)]
    base = setup.experiment.release
    atoms, tr = _end_atoms(setup, Release(*centre, base.roll, base.pitch, base.yaw), size)
    assert {"on(die,inclined_table)", "at_rest(die)"} <= atoms
    moved = sum((a - b) ** 2 for a, b in zip(tr.end.body("die").position, centre)) ** 0.5
    assert moved < 0.01


def test_die_dropped_high_on_the_inclined_top_slides_or_tumbles_off(setups):
    atoms, _ = _end_atoms(setups["die_on_inclined_table"], Release(0.2, 0.0, 0.95, 0.4, 0.0, 0.0))
    assert "on(die,inclined_table)" not in atoms


def test_pencil_dropped_beside_the_box_is_not_inside(setups):
    atoms, _ = _end_atoms(setups["pencil_into_box"], Release(0.15, 0.0, 0.85, 0.0, 0.0, 0.0))
    assert "inside(pencil,box)" not in atoms


def test_same_release_gives_the_same_trajectory(setups):
    setup = setups["die_on_table"]
    release = Release(0.1, 0.1, 0.9, 1.0, 0.5, -0.5)
    a = simulate_release(setup, release, record_every=0.05)
    b = simulate_release(setup, release, record_every=0.05)
    assert a.frames == b.frames
    assert a.end.body("die").position == b.end.body("die").position


@pytest.mark.parametrize("size", ["small", "large"])
def test_a_can_released_past_its_tipping_angle_falls_over(setups, size):
    """The paper's Figure 1, scenario 1: released tilted, the tall can does not stay standing."""
    setup = setups["can_on_table"]
    geometry = setup.world.sizes("crisp_can")[size]
    tilt = 0.5                                   # rad; the tipping angle is atan(r / l) = 0.32
    import math
    h = geometry.half_extents[2] * math.cos(tilt) + geometry.radius * math.sin(tilt)
    atoms, _ = _end_atoms(setup, Release(0.0, 0.0, 0.74 + 0.002 + h, tilt, 0.0, 0.0), size)
    assert "upright(crisp_can)" not in atoms
    upright, _ = _end_atoms(setup, Release(0.0, 0.0, 0.74 + 0.005 + geometry.half_extents[2]), size)
    assert {"upright(crisp_can)", "on(crisp_can,table)", "at_rest(crisp_can)"} <= upright
