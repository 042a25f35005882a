"""safe_region.json documents for tests, built by the document's owner (no hand-written JSON)."""
from __future__ import annotations

import json
from pathlib import Path

from sbaes.io.safe_region import SafeRegionDocument
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.model.frame import WORLD, Frame
from sbaes.model.region import Region


def document(experiment: str, operator: str, obj: str, target: str, limits: dict,
             region: tuple, *, sizes: dict | None = None, passed: bool = True,
             weights: dict | None = None, n: int = 100, frame: Frame = WORLD) -> dict:
    """A safe_region.json with regions we know exactly; sizes default to the region 'all'."""
    lim = {p: tuple(v) for p, v in limits.items()}
    dims, boxes = region
    regions = {}
    for size in SIZES:
        d, b = (sizes or {}).get(size, region)
        regions[size] = Region.from_dict({"dims": list(d), "boxes": b}, lim)
    regions["all"] = Region.from_dict({"dims": list(dims), "boxes": boxes}, lim)
    rate = (0.97 if passed else 0.5) if n else None
    doc = SafeRegionDocument(
        experiment=experiment, operator=operator, object=obj, target=target, threshold=0.9,
        regions=regions, limits=lim, parameters=PARAMETERS,
        weights=weights or {}, samples={s: 0 for s in SIZES},
        validation={"all": {"n": n, "success_rate": rate, "passed": passed}}, frame=frame)
    return doc.to_json()


def write_run(run_dir: Path, doc: dict) -> Path:
    """A run directory holding only ``doc`` as its safe_region.json."""
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "safe_region.json").write_text(json.dumps(doc, indent=2), encoding="utf-8")
    return run_dir


# die_on_table's frame: x, y from the table top's centre, z the die's clearance above it.
DIE_TABLE_FRAME = Frame("target", (0.0, 0.0, 0.74))
DIE_TABLE_LIMITS = {"x": [-0.4, 0.4], "y": [-0.4, 0.4], "z": [0.0, 0.3],
                    "roll": [-3.1416, 3.1416], "pitch": [-3.1416, 3.1416],
                    "yaw": [-3.1416, 3.1416]}
DIE_TABLE_BOX = {"x": [-0.25, 0.25], "y": [-0.25, 0.25]}


def region_document(boxes=(DIE_TABLE_BOX,), experiment: str = "die_on_table",
                    frame: Frame = DIE_TABLE_FRAME) -> dict:
    """die_on_table with one region over (x, y) for every size, not validated."""
    return document(experiment, "release_on", "die", "table", DIE_TABLE_LIMITS,
                    (("x", "y"), [dict(b) for b in boxes]), passed=False, n=0,
                    weights={"x": 0.45, "y": 0.35, "z": 0.2, "roll": 0.0, "pitch": 0.0,
                             "yaw": 0.0}, frame=frame)


def write_region_run(path: Path, **kw) -> Path:
    return write_run(path, region_document(**kw))
