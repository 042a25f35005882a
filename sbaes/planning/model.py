"""What the planner-facing exports are made of: learned regions on the integer grid.

Every export (ASP facts, numeric PDDL, classical PDDL with named poses) is
written from one :class:`SafeRelease`, whose boxes and limits are already
rounded *inward* to millimetres and milliradians.  All forms therefore speak
about exactly the same set, and that set lies inside the learned region.
"""
from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.io.safe_region import SafeRegionDocument
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.model.frame import WORLD, Frame
from sbaes.model.operator import Operator
from sbaes.model.region import Box, Region
from sbaes.units import SCALE, from_fact

_UNPRINTABLE = re.compile(r"[^\x20-\x7e]")


def comment_text(text: str, limit: int = 240) -> str:
    """``text`` safe inside a one-line ASP or PDDL comment: printable ASCII only (a newline
    would end the comment and let the rest be read as facts), at most ``limit`` characters."""
    text = _UNPRINTABLE.sub("?", str(text))
    return text if len(text) <= limit else text[:limit - 3] + "..."

# Float noise tolerated when snapping an edge to the integer grid (in mm / mrad):
# 0.19999999999999996 m is the 200 mm edge, not 199 mm.
_SNAP = 1e-6
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")

Interval = tuple[int, int]


def inward(lo: float, hi: float) -> Interval:
    """An SI interval as the largest integer (mm / mrad) interval inside it."""
    a, b = lo * SCALE, hi * SCALE
    ra, rb = round(a), round(b)
    ilo = ra if abs(a - ra) <= _SNAP else math.ceil(a)
    ihi = rb if abs(b - rb) <= _SNAP else math.floor(b)
    return int(ilo), int(ihi)


def _merged(a: Mapping[str, Interval], b: Mapping[str, Interval],
            dims: Sequence[str]) -> dict[str, Interval] | None:
    """The one box that is exactly ``a`` ∪ ``b``, if there is one: equal on every dim but
    one, and touching or overlapping on that one."""
    differ = [d for d in dims if a[d] != b[d]]
    if len(differ) > 1:
        return None
    if not differ:
        return dict(a)
    d = differ[0]
    (alo, ahi), (blo, bhi) = a[d], b[d]
    if ahi < blo or bhi < alo:
        return None
    return {**a, d: (min(alo, blo), max(ahi, bhi))}


def _volume(box: Mapping[str, Interval]) -> int:
    return math.prod(hi - lo for lo, hi in box.values())


# Up to this many boxes a round merges a maximum-weight matching (networkx's blossom
# algorithm, cubic); above it a greedy one (heaviest union first), so that export stays
# linear in the box count. Learned regions hold tens of boxes.
EXACT_MERGE = 200
MERGE_ROUNDS = 64     # each round merges many pairs at once; the set never changes


def _all_mergeable(current: Sequence[Mapping[str, Interval]],
                   dims: Sequence[str]) -> list[tuple[int, int, int]]:
    """Every pair (i < j) whose union is a box, with its volume, in (i, j) order."""
    edges = []
    for i in range(len(current)):
        for j in range(i + 1, len(current)):
            union = _merged(current[i], current[j], dims)
            if union is not None:
                edges.append((i, j, _volume(union)))
    return edges


def _neighbour_mergeable(current: Sequence[Mapping[str, Interval]],
                         dims: Sequence[str]) -> list[tuple[int, int, int]]:
    """Pairs whose union is a box, found in O(n log n): per dim, the boxes equal on every
    other dim, taken in that dim's order; each touches or overlaps the next one if it
    touches or overlaps any later one, so a region with a mergeable pair yields one."""
    pairs = set()
    for d in dims:
        groups: dict[tuple[Interval, ...], list[int]] = {}
        for i, box in enumerate(current):
            groups.setdefault(tuple(box[e] for e in dims if e != d), []).append(i)
        for members in groups.values():
            members.sort(key=lambda i: (current[i][d], i))
            for i, j in zip(members, members[1:]):
                if current[j][d][0] <= current[i][d][1]:
                    pairs.add((min(i, j), max(i, j)))
    return [(i, j, _volume(_merged(current[i], current[j], dims))) for i, j in sorted(pairs)]


def _greedy_matching(edges: Sequence[tuple[int, int, int]]) -> list[tuple[int, int]]:
    used: set[int] = set()
    out = []
    for i, j, _ in sorted(edges, key=lambda e: (-e[2], e[0], e[1])):
        if i not in used and j not in used:
            used.update((i, j))
            out.append((i, j))
    return out


