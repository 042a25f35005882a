"""What each step of ``sbaes run`` last made from what: ``RUN/stamps.json``.

A step's *inputs* are the digests of the files it read and the options that change
its result (never workers or executor: they do not); its *outputs* the digests of
the files it wrote. A step is up to date when its inputs are unchanged and every
output is still there, byte for byte, so a rerun of a complete run does nothing,
and a file rewritten by hand, or by a lone ``sbaes learn`` with other options,
makes the step run again.
"""
from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sbaes.io.canonical import plain
from sbaes.io.files import lock_file, unlock_file, write_json

STAMPS = "stamps.json"
STAMPS_LOCK = ".stamps.lock"
FORMAT = "sbaes.stamps/1"


def file_digest(path: Path) -> str | None:
    """sha256 of a file's bytes, None when it does not exist or is no regular file (reading
    a FIFO would block, a link to a device read without end)."""
    try:
        if not Path(path).is_file():
            return None
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
        return None


def inputs_of(run_dir: Path, files: Iterable[str], options: Mapping[str, Any]) -> dict[str, Any]:
    """The identity of a step's inputs: the run files it reads (relative names) and its options."""
    return plain({"files": {name: file_digest(run_dir / name) for name in files},
                  "options": dict(options)})


class Stamps:
    """The stamps of one run directory; unreadable or foreign stamps count as none."""

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / STAMPS
        self._steps: dict[str, Any] = self._read()

    def _read(self) -> dict[str, Any]:
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            steps = data["steps"] if data.get("format") == FORMAT else {}
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            steps = {}
        return steps if isinstance(steps, dict) else {}

    def fresh(self, step: str, inputs: Mapping[str, Any]) -> list[Path] | None:
        """The step's outputs if its inputs are unchanged and its outputs intact, else None."""
        entry = self._steps.get(step)
        if not isinstance(entry, dict) or entry.get("inputs") != plain(dict(inputs)):
            return None
        outputs = entry.get("outputs")
        if not isinstance(outputs, dict) or not outputs:
            return None
        paths = []
        for name, digest in outputs.items():
            if digest is None or file_digest(self.run_dir / name) != digest:
                return None
            paths.append(self.run_dir / name)
        return paths

    def output_digest(self, step: str, name: str) -> str | None:
        """The digest ``step`` recorded for its output ``name`` (None: no record)."""
        entry = self._steps.get(step)
        outputs = entry.get("outputs") if isinstance(entry, dict) else None
        digest = outputs.get(name) if isinstance(outputs, dict) else None
        return digest if isinstance(digest, str) else None

    def record(self, step: str, inputs: Mapping[str, Any], outputs: Iterable[Path]) -> None:
        """Remember what ``step`` made from ``inputs`` (paths inside the run directory)."""
        names = [str(Path(p).resolve().relative_to(self.run_dir.resolve())) for p in outputs]
        entry = {"inputs": plain(dict(inputs)),
                 "outputs": {n: file_digest(self.run_dir / n) for n in names}}
        with self._locked():
            self._steps = self._read()     # another step may have written since this one read
            self._steps[step] = entry
            write_json(self.path, {"format": FORMAT, "steps": self._steps})

    def forget(self, step: str) -> None:
        """Drop a step's stamp (it failed or was interrupted half-way)."""
        with self._locked():
            self._steps = self._read()
            if self._steps.pop(step, None) is not None:
                write_json(self.path, {"format": FORMAT, "steps": self._steps})

    @contextmanager
    def _locked(self) -> Iterator[None]:
        """Hold ``RUN/.stamps.lock`` while stamps.json is read and rewritten: two verbs
        recording at once would otherwise each write what they read, and one stamp would
        be lost. Waits for the other (a record takes milliseconds); the lock file is never
        followed through a link (it could create a file outside the run directory)."""
        fd = lock_file(self.run_dir / STAMPS_LOCK, what="the stamps' lock", wait=True,
                       follow_links=False)
        try:
            yield
        finally:
            unlock_file(fd)
