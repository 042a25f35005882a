"""A small interface over one pybullet DIRECT client.

Only this module (and its siblings in ``sbaes.sim``) touches pybullet; it owns
the client id, so several worlds can live in one process without interfering.
"""
from __future__ import annotations

import math

import numpy as np

from sbaes.errors import PhysicsError
from sbaes.model.world import Geometry, Material
from sbaes.sim._bullet import pybullet as p


# Released and clutter objects: no damping at all, so that a free fall is the
# textbook one (and can be computed ahead); Bullet's angular default is 0 too.
LINEAR_DAMPING = 0.0
ANGULAR_DAMPING = 0.0
MAX_RAY_PASSES = 8     # through a hollow object's own walls (a mug's bottom: one)
RAY_STEP = 1e-6        # m below a hit on the object itself the ray goes on
# A scene body's URDF is loaded once per cell: its visual meshes are parsed once per world.
URDF_FLAGS = p.URDF_ENABLE_CACHED_GRAPHICS_SHAPES


def engine_parameters(time_step: float, solver_iterations: int) -> dict:
    """What ``setPhysicsEngineParameter`` is told (``sbaes.sim.scene_spec`` writes it out).

    Deterministic pair ordering keeps trajectories identical across runs."""
    return {"fixedTimeStep": time_step, "numSolverIterations": solver_iterations,
            "numSubSteps": 0, "deterministicOverlappingPairs": 1}


def material_dynamics(material: Material) -> dict:
    """What ``changeDynamics`` is told for a body of this material."""
    return {"lateralFriction": material.lateral_friction, "restitution": material.restitution,
            "rollingFriction": material.rolling_friction,
            "spinningFriction": material.spinning_friction}


