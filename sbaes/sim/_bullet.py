"""Import pybullet without its build-time banner on standard output.

The banner is printed by the C extension straight to file descriptor 1, so it
would corrupt ``--json`` output; we point fd 1 at /dev/null for the import.
"""
from __future__ import annotations

import os
import sys


def _quiet_import():
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            import pybullet
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    return pybullet


pybullet = _quiet_import()
