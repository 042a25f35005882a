"""The confirmation's boundary strips: no box is kept whose face strip is shown below the threshold.

A box's average can pass while the strip along one of its faces fails, and that strip is
where a planner that moves a release to the nearest safe pose puts it. So before the
confirmation round, every size draws up to ``strip_samples`` fresh releases in the inner
strip (``STRIP_WIDTH``: 1 cm, 0.05 rad) along every face of every candidate box: half of
them first, the rest only where not all of the first succeeded. A face is *shown below*
the threshold when, for some size, the Wilson upper bound of all its strip's releases at
z = the learner's one-sided confidence lies below the threshold. Such a box
is shrunk by the strip on each face shown below (it disappears if nothing is left) and
its faces along the parameters it was cut in are tested again in the next strip round
(the other faces keep their verdict: their strips were tested on the box before the cut,
which reached the cut's width further). A box still not cleared when the strip rounds
(``strip_rounds``) or the releases they may spend run out is dropped.

What a kept box then carries: each of its faces' strips was tested on fresh releases of
every size and none was shown below. That is a check against a clear failure, not a
bound: a strip that passes may still succeed less often than the threshold. The confirmation round, on releases drawn after the boxes are fixed,
then certifies each box's average as before.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from scipy import stats

from sbaes.learn.adaptive.options import AdaptiveOptions
from sbaes.learn.validation import wilson
from sbaes.model.constants import STRIP_WIDTH
from sbaes.model.region import Box

Face = tuple[str, int]          # (parameter, side): -1 the lower face, +1 the upper one

KEPT, SHRUNK, DROPPED, UNTESTED, UNPLANNED, UNDECIDED = ("kept", "shrunk", "dropped", "untested",
                                                        "unplanned", "undecided")


def strip_width(parameter: str, span: float) -> float:
    """The strip's width along ``parameter``: ``STRIP_WIDTH``, or for a parameter it does not
    name (synthetic tasks) 1/64 of the frame's span."""
    return float(STRIP_WIDTH[parameter]) if parameter in STRIP_WIDTH else span / 64


def faces(box: Box, widths: Mapping[str, float]) -> list[Face]:
    """A box's faces; of a box no wider than the strip, one face per parameter (both faces'
    strips would be the whole box)."""
    out = []
    for d, (lo, hi) in box.bounds.items():
        out.append((d, -1))
        if hi - lo > widths[d]:
            out.append((d, +1))
    return out


def slab(box: Box, face: Face, width: float) -> Box:
    """The inner strip of ``box`` along ``face``: ``width`` deep (the whole box if thinner)."""
    d, side = face
    lo, hi = box[d]
    w = min(width, hi - lo)
    bounds = dict(box.bounds)
    bounds[d] = (lo, lo + w) if side < 0 else (hi - w, hi)
    return Box(bounds)


def shrink(box: Box, failing: Sequence[Face], widths: Mapping[str, float]) -> Box | None:
    """``box`` without the strips of its ``failing`` faces; None if nothing is left."""
    bounds = dict(box.bounds)
    for d, side in failing:
        lo, hi = bounds[d]
        lo, hi = (lo + widths[d], hi) if side < 0 else (lo, hi - widths[d])
        if hi - lo <= 1e-12 * max(1.0, abs(lo), abs(hi)):
            return None
        bounds[d] = (round(lo, 12), round(hi, 12))
    return Box(bounds)


def shown_below(successes: int, n: int, threshold: float, confidence: float) -> bool:
    """Whether a strip's releases show its rate below ``threshold``: the Wilson upper bound
    at z = the one-sided ``confidence`` quantile lies under it (never with no releases)."""
    if n <= 0:
        return False
    return float(wilson(successes, n, float(stats.norm.ppf(confidence)))[1]) < threshold


