"""What a user sees while labelling: a progress bar on a terminal, one summary line at the end."""
from __future__ import annotations

import sys
from collections.abc import Mapping
from typing import IO

from tqdm import tqdm

from sbaes.sampling.store import SizeTally


class Progress:
    """A tqdm bar in the parent process counting releases, with releases/s, ETA and success rate.

    ``enabled=None`` shows it only when ``file`` (stderr by default) is a
    terminal, so logs, pipes and ``--json`` output stay clean.
    """

    def __init__(self, total: int, *, desc: str = "labelling", file: IO[str] | None = None,
                 enabled: bool | None = None) -> None:
        file = sys.stderr if file is None else file
        if enabled is None:
            enabled = bool(getattr(file, "isatty", lambda: False)())
        self._done = 0
        self._successes = 0
        self._bar = tqdm(total=total, desc=desc, unit=" releases", unit_scale=True, file=file,
                         disable=not enabled, dynamic_ncols=True, smoothing=0.1)

    def update(self, releases: int, successes: int = 0) -> None:
        self._done += releases
        self._successes += successes
        if self._done:
            self._bar.set_postfix_str(f"success {self._successes / self._done:.1%}", refresh=False)
        self._bar.update(releases)

    def close(self) -> None:
        self._bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _size_part(size: str, tally: SizeTally) -> str:
    extras = [f"{tally.successes} successes", f"{tally.timeouts} timeouts"]
    if tally.diverged:
        extras.append(f"{tally.diverged} diverged")
    if tally.skipped:
        extras.append(f"{tally.skipped} skipped")
    return f"{size} {tally.rows} ({', '.join(extras)})"


def summary_line(sizes: Mapping[str, SizeTally], *, new_releases: int, wall_time: float,
                 nothing_to_do: bool) -> str:
    """One line: what this call labelled (or that nothing was left) and what the store now holds."""
    store = "; ".join(_size_part(size, tally) for size, tally in sizes.items())
    if nothing_to_do:
        return f"already complete: nothing to do; {store}"
    rate = new_releases / wall_time if wall_time > 0 else float("inf")
    return (f"labelled {new_releases} releases in {wall_time:.1f} s ({rate:,.0f} releases/s); "
            f"{store}")
