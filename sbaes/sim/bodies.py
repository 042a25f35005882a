"""Put an experiment's bodies into a pybullet world: the one builder of ``sbaes.sim``.

A *cell* is one copy of the experiment's bodies: the static surfaces and
containers, the clutter standing on them, and the released object.  The batched
engine (``sbaes.sim.engine``) puts many cells in one world, each confined to its
own collision filter group; a ``sbaes.sim.scene.Scene`` is a world of one
unfiltered cell; the clutter is settled (``sbaes.sim.clutter``) among the same
statics.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from sbaes.model.world import Geometry, ObjectSpec, World, body_file
from sbaes.sim.physics import Physics, quaternion

FLOOR_GROUP = 1 << 30          # the floor's collision group: it meets every cell
ALL_GROUPS = 0x7FFFFFFF


class ClutterBody(NamedTuple):
    """A clutter object of a cell and the pose every release starts it from."""

    name: str
    body: int
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]


@dataclass(slots=True)
class Cell:
    """One copy of an experiment's bodies in a world (body ids of that world)."""

    group: int | None                 # collision filter group; None: the world's only cell
    floor: int                        # the world's floor (every cell's)
    statics: dict[str, int]           # surfaces and containers by name, in the scene's order
    clutter: tuple[ClutterBody, ...]
    object_name: str
    object: int                       # the released object (replaced when its size changes)
    geometry: Geometry                # ... and its size
    names: dict[int, str]             # body id -> name of the floor, statics and clutter

    @property
    def obstacles(self) -> list[int]:
        """The bodies a release must not start inside: statics, then clutter."""
        return [*self.statics.values(), *(c.body for c in self.clutter)]

    @property
    def ids(self) -> dict[str, int]:
        """Name -> body id of every body of the cell: floor, statics, clutter, object."""
        return {"floor": self.floor, **self.statics, **{c.name: c.body for c in self.clutter},
                self.object_name: self.object}

    @property
    def ray_mask(self) -> int:
        """What a ray from the object may hit: its own cell and the floor."""
        return -1 if self.group is None else self.group | FLOOR_GROUP


def body_kinds(world: World, scene: tuple[str, ...], clutter: tuple,
               object_name: str) -> dict[str, str]:
    """Name -> kind of every body, in a cell's order: floor, statics, clutter, object."""
    kinds = {"floor": "floor"}
    kinds.update((name, "container" if name in world.containers else "surface") for name in scene)
    kinds.update((item.name, "obstacle") for item in clutter)
    kinds[object_name] = "object"
    return kinds


def cavities(world: World, scene: tuple[str, ...]) -> dict[str, tuple[tuple[float, float], ...]]:
    """The inner volume of each container of the scene."""
    return {name: world.containers[name].cavity for name in scene if name in world.containers}


def _confine(physics: Physics, body: int, group: int | None, *, moves: bool) -> None:
    """Let ``body`` meet only its own cell (and the floor, if it moves)."""
    if group is not None:
        physics.filter_collisions(body, group, group | FLOOR_GROUP if moves else group)


def add_floor(physics: Physics, world: World, *, cells: bool = False) -> int:
    """The floor plane; with ``cells``, in the group that meets every cell."""
    body = physics.add_plane(world.floor)
    if cells:
        physics.filter_collisions(body, FLOOR_GROUP, ALL_GROUPS)
    return body


def add_statics(physics: Physics, world: World, scene: tuple[str, ...],
                group: int | None = None) -> dict[str, int]:
    """The named surfaces and containers, by name (a URDF body loaded from its file)."""
    out = {}
    for name in scene:
        model = body_file(world.body(name))
        if model is not None:
            body = physics.add_urdf(model.path, model.position, quaternion(model.orientation_rpy),
                                    scale=model.scale, material=world.body(name).material)
        elif name in world.surfaces:
            s = world.surfaces[name]
            body = physics.add_box(s.half_extents, s.body_position, quaternion(s.tilt_rpy),
                                   material=s.material)
        else:
            c = world.containers[name]
            body = physics.add_compound(c.parts(), material=c.material)
        _confine(physics, body, group, moves=False)
        out[name] = body
    return out


def add_clutter(physics: Physics, world: World, clutter: tuple, poses,
                group: int | None = None) -> tuple[ClutterBody, ...]:
    """The clutter objects, each at its (centre, rpy) of ``poses`` (in ``clutter``'s order)."""
    out = []
    for item, (position, rpy) in zip(clutter, poses):
        other = world.objects[item.object]
        orientation = quaternion(rpy)
        body = physics.add_object(other.geometry, position, orientation, mass=other.mass(),
                                  material=other.material, margin=world.physics.collision_margin)
        _confine(physics, body, group, moves=True)
        out.append(ClutterBody(item.name, body, position, orientation))
    return tuple(out)


def add_object(physics: Physics, world: World, spec: ObjectSpec, geometry: Geometry,
               position, group: int | None = None, mass: float | None = None) -> int:
    """The released object, upright at ``position``, of this size (nominal mass by default)."""
    body = physics.add_object(geometry, position, (0, 0, 0, 1),
                              mass=spec.mass(geometry) if mass is None else mass,
                              material=spec.material, margin=world.physics.collision_margin)
    _confine(physics, body, group, moves=True)
    return body


def add_cell(physics: Physics, world: World, floor: int, scene: tuple[str, ...], clutter: tuple,
             clutter_poses, spec: ObjectSpec, geometry: Geometry, park, *,
             group: int | None = None) -> Cell:
    """One copy of the experiment's bodies: the statics, the clutter at ``clutter_poses``
    and the object waiting at ``park``."""
    statics = add_statics(physics, world, scene, group)
    placed = add_clutter(physics, world, clutter, clutter_poses, group)
    obj = add_object(physics, world, spec, geometry, park, group)
    names = {floor: "floor", **{b: n for n, b in statics.items()}, **{c.body: c.name for c in placed}}
    return Cell(group, floor, statics, placed, spec.name, obj, geometry, names)
