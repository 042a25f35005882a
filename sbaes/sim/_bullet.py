"""Import pybullet without its build-time banner.

The C extension prints the banner straight to a file descriptor, which would
clutter every message of the command line; we point fds 1 and 2 at /dev/null
for the import only.
"""
from __future__ import annotations

import os
import sys


def _quiet_import():
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    try:
        with open(os.devnull, "w") as null:
            for fd in saved:
                os.dup2(null.fileno(), fd)
            import pybullet
    finally:
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
    return pybullet


pybullet = _quiet_import()
