"""Names every part of sbaes agrees on: the releasing-state parameters and the sizes."""
from __future__ import annotations

#: The releasing state (m, rad): position of the centre, then roll, pitch, yaw.
PARAMETERS: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")
ANGLES: tuple[str, ...] = ("roll", "pitch", "yaw")
#: The paper's smallest graspable, actual and largest graspable object of one shape.
SIZES: tuple[str, ...] = ("small", "middle", "large")
#: The learned regions: one per size and their intersection, the one planners get.
REGION_NAMES: tuple[str, ...] = (*SIZES, "all")
#: The one sample set of a continuous-size run: every release draws its own size in the
#: graspable range (``sbaes.model.size_range``).
RANGE: str = "range"
#: Every sample set a store may hold: the size categories, or the range.
SAMPLE_SETS: tuple[str, ...] = (*SIZES, RANGE)
#: The largest count of releases a stored document may claim: far beyond any run
#: (10^8 per size on the command line), so a larger one is a corrupt or forged file.
MAX_RELEASES: int = 10**12
#: The inner boundary strip along a region's faces (m for positions, rad for angles): where
#: a planner that moves a release to the nearest safe pose puts it.  The learn step
#: measures it beside each region; the adaptive confirmation tests every box's strips.
STRIP_WIDTH: dict[str, float] = {p: (0.05 if p in ANGLES else 0.01) for p in PARAMETERS}