def _maximum_matching(n: int, edges: Sequence[tuple[int, int, int]]) -> list[tuple[int, int]]:
    graph = nx.Graph()
    graph.add_nodes_from(range(n))
    for i, j, weight in edges:
        graph.add_edge(i, j, weight=weight)
    return [tuple(sorted(e)) for e in nx.max_weight_matching(graph)]


def merge_boxes(boxes: Sequence[Mapping[str, Interval]],
                dims: Sequence[str]) -> tuple[dict[str, Interval], ...]:
    """Fewer boxes, the same set: planners pay per disjunct (numeric PDDL) and per pose.

    Each round builds the graph of boxes whose union is a box (edges weighted by the
    merged volume), merges a matching of it at once, and repeats until no two boxes can
    merge (or :data:`MERGE_ROUNDS` rounds).  The matching is a maximum-weight one up to
    :data:`EXACT_MERGE` boxes, above that a greedy one on the pairs of neighbours.
    Deterministic: ties are broken by the boxes' order."""
    current = [dict(b) for b in boxes]
    if not dims:   # boxes without intervals are all the same box
        return tuple(current[:1])
    for _ in range(MERGE_ROUNDS):
        if len(current) <= 1:
            break
        if len(current) <= EXACT_MERGE:
            edges = _all_mergeable(current, dims)
            matching = _maximum_matching(len(current), edges) if edges else []
        else:
            matching = _greedy_matching(_neighbour_mergeable(current, dims))
        if not matching:
            break
        pairs = sorted(matching)
        used = {i for pair in pairs for i in pair}
        merged = {i: _merged(current[i], current[j], dims) for i, j in pairs}
        current = [merged[i] if i in merged else box for i, box in enumerate(current)
                   if i in merged or i not in used]
    return tuple(current)


@dataclass(frozen=True, slots=True)
class QuantisedRegion:
    """A region on the integer grid: boxes (dim -> (lo, hi)) over ``dims``, and limits.

    Boxes are closed; a parameter outside ``dims`` is free within ``limits``.
    Boxes that rounding leaves without interior are dropped, and boxes whose union
    is a box are merged (:func:`merge_boxes`).
    """

    dims: tuple[str, ...]
    boxes: tuple[Mapping[str, Interval], ...]
    limits: Mapping[str, Interval]

    @classmethod
    def from_region(cls, region: Region, parameters: Sequence[str] = PARAMETERS) -> "QuantisedRegion":
        limits = {p: inward(*region.limits[p]) for p in parameters}
        boxes = []
        for box in region.boxes:
            q = {}
            for d in region.dims:
                lo, hi = inward(*box[d])
                llo, lhi = limits[d]
                q[d] = (max(lo, llo), min(hi, lhi))
            if all(lo < hi for lo, hi in q.values()):
                boxes.append(q)
        return cls(tuple(region.dims), merge_boxes(boxes, region.dims), limits)

    def is_empty(self) -> bool:
        return not self.boxes

    def to_region(self) -> Region:
        """The same set in SI units, as a :class:`Region` (for its algebra)."""
        limits = {p: (from_fact(lo), from_fact(hi)) for p, (lo, hi) in self.limits.items()}
        boxes = tuple(Box({d: (from_fact(b[d][0]), from_fact(b[d][1])) for d in self.dims})
                      for b in self.boxes)
        return Region(self.dims, boxes, limits)

    def largest_box(self) -> Mapping[str, Interval] | None:
        """The largest single box inside the region (its edges are already integers)."""
        box = self.to_region().largest_box()
        if box is None:
            return None
        return {d: inward(*box[d]) for d in self.dims}

    def contains(self, point: Mapping[str, int]) -> bool:
        """Membership of an integer state (mm / mrad), the rule of safe_release.lp."""
        if any(not lo <= point[p] <= hi for p, (lo, hi) in self.limits.items()):
            return False
        return any(all(b[d][0] <= point[d] <= b[d][1] for d in self.dims) for b in self.boxes)


