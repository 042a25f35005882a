"""The releasing-state frame: the experiment's parameters <-> the world pose of the centre.

In the ``world`` frame (the paper's) x, y, z are the centre of mass in world
coordinates.  In the ``target`` frame x, y are the centre relative to the
target's origin O and z is the clearance: the height of the object's lowest
point above the horizontal plane through O.  One region then serves every size
of a shape, because a bigger object's centre rises with it while its clearance
does not.

The conversion is the one place where the frame exists: the sampler, the store
and the learners see parameter vectors; the labeller converts them just before
the engine, and predict/diagnose convert the world poses a robot observes.
Pure numpy, no simulator.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.model.world import Geometry, World

FRAMES = ("world", "target")
HEIGHTS = {"world": "centre", "target": "clearance"}


def world_z_row(rpy: np.ndarray) -> np.ndarray:
    """The world-z row R[2, :] of the rotation of extrinsic x-y-z Euler angles (pybullet's).

    ``rpy`` is (..., 3) roll, pitch, yaw; the row does not depend on yaw."""
    rpy = np.asarray(rpy, dtype=np.float64)
    roll, pitch = rpy[..., 0], rpy[..., 1]
    cp = np.cos(pitch)
    return np.stack([-np.sin(pitch), cp * np.sin(roll), cp * np.cos(roll)], axis=-1)


def centre_height(geometry: Geometry, rpy: np.ndarray, extents: np.ndarray | None = None) -> np.ndarray:
    """Height h of the centre above the object's lowest point, per orientation.

    Box of half extents a: h = sum_i |R_2i| a_i.  Cylinder of radius r and half
    length l along its local z: h = l |R_22| + r sqrt(1 - R_22^2).  ``extents``:
    per row the object's largest extent, ``geometry`` scaled to it (h scales alike)."""
    row = world_z_row(rpy)
    a = np.asarray(geometry.half_extents, dtype=np.float64)
    factor = 1.0 if extents is None else \
        np.asarray(extents, dtype=np.float64) / geometry.largest_extent
    if geometry.shape == "cylinder":
        c = np.abs(row[..., 2])
        h = a[2] * c + geometry.radius * np.sqrt(np.clip(1.0 - c * c, 0.0, 1.0))
    elif geometry.shape == "box":
        h = np.abs(row) @ a
    elif geometry.shape == "mesh":
        h = geometry.centre_height(row)     # the convex hull's lowest vertex
    else:
        raise SbaesValueError(f"no centre height for shape {geometry.shape!r}")
    return h if extents is None else h * factor


@dataclass(frozen=True, slots=True)
class Frame:
    """The frame releasing-state parameters are expressed in."""

    name: str = "world"
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.name not in FRAMES:
            raise SbaesValueError(f"frame must be one of {FRAMES}, got {self.name!r}")
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 3 or not np.all(np.isfinite(origin)):
            raise SbaesValueError(f"frame origin must be three finite numbers, got {self.origin!r}")
        if self.name == "world" and origin != (0.0, 0.0, 0.0):
            raise SbaesValueError("the world frame has its origin at (0, 0, 0)")
        object.__setattr__(self, "origin", origin)

    @property
    def height(self) -> str:
        """What z means: the centre's height (world) or the lowest point's clearance (target)."""
        return HEIGHTS[self.name]

    @property
    def is_world(self) -> bool:
        return self.name == "world"

    def to_world(self, params: np.ndarray, geometry: Geometry,
                 extents: np.ndarray | None = None) -> np.ndarray:
        """Releasing states (n, 6) in this frame -> world poses (x y z roll pitch yaw) of the centre.

        ``extents``: per release the object's largest extent, when each has its own size
        (a continuous-size run): the clearance is then that of the release's own size."""
        params = np.asarray(params, dtype=np.float64)
        if self.is_world:
            return params.copy()
        out = params.copy()
        ox, oy, oz = self.origin
        out[..., 0] += ox
        out[..., 1] += oy
        out[..., 2] = oz + params[..., 2] + centre_height(geometry, params[..., 3:6], extents)
        return out

    def from_world(self, poses: np.ndarray, geometry: Geometry,
                   extents: np.ndarray | None = None) -> np.ndarray:
        """World poses (n, 6) of the centre -> releasing states in this frame (``extents``
        as in ``to_world``)."""
        poses = np.asarray(poses, dtype=np.float64)
        if self.is_world:
            return poses.copy()
        out = poses.copy()
        ox, oy, oz = self.origin
        out[..., 0] -= ox
        out[..., 1] -= oy
        out[..., 2] = poses[..., 2] - oz - centre_height(geometry, poses[..., 3:6], extents)
        return out

    def to_dict(self) -> dict:
        """The ``frame`` block of safe_region.json (format /2)."""
        return {"name": self.name, "origin": list(self.origin), "height": self.height}

    @classmethod
    def from_dict(cls, block: object) -> "Frame":
        if not isinstance(block, dict):
            raise SbaesValueError(f"expected a mapping with name, origin and height, got {block!r}")
        for key in ("name", "origin", "height"):
            if key not in block:
                raise SbaesValueError(f"missing key {key!r}")
        name, origin = block["name"], block["origin"]
        if name not in FRAMES:
            raise SbaesValueError(f"name must be one of {FRAMES}, got {name!r}")
        if (not isinstance(origin, list) or len(origin) != 3
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in origin)):
            raise SbaesValueError(f"origin must be a list of three numbers, got {origin!r}")
        if block["height"] != HEIGHTS[name]:
            raise SbaesValueError(f"height of the {name} frame is {HEIGHTS[name]!r}, "
                                  f"got {block['height']!r}")
        return cls(name, tuple(float(v) for v in origin))


WORLD = Frame()


def target_origin(world: World, target: str) -> tuple[float, float, float]:
    """O: the centre of a surface's top face, or of the top of a container's inner floor."""
    if target in world.surfaces:
        return tuple(float(v) for v in world.surfaces[target].top_centre)
    if target in world.containers:
        c = world.containers[target]
        return (float(c.position[0]), float(c.position[1]), float(c.floor_top))
    raise SbaesValueError(f"unknown target {target!r}")


def frame_of(world: World, target: str, name: str) -> Frame:
    """The frame called ``name`` for releases onto or into ``target``."""
    return WORLD if name == "world" else Frame(name, target_origin(world, target))
