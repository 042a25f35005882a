"""Static scene bodies from URDF files: pybullet_data's tray as a container.

The cavity the logic reads is derived from the tray's collision boxes; a die
released over its centre ends inside it, one released past its rim does not;
bodies the logic cannot reason over, or placed nonsensically, are refused with
one line naming the file and key.
"""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sbaes.io.experiments import load_setup
from sbaes.io.world import load_world
from sbaes.model.experiment import Release
from sbaes.model.frame import target_origin
from sbaes.sim.engine import BatchEngine, EngineSettings
from sbaes.sim.example import simulate_release
from sbaes.stages.describe import describe, sentences
from support.scenes import write_die_into_tray


@pytest.fixture()
def die_into_tray(project_copy: Path) -> Path:
    return write_die_into_tray(project_copy)


def test_the_cavity_of_traybox_is_the_box_inscribed_between_its_links(setups):
    """Worked out by hand from traybox.urdf: a floor .6 x .6 x .02 centred 5 mm up, four
    walls .02 thick and .15 high centred .25 out and .059 up, leaning out by .5755 rad."""
    tray = setups["die_on_table"].world.containers["tray"]
    model = tray.file
    assert model.geometry == "derived" and model.source == "pybullet_data:tray/traybox.urdf"
    s, (px, py, pz) = model.scale, model.position
    lean = 0.575469961
    inner = 0.25 - 0.01 * math.cos(lean) - 0.075 * math.sin(lean)   # a wall's innermost corner
    rim = 0.059 + 0.01 * math.sin(lean) + 0.075 * math.cos(lean)     # a wall's highest corner
    expected = ((px - s * inner, px + s * inner), (py - s * inner, py + s * inner),
                (pz + s * 0.015, pz + s * rim))
    assert np.allclose(tray.cavity, expected, atol=1e-12)
    # The releasing frame's origin is the cavity floor's centre.
    assert target_origin(setups["die_on_table"].world, "tray") == pytest.approx((px, py, pz + s * 0.015))


def test_a_die_released_over_the_centre_of_the_tray_lands_inside(die_into_tray):
    setup = load_setup(die_into_tray)
    description = describe(setup)
    assert {"inside(die,tray)", "on(die,tray)", "at_rest(die)"} <= set(description.end)


def test_a_die_released_past_the_rim_lands_on_the_table_not_in_the_tray(die_into_tray):
    setup = load_setup(die_into_tray)
    tray = setup.world.containers["tray"]
    x = tray.cavity[0][1] + 0.1          # beyond the tray's outer edge, over the table
    trajectory = simulate_release(setup, Release(x, 0.0, 0.77, 0.0, 0.0, 0.0))
    end = describe_end(setup, trajectory)
    assert trajectory.status == "at_rest"
    assert "on(die,table)" in end and "inside(die,tray)" not in end


def describe_end(setup, trajectory) -> set[str]:
    return set(sentences({"end": trajectory.end}, setup.world.physics)["end"])


def test_the_engine_loads_the_tray_in_every_cell_and_labels_as_the_example(die_into_tray):
    """Eight cells each load the URDF; a release over the centre ends inside in every one."""
    setup = load_setup(die_into_tray)
    exp = setup.experiment
    tray = setup.world.containers["tray"]
    x1, x2 = tray.cavity[0]
    states = np.array([[0.0, 0.0, 0.77, 0, 0, 0]] * 8 + [[x2 + 0.1, 0.0, 0.77, 0, 0, 0]] * 8)
    with BatchEngine(setup.world, exp.scene, exp.object, "middle", EngineSettings(cells=8),
                     target=exp.target) as engine:
        result = engine.run(states)
    ends = [s.bodies[0].position for s in result.end_states]
    inside = [x1 <= p[0] <= x2 and tray.cavity[2][0] <= p[2] <= tray.cavity[2][1] for p in ends]
    assert inside == [True] * 8 + [False] * 8


TRAY = "  tray:\n    # pybullet's tray"


def _replace_tray(project: Path, entry: str) -> None:
    path = project / "domain" / "containers.yaml"
    text = path.read_text(encoding="utf-8")
    head = text[:text.index(TRAY)]
    path.write_text(head + entry, encoding="utf-8")


def _describe(project: Path, simulation: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sbaes", "describe", str(simulation),
                           "--run", str(project / "run")], capture_output=True, text=True,
                          timeout=120)


