"""Mesh objects: a cube given as a mesh is the box die to every part of sbaes that
matters (mass, inertia, lowest point, labels), and bad models are bad input."""
from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
import trimesh

from hostile._edit import append, edit
from sbaes.errors import InputError
from sbaes.io.experiments import load_setup
from sbaes.labeller.worker import LabelConfig, label_states
from sbaes.model.frame import centre_height
from sbaes.sim.physics import Physics

EDGE = 0.01


def cube_obj(edge: float = EDGE, offset=(0.3, -0.2, 0.1), drop_face: bool = False,
             inside_out: bool = False) -> str:
    """A closed cube (trimesh's) away from the file's origin: its centre of mass is not the
    origin, so the body frame must move to it."""
    cube = trimesh.creation.box(extents=(edge,) * 3)
    cube.apply_translation(offset)
    if drop_face:
        cube = trimesh.Trimesh(cube.vertices, cube.faces[2:], process=False)
    if inside_out:
        cube = trimesh.Trimesh(cube.vertices, cube.faces[:, ::-1], process=False)
    return cube.export(file_type="obj")


MESH_DIE = """  mesh_die:
    shape: mesh
    file: {file}
    symmetry: {symmetry}
    density: 1190
    lateral_friction: 1.0
    restitution: 0.5
    rolling_friction: 0.0001
    spinning_friction: 0.0001
"""


def with_mesh_die(project, text: str | None = None, *, symmetry: str = "cube",
                  file: str = "cube.obj", extra: str = "") -> object:
    (project / "domain" / "cube.obj").write_text(cube_obj() if text is None else text)
    append(project / "domain" / "objects.yaml", MESH_DIE.format(file=file, symmetry=symmetry)
           + extra)
    edit(project / "domain" / "robot.yaml", "    box: [0.005, 0.015]",
         "    box: [0.005, 0.015]\n    mesh_die: [0.005, 0.015]")
    return load_setup(project / "simulations" / "die_on_table.yaml")


def test_mass_and_inertia_of_a_mesh_cube_are_the_box_die(project_copy):
    world = with_mesh_die(project_copy).world
    die, mesh = world.objects["die"], world.objects["mesh_die"]
    for size in ("small", "middle", "large"):
        g_box, g_mesh = world.sizes("die")[size], world.sizes("mesh_die")[size]
        assert g_mesh.largest_extent == pytest.approx(g_box.largest_extent)
        assert mesh.mass(g_mesh) == pytest.approx(die.mass(g_box), rel=1e-9)
        a = g_box.largest_extent
        expected = die.mass(g_box) * a * a / 6          # a solid cube about any axis
        np.testing.assert_allclose(g_mesh.inertia_diagonal(mesh.density), [expected] * 3,
                                   rtol=1e-9)
        assert g_mesh.half_diagonal == pytest.approx(g_box.half_diagonal)
    # ... and pybullet is told that inertia, about the centre (not the file's origin).
    with Physics(0.001, 10) as ph:
        g = world.sizes("mesh_die")["middle"]
        body = ph.add_object(g, (0, 0, 1), (0, 0, 0, 1), mass=mesh.mass(g), material=mesh.material)
        info = p.getDynamicsInfo(body, -1, physicsClientId=ph.client)
        np.testing.assert_allclose(info[2], g.inertia_diagonal(mesh.density), rtol=1e-6)
        lo, hi = ph.aabb(body)
        np.testing.assert_allclose((np.add(lo, hi)) / 2, (0, 0, 1), atol=1e-9)


def test_lowest_point_of_a_mesh_cube_is_the_box_formula(project_copy):
    world = with_mesh_die(project_copy).world
    rpy = np.random.default_rng(7).uniform(-np.pi, np.pi, size=(100, 3))
    for size in ("small", "large"):
        np.testing.assert_allclose(centre_height(world.sizes("mesh_die")[size], rpy),
                                   centre_height(world.sizes("die")[size], rpy), atol=1e-12)


def test_pybullet_data_models_load_with_their_collision(setups):
    world = setups["die_on_table"].world
    mug, lego = world.objects["mug"], world.objects["lego_brick"]
    assert mug.geometry.mesh.pieces == 6                   # the cup and five handle pieces
    assert mug.mass() == pytest.approx(0.35)
    assert lego.geometry.half_extents == pytest.approx((0.016, 0.016, 0.0115), abs=1e-6)
    assert world.sizes("mug")["large"].largest_extent == pytest.approx(0.14)


@pytest.mark.slow
def test_a_mesh_cube_is_labelled_like_the_box_die(project_copy):
    setup = with_mesh_die(project_copy)
    sim = str(project_copy / "simulations" / "die_on_table.yaml")
    rng = np.random.default_rng(11)
    n = 2000
    # Releases where the outcome is in doubt: over the table and past its edge, any orientation.
    states = np.column_stack([rng.uniform(-0.35, 0.35, n), rng.uniform(-0.35, 0.35, n),
                              rng.uniform(0.0, 0.2, n), *rng.uniform(-np.pi, np.pi, (3, n))])
    rates = {}
    for name in ("die", "mesh_die"):
        end = (f"at_rest({name})", f"on({name},table)", f"touching({name},table)",
               f"upright({name})")
        config = LabelConfig(simulation=sim, end_atoms=end,
                             object=None if name == "die" else name)
        rates[name] = float(np.mean(label_states(config, "middle", states).labels == 1))
    assert 0.3 < rates["die"] < 0.8
    assert abs(rates["die"] - rates["mesh_die"]) <= 0.01, rates
    assert setup.world.objects["mesh_die"].symmetry == "cube"


