"""Where a release stands against the exported safe region, and how to move it inside.

The regions are exactly those ``sbaes export`` hands to planners: rounded inward
to millimetres and milliradians, empty boxes dropped, boxes numbered as in
``safe_region.lp``; so every proposal and every fact ``diagnose`` prints is one a
planner would accept.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sbaes.diagnosis.results import JITTER_ANGLE, JITTER_LENGTH, RegionCheck, Violation
from sbaes.model.constants import ANGLES, PARAMETERS, REGION_NAMES
from sbaes.model.experiment import Release
from sbaes.model.region import Box, Region
from sbaes.planning.asp import region_box_facts
from sbaes.planning.model import SafeRelease
from sbaes.stages.export import reference_pose
from sbaes.stages.run import Run

JITTER = {p: (JITTER_ANGLE if p in ANGLES else JITTER_LENGTH) for p in PARAMETERS}
# How far a repaired parameter goes inside its interval: several jitters, so
# the jittered copies stay inside too.
MARGIN = {p: (0.05 if p in ANGLES else 0.01) for p in PARAMETERS}
_TOL = 1e-9


@dataclass(frozen=True, slots=True)
class ExportedRegions:
    """A run's safe regions as exported for planners, with what a diagnosis needs."""

    path: Path
    release: SafeRelease
    regions: dict[str, Region]         # small, middle, large, all: the exported sets in SI
    weights: dict[str, float]
    threshold: float
    frame: str = "world"               # what the regions' parameters mean (sbaes.model.frame)
    scene: dict = field(default_factory=dict)   # the world the region was learned in

    @classmethod
    def load(cls, run: Run) -> "ExportedRegions | None":
        """The run's regions, or None if none was learned; refuses another experiment's."""
        path = run.path("safe_region.json")
        if not path.exists():
            return None
        document = run.region()
        release = SafeRelease.from_document(document, run.setup.operator, reference_pose(run))
        regions = {name: release.regions[name].to_region() for name in REGION_NAMES}
        return cls(path, release, regions, dict(document.weights), document.threshold,
                   document.frame.name, dict(document.scene or {}))

    def facts(self, region_name: str, box: int) -> tuple[str, ...]:
        """The ASP facts (mm, mrad) of 0-based ``box`` of ``region_name``, as in
        ``safe_region.lp``: with ``safe_release.lp`` they make a planner's
        ``safe_release/8`` accept exactly that box."""
        return tuple(f"{f}." for f in region_box_facts(self.release, region_name, box + 1))


def _interval(region: Region, box: Box, p: str) -> tuple[float, float]:
    return box[p] if p in region.dims else region.limits[p]


def check_region(file: ExportedRegions, name: str, release: Release) -> RegionCheck:
    """Membership in every region, and the violations against region ``name``."""
    point = release.as_tuple()
    membership = {n: point_in(file.regions[n], release) for n in REGION_NAMES}
    region = file.regions[name]
    weights = file.weights
    if region.is_empty():
        return RegionCheck(file.path, name, False, membership, math.inf, (), file.frame)
    nearest = region.distance(point, PARAMETERS, fewest_changes=True)
    index, distance = nearest.box, nearest.distance
    box = region.boxes[index]
    violations = []
    for p in PARAMETERS:
        if abs(nearest.shift[p]) > _TOL:
            violations.append(Violation(p, getattr(release, p), _interval(region, box, p),
                                        nearest.shift[p], float(weights.get(p, 0.0))))
    # Most important first (WEIGHT-INDEXES), then the larger miss.
    violations.sort(key=lambda v: (-v.weight, -v.distance))
    inside = membership[name]
    return RegionCheck(file.path, name, inside, membership, 0.0 if inside else distance,
                       tuple(violations), file.frame, index)


def point_in(region: Region, release: Release) -> bool:
    return bool(region.contains(np.asarray([release.as_tuple()]), PARAMETERS)[0])


def containing_box(region: Region, release: Release) -> int:
    v = release.as_dict()
    for i, box in enumerate(region.boxes):
        if all(box[d][0] <= v[d] <= box[d][1] for d in region.dims):
            return i
    return -1


# Where a repair puts each violated parameter inside its interval of the box:
# a margin in from the face it crosses, the middle, a margin in from the far face.
ALONG = ("nearest", "middle", "far")


def repair_nearest(region: Region, release: Release, check: RegionCheck,
                   depth: str = "nearest") -> tuple[Release, int]:
    """Move only the violated parameters inside the box they were measured against,
    to ``depth`` (one of ``ALONG``) of their intervals."""
    index = check.box if check.box >= 0 else \
        region.distance(release.as_tuple(), PARAMETERS, fewest_changes=True).box
    box = region.boxes[index]
    values = release.as_dict()
    for v in check.violations:
        lo, hi = _interval(region, box, v.parameter)
        margin = min(MARGIN[v.parameter], (hi - lo) / 2)
        step = {"nearest": margin, "middle": (hi - lo) / 2, "far": hi - lo - margin}[depth]
        values[v.parameter] = lo + step if v.shift > 0 else hi - step
    return Release.from_mapping(values), index


def safest(region: Region, release: Release) -> tuple[Release, int] | None:
    """The centre of the largest box inside the region; free parameters kept (inside limits)."""
    big = region.largest_box()
    if big is None:
        return None
    values = release.as_dict()
    for p, c in big.centre().items():
        values[p] = c
    for p in PARAMETERS:
        if p not in region.dims and p in region.limits:
            lo, hi = region.limits[p]
            margin = min(MARGIN[p], (hi - lo) / 2)
            values[p] = min(max(values[p], lo + margin), hi - margin)
    moved = Release.from_mapping(values)
    return moved, containing_box(region, moved)
