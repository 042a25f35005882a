"""What a user sees while labelling: a progress bar on a terminal, progress lines in a log,
an estimate of the time left after the first result, one summary line at the end."""
from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from typing import IO, Callable

from tqdm import tqdm

from sbaes.sampling.store import SizeTally

# Off a terminal (a log file, a pipe), one progress line at most this often.
LOG_INTERVAL = 30.0
# The time left is estimated from the results after the first, once they span this long:
# the first result also carries the workers' start-up (a few seconds of imports).
ESTIMATE_WINDOW = 1.0


def duration(seconds: float) -> str:
    """``42 s``, ``3 min 20 s``, ``1 h 05 min``: how long, for a person."""
    seconds = max(0.0, seconds)
    if seconds < 10:
        return f"{seconds:.1f} s"
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{int(seconds // 60)} min {int(seconds % 60):02d} s"
    return f"{int(seconds // 3600)} h {int(seconds % 3600 // 60):02d} min"


class Progress:
    """Counts releases: a tqdm bar with releases/s, ETA and success rate on a terminal;
    off one, a plain line every ``interval`` seconds; on both, once the results after the
    first span ``ESTIMATE_WINDOW``, one line estimating the time left from their rate.

    ``enabled=None`` chooses by whether ``file`` (stderr by default) is a terminal;
    ``enabled=False`` prints nothing (``--json``, tests), ``True`` forces the bar.
    """

    def __init__(self, total: int, *, desc: str = "labelling", file: IO[str] | None = None,
                 enabled: bool | None = None, interval: float = LOG_INTERVAL,
                 clock: Callable[[], float] = time.monotonic) -> None:
        file = sys.stderr if file is None else file
        terminal = bool(getattr(file, "isatty", lambda: False)())
        self._bar_on = terminal if enabled is None else enabled
        self._lines_on = enabled is None and not terminal
        self._file, self._desc, self._total = file, desc, total
        self._interval, self._clock = interval, clock
        self._start = self._last_line = clock()
        self._done = 0
        self._successes = 0
        self._estimated = False
        self._first: tuple[float, int] | None = None     # (time, releases) at the first result
        self._note = ""
        self._bar = tqdm(total=total, desc=desc, unit=" releases", unit_scale=True, file=file,
                         disable=not self._bar_on, dynamic_ncols=True, smoothing=0.1)

    @property
    def silent(self) -> bool:
        return not (self._bar_on or self._lines_on)

    def _say(self, text: str) -> None:
        if self._bar_on:
            self._bar.write(text, file=self._file)
        elif self._lines_on:
            print(text, file=self._file, flush=True)

    # Both are called only once the first result is in (``update`` records it and returns).
    def _left(self, now: float) -> float:
        """Seconds left at the rate since the first result (since the start if none came after)."""
        t1, d1 = self._first
        if self._done <= d1 or now <= t1:
            t1, d1 = self._start, 0
        return (now - t1) / max(self._done - d1, 1) * (self._total - self._done)

    def _settled(self, now: float) -> bool:
        return self._done > self._first[1] and now - self._first[0] >= ESTIMATE_WINDOW

    def update(self, releases: int, successes: int = 0) -> None:
        self._done += releases
        self._successes += successes
        if self._done:
            self._bar.set_postfix_str(f"success {self._successes / self._done:.1%}", refresh=False)
        self._bar.update(releases)
        if self.silent or not self._done:
            return
        now = self._clock()
        if self._first is None:
            self._first = (now, self._done)
            return
        elapsed = now - self._start
        if not self._estimated and self._done < self._total and self._settled(now):
            self._estimated = True
            self._say(f"{self._desc}: {self._done:,} of {self._total:,} releases{self._note} "
                      f"took {duration(elapsed)}; about {duration(self._left(now))} left")
        elif self._lines_on and now - self._last_line >= self._interval and self._done < self._total:
            self._last_line = now
            self._say(f"{self._desc}: {self._done:,}/{self._total:,} releases "
                      f"({self._done / self._total:.0%}), {self._done / max(elapsed, 1e-9):,.0f} "
                      f"releases/s, success {self._successes / self._done:.1%}, "
                      f"about {duration(self._left(now))} left")

    def set_total(self, total: int, note: str = "") -> None:
        """A new total (work planned in stages: each stage adds what it turned out to need);
        the time left is estimated again, ``note`` saying why."""
        self._total = total
        self._bar.total = total
        self._bar.refresh()
        self._estimated = False
        self._first = None
        self._note = note

    def close(self) -> None:
        self._bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# What the summary's unusual endings mean (printed once under the line when they occur).
ENDINGS = {
    "timeouts": "still moving at the experiment's max_time (a failure)",
    "diverged": "the physics blew up (a failure)",
    "skipped": "fell past every body, labelled a failure without simulating",
    "overlap": "started inside another body, labelled a failure without simulating",
}


def _size_part(size: str, tally: SizeTally) -> str:
    extras = [f"{tally.successes} successes", f"{tally.timeouts} timeouts"]
    for name in ("diverged", "skipped", "overlap"):
        if getattr(tally, name):
            extras.append(f"{getattr(tally, name)} {name}")
    return f"{size} {tally.rows} ({', '.join(extras)})"


def endings_legend(sizes: Mapping[str, SizeTally]) -> str:
    """One line explaining the unusual endings the tallies contain ('' when none)."""
    seen = [name for name in ENDINGS if any(getattr(t, name) for t in sizes.values())]
    return "; ".join(f"{name}: {ENDINGS[name]}" for name in seen)


def summary_line(sizes: Mapping[str, SizeTally], *, new_releases: int, wall_time: float,
                 nothing_to_do: bool) -> str:
    """One line: what this call labelled (or that nothing was left) and what the store now holds."""
    store = "; ".join(_size_part(size, tally) for size, tally in sizes.items())
    if nothing_to_do:
        return f"already complete: nothing to do; {store}"
    rate = new_releases / wall_time if wall_time > 0 else float("inf")
    return (f"labelled {new_releases} releases in {wall_time:.1f} s ({rate:,.0f} releases/s); "
            f"{store}")
