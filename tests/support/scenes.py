"""Simulation files the tests write into a project copy."""
from __future__ import annotations

from pathlib import Path

DIE_INTO_TRAY = """\
experiment: die_into_tray
description: A die released over the tray.
operator: drop_into
object: die
target: tray
frame: target
scene: [table, tray]
size: middle
release: {x: 0.0, y: 0.0, z: 0.77, roll: 0.0, pitch: 0.0, yaw: 0.0}
max_time: 3.0
"""


def write_die_into_tray(project: Path) -> Path:
    """A die dropped into pybullet_data's tray (a URDF container) on the table."""
    path = project / "simulations" / "die_into_tray.yaml"
    path.write_text(DIE_INTO_TRAY, encoding="utf-8")
    return path
