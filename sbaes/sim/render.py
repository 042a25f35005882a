"""Pictures of an experiment's scene with the safe region painted on the target.

Rendered by pybullet's TinyRenderer, which needs no display, so figures can be
made on a headless machine and in CI.  The region is drawn as thin visual-only
slabs (no collision shape) lying on the target's top face, or at the rim of
a container.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from sbaes.model.experiment import Release
from sbaes.model.setup import Setup
from sbaes.sim._bullet import pybullet as p
from sbaes.sim.physics import quaternion
from sbaes.sim.scene import build_scene

Rect = tuple[tuple[float, float], tuple[float, float]]   # ((x_lo, x_hi), (y_lo, y_hi))

# Plain colours: TinyRenderer has no transparency, so contrast does the work.
FLOOR = (0.85, 0.85, 0.85, 1.0)
SURFACE = (0.80, 0.66, 0.45, 1.0)     # wood
CONTAINER = (0.45, 0.55, 0.70, 1.0)
OBJECT = (0.15, 0.15, 0.15, 1.0)
OBSTACLE = (0.95, 0.75, 0.10, 1.0)   # clutter standing on the surface
REGION = (0.84, 0.15, 0.16, 1.0)      # the paper's red safe areas
SLAB = 0.0008                          # m, half thickness of a painted slab


@dataclass(frozen=True, slots=True)
class Camera:
    """A pinhole camera looking from ``eye`` at ``target``."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov: float = 40.0                 # degrees, vertical
    width: int = 800
    height: int = 600


def _slab(client: int, rect: Rect, z: float, rotation: np.ndarray, orientation) -> None:
    (x0, x1), (y0, y1) = rect
    # A world x-y rectangle seen from above lies on the tilted face stretched by 1/cos.
    hx = (x1 - x0) / 2 / max(abs(rotation[0, 0]), 0.1)
    hy = (y1 - y0) / 2 / max(abs(rotation[1, 1]), 0.1)
    shape = p.createVisualShape(p.GEOM_BOX, halfExtents=[hx, hy, SLAB], rgbaColor=list(REGION),
                                physicsClientId=client)
    p.createMultiBody(baseMass=0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=shape,
                      basePosition=[(x0 + x1) / 2, (y0 + y1) / 2, z], baseOrientation=orientation,
                      physicsClientId=client)


def render(setup: Setup, rects: Sequence[Rect], camera: Camera, *, size: str | float = "middle",
           release: Release | None = None) -> np.ndarray:
    """An (height, width, 3) uint8 picture of the scene with ``rects`` painted on the target.

    The object is shown at ``release`` (the example's releasing state by default).
    """
    exp, world = setup.experiment, setup.world
    scene = build_scene(world, exp.scene, exp.object, size, clutter=exp.clutter)
    client = scene.physics.client
    try:
        scene.release(release or exp.release)
        for name, body in scene.ids.items():
            colour = {"floor": FLOOR, "surface": SURFACE, "container": CONTAINER,
                      "object": OBJECT, "obstacle": OBSTACLE}[scene.kinds[name]]
            p.changeVisualShape(body, -1, rgbaColor=list(colour), textureUniqueId=-1,
                                physicsClientId=client)
        target = world.body(exp.target)
        for rect in rects:
            cx, cy = (rect[0][0] + rect[0][1]) / 2, (rect[1][0] + rect[1][1]) / 2
            if exp.target in world.surfaces:
                z = target.height_at(cx, cy) + 1.5 * SLAB / max(abs(target.normal[2]), 0.1)
                _slab(client, rect, z, target.rotation, quaternion(target.tilt_rpy))
            else:
                _slab(client, rect, target.rim + SLAB, np.eye(3), (0, 0, 0, 1))
        view = p.computeViewMatrix(list(camera.eye), list(camera.target), list(camera.up),
                                   physicsClientId=client)
        dist = float(np.linalg.norm(np.subtract(camera.eye, camera.target)))
        proj = p.computeProjectionMatrixFOV(camera.fov, camera.width / camera.height,
                                            0.02 * dist, 4 * dist, physicsClientId=client)
        w, h, rgba, _, _ = p.getCameraImage(camera.width, camera.height, view, proj,
                                            renderer=p.ER_TINY_RENDERER,
                                            lightDirection=[0.4, -0.3, 1.0],
                                            physicsClientId=client)
    finally:
        scene.physics.close()
    return np.reshape(np.asarray(rgba, dtype=np.uint8), (h, w, 4))[:, :, :3]


def default_cameras(setup: Setup) -> dict[str, Camera]:
    """A perspective view from a corner and a near-orthographic view from straight above."""
    world, exp = setup.world, setup.experiment
    target = world.body(exp.target)
    if exp.target in world.surfaces:
        (cx, cy, cz), extent = target.top_centre, max(target.size)
    else:
        cx, cy = target.position
        cz, extent = target.rim, 4 * max(target.inner[:2])
    d = 1.1 * extent
    return {
        "perspective": Camera(eye=(cx + 0.9 * d, cy - 1.1 * d, cz + 0.9 * d), target=(cx, cy, cz - 0.05 * d)),
        # high and narrow: almost orthographic; +y up in the picture, +x to the right
        "top": Camera(eye=(cx, cy, cz + 12 * extent), target=(cx, cy, cz), up=(0.0, 1.0, 0.0),
                      fov=2 * np.degrees(np.arctan(0.75 / 12)), width=600, height=600),
    }
