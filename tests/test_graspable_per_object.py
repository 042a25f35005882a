"""The graspable range is per object, falling back to the shape: a 4 cm cube and a
1 cm die live in one domain, each with its own smallest and largest size."""
from __future__ import annotations

import pytest

from hostile._edit import append, edit
from sbaes.errors import InputError
from sbaes.io.experiments import load_setup

CUBE = """  wooden_cube:
    shape: box
    size: [0.04, 0.04, 0.04]
    symmetry: cube
    density: 700
    lateral_friction: 0.8
    restitution: 0.3
"""


def _simulation(project):
    return project / "simulations" / "die_on_table.yaml"


def test_a_cube_outside_the_box_range_is_refused_with_the_hint(project_copy):
    append(project_copy / "domain" / "objects.yaml", CUBE)
    with pytest.raises(InputError, match="robot.graspable.wooden_cube: \\[lo, hi\\]") as info:
        load_setup(_simulation(project_copy))
    assert info.value.key == "robot.graspable.box"


def test_an_object_of_its_own_range_lives_beside_the_die(project_copy):
    append(project_copy / "domain" / "objects.yaml", CUBE)
    edit(project_copy / "domain" / "robot.yaml", "    box: [0.005, 0.015]",
         "    box: [0.005, 0.015]\n    wooden_cube: [0.03, 0.06]")
    world = load_setup(_simulation(project_copy)).world
    cube, die = world.sizes("wooden_cube"), world.sizes("die")
    assert cube["small"].largest_extent == pytest.approx(0.03)
    assert cube["large"].largest_extent == pytest.approx(0.06)
    assert die["small"].largest_extent == pytest.approx(0.005)     # the shape's, unchanged
    assert die["large"].largest_extent == pytest.approx(0.015)


def test_a_range_for_an_unknown_name_is_refused(project_copy):
    edit(project_copy / "domain" / "robot.yaml", "    box: [0.005, 0.015]",
         "    box: [0.005, 0.015]\n    teapot: [0.1, 0.2]")
    with pytest.raises(InputError, match="neither a shape") as info:
        load_setup(_simulation(project_copy))
    assert info.value.key == "robot.graspable.teapot"


def test_another_objects_range_leaves_the_die_runs_identity(project_copy):
    from sbaes.stages.identity import identity
    before = identity(load_setup(_simulation(project_copy)))
    append(project_copy / "domain" / "objects.yaml", CUBE)
    edit(project_copy / "domain" / "robot.yaml", "    box: [0.005, 0.015]",
         "    box: [0.005, 0.015]\n    wooden_cube: [0.03, 0.06]")
    assert identity(load_setup(_simulation(project_copy))) == before
    edit(project_copy / "domain" / "robot.yaml", "    box: [0.005, 0.015]", "    box: [0.005, 0.016]")
    assert identity(load_setup(_simulation(project_copy))) != before    # the die's own range counts