@pytest.mark.parametrize("text, extra, match", [
    (cube_obj(drop_face=True), "", "not watertight"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n", "", "flat mesh"),
    ("this is not a mesh\n", "", "mesh_die"),
    (cube_obj(), "    scale: 0\n", "positive"),
    (cube_obj(), "    scale: -2\n", "positive"),
    (cube_obj(inside_out=True), "", "inside out"),
    (cube_obj(), "    mass: 0.001\n", "exactly one of density"),
])
def test_bad_meshes_are_refused(project_copy, text, extra, match):
    with pytest.raises(InputError, match=match) as info:
        with_mesh_die(project_copy, text, extra=extra)
    assert "objects.yaml" in str(info.value) and "\n" not in str(info.value)


def test_an_open_mesh_with_a_mass_takes_its_hull(project_copy):
    text = cube_obj(drop_face=True)
    (project_copy / "domain" / "cube.obj").write_text(text)
    append(project_copy / "domain" / "objects.yaml",
           MESH_DIE.format(file="cube.obj", symmetry="none").replace("density: 1190",
                                                                     "mass: 0.00119"))
    edit(project_copy / "domain" / "robot.yaml", "    box: [0.005, 0.015]",
         "    box: [0.005, 0.015]\n    mesh_die: [0.005, 0.015]")
    spec = load_setup(project_copy / "simulations" / "die_on_table.yaml").world.objects["mesh_die"]
    assert spec.geometry.mesh.mass_from == "hull"
    assert spec.mass() == pytest.approx(0.00119)


def test_a_urdf_with_joints_and_a_false_symmetry_are_refused(project_copy):
    urdf = ("<robot name='r'><link name='a'><collision><geometry><mesh filename='cube.obj'/>"
            "</geometry></collision></link><link name='b'/><joint name='j' type='fixed'>"
            "<parent link='a'/><child link='b'/></joint></robot>")
    (project_copy / "domain" / "two.urdf").write_text(urdf)
    with pytest.raises(InputError, match="2 links and 1 joints"):
        with_mesh_die(project_copy, file="two.urdf")


def test_a_symmetry_the_mesh_has_not_is_refused(project_copy):
    bar = trimesh.creation.box(extents=(0.03, 0.01, 0.01)).export(file_type="obj")
    with pytest.raises(InputError, match="does not look the same") as info:
        with_mesh_die(project_copy, bar, symmetry="cube")
    assert info.value.key == "objects.mesh_die.symmetry"


def test_a_mug_cannot_claim_to_be_a_cylinder(project_copy):
    edit(project_copy / "domain" / "objects.yaml",
         "    symmetry: none                       # the handle",
         "    symmetry: cylinder")
    with pytest.raises(InputError, match="turn about its local z axis"):
        load_setup(project_copy / "simulations" / "die_on_table.yaml")


def test_a_mug_lying_on_its_side_is_a_failure_where_upright_is_required(setups):
    sim = setups["die_on_table"].experiment.source
    end = ("at_rest(mug)", "on(mug,table)", "touching(mug,table)", "upright(mug)")
    config = LabelConfig(simulation=str(sim), end_atoms=end, object="mug")
    states = np.array([[0.0, 0.0, 0.005, 0.0, 0.0, 0.0],          # standing, 5 mm above
                       [0.0, 0.0, 0.005, np.pi / 2, 0.0, 0.0]])   # on its side
    out = label_states(config, "middle", states)
    assert list(out.labels) == [1, -1]
    assert out.result.status == ["ok", "ok"]


def test_a_mug_upside_down_is_not_upright_but_a_die_or_a_pencil_is(setups):
    from sbaes.sim.physics import quaternion, tilt
    flipped = quaternion((np.pi, 0.0, 0.0))
    assert tilt(flipped, "none") == pytest.approx(np.pi)          # one way up: its +z
    assert tilt(flipped, "cube") == pytest.approx(0.0, abs=1e-9)
    assert tilt(flipped, "cylinder") == pytest.approx(0.0, abs=1e-9)
    sim = setups["die_on_table"].experiment.source
    end = ("at_rest(mug)", "on(mug,table)", "touching(mug,table)", "upright(mug)")
    config = LabelConfig(simulation=str(sim), end_atoms=end, object="mug")
    states = np.array([[0.0, 0.0, 0.005, 0.0, 0.0, 0.0],          # standing
                       [0.0, 0.0, 0.005, np.pi, 0.0, 0.0]])       # on its rim, upside down
    out = label_states(config, "middle", states)
    assert list(out.labels) == [1, -1]


def test_the_command_line_names_file_and_key_of_a_model_outside_the_domain(project_copy):
    from hostile._edit import refused
    append(project_copy / "domain" / "objects.yaml",
           MESH_DIE.format(file="../../etc/passwd.obj", symmetry="none"))
    error = refused(project_copy, match="inside its folder")
    assert error.key == "objects.mesh_die.file" and error.path.endswith("objects.yaml")


def test_the_configuration_hash_follows_the_model_content(project_copy):
    from sbaes.io.canonical import config_hash, plain
    first = with_mesh_die(project_copy).world.objects["mesh_die"]
    (project_copy / "domain" / "cube.obj").write_text(cube_obj(edge=0.0101))
    again = load_setup(project_copy / "simulations" / "die_on_table.yaml").world.objects["mesh_die"]
    assert config_hash({"object": first}) != config_hash({"object": again})
    block = plain(first)["geometry"]["mesh"]
    assert block["digest"] == first.geometry.mesh.source.digest and "hull" not in block
    # A primitive's configuration has no key it did not have before meshes existed.
    die = load_setup(project_copy / "simulations" / "die_on_table.yaml").world.objects["die"]
    assert set(plain(die.geometry)) == {"shape", "half_extents"}
