"""The world model: surfaces, containers, objects, the robot and the physics.

Everything is SI.  Derived geometry (body poses, half extents, scaled objects)
is computed here once so that the simulator, the logic and the exporters agree.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sbaes.errors import SbaesValueError

SHAPES = ("box", "cylinder", "mesh")
SYMMETRIES = ("none", "box", "cube", "cylinder")


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix of extrinsic x-y-z Euler angles, as pybullet uses them."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


@dataclass(frozen=True, slots=True)
class Material:
    lateral_friction: float
    restitution: float
    rolling_friction: float = 0.0   # damps the endless contact jitter of cylinders on end faces
    spinning_friction: float = 0.0

    def __post_init__(self) -> None:
        if self.lateral_friction < 0:
            raise SbaesValueError(f"lateral_friction must be >= 0, got {self.lateral_friction}")
        if self.rolling_friction < 0 or self.spinning_friction < 0:
            raise SbaesValueError("rolling and spinning friction must be >= 0")
        if not 0 <= self.restitution <= 1:
            raise SbaesValueError(f"restitution must be in [0, 1], got {self.restitution}")


@dataclass(frozen=True, slots=True)
class Surface:
    """A table top described by its top face: centre, size, thickness, tilt."""

    name: str
    top_centre: tuple[float, float, float]
    size: tuple[float, float]
    thickness: float
    tilt_rpy: tuple[float, float, float]
    material: Material

    @property
    def rotation(self) -> np.ndarray:
        return _rpy_matrix(*self.tilt_rpy)

    @property
    def normal(self) -> np.ndarray:
        """Unit normal of the top face, pointing away from the table."""
        return self.rotation[:, 2]

    @property
    def half_extents(self) -> tuple[float, float, float]:
        return (self.size[0] / 2, self.size[1] / 2, self.thickness / 2)

    @property
    def body_position(self) -> tuple[float, float, float]:
        centre = np.asarray(self.top_centre) - self.normal * self.thickness / 2
        return tuple(float(v) for v in centre)

    @property
    def tilted(self) -> bool:
        return any(abs(a) > 1e-9 for a in self.tilt_rpy)

    def height_at(self, x: float, y: float) -> float:
        """Height of the top face above the world point (x, y)."""
        n = self.normal
        c = self.top_centre
        return c[2] - (n[0] * (x - c[0]) + n[1] * (y - c[1])) / n[2]


@dataclass(frozen=True, slots=True)
class Container:
    """An open box: a floor and four walls around an inner volume."""

    name: str
    inner: tuple[float, float, float]
    wall: float
    stands_on: str
    position: tuple[float, float]
    material: Material
    base_z: float = 0.0  # height of the surface it stands on, filled in by the loader

    @property
    def floor_top(self) -> float:
        return self.base_z + self.wall

    @property
    def rim(self) -> float:
        return self.floor_top + self.inner[2]

    @property
    def cavity(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """The inner volume as ((x_lo, x_hi), (y_lo, y_hi), (z_lo, z_hi))."""
        x, y = self.position
        return ((x - self.inner[0] / 2, x + self.inner[0] / 2),
                (y - self.inner[1] / 2, y + self.inner[1] / 2),
                (self.floor_top, self.rim))

    def parts(self) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
        """(half extents, centre) of the floor and the four walls, in world coordinates."""
        x, y = self.position
        lx, ly, d = self.inner
        w = self.wall
        outer_x, outer_y = lx / 2 + w, ly / 2 + w
        wall_z = self.floor_top + d / 2
        return [
            ((outer_x, outer_y, w / 2), (x, y, self.base_z + w / 2)),
            ((w / 2, outer_y, d / 2), (x - lx / 2 - w / 2, y, wall_z)),
            ((w / 2, outer_y, d / 2), (x + lx / 2 + w / 2, y, wall_z)),
            ((lx / 2, w / 2, d / 2), (x, y - ly / 2 - w / 2, wall_z)),
            ((lx / 2, w / 2, d / 2), (x, y + ly / 2 + w / 2, wall_z)),
        ]


@dataclass(frozen=True, slots=True)
class BodyFile:
    """The URDF a static scene body is loaded from, and where it stands.

    ``digest`` (the sha256 over the model's files) is the file's identity in a
    configuration hash; ``path``, where it lies on this machine, is not.  The body's
    top or cavity (``UrdfSurface``, ``UrdfContainer``) is ``geometry``: derived from
    the file's collision boxes or declared in the domain."""

    source: str                                  # the ``urdf:`` value as written
    digest: str
    files: tuple[tuple[str, str], ...]           # (path relative to the model's root, sha256)
    run_path: str                                # where a run keeps its copy, run-relative
    position: tuple[float, float, float]         # the URDF's base frame in the world
    orientation_rpy: tuple[float, float, float]
    scale: float                                 # pybullet's globalScaling
    geometry: str                                # "derived" or "declared"
    path: str = field(default="", compare=False, metadata={"plain": False})
    model: Any = field(default=None, compare=False, repr=False, metadata={"plain": False})


@dataclass(frozen=True, slots=True, kw_only=True)
class UrdfSurface(Surface):
    """A support surface loaded from a URDF.  The fields of ``Surface`` describe its
    support face (``top:``, a box in the file's frame, placed and scaled with the body);
    pybullet collides with the file's own shapes."""

    file: BodyFile


@dataclass(frozen=True, slots=True, kw_only=True)
class UrdfContainer(Container):
    """A container loaded from a URDF.  ``inner`` and ``position`` are its cavity's size
    and centre (``cavity:``, a box in the file's frame, placed and scaled with the body),
    ``base_z`` the cavity's floor and ``wall`` 0: the file holds the walls."""

    file: BodyFile

    def parts(self):
        raise SbaesValueError(f"container {self.name!r} is a URDF; it has no box parts")


def body_file(body: "Surface | Container") -> BodyFile | None:
    """The URDF a static body is loaded from, None for a box table or container."""
    return getattr(body, "file", None)


@dataclass(frozen=True, slots=True)
class Geometry:
    """The shape of one object at one size: a box or a z-axis cylinder (a mesh:
    ``sbaes.model.mesh.MeshGeometry``)."""

    shape: str
    half_extents: tuple[float, float, float]  # for a cylinder: (r, r, length / 2)

    @property
    def radius(self) -> float:
        return self.half_extents[0]

    @property
    def length(self) -> float:
        return 2 * self.half_extents[2]

    @property
    def largest_extent(self) -> float:
        return 2 * max(self.half_extents)

    @property
    def half_diagonal(self) -> float:
        """Distance from the centre to the farthest point (bounds point speeds)."""
        if self.shape == "cylinder":
            return math.hypot(self.radius, self.half_extents[2])
        return math.sqrt(sum(h * h for h in self.half_extents))

    @property
    def rest_height(self) -> float:
        """Height of the centre above the lowest point when upright (reference orientation)."""
        return self.half_extents[2]

    @property
    def volume(self) -> float:
        if self.shape == "cylinder":
            return math.pi * self.radius ** 2 * self.length
        return 8 * math.prod(self.half_extents)

    def scaled(self, factor: float) -> "Geometry":
        return Geometry(self.shape, tuple(h * factor for h in self.half_extents))


@dataclass(frozen=True, slots=True)
class ObjectSpec:
    name: str
    geometry: Geometry
    symmetry: str
    density: float
    material: Material

    def __post_init__(self) -> None:
        if self.geometry.shape not in SHAPES:
            raise SbaesValueError(f"shape must be one of {SHAPES}, got {self.geometry.shape!r}")
        if self.symmetry not in SYMMETRIES:
            raise SbaesValueError(f"symmetry must be one of {SYMMETRIES}, got {self.symmetry!r}")
        if self.density <= 0:
            raise SbaesValueError(f"density must be > 0, got {self.density}")

    def mass(self, geometry: Geometry | None = None) -> float:
        return self.density * (geometry or self.geometry).volume


@dataclass(frozen=True, slots=True)
class Robot:
    name: str
    graspable: dict[str, tuple[float, float]]   # by object name, else by shape
    release_clearance: tuple[float, float]
    workspace: dict[str, tuple[float, float]]

    def graspable_range(self, object_name: str, shape: str) -> tuple[float, float]:
        """The largest extents the gripper holds of this object: its own range if the
        robot names it, else its shape's (a 4 cm cube and a 1 cm die in one domain)."""
        return self.graspable.get(object_name) or self.graspable[shape]


@dataclass(frozen=True, slots=True)
class Physics:
    gravity: tuple[float, float, float]
    solver_iterations: int
    time_steps: tuple[tuple[float, float], ...]  # (up_to_extent, step), ascending
    collision_margin: float
    contact_tolerance: float
    rest_speed: float
    rest_window: float
    max_time: float
    upright_tolerance: float
    support_normal: float
    stay_tolerance: float = 0.005   # m a clutter object may move and still "stay"

    def time_step(self, geometry: Geometry) -> float:
        """The integration step for an object of this size (finer for small ones)."""
        for up_to, step in self.time_steps:
            if geometry.largest_extent <= up_to:
                return step
        raise SbaesValueError(f"physics.time_steps has no step for an object of largest extent "
                              f"{geometry.largest_extent:g} m (the last tier ends at "
                              f"{self.time_steps[-1][0]:g} m): end it with up_to_extent: .inf")


@dataclass(frozen=True, slots=True)
class LimitSettings:
    """Margins by which release limits reach past the target (failures get sampled)."""

    edge_margin: float = 0.1
    container_margin: float = 0.03
    container_clearance: float = 0.05


@dataclass(frozen=True, slots=True)
class World:
    surfaces: dict[str, Surface]
    containers: dict[str, Container]
    objects: dict[str, ObjectSpec]
    robot: Robot
    physics: Physics
    floor: Material
    limits: LimitSettings = LimitSettings()
    source: str = ""
    extra: dict = field(default_factory=dict)
    uncertainty: Any = None     # the domain's default Uncertainty, opted into per experiment

    def body(self, name: str) -> Surface | Container:
        if name in self.surfaces:
            return self.surfaces[name]
        if name in self.containers:
            return self.containers[name]
        raise KeyError(name)

    def sizes(self, object_name: str) -> dict[str, Geometry]:
        """The object at the smallest graspable, actual and largest graspable size."""
        spec = self.objects[object_name]
        lo, hi = self.robot.graspable_range(object_name, spec.geometry.shape)
        actual = spec.geometry.largest_extent
        return {"small": spec.geometry.scaled(lo / actual),
                "middle": spec.geometry,
                "large": spec.geometry.scaled(hi / actual)}

    def clutter_pose(self, clutter) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Centre and orientation (rpy) of a clutter object standing on its surface."""
        x, y = clutter.position
        geometry = self.objects[clutter.object].geometry
        z = self.surfaces[clutter.on].height_at(x, y) + geometry.rest_height
        return (x, y, z), (0.0, 0.0, clutter.yaw)

    def geometry(self, object_name: str, size: str | float) -> Geometry:
        """The object at a size category or at a largest extent in metres."""
        if isinstance(size, str):
            return self.sizes(object_name)[size]
        spec = self.objects[object_name]
        return spec.geometry.scaled(float(size) / spec.geometry.largest_extent)
