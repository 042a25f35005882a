"""Read the released object's state, and the world of one release (``Scene``).

``object_state`` is the one state reader of ``sbaes.sim``: the batched engine
reads each release's end state through it, the example simulation its start and
end.  They differ only in how contacts are found (``ContactRule``): the engine
reads the contact points Bullet kept from its last step; the example queries each
body afresh, as its held start state is read before any step.

A ``Scene`` is a world holding one cell (``sbaes.sim.bodies``); the example
simulation, the renderer and the benches build one.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from sbaes.model.experiment import Release
from sbaes.model.world import Geometry, ObjectSpec, World
from sbaes.sim.bodies import Cell, add_cell, add_floor, body_kinds, cavities
from sbaes.sim.clutter import clutter_poses
from sbaes.sim.physics import Physics, quaternion, tilt
from sbaes.model.state import BodyState, Contact, SimState

SCENE_PARK = (0.0, 0.0, 10.0)  # where a scene's object waits for its release
NO_AABB = ((0, 0, 0), (0, 0, 0))


# -- the state reader ------------------------------------------------------------------------
class ContactRule(Enum):
    """How ``object_state`` finds what the object touches and how far its support is.

    Both keep, per body, the most upright normal and the smallest distance of the
    points within the contact tolerance; they read different points.
    """

    #: The contact points Bullet kept from the last step: one query for the whole cell.
    #: The gap to the support is a bound from the ray's hit, centre height minus half
    #: diagonal (0 when touching it).  Needs a step first; what labels every release.
    MANIFOLD = "manifold"
    #: A closest-point query against each body, and the closest distance to the support:
    #: right in any pose, stepped or not.  The example's held start state is read before
    #: its first step; its start and end states make the description.
    CLOSEST = "closest"


def _manifold_contacts(physics: Physics, cell: Cell, tolerance: float) -> tuple[Contact, ...]:
    best: dict[str, tuple[float, float]] = {}
    for other, normal, distance in physics.contacts(cell.object):
        if distance > tolerance or other not in cell.names:
            continue
        name = cell.names[other]
        nz, d = best.get(name, (-2.0, math.inf))
        best[name] = (max(nz, normal[2]), min(d, distance))
    return tuple(Contact(name, nz, d) for name, (nz, d) in sorted(best.items()))


def _closest_contacts(physics: Physics, cell: Cell, tolerance: float) -> tuple[Contact, ...]:
    contacts = []
    for body, name in cell.names.items():
        points = physics.closest(cell.object, body, tolerance)
        if points:
            normal, _ = max(points, key=lambda pt: pt[0][2])   # the most supporting point
            contacts.append(Contact(name, float(normal[2]), float(min(d for _, d in points))))
    return tuple(sorted(contacts, key=lambda c: c.other))


def _support(physics: Physics, cell: Cell, position, contacts: tuple[Contact, ...],
             rule: ContactRule) -> tuple[str, float] | None:
    """The first body straight below the object's centre, and the gap to it."""
    hit = physics.ray_down(position, mask=cell.ray_mask, past=cell.object)
    if hit is None or hit[0] not in cell.names:
        return None
    name = cell.names[hit[0]]
    if rule is ContactRule.CLOSEST:
        gap = min((d for _, d in physics.closest(cell.object, hit[0], 10.0)), default=0.0)
        return name, float(gap)
    touching = any(c.other == name for c in contacts)
    return name, 0.0 if touching else max(0.0, position[2] - cell.geometry.half_diagonal - hit[1])


def object_state(physics: Physics, cell: Cell, spec: ObjectSpec, tolerance: float, *,
                 rule: ContactRule, time: float,
                 window_speeds: tuple[float, ...] = ()) -> SimState:
    """The state of the cell's object: its pose, contacts, support, tilt, and how far
    each clutter object moved.  ``bodies`` holds the object alone (no bounding box)."""
    pos, orn = physics.pose(cell.object)
    if rule is ContactRule.MANIFOLD:
        contacts = _manifold_contacts(physics, cell, tolerance)
    else:
        contacts = _closest_contacts(physics, cell, tolerance)
    moved = tuple((c.name, float(np.linalg.norm(np.subtract(physics.pose(c.body)[0], c.position))))
                  for c in cell.clutter)
    body = BodyState(spec.name, "object", tuple(pos), tuple(orn), NO_AABB)
    return SimState(time=time, object=spec.name, bodies=(body,), contacts=contacts,
                    support=_support(physics, cell, pos, contacts, rule),
                    tilt=tilt(orn, spec.symmetry), window_speeds=window_speeds,
                    displacements=moved)


# -- a world of one cell ------------------------------------------------------------------
@dataclass
class Scene:
    """A pybullet world holding the static bodies of an experiment and one object."""

    physics: Physics
    world: World
    spec: ObjectSpec
    cell: Cell
    kinds: dict[str, str]      # name -> kind, every body
    cavities: dict[str, tuple[tuple[float, float], ...]]

    @property
    def geometry(self) -> Geometry:
        return self.cell.geometry

    @property
    def object_id(self) -> int:
        return self.cell.object

    @property
    def ids(self) -> dict[str, int]:
        """Name -> body id of every body, the floor first and the object last."""
        return self.cell.ids

    def release(self, release: Release) -> None:
        """Place the object at the releasing state with zero velocity."""
        self.physics.reset_pose(self.object_id, release.position, quaternion(release.rpy))

    def overlapping(self) -> tuple[str, ...]:
        """The bodies the object interpenetrates where it is now (the engine's ``overlap``;
        the floor counts here too)."""
        return tuple(name for name, body in self.ids.items()
                     if body != self.object_id and self.physics.overlaps(self.object_id, body))

    def state(self, *, held: bool = False, window_speeds: tuple[float, ...] = ()) -> SimState:
        """The object's state (``ContactRule.CLOSEST``) with every body's pose and box."""
        ph = self.physics
        bodies = tuple(BodyState(name, self.kinds[name], *map(tuple, ph.pose(body)), ph.aabb(body))
                       for name, body in self.ids.items())
        own = object_state(ph, self.cell, self.spec, self.world.physics.contact_tolerance,
                           rule=ContactRule.CLOSEST, time=ph.time, window_speeds=window_speeds)
        return dataclasses.replace(own, bodies=bodies, held=held, cavities=dict(self.cavities))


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
    poses = [(position, rpy) for _, position, rpy in clutter_poses(world, scene, clutter)]
    cell = add_cell(physics, world, add_floor(physics, world), scene, clutter, poses, spec,
                    geometry, SCENE_PARK)
    return Scene(physics, world, spec, cell, body_kinds(world, scene, clutter, spec.name),
                 cavities(world, scene))
