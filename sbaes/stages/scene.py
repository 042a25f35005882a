"""The ``scene`` block of safe_region.json: the physical set-up a re-simulation needs."""
from __future__ import annotations

from typing import Any

from sbaes.model.setup import Setup
from sbaes.model.world import Geometry
from sbaes.sim.engine import EngineSettings


def _geometry(g: Geometry) -> dict:
    if g.shape == "cylinder":
        return {"radius": g.radius, "length": g.length, "axis": "local z"}
    return {"half_extents": list(g.half_extents)}


def scene_block(setup: Setup, success: dict[str, Any], engine: EngineSettings,
                extra_sizes: dict[str, Geometry]) -> dict[str, Any]:
    world, exp = setup.world, setup.experiment
    phys = world.physics
    bodies: list[dict[str, Any]] = [{
        "name": "floor", "shape": "plane", "normal": [0, 0, 1], "position": [0, 0, 0], "mass": 0,
        "lateral_friction": world.floor.lateral_friction, "restitution": world.floor.restitution}]
    for name in exp.scene:
        if name in world.surfaces:
            s = world.surfaces[name]
            bodies.append({"name": name, "shape": "box", "half_extents": list(s.half_extents),
                           "position": list(s.body_position), "orientation_rpy": list(s.tilt_rpy),
                           "mass": 0, "lateral_friction": s.material.lateral_friction,
                           "restitution": s.material.restitution})
        else:
            c = world.containers[name]
            bodies.append({"name": name, "shape": "compound", "mass": 0,
                           "parts": [{"shape": "box", "half_extents": list(h), "position": list(p),
                                      "orientation_rpy": [0, 0, 0]} for h, p in c.parts()],
                           "cavity": [list(a) for a in c.cavity],
                           "lateral_friction": c.material.lateral_friction,
                           "restitution": c.material.restitution})
    spec = world.objects[exp.object]
    sizes = {**world.sizes(exp.object), **extra_sizes}
    return {
        "engine": "pybullet (Bullet), maximal-coordinate rigid bodies, DIRECT client",
        "gravity": list(phys.gravity),
        "time_step": {k: phys.time_step(g) for k, g in sizes.items()},
        "solver_iterations": engine.solver_iterations or phys.solver_iterations,
        "contact_pairs": "Bullet multiplies the two bodies' friction and restitution",
        "settle": {"max_time": exp.max_time, "rest_speed": phys.rest_speed,
                   "rest_window": phys.rest_window, "check_interval": engine.check_interval,
                   "rest_rule": "the object's maximum point speed, |v| + |w| * half diagonal, "
                                "sampled every check_interval, stays <= rest_speed over "
                                "rest_window; not at rest by max_time: timed out (a failure)"},
        "bodies": bodies,
        "object": {"name": spec.name, "shape": spec.geometry.shape, "symmetry": spec.symmetry,
                   "sizes": {k: _geometry(g) for k, g in sizes.items()},
                   "density": spec.density, "mass": {k: spec.mass(g) for k, g in sizes.items()},
                   "lateral_friction": spec.material.lateral_friction,
                   "restitution": spec.material.restitution,
                   "rolling_friction": spec.material.rolling_friction,
                   "spinning_friction": spec.material.spinning_friction,
                   "collision_margin": phys.collision_margin, "linear_damping": 0.0,
                   "release": "pose of the centre of mass, zero velocity; orientation "
                              "getQuaternionFromEuler([roll, pitch, yaw])"},
        "success": {**success, "contact_tolerance": phys.contact_tolerance,
                    "upright_tolerance": phys.upright_tolerance,
                    "support_normal": phys.support_normal},
    }
