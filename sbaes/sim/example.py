"""The example simulation of an experiment: release once, record first and last state."""
from __future__ import annotations

from sbaes.model.experiment import Release
from sbaes.model.setup import Setup
from sbaes.sim.scene import build_scene
from sbaes.sim.settle import settle
from sbaes.model.state import Trajectory


def simulate_release(setup: Setup, release: Release | None = None, size: str | float | None = None,
                     *, record_every: float | None = None) -> Trajectory:
    """Simulate one release (the experiment's example by default) in a fresh world.

    A release that starts inside a body ends at once with status ``overlap``."""
    exp = setup.experiment
    phys = setup.world.physics
    scene = build_scene(setup.world, exp.scene, exp.object, exp.size if size is None else size,
                        clutter=exp.clutter)
    try:
        scene.release(release or exp.release)
        start = scene.state(held=True)
        if scene.overlapping():
            # As the labeller: a release that starts inside a body is not simulated.
            return Trajectory(start=start, end=start, status="overlap", settle_time=0.0,
                              frames=())
        result = settle(scene, rest_speed=phys.rest_speed, window=phys.rest_window,
                        max_time=exp.max_time, record_every=record_every)
        end = scene.state(window_speeds=result.window_speeds)
    finally:
        scene.physics.close()
    return Trajectory(start=start, end=end, status=result.status, settle_time=result.time,
                      frames=result.frames)
