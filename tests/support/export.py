"""Small safe_region.json documents for the export tests (no dependency on runs/)."""
from __future__ import annotations

import math
from pathlib import Path

from sbaes.io.experiments import load_setup
from sbaes.io.safe_region import load_safe_region
from sbaes.planning import SafeRelease
from support.documents import DIE_TABLE_FRAME, document, write_run  # noqa: F401  (re-exported for the export tests)

PI = 3.142
DIE_LIMITS = {"x": [-0.4, 0.4], "y": [-0.4, 0.4], "z": [0.0, 0.3],
              "roll": [-PI, PI], "pitch": [-PI, PI], "yaw": [-PI, PI]}
# The table's centre, low enough that a die lands gently (it stays there); z is the
# clearance (die_on_table's target frame): an upright 10 mm die at z = 0.005 has its centre
# at 0.74 + 0.005 + 0.005 m.
DIE_REGION = (("x", "y", "z"), [{"x": [-0.2, 0.2], "y": [-0.2, 0.2], "z": [0.005, 0.05]},
                                {"x": [0.2, 0.24], "y": [-0.1, 0.1], "z": [0.005, 0.04]}])
PENCIL_LIMITS = {"x": [-0.045, 0.045], "y": [-0.045, 0.045], "z": [0.8, 0.95],
                 "roll": [-0.6, 0.6], "pitch": [-0.6, 0.6], "yaw": [-math.pi / 2, math.pi / 2]}
# Over the box's opening, nearly upright.
PENCIL_REGION = (("x", "y", "roll", "pitch"),
                 [{"x": [-0.012, 0.012], "y": [-0.012, 0.012], "roll": [-0.1, 0.1],
                   "pitch": [-0.1, 0.1]}])


def die_document(**kw) -> dict:
    return document("die_on_table", "release_on", "die", "table", DIE_LIMITS, DIE_REGION,
                    **{"frame": DIE_TABLE_FRAME, **kw})


def pencil_document(**kw) -> dict:
    return document("pencil_into_box", "drop_into", "pencil", "box", PENCIL_LIMITS,
                    PENCIL_REGION, **kw)


def release_from(run_dir: Path, simulation: str) -> SafeRelease:
    setup = load_setup(simulation)
    return SafeRelease.from_document(load_safe_region(run_dir / "safe_region.json"), setup.operator,
                                 setup.experiment.release.as_dict())
