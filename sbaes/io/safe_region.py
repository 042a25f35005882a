"""Read ``safe_region.json`` back into regions, checking it on the way.

Every consumer (export, diagnose, predict, plot) goes through here, so a
corrupt or foreign file gets one message naming the file and the key.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sbaes.errors import InputError, SbaesValueError
from sbaes.learn.region import Region

FORMAT = "sbaes.safe_region/1"
REGION_NAMES = ("small", "middle", "large", "all")


@dataclass(frozen=True, slots=True)
class SafeRegionFile:
    path: Path
    document: dict[str, Any]
    regions: dict[str, Region]              # small, middle, large, all
    limits: dict[str, tuple[float, float]]  # the limits common to all sizes
    parameters: tuple[str, ...]

    @property
    def all(self) -> Region:
        return self.regions["all"]

    @property
    def passed(self) -> bool:
        return bool(self.document.get("validation", {}).get("all", {}).get("passed", False))

    @property
    def weights(self) -> dict[str, float]:
        return dict(self.document.get("weights", {}))

    def region_limits(self, name: str) -> dict[str, tuple[float, float]]:
        if name in ("small", "middle", "large") and name in self.document.get("limits_by_size", {}):
            return {p: tuple(v) for p, v in self.document["limits_by_size"][name].items()}
        return self.limits


def load_safe_region(path: str | Path) -> SafeRegionFile:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("no learned safe region here; run 'sbaes learn' or 'sbaes run' first",
                         path=path) from None
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path=path) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"corrupt JSON: {exc.msg}", path=path, line=exc.lineno,
                         column=exc.colno) from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(f"not a {FORMAT} document", path=path, key="format")
    for key in ("experiment", "parameters", "limits", "regions"):
        if key not in doc:
            raise InputError("missing required key", path=path, key=key)
    parameters = tuple(doc["parameters"])
    try:
        limits = {p: (float(doc["limits"][p][0]), float(doc["limits"][p][1])) for p in parameters}
    except (KeyError, TypeError, IndexError, ValueError):
        raise InputError("expected [lo, hi] for every parameter", path=path, key="limits") from None
    regions = {}
    for name in REGION_NAMES:
        if name not in doc["regions"]:
            raise InputError("missing region", path=path, key=f"regions.{name}")
        sized = doc.get("limits_by_size", {}).get(name)
        lim = limits if sized is None else {p: tuple(map(float, sized[p])) for p in parameters}
        try:
            regions[name] = Region.from_dict(doc["regions"][name], lim)
        except (SbaesValueError, KeyError, TypeError, ValueError) as exc:
            raise InputError(f"bad region: {exc}", path=path, key=f"regions.{name}") from None
    return SafeRegionFile(path, doc, regions, limits, parameters)
