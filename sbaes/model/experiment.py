"""An experiment: the example simulation of one releasing action."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from sbaes.errors import SbaesValueError
from sbaes.model.constants import PARAMETERS
from sbaes.model.uncertainty import Uncertainty


@dataclass(frozen=True, slots=True)
class Release:
    """A releasing state: the pose of the object's centre of mass, zero velocity."""

    x: float
    y: float
    z: float
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        for name in PARAMETERS:
            if not math.isfinite(getattr(self, name)):
                raise SbaesValueError(f"release {name} must be finite, got {getattr(self, name)}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, float]) -> "Release":
        return cls(**{k: float(values[k]) for k in PARAMETERS if k in values})

    def as_tuple(self) -> tuple[float, ...]:
        return tuple(getattr(self, k) for k in PARAMETERS)

    def as_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in PARAMETERS}

    @property
    def position(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.z)

    @property
    def rpy(self) -> tuple[float, float, float]:
        return (self.roll, self.pitch, self.yaw)


@dataclass(frozen=True, slots=True)
class Clutter:
    """Another object already standing on a surface or inside a container (the world
    has changed).

    It is a free body: a release may knock it over, which ``stays/1`` notices.  In a
    container it is put in tilted by ``roll``, ``pitch`` and settled once before the
    releases (``sbaes.sim.clutter``)."""

    name: str
    object: str
    on: str
    position: tuple[float, float]
    yaw: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0


@dataclass(frozen=True, slots=True)
class Experiment:
    """Which world, object, target and operator, the example release, how long to run."""

    name: str
    operator: str
    object: str
    target: str
    scene: tuple[str, ...]           # surfaces and containers present (the floor always is)
    size: str
    release: Release
    max_time: float
    reduce_symmetry: bool = False    # the paper's symmetry reduction of the orientation limits
    orientation_tolerance: float | None = None  # grasp holds the example's orientation within this
    clutter: tuple[Clutter, ...] = ()
    keep_others: bool = True         # success also needs every clutter object to stay put
    frame: str = "target"            # what the releasing-state parameters mean (sbaes.model.frame)
    description: str = ""
    source: str = ""
    uncertainty: Uncertainty | None = None   # None: nominal physics, labels as without a model