class Physics:
    """One pybullet world stepped at a fixed time step."""

    def __init__(self, time_step: float, solver_iterations: int,
                 gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)) -> None:
        self.client = p.connect(p.DIRECT)
        if self.client < 0:
            raise PhysicsError("could not start a pybullet DIRECT client")
        self.time_step = time_step
        self.solver_iterations = solver_iterations
        self.time = 0.0
        self.steps = 0  # integer step count: exact elapsed times, whatever the history
        # Mesh bodies: their inertia diagonal per kg (Bullet's own guess for a mesh is its
        # bounding box's, and it guesses again whenever the mass changes).
        self._inertia_per_kg: dict[int, tuple[float, float, float]] = {}
        p.setGravity(*gravity, physicsClientId=self.client)
        p.setPhysicsEngineParameter(**engine_parameters(time_step, solver_iterations),
                                    physicsClientId=self.client)

    def set_time_step(self, time_step: float) -> None:
        """Step the world at ``time_step`` from now on (between releases, not during one)."""
        if time_step != self.time_step:
            p.setPhysicsEngineParameter(**engine_parameters(time_step, self.solver_iterations),
                                        physicsClientId=self.client)
            self.time_step = time_step

    # -- building -----------------------------------------------------------------
    def _body(self, collision: int, mass: float, position, orientation, material: Material,
              margin: float | None) -> int:
        if collision < 0:
            raise PhysicsError("pybullet refused a collision shape")
        body = p.createMultiBody(baseMass=mass, baseCollisionShapeIndex=collision,
                                 basePosition=position, baseOrientation=orientation,
                                 useMaximalCoordinates=True, physicsClientId=self.client)
        kwargs = dict(material_dynamics(material), physicsClientId=self.client)
        if margin is not None:
            kwargs["collisionMargin"] = margin
        p.changeDynamics(body, -1, **kwargs)
        return body

    def add_plane(self, material: Material) -> int:
        shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=self.client)
        return self._body(shape, 0.0, (0, 0, 0), (0, 0, 0, 1), material, None)

    def add_box(self, half_extents, position, orientation=(0, 0, 0, 1), *, mass: float = 0.0,
                material: Material, margin: float | None = None) -> int:
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(half_extents),
                                       physicsClientId=self.client)
        return self._body(shape, mass, position, orientation, material, margin)

    def add_object(self, geometry: Geometry, position, orientation, *, mass: float,
                   material: Material, margin: float | None = None) -> int:
        """A free object (the released one or clutter): never put to sleep, undamped."""
        if geometry.shape == "mesh":
            return self._add_mesh(geometry, position, orientation, mass, material, margin)
        if geometry.shape == "cylinder":
            shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=geometry.radius,
                                           height=geometry.length, physicsClientId=self.client)
        else:
            shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(geometry.half_extents),
                                           physicsClientId=self.client)
        body = self._body(shape, mass, position, orientation, material, margin)
        p.changeDynamics(body, -1, linearDamping=LINEAR_DAMPING, angularDamping=ANGULAR_DAMPING,
                         activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING,
                         physicsClientId=self.client)
        return body

    def _add_mesh(self, geometry, position, orientation, mass: float, material: Material,
                  margin: float | None) -> int:
        """A mesh object: its convex pieces (written about the centre of mass, in the file's
        axes) scaled, with the mesh's inertia.  Bullet keeps the margin of the pieces of a
        compound at its own 0.001 m; a single piece takes ``margin``."""
        s = geometry.scale
        shape = p.createCollisionShape(p.GEOM_MESH, fileName=geometry.mesh.collision_file,
                                       meshScale=[s, s, s], physicsClientId=self.client)
        body = self._body(shape, mass, position, orientation, material, None)
        per_kg = tuple(v / geometry.volume for v in geometry.inertia_diagonal(1.0))
        self._inertia_per_kg[body] = per_kg
        # Bullet drops the margin when it takes a new inertia: the margin goes last.
        p.changeDynamics(body, -1, linearDamping=LINEAR_DAMPING, angularDamping=ANGULAR_DAMPING,
                         activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING,
                         mass=mass, localInertiaDiagonal=[v * mass for v in per_kg],
                         physicsClientId=self.client)
        if margin is not None:
            p.changeDynamics(body, -1, collisionMargin=margin, physicsClientId=self.client)
        return body

    def remove_object(self, body: int) -> None:
        """Remove a free object.  Its collision shape stays with the client (Bullet refuses
        to free a shape a removed maximal-coordinate body held); it goes with the world."""
        p.removeBody(body, physicsClientId=self.client)
        self._inertia_per_kg.pop(body, None)

    def add_compound(self, parts, *, material: Material) -> int:
        """A static body made of boxes given as (half extents, world centre)."""
        shape = p.createCollisionShapeArray(
            shapeTypes=[p.GEOM_BOX] * len(parts),
            halfExtents=[list(h) for h, _ in parts],
            collisionFramePositions=[list(c) for _, c in parts],
            physicsClientId=self.client)
        return self._body(shape, 0.0, (0, 0, 0), (0, 0, 0, 1), material, None)

    def add_urdf(self, path: str, position, orientation, *, scale: float,
                 material: Material) -> int:
        """A static body loaded from a URDF: fixed base, the domain's material on its link."""
        try:
            body = p.loadURDF(path, basePosition=list(position), baseOrientation=list(orientation),
                              globalScaling=scale, useFixedBase=True, useMaximalCoordinates=True,
                              flags=URDF_FLAGS, physicsClientId=self.client)
        except p.error:
            raise PhysicsError(f"pybullet could not load {path}") from None
        p.changeDynamics(body, -1, **material_dynamics(material), physicsClientId=self.client)
        return body

    # -- running ------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        for _ in range(n):
            p.stepSimulation(physicsClientId=self.client)
        self.time += n * self.time_step
        self.steps += n

    def reset_pose(self, body: int, position, orientation, linear=(0, 0, 0),
                   angular=(0, 0, 0)) -> None:
        p.resetBasePositionAndOrientation(body, position, orientation, physicsClientId=self.client)
        p.resetBaseVelocity(body, linear, angular, physicsClientId=self.client)

    def set_material(self, body: int, lateral_friction: float, restitution: float,
                     mass: float | None = None) -> None:
        """Change a body's friction and restitution (and a dynamic body's mass, which
        Bullet answers with the shape's inertia at that mass)."""
        kwargs = dict(lateralFriction=lateral_friction, restitution=restitution)
        if mass is not None:
            kwargs["mass"] = mass
            if body in self._inertia_per_kg:
                kwargs["localInertiaDiagonal"] = [v * mass for v in self._inertia_per_kg[body]]
        p.changeDynamics(body, -1, physicsClientId=self.client, **kwargs)

    def filter_collisions(self, body: int, group: int, mask: int) -> None:
        """Bodies collide only if each one's group meets the other's mask."""
        p.setCollisionFilterGroupMask(body, -1, group, mask, physicsClientId=self.client)

    def contacts(self, body: int):
        """Contact points of ``body``: (other body, normal on other towards body, distance)."""
        return [(pt[2], pt[7], pt[8]) for pt in
                p.getContactPoints(bodyA=body, physicsClientId=self.client)]

    def overlaps(self, a: int, b: int) -> bool:
        """Whether a and b interpenetrate."""
        return any(pt[8] < 0 for pt in p.getClosestPoints(a, b, 0.0, physicsClientId=self.client))

    # -- reading ------------------------------------------------------------------
    def pose(self, body: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=self.client)
        if not all(math.isfinite(v) for v in pos):
            raise PhysicsError(f"the simulation diverged (body {body} at {pos}); "
                               "try a smaller time step in domain/physics.yaml")
        return pos, orn

    def velocity(self, body: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        return p.getBaseVelocity(body, physicsClientId=self.client)

    def collision_margin(self, body: int) -> float:
        return p.getDynamicsInfo(body, -1, physicsClientId=self.client)[11]

    def aabb(self, body: int):
        return p.getAABB(body, physicsClientId=self.client)

    def closest(self, a: int, b: int, distance: float):
        """Points of a and b closer than ``distance``: (normal on b towards a, distance)."""
        return [(pt[7], pt[8]) for pt in
                p.getClosestPoints(a, b, distance, physicsClientId=self.client)]

    def ray_down(self, start, length: float = 10.0, mask: int = -1,
                 past: int | None = None) -> tuple[int, float] | None:
        """First body whose group meets ``mask`` straight below ``start``, and the hit height.

        A ray that starts inside a convex body does not hit that body, so a ray
        from an object's centre finds what lies beneath it.  A hollow object (a mug,
        its centre above its own inner bottom) is hit by it: a hit on ``past`` goes on
        from just below the hit, so the answer is the first other body beneath."""
        top, bottom = start[2], start[2] - length
        for _ in range(MAX_RAY_PASSES):
            hit = p.rayTestBatch([(start[0], start[1], top)], [(start[0], start[1], bottom)],
                                 collisionFilterMask=mask, physicsClientId=self.client)[0]
            if hit[0] < 0:
                return None
            if hit[0] != past:
                return hit[0], hit[3][2]
            top = hit[3][2] - RAY_STEP
            if top <= bottom:
                return None
        return None

    def close(self) -> None:
        if self.client >= 0:
            p.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> "Physics":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def quaternion(rpy) -> tuple[float, float, float, float]:
    return p.getQuaternionFromEuler(list(rpy))


def rotation(orientation) -> np.ndarray:
    return np.asarray(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)


def point_speed(linear, angular, half_diagonal: float) -> float:
    """Upper bound of the speed of any point of the body (size-aware rest test)."""
    return math.sqrt(sum(v * v for v in linear)) + math.sqrt(sum(w * w for w in angular)) * half_diagonal


def tilt(orientation, symmetry: str) -> float:
    """Angle between the object's symmetry axis and the vertical: either end up for a
    symmetric object, the local +z up for one of no symmetry (a mug upside down is not
    standing: its tilt is pi)."""
    r = rotation(orientation)
    if symmetry == "cube":
        cos = max(abs(r[2, i]) for i in range(3))   # any face down is the same die
    elif symmetry == "none":
        cos = r[2, 2]
    else:
        cos = abs(r[2, 2])
    return math.acos(max(-1.0, min(1.0, cos)))
