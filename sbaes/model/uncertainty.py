"""Physical uncertainty of a release: what a real gripper, table and object vary in.

An ``Uncertainty`` holds one interval per quantity; every release draws its own
perturbation uniformly from them.  Friction and density vary relative to the
nominal value (a factor ``1 + u``), restitution by an absolute offset, the
release pose by an offset per axis and the release velocity (the gripper's
opening jerk) per axis.  A perturbation row holds the *applied* values, not
the draws, so a third party can re-simulate a stored release as it ran.

Each release owns the random stream ``SeedSequence(seed, spawn_key=(stream,
*key, sample_id))`` and draws ``len(DRAWS)`` uniforms from it in ``DRAWS``
order: the perturbation of a release depends on nothing but the seed, its key
and its id, whatever the chunking, workers or executor.  ``stream`` keeps these
draws apart from the state draws (whose spawn keys are ``(size, chunk)``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from sbaes.errors import SbaesValueError

# The applied values, in the order the engine reads them (stored as Parquet columns).
PERTURBATION = ("u_target_friction", "u_target_restitution", "u_object_friction",
                "u_object_restitution", "u_object_density",
                "u_dx", "u_dy", "u_dz", "u_droll", "u_dpitch", "u_dyaw",
                "u_vx", "u_vy", "u_vz", "u_wx", "u_wy", "u_wz")
POSE_ERROR = slice(5, 11)
LINEAR_VELOCITY = slice(11, 14)
ANGULAR_VELOCITY = slice(14, 17)

# Quantity -> (unit, how it applies, number of uniforms it takes).
QUANTITIES = {
    "target_friction": ("1", "relative", 1),
    "target_restitution": ("1", "absolute", 1),
    "object_friction": ("1", "relative", 1),
    "object_restitution": ("1", "absolute", 1),
    "object_density": ("1", "relative", 1),
    "position": ("m", "absolute, each of x y z", 3),
    "orientation": ("rad", "absolute, each of roll pitch yaw", 3),
    "linear_velocity": ("m/s", "absolute, each of x y z", 3),
    "angular_velocity": ("rad/s", "absolute, each of x y z", 3),
}
DRAWS = sum(k for _, _, k in QUANTITIES.values())
# The largest magnitude of each quantity's bounds that is still a physical uncertainty of a
# release: beyond, a "placing error" misses every body and a "jerk" outruns every time step.
BOUNDS = {"target_friction": 10.0, "target_restitution": 1.0, "object_friction": 10.0,
          "object_restitution": 1.0, "object_density": 10.0, "position": 0.5,
          "orientation": math.pi, "linear_velocity": 10.0, "angular_velocity": 100.0}

Interval = tuple[float, float]
_ZERO: Interval = (0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Uncertainty:
    """Intervals ``(lo, hi)`` around the nominal value, one per quantity (see ``QUANTITIES``)."""

    target_friction: Interval = _ZERO
    target_restitution: Interval = _ZERO
    object_friction: Interval = _ZERO
    object_restitution: Interval = _ZERO
    object_density: Interval = _ZERO
    position: Interval = _ZERO
    orientation: Interval = _ZERO
    linear_velocity: Interval = _ZERO
    angular_velocity: Interval = _ZERO

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            try:
                lo, hi = (float(v) for v in value)
            except (TypeError, ValueError):
                raise SbaesValueError(f"uncertainty '{f.name}' must be an interval [lo, hi]; "
                                      f"got {value!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                raise SbaesValueError(f"uncertainty '{f.name}' must be a finite interval with "
                                      f"lo <= hi; got [{lo:g}, {hi:g}]")
            bound = BOUNDS[f.name]
            if max(abs(lo), abs(hi)) > bound:
                unit = QUANTITIES[f.name][0]
                raise SbaesValueError(f"uncertainty '{f.name}' must lie within ±{bound:g}"
                                      f"{'' if unit == '1' else ' ' + unit}; got [{lo:g}, {hi:g}]")
            if QUANTITIES[f.name][1] == "relative" and lo <= -1.0:
                raise SbaesValueError(f"uncertainty '{f.name}' is relative (a factor 1 + u); "
                                      f"its lower bound must be > -1, got {lo:g}")
            object.__setattr__(self, f.name, (lo, hi))

    @property
    def is_nominal(self) -> bool:
        """True when every interval is [0, 0]: releases run exactly as without a model."""
        return all(getattr(self, f.name) == _ZERO for f in fields(self))

    def to_dict(self) -> dict[str, Any]:
        """The model as safe_region.json's ``scene.uncertainty`` (and the store's hash) hold it."""
        return {
            "ranges": {f.name: list(getattr(self, f.name)) for f in fields(self)},
            "units": {name: unit for name, (unit, _, _) in QUANTITIES.items()},
            "applies": {name: how for name, (_, how, _) in QUANTITIES.items()},
            "distribution": "uniform in each interval, independently per quantity and axis",
            "draw": ("per release: numpy default_rng(SeedSequence(seed, spawn_key=(stream, "
                     "*key, sample_id))).random(17) mapped in the order of 'ranges' (three "
                     "uniforms for each per-axis quantity); relative: nominal * (1 + u), "
                     "absolute: nominal + u; friction clipped at >= 0, restitution to [0, 1]"),
            "columns": list(PERTURBATION),
            "release": ("the perturbed release starts at the releasing state plus the pose "
                        "offsets (u_dx .. u_dyaw) with linear velocity u_vx..u_vz and angular "
                        "velocity u_wx..u_wz (world frame); the target's and the object's "
                        "lateral friction and restitution, and the object's density, are the "
                        "u_ columns"),
        }

    @classmethod
    def from_dict(cls, data: Any) -> "Uncertainty":
        ranges = data.get("ranges") if isinstance(data, dict) else None
        if not isinstance(ranges, dict):
            raise SbaesValueError("an uncertainty document needs a mapping 'ranges'")
        unknown = sorted(set(ranges) - set(QUANTITIES))
        if unknown:
            raise SbaesValueError(f"unknown uncertainty quantities {unknown}; "
                                  f"expected {list(QUANTITIES)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in ranges.items()})


@dataclass(frozen=True, slots=True)
class Nominal:
    """The nominal physical values a perturbation is drawn around."""

    target_friction: float
    target_restitution: float
    object_friction: float
    object_restitution: float
    object_density: float

    @classmethod
    def of(cls, world, object_name: str, target: str) -> "Nominal":
        spec, body = world.objects[object_name], world.body(target)
        return cls(body.material.lateral_friction, body.material.restitution,
                   spec.material.lateral_friction, spec.material.restitution, spec.density)


def uniforms(seed: int, key: tuple[int, ...], ids: np.ndarray) -> np.ndarray:
    """(len(ids), DRAWS) uniforms in [0, 1), one independent stream per release id."""
    ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    out = np.empty((len(ids), DRAWS))
    for row, i in enumerate(ids):
        seq = np.random.SeedSequence(int(seed), spawn_key=(*key, int(i)))
        out[row] = np.random.default_rng(seq).random(DRAWS)
    return out


def perturbations(model: Uncertainty, nominal: Nominal, u: np.ndarray) -> np.ndarray:
    """Applied values (n, len(PERTURBATION)) from uniforms ``u`` (n, DRAWS)."""
    u = np.asarray(u, dtype=np.float64)
    out = np.empty((len(u), len(PERTURBATION)))
    col = 0
    for name, (_, how, k) in QUANTITIES.items():
        lo, hi = getattr(model, name)
        offset = lo + (hi - lo) * u[:, col:col + k]
        if k == 1:
            base = getattr(nominal, name)
            value = base * (1.0 + offset[:, 0]) if how == "relative" else base + offset[:, 0]
            if name.endswith("friction"):
                value = np.maximum(value, 0.0)
            elif name.endswith("restitution"):
                value = np.clip(value, 0.0, 1.0)
            out[:, col] = value
        else:
            out[:, col:col + k] = offset
        col += k
    return out


def draw(model: Uncertainty, nominal: Nominal, seed: int, key: tuple[int, ...],
         ids: np.ndarray) -> np.ndarray:
    """The applied perturbation of each release ``ids`` of the stream ``(seed, key)``."""
    return perturbations(model, nominal, uniforms(seed, key, ids))
