"""Bullet's materials as MuJoCo contacts: the mapping ``docs/witness.md`` justifies and measures.

Bullet gives each body one friction, restitution, rolling and spinning friction and
combines them per contact (``btManifoldResult``): sliding friction and restitution
are multiplied, rolling and spinning friction are ``r_a mu_b + r_b mu_a``, each
clamped to 10.  MuJoCo takes one explicit ``<pair>`` per pair of geoms instead, so
the witness writes Bullet's combined values there.  MuJoCo has no restitution: its
soft contact is a spring-damper whose damping ratio sets the rebound, so the ratio
of each pair is calibrated until a flat drop rebounds as Bullet's does, measured
by the same drop in Bullet (sbaes's engine settings for that size).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

from sbaes.model.world import Geometry, Material

MAX_COMBINED = 10.0                 # Bullet clamps every combined friction to +-10
# A flat face's rebound in either engine depends on where in a step the face meets the
# plane (Bullet's manifold points do not all meet it in one step; MuJoCo's soft contact
# starts part-way through one): one drop scatters by +-0.05, so both sides of the
# calibration are means over drops at these impact speeds (m/s; 1 m/s is a 5 cm drop).
CALIBRATION_SPEEDS = tuple(0.5 + 0.1 * k for k in range(11))
BULLET_RESTITUTION_THRESHOLD = 0.2  # m/s: below this impact speed Bullet does not bounce
DAMPRATIO_RANGE = (0.05, 5.0)       # a unilateral spring-damper still rebounds at 1


@dataclass(frozen=True, slots=True)
class Options:
    """How the witness integrates: its step as a share of Bullet's step for the size, the
    contact's time constant in its own steps, and the mapping's sensitivity knobs."""

    step_factor: float = 0.5          # the witness's step = Bullet's * this
    timeconst_steps: float = 2.0      # MuJoCo's soft-contact time constant, in its steps (its least)
    impratio: float = 1.0
    restitution_scale: float = 1.0    # the calibration target: Bullet's rebound * this
    rolling_scale: float = 1.0        # rolling and spinning friction * this

    def time_step(self, bullet_step: float) -> float:
        return bullet_step * self.step_factor

    def timeconst(self, bullet_step: float) -> float:
        return self.timeconst_steps * self.time_step(bullet_step)

    def identity(self) -> dict:
        return {"step_factor": self.step_factor, "timeconst_steps": self.timeconst_steps,
                "impratio": self.impratio, "restitution_scale": self.restitution_scale,
                "rolling_scale": self.rolling_scale}


def sensitivity_variants() -> dict[str, Options]:
    """The mapping's sensitivity study (bench/engines.py): each knob moved alone."""
    base = Options()
    return {"restitution x0.5": replace(base, restitution_scale=0.5),
            "restitution x1.5": replace(base, restitution_scale=1.5),
            "rolling friction x0.5": replace(base, rolling_scale=0.5),
            "rolling friction x2": replace(base, rolling_scale=2.0),
            "step halved": replace(base, step_factor=base.step_factor / 2)}


def _clamp(value: float) -> float:
    return max(-MAX_COMBINED, min(MAX_COMBINED, value))


@dataclass(frozen=True, slots=True)
class PairMaterial:
    """What Bullet makes of two bodies' materials at their contact."""

    sliding: float
    rolling: float
    spinning: float
    restitution: float

    @property
    def condim(self) -> int:
        """MuJoCo's contact dimension: 6 with rolling friction, 4 with spinning only."""
        return 6 if self.rolling > 0 else 4 if self.spinning > 0 else 3

    def friction(self, rolling_scale: float = 1.0) -> tuple[float, float, float, float, float]:
        """MuJoCo's pair friction: two sliding, one torsional, two rolling coefficients
        (rolling and torsional in metres, as Bullet's)."""
        roll, spin = self.rolling * rolling_scale, self.spinning * rolling_scale
        return (self.sliding, self.sliding, spin, roll, roll)


def combine(a: Material, b: Material) -> PairMaterial:
    """Bullet's combination rules (btManifoldResult::calculateCombined*)."""
    mu_a, mu_b = a.lateral_friction, b.lateral_friction
    return PairMaterial(
        sliding=_clamp(mu_a * mu_b),
        rolling=_clamp(a.rolling_friction * mu_b + b.rolling_friction * mu_a),
        spinning=_clamp(a.spinning_friction * mu_b + b.spinning_friction * mu_a),
        restitution=a.restitution * b.restitution)


# -- restitution: Bullet's measured rebound, and the damping ratio that gives it -------------

def bullet_rebound(obj: Material, other: Material, geometry: Geometry, mass: float,
                   time_step: float, solver_iterations: int, margin: float,
                   gravity: tuple[float, float, float], speed: float = 1.0) -> float:
    """Rebound ratio (upward speed after / downward speed before) of ``geometry`` dropped
    flat onto a plane of ``other`` at ``speed``, in Bullet with sbaes's engine settings."""
    from sbaes.sim.physics import Physics

    with Physics(time_step, solver_iterations, gravity) as ph:
        ph.add_plane(other)
        h = geometry.half_extents[2]
        body = ph.add_object(geometry, (0, 0, h + 0.002), (0, 0, 0, 1), mass=mass, material=obj,
                             margin=margin)
        # Start just above the plane moving down at the speed it reaches the plane with.
        v0 = -math.sqrt(max(speed * speed - 2 * 9.81 * 0.002, 0.0))
        ph.reset_pose(body, (0, 0, h + 0.002), (0, 0, 0, 1), (0, 0, v0))
        return _rebound(lambda: ph.step(1), lambda: ph.velocity(body)[0][2], speed, time_step)


