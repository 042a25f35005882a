"""Small safe_region.json documents for the export tests (no dependency on runs/)."""
from __future__ import annotations

import json
import math
from pathlib import Path

from sbaes.export import SafeRelease
from sbaes.io.experiments import load_setup
from sbaes.io.safe_region import load_safe_region

PI = 3.142
DIE_LIMITS = {"x": [-0.4, 0.4], "y": [-0.4, 0.4], "z": [0.753, 1.044],
              "roll": [-PI, PI], "pitch": [-PI, PI], "yaw": [-PI, PI]}
# The table's centre, low enough that a die lands gently (DESIGN.md: it stays there).
DIE_REGION = (("x", "y", "z"), [{"x": [-0.2, 0.2], "y": [-0.2, 0.2], "z": [0.755, 0.8]},
                                {"x": [0.2, 0.24], "y": [-0.1, 0.1], "z": [0.755, 0.79]}])
PENCIL_LIMITS = {"x": [-0.045, 0.045], "y": [-0.045, 0.045], "z": [0.8, 0.95],
                 "roll": [-0.6, 0.6], "pitch": [-0.6, 0.6], "yaw": [-math.pi / 2, math.pi / 2]}
# Over the box's opening, nearly upright.
PENCIL_REGION = (("x", "y", "roll", "pitch"),
                 [{"x": [-0.012, 0.012], "y": [-0.012, 0.012], "roll": [-0.1, 0.1],
                   "pitch": [-0.1, 0.1]}])


def document(experiment: str, operator: str, obj: str, target: str, limits: dict,
             region: tuple, sizes: dict | None = None, passed: bool = True) -> dict:
    """A minimal sbaes.safe_region/1 document; sizes default to the region 'all'."""
    dims, boxes = region
    regions = {"all": {"dims": list(dims), "boxes": boxes}}
    for size in ("small", "middle", "large"):
        d, b = (sizes or {}).get(size, region)
        regions[size] = {"dims": list(d), "boxes": b}
    return {"format": "sbaes.safe_region/1", "experiment": experiment, "operator": operator,
            "object": obj, "target": target, "threshold": 0.9,
            "parameters": ["x", "y", "z", "roll", "pitch", "yaw"], "limits": limits,
            "regions": regions,
            "validation": {"all": {"n": 100, "success_rate": 0.97 if passed else 0.5,
                                   "passed": passed}}}


def write_run(run_dir: Path, doc: dict) -> Path:
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / "safe_region.json"
    path.write_text(json.dumps(doc, indent=2), encoding="utf-8")
    return run_dir


def die_document(**kw) -> dict:
    return document("die_on_table", "release_on", "die", "table", DIE_LIMITS, DIE_REGION, **kw)


def pencil_document(**kw) -> dict:
    return document("pencil_into_box", "drop_into", "pencil", "box", PENCIL_LIMITS,
                    PENCIL_REGION, **kw)


def release_from(run_dir: Path, simulation: str) -> SafeRelease:
    setup = load_setup(simulation)
    return SafeRelease.from_file(load_safe_region(run_dir / "safe_region.json"), setup.operator,
                                 setup.experiment.release.as_dict())
