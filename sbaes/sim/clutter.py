"""Where the clutter starts every release: standing on its surface, or settled in its container.

Objects already in a container (pencils in a holder) are put in tilted as the
experiment says, just above the floor, and simulated together once until all are
at rest; every release then starts from those poses.  The engine, the example
simulation and the scene block of safe_region.json all take them from here.
"""
from __future__ import annotations

import math

import numpy as np

from sbaes.model.frame import centre_height
from sbaes.model.world import World
from sbaes.sim.bodies import add_clutter, add_floor, add_statics
from sbaes.sim.physics import Physics, point_speed

SETTLE_MAX_TIME = 5.0      # s; clutter still moving by then is used as it is
_CACHE: dict = {}

Pose = tuple[str, tuple[float, float, float], tuple[float, float, float]]  # name, centre, rpy


def clutter_poses(world: World, scene: tuple[str, ...], clutter: tuple) -> tuple[Pose, ...]:
    """(name, centre, rpy) of every clutter object at the start of each release."""
    key = (world.source, scene, clutter)
    if key not in _CACHE:
        _CACHE[key] = _poses(world, scene, clutter)
    return _CACHE[key]


def _initial(world: World, item) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    if item.on in world.surfaces:
        return world.clutter_pose(item)
    geometry = world.objects[item.object].geometry
    rpy = (item.roll, item.pitch, item.yaw)
    floor = world.containers[item.on].floor_top
    h = float(centre_height(geometry, np.array([rpy]))[0])
    return (item.position[0], item.position[1], floor + h + 0.001), rpy


def _poses(world: World, scene: tuple[str, ...], clutter: tuple) -> tuple[Pose, ...]:
    start = {item.name: _initial(world, item) for item in clutter}
    inside = [item for item in clutter if item.on in world.containers]
    if not inside:
        return tuple((item.name, *start[item.name]) for item in clutter)
    phys = world.physics
    step = min(phys.time_step(world.objects[i.object].geometry) for i in inside)
    with Physics(step, phys.solver_iterations, phys.gravity) as ph:
        add_floor(ph, world)
        add_statics(ph, world, scene)
        bodies = {c.name: c.body for c in
                  add_clutter(ph, world, clutter, [start[item.name] for item in clutter])}
        check = max(1, round(0.01 / step))
        needed = max(1, round(phys.rest_window / (check * step)))
        quiet = 0
        while ph.steps * step < SETTLE_MAX_TIME and quiet < needed:
            ph.step(check)
            fastest = max(point_speed(*ph.velocity(b), world.objects[i.object].geometry.half_diagonal)
                          for i, b in ((i, bodies[i.name]) for i in clutter))
            quiet = quiet + 1 if fastest <= phys.rest_speed else 0
        out = []
        for item in clutter:
            if item.on in world.surfaces:
                out.append((item.name, *start[item.name]))
                continue
            position, orn = ph.pose(bodies[item.name])
            out.append((item.name, tuple(float(v) for v in position), _rpy(orn)))
        return tuple(out)


def _rpy(q) -> tuple[float, float, float]:
    """Euler angles of a quaternion (x, y, z, w), pybullet's convention."""
    x, y, z, w = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def clutter_pose(world: World, scene: tuple[str, ...], clutter: tuple, item):
    """(centre, rpy) of one clutter object at the start of each release."""
    for name, position, rpy in clutter_poses(world, scene, clutter):
        if name == item.name:
            return position, rpy
    raise KeyError(item.name)
