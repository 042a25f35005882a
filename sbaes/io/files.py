"""Writing files so that a reader never sees half of one, and JSON any reader can parse.

Every artifact sbaes writes (run-directory documents, exports, sample-store chunks
and manifest) goes through :func:`atomic_write`: the bytes go to a temporary file
beside the target, are flushed to disk, and the file is renamed over the target,
so a crash leaves either the old file or the new one.
"""
from __future__ import annotations

import json
import os
import secrets
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # pragma: no cover - non-POSIX
    fcntl = None

from sbaes.errors import InputError
from sbaes.io.canonical import plain

TEMPORARY_PREFIX = ".tmp-"  # what a crash may leave behind; cleaned by the store


def atomic_write(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` atomically and durably (fsync of file and directory).

    Raises :class:`InputError` naming the path when the file system refuses
    (a file where a directory should be, no permission, disk full)."""
    path = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    tmp = path.with_name(f"{TEMPORARY_PREFIX}{path.name}.{os.getpid()}.{secrets.token_hex(4)}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError as exc:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        raise InputError(f"cannot write ({exc.strerror or exc})", path=path) from None
    return path


def json_text(data: Any, *, indent: int | None = 2) -> str:
    """Strict JSON (no NaN or Infinity tokens) of :func:`plain` ``(data)``."""
    return json.dumps(plain(data), indent=indent, allow_nan=False) + "\n"


def write_json(path: str | Path, data: Any) -> Path:
    """Write strict JSON atomically."""
    return atomic_write(path, json_text(data))


def write_text(path: str | Path, text: str) -> Path:
    """Write text atomically."""
    return atomic_write(path, text)


def lock_file(path: Path, *, what: str, wait: bool, follow_links: bool) -> int | None:
    """Open (creating) ``path`` and take an exclusive flock on it; closing the returned
    descriptor releases it (None where the system has no flock).  ``wait=False`` raises
    BlockingIOError while another process holds it; a file that cannot be opened (or, with
    ``follow_links=False``, is a link) is an InputError naming ``what``."""
    if fcntl is None:  # pragma: no cover - non-POSIX
        return None
    flags = os.O_RDWR | os.O_CREAT | (0 if follow_links else os.O_NOFOLLOW)
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as exc:
        raise InputError(f"cannot open {what} ({exc.strerror or exc}"
                         + ("" if follow_links else "; a link is never followed") + ")",
                         path=path) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
    except BaseException:
        os.close(fd)
        raise
    return fd


def unlock_file(fd: int | None) -> None:
    if fd is not None:
        os.close(fd)
