"""The releasing-state frame: world <-> target conversions against Bullet's own geometry."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from sbaes.errors import InputError, SbaesValueError
from sbaes.io.safe_region import load_safe_region
from sbaes.model.constants import PARAMETERS
from sbaes.model.frame import WORLD, Frame, centre_height, frame_of, target_origin
from sbaes.model.world import Geometry, Material
from sbaes.sim.physics import Physics, quaternion
from support.frames import experiment_frame

BOX = Geometry("box", (0.004, 0.011, 0.027))
CYLINDER = Geometry("cylinder", (0.0035, 0.0035, 0.0875))
ORIGIN = (0.12, -0.07, 0.744)


def _random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.column_stack([rng.uniform(-0.1, 0.1, (n, 2)), rng.uniform(0.0, 0.3, n),
                            rng.uniform(-np.pi, np.pi, (n, 3))])


@pytest.mark.parametrize("geometry", [BOX, CYLINDER], ids=["box", "cylinder"])
def test_world_target_world_round_trip_at_random_orientations(geometry):
    frame = Frame("target", ORIGIN)
    world = _random_states(np.random.default_rng(1), 500) + np.array([0, 0, 0.8, 0, 0, 0])
    back = frame.to_world(frame.from_world(world, geometry), geometry)
    np.testing.assert_allclose(back, world, rtol=0, atol=1e-12)
    params = _random_states(np.random.default_rng(2), 500)
    np.testing.assert_allclose(frame.from_world(frame.to_world(params, geometry), geometry),
                               params, rtol=0, atol=1e-12)


def test_target_frame_moves_x_y_by_the_origin_and_keeps_the_orientation():
    frame = Frame("target", ORIGIN)
    params = _random_states(np.random.default_rng(3), 50)
    world = frame.to_world(params, BOX)
    np.testing.assert_allclose(world[:, :2], params[:, :2] + ORIGIN[:2], atol=1e-15)
    np.testing.assert_array_equal(world[:, 3:], params[:, 3:])
    # Upright, the lowest point is the bottom face: centre = O_z + clearance + half height.
    upright = frame.to_world(np.array([[0.0, 0.0, 0.01, 0.0, 0.0, 0.3]]), CYLINDER)
    assert upright[0, 2] == pytest.approx(ORIGIN[2] + 0.01 + 0.0875, abs=1e-12)
    lying = frame.to_world(np.array([[0.0, 0.0, 0.01, np.pi / 2, 0.0, 0.0]]), CYLINDER)
    assert lying[0, 2] == pytest.approx(ORIGIN[2] + 0.01 + 0.0035, abs=1e-12)


def test_world_frame_is_the_identity():
    params = _random_states(np.random.default_rng(4), 20)
    np.testing.assert_array_equal(WORLD.to_world(params, BOX), params)
    np.testing.assert_array_equal(WORLD.from_world(params, CYLINDER), params)


def _bullet_lowest_points(geometry: Geometry, rpys: np.ndarray):
    """(AABB bottom, distance to the floor plane) of the body centred at z = 1 per orientation."""
    ph = Physics(0.001, 10)
    try:
        material = Material(0.5, 0.1)
        floor = ph.add_plane(material)
        out = []
        for rpy in rpys:
            body = ph.add_object(geometry, (0.0, 0.0, 1.0), quaternion(rpy), mass=0.1,
                                 material=material, margin=0.0)
            lo, _ = ph.aabb(body)
            gap = min(d for _, d in ph.closest(body, floor, 2.0))
            out.append((lo[2], gap))
        return np.array(out)
    finally:
        ph.close()


@pytest.mark.parametrize("geometry", [BOX, CYLINDER], ids=["box", "cylinder"])
def test_lowest_point_matches_bullet(geometry):
    rpys = np.random.default_rng(5).uniform(-np.pi, np.pi, (40, 3))
    h = centre_height(geometry, rpys)
    aabb_bottom, gap = _bullet_lowest_points(geometry, rpys).T
    # The distance to the floor plane is Bullet's exact lowest point for both shapes.
    np.testing.assert_allclose(1.0 - gap, h, atol=2e-6)
    if geometry.shape == "box":
        np.testing.assert_allclose(1.0 - aabb_bottom, h, atol=1e-9)
    else:
        # Bullet bounds a cylinder by its enclosing box: never above the true lowest point,
        # exactly where the cylinder's box would put it.
        assert np.all(aabb_bottom <= 1.0 - h + 1e-9)
        box_h = centre_height(Geometry("box", geometry.half_extents), rpys)
        np.testing.assert_allclose(1.0 - aabb_bottom, box_h, atol=1e-9)


def test_frame_block_round_trip_and_bad_blocks():
    frame = Frame("target", ORIGIN)
    assert frame.to_dict() == {"name": "target", "origin": list(ORIGIN), "height": "clearance"}
    assert Frame.from_dict(frame.to_dict()) == frame
    assert Frame.from_dict({"name": "world", "origin": [0, 0, 0], "height": "centre"}) == WORLD
    for bad in ({"name": "target", "origin": [0, 0], "height": "clearance"},
                {"name": "target", "origin": [0, 0, 0], "height": "centre"},
                {"name": "polar", "origin": [0, 0, 0], "height": "clearance"},
                {"name": "world", "origin": [1, 0, 0], "height": "centre"},
                {"origin": [0, 0, 0]}, [0, 0, 0]):
        with pytest.raises(SbaesValueError):
            Frame.from_dict(bad)


def test_origins_of_a_surface_and_a_container(setups):
    world = setups["pencil_into_box"].world
    assert target_origin(world, "table") == world.surfaces["table"].top_centre
    box = world.containers["box"]
    assert target_origin(world, "box") == (box.position[0], box.position[1], box.floor_top)
    assert frame_of(world, "box", "world") == WORLD


def _doc(**kw):
    sys.path.insert(0, str(Path(__file__).parent))
    from support.documents import region_document
    return region_document(**{"frame": WORLD, **kw})


def test_safe_region_format_2_carries_the_frame_and_format_1_still_loads(tmp_path):
    doc = _doc()
    assert doc["format"] == "sbaes.safe_region/2"
    assert doc["frame"] == {"name": "world", "origin": [0.0, 0.0, 0.0], "height": "centre"}
    old = {k: v for k, v in doc.items() if k != "frame"} | {"format": "sbaes.safe_region/1"}
    path = tmp_path / "safe_region.json"
    path.write_text(json.dumps(old))
    assert load_safe_region(path).frame == WORLD
    target = dict(doc, frame={"name": "target", "origin": [0.1, 0.0, 0.74], "height": "clearance"})
    path.write_text(json.dumps(target))
    assert load_safe_region(path).frame == Frame("target", (0.1, 0.0, 0.74))
    assert load_safe_region(path).to_json()["frame"] == target["frame"]


@pytest.mark.parametrize("frame", [None, {"name": "target", "origin": [0, 0], "height": "clearance"},
                                   {"name": "target", "origin": [0, 0, 0], "height": "centre"}])
def test_a_format_2_document_without_a_good_frame_is_refused(tmp_path, frame):
    doc = _doc()
    if frame is None:
        del doc["frame"]
    else:
        doc["frame"] = frame
    path = tmp_path / "safe_region.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError) as err:
        load_safe_region(path)
    assert "frame" in str(err.value) and str(path) in str(err.value)


def test_world_form_of_a_target_region_lies_inside_it_for_the_concrete_size():
    from sbaes.model.region import Box, Region
    from sbaes.planning.world_form import world_region
    limits = {"x": (-0.02, 0.02), "y": (-0.02, 0.02), "z": (0.0, 0.19),
              "roll": (0.0, 0.2), "pitch": (0.0, 0.2), "yaw": (0.0, 1.5708)}
    region = Region(("x", "z", "roll"), (Box({"x": (0.0, 0.02), "z": (0.0, 0.08),
                                              "roll": (0.0, 0.1)}),), limits)
    frame = Frame("target", ORIGIN)
    for geometry in (CYLINDER, Geometry("cylinder", (0.005, 0.005, 0.125)), BOX):
        world = world_region(region, frame, geometry)
        assert world.dims == ("x", "z", "roll") and len(world.boxes) == 1
        poses = world.sample(2000, np.random.default_rng(6), PARAMETERS)
        back = frame.from_world(poses, geometry)
        assert region.contains(back, PARAMETERS).all()
        # Not much smaller: the world box's z band loses only the spread of h over the tilts.
        lo, hi = world.boxes[0]["z"]
        assert hi - lo > 0.08 - 0.01


def test_limits_in_the_target_frame(setups):
    from sbaes.logic.limits import derive_limits
    import math
    pencil = setups["pencil_into_box"]
    end = ("inside(pencil,box)", "at_rest(pencil)", "upright(pencil)")
    limits = derive_limits(pencil, experiment_frame(pencil), end)
    box = pencil.world.containers["box"]
    for size, g in pencil.world.sizes("pencil").items():
        lim = limits[size]
        # Within the opening less the radius (nearer, every orientation starts in a wall).
        assert lim["x"][1] == pytest.approx(box.inner[0] / 2 - g.radius, abs=1e-3)
        assert lim["z"] == pytest.approx((0.0, box.inner[2] + pencil.world.limits.container_clearance))
        # Roll and pitch each up to the tilt whose combination with the other fits the opening.
        fit = math.atan((min(box.inner[:2]) - 2 * g.radius) / min(g.length, box.inner[2])
                        / math.sqrt(2))
        # (facts are whole mm: the small radius 2.4 mm counts as 2 mm)
        assert lim["roll"][1] == pytest.approx(fit, abs=6e-3) and lim["roll"] == lim["pitch"]
    can = setups["can_on_table"]
    limits = derive_limits(can, experiment_frame(can),
                           ("on(crisp_can,table)", "upright(crisp_can)"))
    for size, g in can.world.sizes("crisp_can").items():
        lim = limits[size]
        assert lim["z"] == pytest.approx(can.world.robot.release_clearance)
        assert lim["x"] == pytest.approx((-0.4, 0.4))
        # The tipping angle (the centre of mass over the edge it stands on), / sqrt 2 per axis.
        tipping = math.atan(g.radius / (g.length / 2) / math.sqrt(2))
        assert lim["pitch"][1] == pytest.approx(tipping, abs=8e-3)
