"""How today's world differs from the one a safe region was learned in.

The region's ``scene`` block records every body and physical property the
engine used; the same block built from today's world files says what changed
(a body moved, another friction, a new obstacle), which no re-simulation in
today's world can reveal by itself.
"""
from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from sbaes.model.constants import SIZES
from sbaes.sim.engine import EngineSettings
from sbaes.sim.scene_spec import scene_block
from sbaes.stages.run import Run

# What of the object decides a label (its sizes at the three categories included).
_OBJECT_KEYS = ("shape", "symmetry", "density", "lateral_friction", "restitution",
                "rolling_friction", "spinning_friction", "collision_margin")


def _plain(value: Any) -> Any:
    return json.loads(json.dumps(value))


def _differing(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def world_changes(run: Run, scene: Mapping[str, Any]) -> tuple[str, ...]:
    """One line per difference between ``scene`` (a safe_region.json's) and today's world."""
    if not scene or "bodies" not in scene:
        return ()          # a document without its scene: nothing to compare against
    now = _plain(scene_block(run.setup, run.frame, {"required": [], "forbidden": []},
                             EngineSettings(), {}))
    out = []
    if scene.get("gravity") != now["gravity"]:
        out.append(f"gravity {scene.get('gravity')} -> {now['gravity']}")
    before = {b.get("name"): b for b in scene["bodies"] if isinstance(b, Mapping)}
    after = {b["name"]: b for b in now["bodies"]}
    for name in sorted(set(before) | set(after), key=str):
        if name not in after:
            out.append(f"{name} is gone")
        elif name not in before:
            out.append(f"{name} is new")
        elif before[name] != after[name]:
            out.append(f"{name}: {', '.join(_differing(before[name], after[name]))} changed")
    old, new = scene.get("object") or {}, now["object"]
    keys = [k for k in _OBJECT_KEYS if old.get(k) != new.get(k)]
    keys += [f"size {s}" for s in SIZES
             if (old.get("sizes") or {}).get(s) != new["sizes"].get(s)]
    if keys:
        out.append(f"the object {new['name']}: {', '.join(keys)} changed")
    return tuple(out)
