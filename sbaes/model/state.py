"""Simulator states as plain data, free of pybullet, for the logic to read."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class BodyState:
    name: str
    kind: str                                   # object, surface, container, floor
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    aabb: tuple[tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True, slots=True)
class Contact:
    """The released object touches ``other``; ``normal_z`` of the normal from other to object."""

    other: str
    normal_z: float
    distance: float


@dataclass(frozen=True, slots=True)
class SimState:
    """What the logic needs to know of one moment of a release.

    ``window_speeds`` are the released object's maximum point speeds in each
    fifth of the trailing rest window (empty while it is still held).
    """

    time: float
    object: str
    bodies: tuple[BodyState, ...]
    contacts: tuple[Contact, ...]
    support: tuple[str, float] | None           # first body straight below, and the gap to it
    tilt: float                                 # rad, symmetry axis against the vertical
    window_speeds: tuple[float, ...] = ()
    held: bool = False
    cavities: dict[str, tuple[tuple[float, float], ...]] = field(default_factory=dict)
    displacements: tuple[tuple[str, float], ...] = ()   # clutter: how far each moved (m)

    def body(self, name: str) -> BodyState:
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(name)


@dataclass(frozen=True, slots=True)
class Trajectory:
    """The example simulation: first and last state, how it ended, optional frames."""

    start: SimState
    end: SimState
    status: str                                 # at_rest or timeout
    settle_time: float
    frames: tuple[tuple[float, tuple[float, ...]], ...] = ()  # (t, x y z qx qy qz qw)
