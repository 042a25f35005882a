"""Reading a user's text file with bounds: the one reader under YAML, operator and logic files.

It sits at the bottom with ``errors`` and ``units`` so that both ``io`` (world models,
operators) and ``logic`` (its programs) read files by the same rules without either
importing the other.
"""
from __future__ import annotations

from pathlib import Path

from sbaes.errors import InputError


def read_text(path: Path, what: str, max_bytes: int) -> str:
    """A user's text file: bounded in size, UTF-8, no NUL bytes; errors name the file."""
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise InputError(f"{what} not found", path=path) from None
    except IsADirectoryError:
        raise InputError(f"expected a {what}, found a directory", path=path) from None
    except OSError as exc:
        raise InputError(f"cannot read {what} ({exc.strerror or exc})", path=path) from None
    if len(data) > max_bytes:
        raise InputError(f"{what} larger than {max_bytes // 1024} KiB; refusing to read it",
                         path=path)
    if b"\x00" in data:
        raise InputError(f"{what} is binary (holds NUL bytes), expected text", path=path)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(f"{what} is not UTF-8 text (byte 0x{data[exc.start]:02x})",
                         path=path, line=line) from None