@dataclass(slots=True)
class StripRounds:
    """The strip rounds the sizes of a run share: the candidate boxes (in the shared frame),
    the faces each strip round tests and, per size, what its releases showed.

    ``afford(m, n)``: whether size ``m`` may spend ``n`` more releases on strips. A round
    tests the boxes in order of decreasing volume while every size can afford their faces.
    """

    boxes: list[Box | None]
    tiers: list[int]
    widths: dict[str, float]
    threshold: float
    options: AdaptiveOptions
    members: int
    round: int = 0
    testing: dict[int, list[Face]] = field(default_factory=dict)   # box -> its faces under test
    draws: dict[tuple[int, Face], int] = field(default_factory=dict)   # ... releases this round
    labels: dict[int, dict] = field(default_factory=dict)          # member -> {(box, face): (s, n)}
    tally: dict[tuple[int, Face], list] = field(default_factory=dict)  # per member (s, n) so far
    waiting: dict[int, dict] = field(default_factory=dict)   # boxes no round could pay for yet
    history: list[dict] = field(default_factory=list)
    finished: bool = False

    def start(self, afford: Callable[[int, int], bool], planned: set[int]) -> None:
        """Choose the first round's boxes: those of ``planned``, the boxes the confirmation
        would test for every size (the others are dropped: it would not keep them), with
        all their faces."""
        for i in range(len(self.boxes)):
            if i not in planned:
                self._drop(i, UNPLANNED)
        self._choose({i: self._first_look(faces(self.boxes[i], self.widths))
                      for i in range(len(self.boxes)) if i in planned}, afford)

    def _first_look(self, box_faces) -> dict[Face, tuple[int, int]]:
        """Per face: the releases of its first look, and those it may need in all."""
        return dict.fromkeys(box_faces, (self.first, self.options.strip_samples))

    @property
    def first(self) -> int:
        """A face's first look: half its releases (a face all of them succeed on is cleared)."""
        return max(1, self.options.strip_samples // 2)

    def _choose(self, pending: dict[int, dict[Face, tuple[int, int]]],
                afford: Callable[[int, int], bool]) -> None:
        """The next round's faces: ``pending[box][face] = (releases now, releases it may need
        in all)``. Boxes under way go first, then new ones largest first, while every size
        can pay for what they may need; a new box that does not fit waits for a later
        round (cleared faces give back what they held)."""
        self.testing, self.draws, self.labels = {}, {}, {}
        waiting, self.waiting = self.waiting, {}
        if self.round >= self.options.strip_rounds:
            for i in (*pending, *waiting):
                self._drop(i, UNTESTED)
            self.finished = True
            return
        cost = 0
        order = sorted(pending, key=lambda i: (-self.boxes[i].volume(), i)) + \
            sorted(waiting, key=lambda i: (-self.boxes[i].volume(), i))
        for i in order:
            looks = pending[i] if i in pending else waiting[i]
            more = cost + sum(need for _, need in looks.values())
            if all(afford(m, more) for m in range(self.members)):
                self.testing[i] = list(looks)
                self.draws.update({(i, face): k for face, (k, _) in looks.items()})
                cost = more
            else:
                self.waiting[i] = looks
        if not self.testing:
            for i in self.waiting:
                self._drop(i, UNTESTED)       # nothing under way will give releases back
            self.waiting = {}
        self.finished = not self.testing

    def _drop(self, i: int, why: str) -> None:
        self.history.append({"round": self.round, "box": self.boxes[i].to_dict(), "verdict": why})
        self.boxes[i] = None

    def record(self, member: int, results: Mapping[tuple[int, Face], tuple[int, int]]) -> None:
        """Size ``member``'s strip releases of this round: successes and releases per face."""
        self.labels[member] = dict(results)

    def resolve(self, afford: Callable[[int, int], bool]) -> bool:
        """Once every size has recorded this round: shrink the boxes with a face shown below
        and choose the next round. False while some size has not recorded it."""
        if self.finished:
            return True
        if len(self.labels) < self.members:
            return False
        retest: dict[int, dict[Face, tuple[int, int]]] = {}
        rest = self.options.strip_samples - self.first
        for i, box_faces in self.testing.items():
            box = self.boxes[i]
            entry = {"round": self.round, "box": box.to_dict(), "faces": []}
            failing, undecided = [], []
            for face in box_faces:
                earlier = self.tally.get((i, face), [(0, 0)] * self.members)
                new = [self.labels[m].get((i, face), (0, 0)) for m in range(self.members)]
                counts = [(a + b, c + d) for (a, c), (b, d) in zip(earlier, new)]
                self.tally[(i, face)] = counts
                # Cleared once every size's releases all succeeded, or it has them all; judged
                # (shown below or not) only on all of them: a first look only clears.
                cleared = all(s == n or n >= self.options.strip_samples for s, n in counts)
                full = all(n >= self.options.strip_samples for s, n in counts if n)
                below = full and any(shown_below(s, n, self.threshold, self.options.confidence)
                                     for s, n in counts)
                entry["faces"].append({"parameter": face[0], "side": "lower" if face[1] < 0 else "upper",
                                       "successes": [s for s, _ in counts], "n": [n for _, n in counts],
                                       "shown_below": below})
                if below:
                    failing.append(face)
                elif not cleared:
                    undecided.append(face)
            if not failing and not undecided:
                entry["verdict"] = KEPT
            elif not failing:
                entry["verdict"] = UNDECIDED
                retest[i] = dict.fromkeys(undecided, (rest, rest))
            else:
                smaller = shrink(box, failing, self.widths)
                entry["verdict"] = SHRUNK if smaller is not None else DROPPED
                if smaller is not None:
                    entry["to"] = smaller.to_dict()
                    self.boxes[i] = smaller
                    moved = {d for d, _ in failing}
                    for key in [k for k in self.tally if k[0] == i and k[1][0] in moved]:
                        del self.tally[key]
                    retest[i] = {**{f: (rest, rest) for f in undecided if f[0] not in moved},
                                 **self._first_look(f for f in faces(smaller, self.widths) if f[0] in moved)}
                else:
                    self.boxes[i] = None
            self.history.append(entry)
        self.round += 1
        if retest or self.waiting:
            self._choose(retest, afford)
        else:
            self.testing, self.finished = {}, True
        return True

    def kept(self) -> tuple[list[Box], list[int]]:
        """The boxes that remain and their tiers (once finished)."""
        idx = [i for i, b in enumerate(self.boxes) if b is not None]
        return [self.boxes[i] for i in idx], [self.tiers[i] for i in idx]


def widths_for(frame: Mapping[str, tuple[float, float]], dims: Sequence[str]) -> dict[str, float]:
    """The strip's width of every split parameter in the shared frame."""
    return {d: strip_width(d, frame[d][1] - frame[d][0]) for d in dims}
