"""A target-frame region as world-frame boxes for one concrete object size.

A target-frame region is size-free: x, y relative to the target's origin O, z the
clearance of the object's lowest point.  A planner that holds a concrete object
and reasons in world coordinates gets, per size, boxes over world x, y, z and the
orientation: x, y shifted by O, and the centre's height

    z_world = O_z + clearance + h(roll, pitch),

so a box with clearance in [c1, c2] and tilts in its orientation intervals becomes
z_world in [O_z + c1 + max h, O_z + c2 + min h]: every world pose in it has its
clearance inside [c1, c2] whatever its orientation in the box (an inner
approximation; a box whose orientation spread moves h more than its clearance
band is dropped).
"""
from __future__ import annotations

import numpy as np

from sbaes.model.constants import PARAMETERS
from sbaes.model.frame import Frame, centre_height
from sbaes.model.region import Box, Region
from sbaes.model.world import Geometry

GRID = 33   # roll x pitch samples of h per box; the margin below covers what lies between


def _h_range(geometry: Geometry, roll: tuple[float, float], pitch: tuple[float, float]):
    """min and max of h over a box of roll and pitch (sampled, widened by the sampling bound)."""
    r = np.linspace(*roll, GRID)
    p = np.linspace(*pitch, GRID)
    rr, pp = np.meshgrid(r, p, indexing="ij")
    h = centre_height(geometry, np.stack([rr.ravel(), pp.ravel(), np.zeros(rr.size)], axis=1))
    # |dh/d angle| <= the half diagonal; between samples h moves at most that times half a step.
    step = max(roll[1] - roll[0], pitch[1] - pitch[0]) / (GRID - 1)
    slack = geometry.half_diagonal * step
    return float(h.min()) - slack, float(h.max()) + slack


def world_region(region: Region, frame: Frame, geometry: Geometry) -> Region:
    """``region`` (target frame) as a world-frame region for an object of ``geometry``."""
    if frame.is_world:
        return region
    ox, oy, oz = frame.origin
    lim = region.limits
    h_lo, h_hi = _h_range(geometry, lim["roll"], lim["pitch"])
    limits = dict(lim)
    limits["x"] = (lim["x"][0] + ox, lim["x"][1] + ox)
    limits["y"] = (lim["y"][0] + oy, lim["y"][1] + oy)
    limits["z"] = (lim["z"][0] + oz + h_lo, lim["z"][1] + oz + h_hi)   # every pose of the limits
    dims = tuple(dict.fromkeys((*region.dims, "z")))
    boxes = []
    h_ranges: dict[tuple, tuple[float, float]] = {}   # boxes free in roll and pitch share one
    for box in region.boxes:
        bounds = {d: box[d] if d in region.dims else lim[d] for d in PARAMETERS}
        key = (bounds["roll"], bounds["pitch"])
        if key not in h_ranges:
            h_ranges[key] = _h_range(geometry, *key)
        lo, hi = h_ranges[key]
        c1, c2 = bounds["z"]
        z = (oz + c1 + hi, oz + c2 + lo)
        if z[0] >= z[1]:
            continue
        world = {}
        for d in dims:
            if d == "x":
                world[d] = (bounds["x"][0] + ox, bounds["x"][1] + ox)
            elif d == "y":
                world[d] = (bounds["y"][0] + oy, bounds["y"][1] + oy)
            elif d == "z":
                world[d] = z
            else:
                world[d] = bounds[d]
        boxes.append(Box(world))
    return Region(dims, tuple(boxes), limits)
