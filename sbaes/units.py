"""The one scaling constant between SI values and the integers of ASP facts.

ASP facts never carry floats: lengths are millimetres, angles milliradians,
speeds millimetres per second, unit-vector components thousandths.
"""
from __future__ import annotations

import math

SCALE = 1000  # SI unit -> integer fact unit (m -> mm, rad -> mrad, m/s -> mm/s)


def to_fact(value: float) -> int:
    """An SI value as the integer a fact carries (rounded half away from zero)."""
    return int(math.floor(value * SCALE + 0.5)) if value >= 0 else -int(math.floor(-value * SCALE + 0.5))


def from_fact(value: int) -> float:
    """The SI value of an integer fact argument."""
    return value / SCALE