@dataclass(frozen=True, slots=True)
class SafeRelease:
    """One learned safe region tied to its operator, object and target.

    ``regions`` holds ``all`` and, when the file has them, the per-size regions,
    each quantised.  ``reference`` (integers) gives the values of parameters a
    box leaves free when a single pose is wanted: the example release, clipped to
    the limits, or the centre of the limits.
    """

    experiment: str
    operator: Operator
    object: str
    target: str
    regions: Mapping[str, QuantisedRegion]
    reference: Mapping[str, int]
    threshold: float
    passed: bool
    source: str = ""
    parameters: tuple[str, ...] = PARAMETERS
    size_passed: Mapping[str, bool] = field(default_factory=dict)   # each size region's validation
    action: str = field(default="")
    frame: Frame = WORLD        # what the parameters of "all" and the size regions mean

    def __post_init__(self) -> None:
        for what, name in (("operator", self.operator.name), ("object", self.object),
                           ("target", self.target)):
            if not _NAME.match(name):
                raise SbaesValueError(f"The {what} name must be lower-case letters, digits and "
                                      f"'_' to be an ASP and PDDL name. Got {name!r} instead.")
        if "all" not in self.regions:
            raise SbaesValueError("A SafeRelease needs the region 'all'.")
        if len(self.operator.parameters) != 2:
            raise SbaesValueError(f"Operator {self.operator.name} must take (object, target); "
                                  f"it takes {len(self.operator.parameters)} parameters.")
        if not self.action:
            object.__setattr__(self, "action", self.operator.name)

    @classmethod
    def from_document(cls, sr: SafeRegionDocument, operator: Operator,
                      reference: Mapping[str, float] | None = None) -> "SafeRelease":
        if (sr.operator or operator.name) != operator.name:
            raise SbaesValueError(f"{sr.path} was learned for operator {sr.operator!r}, "
                                  f"not {operator.name!r}.")
        regions = {"all": QuantisedRegion.from_region(sr.all, sr.parameters)}
        for size in SIZES:
            if size in sr.regions:
                regions[size] = QuantisedRegion.from_region(sr.regions[size], sr.parameters)
        limits = regions["all"].limits
        ref = {}
        for p in sr.parameters:
            lo, hi = limits[p]
            value = (reference or {}).get(p)
            ref[p] = (lo + hi) // 2 if value is None else int(np.clip(round(value * SCALE), lo, hi))
        return cls(experiment=sr.experiment, operator=operator, object=sr.object,
                   target=sr.target, regions=regions, reference=ref, threshold=sr.threshold,
                   passed=sr.passed, source="" if sr.path is None else str(sr.path),
                   size_passed={size: bool(sr.validation[size].get("passed", False))
                                for size in SIZES if size in sr.regions and size in sr.validation},
                   parameters=tuple(sr.parameters), frame=sr.frame)

    @property
    def region(self) -> QuantisedRegion:
        return self.regions["all"]

    @property
    def object_var(self) -> str:
        return self.operator.parameters[0][0]

    @property
    def target_var(self) -> str:
        return self.operator.parameters[1][0]

    @property
    def target_type(self) -> str:
        return self.operator.parameters[1][1]

    def header(self) -> list[str]:
        return [comment_text(line) for line in self._header()]

    def _header(self) -> list[str]:
        """Lines every exported file starts with (as comments): provenance and status."""
        lines = [f"sbaes export of {self.experiment}: {self.operator.name}({self.object}, "
                 f"{self.target}), threshold {self.threshold:g}",
                 f"from {self.source}" if self.source else "",
                 f"region 'all' over ({', '.join(self.region.dims)}): {len(self.region.boxes)} "
                 f"boxes, rounded inward to mm / mrad"]
        if not self.frame.is_world:
            lines.append("target frame: x, y from the target's origin "
                         f"({', '.join(f'{v:.4g}' for v in self.frame.origin)}) m, z the "
                         "clearance of the object's lowest point; <size>_world regions: the "
                         "same in world coordinates for the object at that size")
        if not self.passed:
            lines.append("WARNING: this region FAILED validation; releases inside it may not "
                         "reach the threshold")
        return [line for line in lines if line]

    def poses(self, per_box: int = 1, seed: int = 0) -> list[dict[str, int]]:
        """Named-pose candidates inside the region (integers): each box's centre on its
        dims and the reference elsewhere, then ``per_box - 1`` uniform draws per box."""
        region = self.region
        rng = np.random.default_rng(seed)
        out: list[dict[str, int]] = []
        seen: set[tuple[int, ...]] = set()
        for box in region.boxes:
            draws = [{d: (lo + hi) // 2 for d, (lo, hi) in box.items()}]
            for _ in range(per_box - 1):
                draws.append({d: int(rng.integers(lo, hi + 1)) for d, (lo, hi) in box.items()})
            for draw in draws:
                pose = {p: draw.get(p, self.reference[p]) for p in self.parameters}
                key = tuple(pose.values())
                if key not in seen:
                    seen.add(key)
                    out.append(pose)
        return out