HOSTILE = {
    "missing file": ("    urdf: no_such_tray.urdf\n    position: [0, 0, 0.74]\n",
                     "containers.tray.urdf", "cannot read"),
    "zero scale": ("    urdf: pybullet_data:tray/traybox.urdf\n    position: [0, 0, 0.74]\n"
                   "    scale: 0\n", "containers.tray.scale", "positive"),
    "huge scale": ("    urdf: pybullet_data:tray/traybox.urdf\n    position: [0, 0, 0.74]\n"
                   "    scale: 1000\n", "containers.tray.scale", "<= 100"),
    "no derivable cavity": ("    urdf: pybullet_data:objects/mug.urdf\n    position: [0, 0, 0.74]\n",
                            "containers.tray.cavity", "cannot be derived"),
    "cavity outside the body": ("    urdf: pybullet_data:tray/traybox.urdf\n"
                                "    position: [0, 0, 0.74]\n"
                                "    cavity: {centre: [0, 0, 0.5], size: [0.2, 0.2, 0.1]}\n",
                                "containers.tray.cavity", "outside the body"),
    "tilted container": ("    urdf: pybullet_data:tray/traybox.urdf\n    position: [0, 0, 0.74]\n"
                         "    orientation_rpy: [0.1, 0, 0]\n", "containers.tray.orientation_rpy",
                         "level"),
    "a URL": ("    urdf: https://example.com/tray.urdf\n    position: [0, 0, 0.74]\n",
              "containers.tray.urdf", "URL"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_a_urdf_body_the_logic_cannot_use_is_refused_in_one_line(case, die_into_tray):
    project = die_into_tray.parents[1]
    entry, key, words = HOSTILE[case]
    _replace_tray(project, "  tray:\n" + entry + "    lateral_friction: 0.5\n    restitution: 0.1\n")
    done = _describe(project, die_into_tray)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "containers.yaml" in lines[0] and key in lines[0] and words in lines[0], lines[0]
    assert not (project / "run").exists()


def test_a_urdf_surface_without_a_derivable_top_is_refused(project_copy):
    path = project_copy / "domain" / "surfaces.yaml"
    path.write_text(path.read_text(encoding="utf-8") +
                    "  shelf:\n    urdf: pybullet_data:tray/traybox.urdf\n"
                    "    position: [1.0, 0, 0.5]\n    lateral_friction: 0.5\n"
                    "    restitution: 0.1\n", encoding="utf-8")
    with pytest.raises(Exception) as caught:
        load_world(project_copy / "domain")
    assert "surfaces.shelf.top" in str(caught.value) and "cannot be derived" in str(caught.value)


def test_a_declared_top_places_the_support_face_and_the_frame(project_copy):
    """The tray's floor declared as a shelf's top face: its centre, turned and scaled with
    the body, is the surface's top centre (the target frame's origin)."""
    path = project_copy / "domain" / "surfaces.yaml"
    path.write_text(path.read_text(encoding="utf-8") +
                    "  shelf:\n    urdf: pybullet_data:tray/traybox.urdf\n"
                    "    position: [1.0, 0.5, 0.5]\n    orientation_rpy: [0, 0, 1.5707963267948966]\n"
                    "    scale: 2.0\n"
                    "    top: {centre: [0.1, 0, 0.005], size: [0.4, 0.6, 0.02]}\n"
                    "    lateral_friction: 0.5\n    restitution: 0.1\n", encoding="utf-8")
    world = load_world(project_copy / "domain")
    shelf = world.surfaces["shelf"]
    assert shelf.file.geometry == "declared"
    # x of the file turns into y; the face is 2 * 0.015 above the base.
    assert shelf.top_centre == pytest.approx((1.0, 0.5 + 0.2, 0.5 + 0.03))
    assert shelf.size == pytest.approx((0.8, 1.2)) and shelf.thickness == pytest.approx(0.04)
    assert target_origin(world, "shelf") == pytest.approx(shelf.top_centre)


DIE_ON_URDF_TABLE = """\
experiment: die_on_urdf_table
description: A die released over pybullet's table.
operator: release_on
object: die
target: board
frame: target
scene: [board]
size: middle
release: {x: 0.1, y: 0.0, z: 0.755, roll: 0.0, pitch: 0.0, yaw: 0.0}
max_time: 3.0
"""


def test_a_die_lands_on_a_urdf_table_whose_top_is_derived_from_its_box(project_copy):
    """pybullet's table.urdf collides with one box (1.5 x 1 x 0.05 m, centred 0.6 m up):
    placed 0.115 m up, its derived top face is at the table height of the other experiments."""
    path = project_copy / "domain" / "surfaces.yaml"
    path.write_text(path.read_text(encoding="utf-8") +
                    "  board:\n    urdf: pybullet_data:table/table.urdf\n"
                    "    position: [0.0, 0.0, 0.115]\n    lateral_friction: 0.5\n"
                    "    restitution: 0.2\n", encoding="utf-8")
    simulation = project_copy / "simulations" / "die_on_urdf_table.yaml"
    simulation.write_text(DIE_ON_URDF_TABLE, encoding="utf-8")
    setup = load_setup(simulation)
    board = setup.world.surfaces["board"]
    assert board.file.geometry == "derived"
    assert board.top_centre == pytest.approx((0.0, 0.0, 0.74)) and board.size == pytest.approx((1.5, 1.0))
    assert {"on(die,board)", "at_rest(die)"} <= set(describe(setup).end)
    # Past its 0.75 m half length the die falls to the floor.
    trajectory = simulate_release(setup, Release(0.9, 0.0, 0.755, 0.0, 0.0, 0.0))
    assert "on_floor(die)" in describe_end(setup, trajectory)


def test_a_frame_moved_apart_from_its_tray_is_refused(tmp_path):
    """The target frame of a URDF container is the centre of its cavity's floor, as the
    scene block places the cavity; a document whose origin is elsewhere is refused."""
    import json
    from sbaes.errors import InputError
    from sbaes.io.safe_region import load_safe_region
    from sbaes.sim.scene_spec import scene_block
    from support.export import die_document
    from support.frames import experiment_frame
    setup = load_setup("mug_into_tray")
    frame = experiment_frame(setup)
    doc = die_document()
    doc["target"] = "tray"
    doc["frame"] = frame.to_dict()
    doc["scene"] = json.loads(json.dumps(scene_block(
        setup, frame, {"required": ["inside(mug,tray)"], "forbidden": []}, EngineSettings(), {})))
    path = tmp_path / "safe_region.json"
    path.write_text(json.dumps(doc))
    load_safe_region(path)                                  # the honest one loads
    moved = [frame.origin[0] + 0.05, frame.origin[1], frame.origin[2]]
    doc["frame"]["origin"] = moved
    doc["scene"]["release"]["frame"]["origin"] = moved
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="frame.origin"):
        load_safe_region(path)
