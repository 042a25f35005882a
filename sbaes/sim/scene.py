"""Build the scene of an experiment from the world model and read its states."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sbaes.model.experiment import Release
from sbaes.model.world import Geometry, ObjectSpec, World
from sbaes.sim.clutter import clutter_pose as _clutter_pose
from sbaes.sim.physics import Physics, quaternion, tilt
from sbaes.model.state import BodyState, Contact, SimState


@dataclass
class Scene:
    """A pybullet world holding the static bodies of an experiment and one object."""

    physics: Physics
    world: World
    spec: ObjectSpec
    geometry: Geometry
    object_id: int = -1
    ids: dict[str, int] = field(default_factory=dict)      # name -> body id
    kinds: dict[str, str] = field(default_factory=dict)    # name -> kind
    names: dict[int, str] = field(default_factory=dict)    # body id -> name
    clutter_start: dict[str, tuple[float, float, float]] = field(default_factory=dict)

    def _register(self, name: str, kind: str, body: int) -> None:
        self.ids[name], self.kinds[name], self.names[body] = body, kind, name

    def release(self, release: Release) -> None:
        """Place the object at the releasing state with zero velocity."""
        self.physics.reset_pose(self.object_id, release.position, quaternion(release.rpy))

    def overlapping(self) -> tuple[str, ...]:
        """The bodies the object interpenetrates where it is now (the engine's ``overlap``)."""
        return tuple(name for name, body in self.ids.items()
                     if body != self.object_id and self.physics.overlaps(self.object_id, body))

    def state(self, *, held: bool = False, window_speeds: tuple[float, ...] = ()) -> SimState:
        ph = self.physics
        bodies = []
        for name, body in self.ids.items():
            pos, orn = ph.pose(body)
            bodies.append(BodyState(name, self.kinds[name], tuple(pos), tuple(orn), ph.aabb(body)))
        obj = self.spec.name
        tol = self.world.physics.contact_tolerance
        contacts = []
        for name, body in self.ids.items():
            if name == obj:
                continue
            points = ph.closest(self.object_id, body, tol)
            if points:
                # The most supporting point: the normal closest to straight up.
                normal, distance = max(points, key=lambda pt: pt[0][2])
                contacts.append(Contact(name, float(normal[2]), float(min(d for _, d in points))))
        pos, orn = ph.pose(self.object_id)
        support = None
        hit = ph.ray_down(pos)
        if hit is not None and hit[0] in self.names and hit[0] != self.object_id:
            gap = min((d for _, d in ph.closest(self.object_id, hit[0], 10.0)), default=0.0)
            support = (self.names[hit[0]], float(gap))
        cavities = {name: c.cavity for name, c in self.world.containers.items() if name in self.ids}
        moved = tuple((name, float(np.linalg.norm(np.subtract(ph.pose(self.ids[name])[0], start))))
                      for name, start in self.clutter_start.items())
        return SimState(time=ph.time, object=obj, bodies=tuple(bodies), contacts=tuple(contacts),
                        support=support, tilt=tilt(orn, self.spec.symmetry),
                        window_speeds=window_speeds, held=held, cavities=cavities,
                        displacements=moved)


def build_scene(world: World, scene: tuple[str, ...], object_name: str, size: str | float,
                *, time_step: float | None = None, solver_iterations: int | None = None,
                clutter: tuple = ()) -> Scene:
    """A fresh DIRECT world with the floor, the named surfaces and containers, the
    clutter standing on them, and the object."""
    spec = world.objects[object_name]
    geometry = world.geometry(object_name, size)
    phys = world.physics
    physics = Physics(time_step or phys.time_step(geometry),
                      solver_iterations or phys.solver_iterations, phys.gravity)
    sc = Scene(physics, world, spec, geometry)
    sc._register("floor", "floor", physics.add_plane(world.floor))
    for name in scene:
        if name in world.surfaces:
            s = world.surfaces[name]
            sc._register(name, "surface", physics.add_box(
                s.half_extents, s.body_position, quaternion(s.tilt_rpy), material=s.material))
        else:
            c = world.containers[name]
            sc._register(name, "container", physics.add_compound(c.parts(), material=c.material))
    for c in clutter:
        other = world.objects[c.object]
        position, rpy = _clutter_pose(world, scene, clutter, c)
        cid = physics.add_object(other.geometry, position, quaternion(rpy),
                                 mass=other.mass(), material=other.material,
                                 margin=phys.collision_margin)
        sc._register(c.name, "obstacle", cid)
        sc.clutter_start[c.name] = position
    body = physics.add_object(geometry, (0, 0, 10), (0, 0, 0, 1), mass=spec.mass(geometry),
                              material=spec.material, margin=phys.collision_margin)
    sc.object_id = body
    sc._register(spec.name, "object", body)
    return sc
