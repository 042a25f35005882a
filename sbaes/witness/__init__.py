"""The witness: a learned region re-simulated in a second physics engine, MuJoCo.

The only importer of ``mujoco`` (the ``mujoco`` extra).  It reads nothing but the
``scene`` block of a safe_region.json (``block``), turns Bullet's materials into MuJoCo
contacts (``mapping``), writes the model (``mjcf``) and runs releases by the rules of
sbaes's engine, labelling them by sbaes's own postcondition (``engine``).  The stage
``sbaes.stages.witness`` and the verb ``sbaes validate --engine mujoco`` use it;
docs/witness.md says what it proves and what it does not.
"""
from __future__ import annotations

from sbaes.errors import InputError


def require_mujoco() -> None:
    """Refuse, in one line, a witness without the ``mujoco`` package."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise InputError("the mujoco package is not installed; pip install 'sbaes[mujoco]'",
                         key="--engine") from None