def _rebound(step, vz, speed: float, time_step: float) -> float:
    """Step until the body has left the plane again: the largest upward speed / ``speed``."""
    best, touched = 0.0, False
    for _ in range(int(0.1 / time_step)):
        step()
        v = vz()
        if v > best:
            best, touched = v, True
        elif touched and v < best - 9.81 * time_step * 0.5:
            break        # falling back under gravity alone: the rebound is over
    return best / speed


def mujoco_rebound(pair: PairMaterial, geometry: Geometry, mass: float, time_step: float,
                   timeconst: float, dampratio: float, gravity: tuple[float, float, float],
                   impratio: float = 1.0, speed: float = 1.0) -> float:
    """The same drop in MuJoCo, with the pair's contact at ``dampratio``."""
    import mujoco

    from sbaes.witness.mjcf import drop_model
    model = mujoco.MjModel.from_xml_string(drop_model(pair, geometry, mass, time_step, timeconst,
                                                      dampratio, gravity, impratio))
    data = mujoco.MjData(model)
    h = geometry.half_extents[2]
    data.qpos[:3] = (0, 0, h + 0.0005)
    data.qvel[2] = -math.sqrt(max(speed * speed - 2 * 9.81 * 0.0005, 0.0))
    return _rebound(lambda: mujoco.mj_step(model, data), lambda: float(data.qvel[2]), speed,
                    time_step)


def mujoco_penetration(pair: PairMaterial, geometry: Geometry, mass: float, time_step: float,
                       timeconst: float, dampratio: float, gravity: tuple[float, float, float],
                       impratio: float = 1.0, speed: float = 1.0) -> tuple[float, float]:
    """The deepest penetration (m) of a flat drop at ``speed``, and the depth it rests at
    0.3 s later: the soft contact's price, which the witness keeps under a millimetre."""
    import mujoco

    from sbaes.witness.mjcf import drop_model
    model = mujoco.MjModel.from_xml_string(drop_model(pair, geometry, mass, time_step, timeconst,
                                                      dampratio, gravity, impratio))
    data = mujoco.MjData(model)
    data.qpos[:3] = (0, 0, geometry.half_extents[2] + 0.0005)
    data.qvel[2] = -math.sqrt(max(speed * speed - 2 * 9.81 * 0.0005, 0.0))
    deepest = 0.0
    for _ in range(int(0.3 / time_step)):
        mujoco.mj_step(model, data)
        if data.ncon:
            deepest = max(deepest, -float(min(data.contact.dist[:data.ncon])))
    resting = -float(min(data.contact.dist[:data.ncon])) if data.ncon else 0.0
    return deepest, max(resting, 0.0)


def mean_mujoco_rebound(pair: PairMaterial, geometry: Geometry, mass: float, time_step: float,
                        timeconst: float, dampratio: float, gravity: tuple[float, float, float],
                        impratio: float = 1.0, speeds=CALIBRATION_SPEEDS) -> float:
    return sum(mujoco_rebound(pair, geometry, mass, time_step, timeconst, dampratio, gravity,
                              impratio, v) for v in speeds) / len(speeds)


@lru_cache(maxsize=256)
def calibrate(pair: PairMaterial, target: float, geometry: Geometry, mass: float,
              time_step: float, timeconst: float, gravity: tuple[float, float, float],
              impratio: float = 1.0) -> float:
    """The damping ratio at which MuJoCo's flat drops rebound ``target`` on average
    (bisection; the rebound falls as the ratio rises).  A rebound MuJoCo cannot reach
    gives the range's end."""
    def rebound(ratio: float) -> float:
        return mean_mujoco_rebound(pair, geometry, mass, time_step, timeconst, ratio, gravity,
                                   impratio)

    lo, hi = DAMPRATIO_RANGE
    if target <= rebound(hi):
        return hi
    if target >= rebound(lo):
        return lo
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        if rebound(mid) > target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def mean_bullet_rebound(obj: Material, other: Material, geometry: Geometry, mass: float,
                        time_step: float, solver_iterations: int, margin: float,
                        gravity: tuple[float, float, float], speeds=CALIBRATION_SPEEDS) -> float:
    return sum(bullet_rebound(obj, other, geometry, mass, time_step, solver_iterations, margin,
                              gravity, v) for v in speeds) / len(speeds)


@lru_cache(maxsize=256)
def bullet_target(obj: Material, other: Material, geometry: Geometry, mass: float,
                  time_step: float, solver_iterations: int, margin: float,
                  gravity: tuple[float, float, float]) -> float:
    """Bullet's measured rebound ratio for this pair and size: the mean over
    :data:`CALIBRATION_SPEEDS` (cached: the same drops)."""
    return mean_bullet_rebound(obj, other, geometry, mass, time_step, solver_iterations, margin,
                               gravity)
