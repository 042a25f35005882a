"""Run a released object until it is at rest or a time limit passes.

At rest is size-aware: the largest point speed of the body, linear speed plus
angular speed times its half diagonal, must stay under the rest speed for a
whole window.  A plain angular-velocity threshold never fires for a 5 mm die,
which Bullet leaves spinning slowly on its face.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from sbaes.sim.physics import point_speed
from sbaes.sim.scene import Scene

WINDOW_PARTS = 5  # the rest window is reported as the peak speed in each fifth


@dataclass(frozen=True, slots=True)
class SettleResult:
    status: str                        # at_rest or timeout
    time: float                        # simulated seconds since release
    window_speeds: tuple[float, ...]   # peak point speed per fifth of the last window
    frames: tuple = ()


def settle(scene: Scene, *, rest_speed: float, window: float, max_time: float,
           record_every: float | None = None) -> SettleResult:
    """Step ``scene`` until its object rests for ``window`` seconds or ``max_time`` passes."""
    ph = scene.physics
    dt = ph.time_step
    steps_per_part = max(1, round(window / WINDOW_PARTS / dt))
    half_diagonal = scene.geometry.half_diagonal
    body = scene.object_id
    parts: deque[float] = deque(maxlen=WINDOW_PARTS)
    frames = []
    record_steps = None if record_every is None else max(1, round(record_every / dt))
    start = ph.time
    step = 0
    while True:
        peak = 0.0
        for _ in range(steps_per_part):
            ph.step()
            step += 1
            lin, ang = ph.velocity(body)
            peak = max(peak, point_speed(lin, ang, half_diagonal))
            if record_steps and step % record_steps == 0:
                pos, orn = ph.pose(body)
                frames.append((ph.time - start, tuple(pos) + tuple(orn)))
        parts.append(peak)
        elapsed = ph.time - start
        if len(parts) == WINDOW_PARTS and max(parts) <= rest_speed:
            return SettleResult("at_rest", elapsed, tuple(parts), tuple(frames))
        if elapsed >= max_time:
            return SettleResult("timeout", elapsed, tuple(parts), tuple(frames))
