"""Names every part of sbaes agrees on: the releasing-state parameters and the sizes."""
from __future__ import annotations

#: The releasing state (m, rad): position of the centre, then roll, pitch, yaw.
PARAMETERS: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")
ANGLES: tuple[str, ...] = ("roll", "pitch", "yaw")
#: The paper's smallest graspable, actual and largest graspable object of one shape.
SIZES: tuple[str, ...] = ("small", "middle", "large")
#: The learned regions: one per size and their intersection, the one planners get.
REGION_NAMES: tuple[str, ...] = (*SIZES, "all")
