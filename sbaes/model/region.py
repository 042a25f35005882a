"""Region algebra: unions of axis-aligned boxes over a few dims of the state space.

A :class:`Region` is what FIND-HIST produces (the hyper-rectangles with
``F > threshold``, Algorithm 1, line 7) and what FIND-SAFE-STATE-SPACE
intersects (Algorithm 1, line 9).  It lives on its own ``dims``; every other
parameter of ``limits`` is free within its limits.  Boxes are closed
intervals, so two cells that share a face both contain the face.

The serial form is the ``regions`` entry of ``safe_region.json`` (docs/formats.md):
``{"dims": [...], "boxes": [{"x": [lo, hi], ...}]}``; the limits are stored
next to it in that file, so :meth:`Region.from_dict` takes them separately.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.model.constants import PARAMETERS

# Above this many elementary cells a merge is skipped (the boxes stay as they are).
_MAX_SIMPLIFY_CELLS = 2_000_000
_EPS = 1e-9        # a shift this small is no change; a span this small is no range


def _interval(value: Any, where: str) -> tuple[float, float]:
    try:
        if isinstance(value, (str, bytes)) or any(isinstance(v, (str, bytes, bool)) for v in value):
            raise TypeError("a bound is not a number")
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise SbaesValueError(f"{where} must be a pair [lo, hi] of numbers; got {value!r}.") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise SbaesValueError(f"{where} must satisfy lo <= hi with finite numbers; got [{lo}, {hi}].")
    return lo, hi


@dataclass(frozen=True, slots=True)
class Box:
    """An axis-aligned box: ``bounds`` maps each dim to a closed interval (lo, hi)."""

    bounds: Mapping[str, tuple[float, float]]

    def __post_init__(self) -> None:
        clean = {str(d): _interval(iv, f"box interval of {d!r}") for d, iv in self.bounds.items()}
        object.__setattr__(self, "bounds", clean)

    def __hash__(self) -> int:
        return hash(tuple(sorted(self.bounds.items())))

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(self.bounds)

    def __getitem__(self, dim: str) -> tuple[float, float]:
        return self.bounds[dim]

    def volume(self) -> float:
        """Product of the interval lengths over the box's own dims."""
        return float(np.prod([hi - lo for lo, hi in self.bounds.values()])) if self.bounds else 1.0

    def centre(self) -> dict[str, float]:
        return {d: 0.5 * (lo + hi) for d, (lo, hi) in self.bounds.items()}

    def to_dict(self) -> dict[str, list[float]]:
        return {d: [lo, hi] for d, (lo, hi) in self.bounds.items()}


@dataclass(frozen=True, slots=True)
class Distance:
    """How far a state is from a region, in units normalised by the limits.

    ``shift`` says per parameter how much (SI units, signed) the state must
    move to reach the nearest point of the region; ``box`` is the index of the
    nearest box (-1 for an empty region).
    """

    distance: float
    shift: dict[str, float]
    box: int


@dataclass(frozen=True, slots=True)
class Region:
    """Union of axis-aligned ``boxes`` over ``dims``; free within ``limits`` elsewhere.

    ``limits`` holds the sampling box of every parameter the region speaks
    about (at least its dims); boxes are clipped to it on construction.
    A region with no dims and one (empty-bounds) box is the whole sampling box.
    """

    dims: tuple[str, ...]
    boxes: tuple[Box, ...]
    limits: Mapping[str, tuple[float, float]]

    def __post_init__(self) -> None:
        dims = tuple(str(d) for d in self.dims)
        if len(set(dims)) != len(dims):
            raise SbaesValueError(f"Region dims must be distinct; got {list(dims)}.")
        limits = {str(p): _interval(iv, f"limits[{p!r}]") for p, iv in self.limits.items()}
        missing = [d for d in dims if d not in limits]
        if missing:
            raise SbaesValueError(f"Region limits lack its dims {missing}.")
        boxes = []
        for i, box in enumerate(self.boxes):
            box = box if isinstance(box, Box) else Box(box)
            if set(box.dims) != set(dims):
                raise SbaesValueError(
                    f"box {i} has intervals for {sorted(box.dims)} but the region's dims "
                    f"are {list(dims)}.")
            clipped = {}
            for d in dims:
                lo, hi = box[d]
                llo, lhi = limits[d]
                clipped[d] = (max(lo, llo), min(hi, lhi))
            if all(lo < hi for lo, hi in clipped.values()):
                boxes.append(Box(clipped))
        object.__setattr__(self, "dims", dims)
        object.__setattr__(self, "boxes", tuple(boxes))
        object.__setattr__(self, "limits", limits)

    def __hash__(self) -> int:
        return hash((self.dims, self.boxes, tuple(sorted(self.limits.items()))))

    # ------------------------------------------------------------ constructors

    @classmethod
    def whole(cls, limits: Mapping[str, Sequence[float]]) -> "Region":
        """The whole sampling box (no dims constrained)."""
        return cls((), (Box({}),), limits)

    @classmethod
    def empty(cls, limits: Mapping[str, Sequence[float]], dims: Sequence[str] = ()) -> "Region":
        return cls(tuple(dims), (), limits)

    @classmethod
    def from_cells(cls, dims: Sequence[str], edges: Mapping[str, np.ndarray], mask: np.ndarray,
                   limits: Mapping[str, Sequence[float]]) -> "Region":
        """Region of the ``True`` cells of a grid, merged greedily into few boxes.

        ``mask`` has one axis per dim (C order of ``dims``); ``edges[d]`` are the
        ``mask.shape[i] + 1`` cell edges along dim ``d``.
        """
        dims = tuple(dims)
        mask = np.asarray(mask, dtype=bool)
        if mask.ndim != len(dims):
            raise SbaesValueError("mask must have one axis per dim.")
        if not dims:
            return cls.whole(limits) if bool(mask) else cls.empty(limits)
        boxes = []
        for start, stop in _merge_cells(mask):
            boxes.append(Box({d: (float(edges[d][a]), float(edges[d][b]))
                              for d, a, b in zip(dims, start, stop)}))
        return cls(dims, tuple(boxes), limits)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], limits: Mapping[str, Sequence[float]]) -> "Region":
        """Read the serial shape ``{"dims": [...], "boxes": [{dim: [lo, hi]}]}``."""
        if not isinstance(data, Mapping) or "dims" not in data or "boxes" not in data:
            raise SbaesValueError('a region must be an object with keys "dims" and "boxes".')
        dims = data["dims"]
        if not isinstance(dims, (list, tuple)) or not all(isinstance(d, str) for d in dims):
            raise SbaesValueError('region "dims" must be a list of parameter names.')
        if not isinstance(data["boxes"], (list, tuple)):
            raise SbaesValueError('region "boxes" must be a list of objects.')
        boxes = []
        for i, raw in enumerate(data["boxes"]):
            if not isinstance(raw, Mapping):
                raise SbaesValueError(f"region boxes[{i}] must be an object dim -> [lo, hi].")
            boxes.append(Box({d: _interval(iv, f"boxes[{i}].{d}") for d, iv in raw.items()}))
        return cls(tuple(dims), tuple(boxes), limits)

    def to_dict(self) -> dict[str, Any]:
        """The serial shape; box intervals listed in ``dims`` order."""
        return {"dims": list(self.dims),
                "boxes": [{d: [b[d][0], b[d][1]] for d in self.dims} for b in self.boxes]}

    # ------------------------------------------------------------ basics

    def is_empty(self) -> bool:
        return not self.boxes

    def _arrays(self, dims: Sequence[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Box bounds as (k, d) arrays over ``dims`` (missing dims -> limits)."""
        dims = self.dims if dims is None else tuple(dims)
        k = len(self.boxes)
        lo = np.empty((k, len(dims)))
        hi = np.empty((k, len(dims)))
        for j, d in enumerate(dims):
            if d in self.dims:
                lo[:, j] = [b[d][0] for b in self.boxes]
                hi[:, j] = [b[d][1] for b in self.boxes]
            else:
                lo[:, j], hi[:, j] = self.limits[d]
        return lo, hi

    def _spans(self, dims: Sequence[str]) -> np.ndarray:
        return np.array([self.limits[d][1] - self.limits[d][0] for d in dims])

    def extended(self, dims: Sequence[str]) -> "Region":
        """The same set written over more ``dims`` (new dims take their full limits)."""
        dims = tuple(self.dims) + tuple(d for d in dims if d not in self.dims)
        missing = [d for d in dims if d not in self.limits]
        if missing:
            raise SbaesValueError(f"cannot extend region to {missing}: no limits for them.")
        boxes = tuple(Box({d: (b[d] if d in self.dims else self.limits[d]) for d in dims})
                      for b in self.boxes)
        return Region(dims, boxes, self.limits)

    # ------------------------------------------------------------ algebra

    def intersect(self, other: "Region") -> "Region":
        """Points in both regions (Algorithm 1, line 9).  Dims: the union of both.

        Limits are intersected too: a parameter free in both stays free within
        the tighter of the two sampling boxes.
        """
        limits = _intersect_limits(self.limits, other.limits)
        dims = tuple(self.dims) + tuple(d for d in other.dims if d not in self.dims)
        if limits is None:  # the two sampling boxes do not even overlap
            return Region.empty(self.limits, ())
        a = Region(self.dims, self.boxes, {**limits}).extended(dims)
        b = Region(other.dims, other.boxes, {**limits}).extended(dims)
        if not a.boxes or not b.boxes:
            return Region(dims, (), limits)
        if not dims:          # both constrain nothing: the whole of the tighter limits
            return Region(dims, a.boxes[:1], limits)
        alo, ahi = a._arrays(dims)
        blo, bhi = b._arrays(dims)
        lo = np.maximum(alo[:, None, :], blo[None, :, :]).reshape(-1, len(dims))
        hi = np.minimum(ahi[:, None, :], bhi[None, :, :]).reshape(-1, len(dims))
        keep = np.all(lo < hi, axis=1)
        boxes = tuple(Box({d: (float(l[j]), float(h[j])) for j, d in enumerate(dims)})
                      for l, h in zip(lo[keep], hi[keep]))
        return Region(dims, boxes, limits).simplified()

    __and__ = intersect

    def simplified(self) -> "Region":
        """The same set with boxes merged greedily on the grid of box edges."""
        if len(self.boxes) <= 1 or not self.dims:
            return self
        edges = {d: np.unique(np.concatenate([[b[d][0] for b in self.boxes],
                                              [b[d][1] for b in self.boxes]]))
                 for d in self.dims}
        shape = tuple(len(edges[d]) - 1 for d in self.dims)
        if math.prod(shape) > _MAX_SIMPLIFY_CELLS:
            return self
        mask = self._cover_mask(edges)
        merged = Region.from_cells(self.dims, edges, mask, self.limits)
        return merged if len(merged.boxes) <= len(self.boxes) else self

    def _cover_mask(self, edges: Mapping[str, np.ndarray]) -> np.ndarray:
        """Which elementary cells of the edge grid lie inside the union of boxes."""
        shape = tuple(len(edges[d]) - 1 for d in self.dims)
        mask = np.zeros(shape, dtype=bool)
        for b in self.boxes:
            sl = []
            for d in self.dims:
                e = edges[d]
                i0 = int(np.searchsorted(e, b[d][0], side="left"))
                i1 = int(np.searchsorted(e, b[d][1], side="left"))
                sl.append(slice(i0, i1))
            mask[tuple(sl)] = True
        return mask

    # ------------------------------------------------------------ membership

    def contains(self, X: Any, parameters: Sequence[str] = PARAMETERS) -> np.ndarray:
        """Boolean membership of each state.

        ``X`` is an (m, n) array whose columns are ``parameters``, or a dict of
        equally long 1-D arrays by parameter name.  Parameters outside the
        region's dims must lie inside ``limits`` (where the region defines them).
        """
        cols = _columns(X, parameters)
        missing = [d for d in self.dims if d not in cols]
        if missing:
            raise SbaesValueError(f"states lack the region's dims {missing}.")
        m = len(next(iter(cols.values()))) if cols else 0
        inside_limits = np.ones(m, dtype=bool)
        for p, col in cols.items():
            if p in self.limits:
                lo, hi = self.limits[p]
                inside_limits &= (col >= lo) & (col <= hi)
        hit = np.zeros(m, dtype=bool)
        for b in self.boxes:
            ok = inside_limits & ~hit
            for d in self.dims:
                lo, hi = b[d]
                ok &= (cols[d] >= lo) & (cols[d] <= hi)
            hit |= ok
        return hit

    def __contains__(self, point: Any) -> bool:
        if isinstance(point, Mapping):
            return bool(self.contains({k: np.array([v]) for k, v in point.items()},
                                      tuple(point))[0])
        return bool(self.contains(np.atleast_2d(point))[0])

    # ------------------------------------------------------------ measure

    def volume(self) -> float:
        """Exact measure of the union inside the sampling box (SI units).

        The union over the region's dims is measured by slab decomposition on
        the grid of box edges (Klee's measure, recursive over dims); free
        parameters contribute their full limit spans.
        """
        free = [p for p in self.limits if p not in self.dims]
        free_vol = float(np.prod(self._spans(free))) if free else 1.0
        if not self.boxes:
            return 0.0
        if not self.dims:
            return free_vol
        lo, hi = self._arrays()
        return _union_measure(lo, hi) * free_vol

    def fraction(self) -> float:
        """Share of the sampling box (all limits) the region covers, in [0, 1]."""
        total = float(np.prod(self._spans(list(self.limits)))) if self.limits else 1.0
        return self.volume() / total

    # ------------------------------------------------------------ structure

    def components(self) -> list["Region"]:
        """Connected components: boxes that overlap or share a face are linked."""
        k = len(self.boxes)
        if k <= 1:
            return [self] if k else []
        lo, hi = self._arrays()
        overlap = np.minimum(hi[:, None, :], hi[None, :, :]) - np.maximum(lo[:, None, :], lo[None, :, :])
        scale = self._spans(self.dims)
        eps = 1e-12 * scale
        touching = np.all(overlap >= -eps, axis=2)
        thin = np.sum(overlap <= eps, axis=2)
        adjacent = touching & (thin <= 1)
        g = nx.Graph()
        g.add_nodes_from(range(k))
        ii, jj = np.nonzero(np.triu(adjacent, 1))
        g.add_edges_from(zip(ii.tolist(), jj.tolist()))
        comps = sorted((sorted(c) for c in nx.connected_components(g)), key=lambda c: c[0])
        return [Region(self.dims, tuple(self.boxes[i] for i in c), self.limits) for c in comps]

    def largest_box(self, max_work: int = 500_000) -> Box | None:
        """The largest single axis-aligned box inside the region (over its dims).

        Exact on the grid of box edges: every maximal box inside a union of
        boxes has its faces on box edges, so searching sub-boxes of the
        elementary cell grid finds the optimum.  Fine for modest box counts;
        when the search would exceed about ``max_work`` steps (many boxes in
        many dims) the largest listed box is returned
        instead.  ``None`` for an empty region.
        """
        if not self.boxes:
            return None
        if not self.dims:
            return Box({})
        grid = self._edge_grid(max_work)
        if grid is None:
            return max(self.boxes, key=lambda b: b.volume())
        edges, mask, widths = grid
        _, ranges = _largest_true_box(mask, widths)
        return Box({d: (float(edges[d][a]), float(edges[d][b]))
                    for d, (a, b) in zip(self.dims, ranges)})

    def _edge_grid(self, max_work: int):
        """The grid of box edges, the mask of its cells inside the union and their widths;
        None when a largest-box search over it would exceed about ``max_work`` steps."""
        edges = {d: np.unique(np.concatenate([[b[d][0] for b in self.boxes],
                                              [b[d][1] for b in self.boxes]]))
                 for d in self.dims}
        shape = [len(edges[d]) - 1 for d in self.dims]
        if shape[-1] * math.prod(g * (g + 1) // 2 for g in shape[:-1]) > max_work:
            return None
        return edges, self._cover_mask(edges), [np.diff(edges[d]) for d in self.dims]

    def cover(self, max_work: int = 2_000_000) -> list[Box]:
        """The union as few disjoint boxes: repeatedly the largest box inside what is left.

        Boxes that only touch (a partition's cells) become the few large boxes their
        union is made of, where merging shared faces leaves staircases of small ones.
        Falls back to the boxes as they are when the edge grid is too large."""
        grid = self._edge_grid(max_work) if self.dims and len(self.boxes) > 1 else None
        if grid is None:
            return list(self.boxes)
        edges, mask, widths = grid
        out = []
        while mask.any():
            _, ranges = _largest_true_box(mask, widths)
            if all(a == b for a, b in ranges):
                break
            mask[tuple(slice(a, b) for a, b in ranges)] = False
            out.append(Box({d: (float(edges[d][a]), float(edges[d][b]))
                            for d, (a, b) in zip(self.dims, ranges)}))
        return out

    # ------------------------------------------------------------ geometry

    def distance(self, point: Any, parameters: Sequence[str] = PARAMETERS, *,
                 fewest_changes: bool = False) -> Distance:
        """Distance of one state to the region, normalised by the limit spans.

        ``fewest_changes``: to the box reached by changing the fewest parameters (then
        the nearest of those). A failure usually has one cause; the geometrically
        nearest box of a region of several boxes may need two or three parameters
        changed where one suffices (the diagnosis names that box)."""
        near, box, dist = self._nearest(point, parameters, fewest_changes)
        x = point_to_array(point, tuple(parameters))
        shift = {p: float(near[j] - x[j]) for j, p in enumerate(parameters)}
        return Distance(dist, shift, box)

    def nearest_point(self, point: Any, parameters: Sequence[str] = PARAMETERS
                      ) -> dict[str, float] | None:
        """The region's point closest to ``point`` (normalised Euclidean); None if empty."""
        near, box, _ = self._nearest(point, parameters)
        if box < 0:
            return None
        return {p: float(near[j]) for j, p in enumerate(parameters)}

    def _nearest(self, point: Any, parameters: Sequence[str],
                 fewest_changes: bool = False) -> tuple[np.ndarray, int, float]:
        parameters = tuple(parameters)
        x = point_to_array(point, parameters)
        missing = [d for d in self.dims if d not in parameters]
        if missing:
            raise SbaesValueError(f"point lacks the region's dims {missing}.")
        if not self.boxes:
            return x.copy(), -1, math.inf
        # Per parameter: lo/hi of each box (free -> limits, unknown -> unbounded).
        k = len(self.boxes)
        lo = np.full((k, len(parameters)), -np.inf)
        hi = np.full((k, len(parameters)), np.inf)
        scale = np.ones(len(parameters))
        for j, p in enumerate(parameters):
            if p in self.limits:
                lo[:, j], hi[:, j] = self.limits[p]
                scale[j] = max(self.limits[p][1] - self.limits[p][0], _EPS)
            if p in self.dims:
                lo[:, j] = [b[p][0] for b in self.boxes]
                hi[:, j] = [b[p][1] for b in self.boxes]
        near = np.clip(x[None, :], lo, hi)
        v = np.abs(near - x[None, :]) / scale
        vmax = v.max(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            # scaled by the largest component so tiny shifts do not underflow to 0
            d = np.where(vmax > 0, vmax * np.sqrt(((v / np.where(vmax > 0, vmax, 1.0)[:, None]) ** 2)
                                                  .sum(axis=1)), 0.0)
        if fewest_changes:
            changed = (np.abs(near - x[None, :]) > _EPS).sum(axis=1)
            i = int(np.lexsort((d, changed))[0])
        else:
            i = int(np.argmin(d))
        return near[i], i, float(d[i])

    # ------------------------------------------------------------ sampling

    def sample(self, n: int, rng: np.random.Generator,
               parameters: Sequence[str] = PARAMETERS) -> np.ndarray:
        """``n`` states uniform in the region, as an (n, len(parameters)) array.

        A box is chosen with probability proportional to its volume and a point
        drawn uniformly in it; a point also inside an earlier box is rejected,
        which makes the draw uniform on the union even when boxes overlap.
        Free parameters are uniform within their limits.
        """
        parameters = tuple(parameters)
        for p in parameters:
            if p not in self.dims and p not in self.limits:
                raise SbaesValueError(f"cannot sample {p!r}: it has no limits in this region.")
        missing = [d for d in self.dims if d not in parameters]
        if missing:
            raise SbaesValueError(f"parameters lack the region's dims {missing}.")
        if n <= 0:
            return np.empty((0, len(parameters)))
        if not self.boxes:
            raise SbaesValueError("cannot sample from an empty region.")
        lo_b, hi_b = self._arrays()
        vols = np.prod(hi_b - lo_b, axis=1) if self.dims else np.ones(len(self.boxes))
        prob = vols / vols.sum()
        out = np.empty((n, len(parameters)))
        got = 0
        while got < n:
            want = n - got
            draw = max(want, 64) if len(self.boxes) > 1 else want
            which = rng.choice(len(self.boxes), size=draw, p=prob)
            u = rng.random((draw, len(parameters)))
            pts = np.empty_like(u)
            for j, p in enumerate(parameters):
                if p in self.dims:
                    jd = self.dims.index(p)
                    lo, hi = lo_b[which, jd], hi_b[which, jd]
                else:
                    lo, hi = self.limits[p]
                pts[:, j] = lo + u[:, j] * (hi - lo)
            if len(self.boxes) > 1 and self.dims:
                idx = [parameters.index(d) for d in self.dims]
                sub = pts[:, idx]
                # The first box holding each point, a few rows at a time (memory: rows x boxes).
                first = np.empty(len(sub), dtype=np.intp)
                rows = max(1, 4_000_000 // (len(self.boxes) * len(idx)))
                for a in range(0, len(sub), rows):
                    part = sub[a:a + rows, None, :]
                    inside = np.all((part >= lo_b[None]) & (part <= hi_b[None]), axis=2)
                    first[a:a + rows] = np.argmax(inside, axis=1)
                pts = pts[first == which]
            take = min(want, pts.shape[0])
            out[got:got + take] = pts[:take]
            got += take
        return out

    def sample_strip(self, n: int, rng: np.random.Generator, width: Mapping[str, float],
                     parameters: Sequence[str] = PARAMETERS) -> np.ndarray:
        """``n`` states in the region's inner boundary strip: within ``width[d]`` inside a
        box face (dimension ``d``) beyond which the region ends, where a planner that
        moves a release to the nearest safe pose puts it.

        A face slab is chosen with probability proportional to its volume and a point
        drawn uniformly in it; a point whose mirror just across the face is still inside
        the region (a face two boxes share) is rejected.  Free parameters are uniform
        within their limits.  An (n, len(parameters)) array."""
        parameters = tuple(parameters)
        if n <= 0:
            return np.empty((0, len(parameters)))
        if not self.boxes or not self.dims:
            raise SbaesValueError("cannot sample the boundary strip of an empty or unbounded region.")
        lo_b, hi_b = self._arrays()
        slabs = []      # (box, dim, side, lo, hi) of each face slab
        for b in range(len(self.boxes)):
            for j, d in enumerate(self.dims):
                w = min(float(width[d]), float(hi_b[b, j] - lo_b[b, j]))
                at = np.arange(len(self.dims)) == j
                slabs.append((b, j, -1, lo_b[b], np.where(at, lo_b[b] + w, hi_b[b])))
                slabs.append((b, j, +1, np.where(at, hi_b[b] - w, lo_b[b]), hi_b[b]))
        vols = np.array([np.prod(s[4] - s[3]) for s in slabs])
        if vols.sum() <= 0:
            raise SbaesValueError("the region's boxes have no volume to draw a strip from.")
        prob = vols / vols.sum()
        idx = [parameters.index(d) for d in self.dims]
        out = np.empty((n, len(parameters)))
        got = tries = 0
        while got < n:
            tries += 1
            if tries > 1000:
                raise SbaesValueError("the region has (almost) no boundary faces to draw from.")
            draw = max(n - got, 64)
            which = rng.choice(len(slabs), size=draw, p=prob)
            u = rng.random((draw, len(parameters)))
            pts = np.empty_like(u)
            for j, p in enumerate(parameters):
                if p in self.dims:
                    jd = self.dims.index(p)
                    lo = np.array([slabs[k][3][jd] for k in which])
                    hi = np.array([slabs[k][4][jd] for k in which])
                else:
                    lo, hi = self.limits[p]
                pts[:, j] = lo + u[:, j] * (hi - lo)
            mirror = pts.copy()
            for row, k in enumerate(which):
                b, jd, side = slabs[k][:3]
                face = hi_b[b, jd] if side > 0 else lo_b[b, jd]
                step = 1e-9 * max(1.0, abs(face))
                mirror[row, idx[jd]] = face + side * step
            keep = ~self.contains(mirror, parameters)
            pts = pts[keep]
            take = min(n - got, pts.shape[0])
            out[got:got + take] = pts[:take]
            got += take
        return out


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def point_to_array(point: Any, parameters: Sequence[str]) -> np.ndarray:
    """A single state given as dict or sequence -> 1-D array in ``parameters`` order."""
    if isinstance(point, Mapping):
        missing = [p for p in parameters if p not in point]
        if missing:
            raise SbaesValueError(f"point has no value for {missing}.")
        return np.array([float(point[p]) for p in parameters])
    arr = np.asarray(point, dtype=np.float64).ravel()
    if arr.shape[0] != len(parameters):
        raise SbaesValueError(
            f"point must have {len(parameters)} values ({', '.join(parameters)}); "
            f"got {arr.shape[0]}.")
    return arr


def _columns(X: Any, parameters: Sequence[str]) -> dict[str, np.ndarray]:
    if isinstance(X, Mapping):
        cols = {str(k): np.asarray(v, dtype=np.float64).ravel() for k, v in X.items()}
        lengths = {len(v) for v in cols.values()}
        if len(lengths) > 1:
            raise SbaesValueError("all state columns must have the same length.")
        return cols
    arr = np.asarray(X, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != len(parameters):
        raise SbaesValueError(
            f"states must be an (m, {len(parameters)}) array with columns "
            f"{list(parameters)}; got shape {arr.shape}.")
    return {p: arr[:, j] for j, p in enumerate(parameters)}


def _intersect_limits(a: Mapping[str, tuple[float, float]], b: Mapping[str, tuple[float, float]]
                      ) -> dict[str, tuple[float, float]] | None:
    out = dict(a)
    for p, (lo, hi) in b.items():
        if p in out:
            lo, hi = max(lo, out[p][0]), min(hi, out[p][1])
            if lo > hi:
                return None
        out[p] = (lo, hi)
    return out


def _union_measure(lo: np.ndarray, hi: np.ndarray) -> float:
    """Measure of a union of boxes (k, d): slabs between edges along dim 0, recursively."""
    if lo.shape[0] == 0:
        return 0.0
    if lo.shape[1] == 1:
        order = np.argsort(lo[:, 0])
        total, cur_lo, cur_hi = 0.0, lo[order[0], 0], hi[order[0], 0]
        for i in order[1:]:
            if lo[i, 0] > cur_hi:
                total += cur_hi - cur_lo
                cur_lo, cur_hi = lo[i, 0], hi[i, 0]
            else:
                cur_hi = max(cur_hi, hi[i, 0])
        return float(total + cur_hi - cur_lo)
    edges = np.unique(np.concatenate([lo[:, 0], hi[:, 0]]))
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        active = (lo[:, 0] <= a) & (hi[:, 0] >= b)
        if active.any():
            total += (b - a) * _union_measure(lo[active, 1:], hi[active, 1:])
    return float(total)


def _merge_cells(mask: np.ndarray) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Greedy cover of the True cells by disjoint boxes (start, stop index tuples).

    From the first uncovered cell in C order, a box grows along the last axis,
    then along each earlier axis while the whole next slab is True and uncovered.
    """
    todo = mask.copy()
    boxes = []
    d = mask.ndim
    for start in map(tuple, np.argwhere(mask)):
        if not todo[start]:
            continue
        stop = [s + 1 for s in start]
        for axis in range(d - 1, -1, -1):
            while stop[axis] < mask.shape[axis]:
                sl = tuple(slice(start[a], stop[a]) if a != axis else slice(stop[axis], stop[axis] + 1)
                           for a in range(d))
                if todo[sl].all():
                    stop[axis] += 1
                else:
                    break
        todo[tuple(slice(a, b) for a, b in zip(start, stop))] = False
        boxes.append((start, tuple(stop)))
    return boxes


def _best_run(v: np.ndarray, w: np.ndarray) -> tuple[float, int, int]:
    """Heaviest run of True in ``v`` with weights ``w``: (weight, start, stop)."""
    if not v.any():
        return 0.0, 0, 0
    c = np.cumsum(np.where(v, w, 0.0))
    base = np.maximum.accumulate(np.where(v, 0.0, c))
    run = c - base
    end = int(np.argmax(run))
    # start = one past the last False before ``end``
    falses = np.nonzero(~v[: end + 1])[0]
    start = int(falses[-1] + 1) if falses.size else 0
    return float(run[end]), start, end + 1


def _largest_true_box(mask: np.ndarray, widths: Sequence[np.ndarray]
                      ) -> tuple[float, list[tuple[int, int]]]:
    """Max-volume all-True sub-box of ``mask`` with per-axis cell ``widths``."""
    if mask.ndim == 1:
        vol, a, b = _best_run(mask, widths[0])
        return vol, [(a, b)]
    rest_cell = widths[1]
    for w in widths[2:]:
        rest_cell = np.multiply.outer(rest_cell, w)
    w0 = widths[0]
    tail = np.cumsum(w0[::-1])[::-1]  # sum of w0[i:]
    best, best_ranges = 0.0, [(0, 0)] * mask.ndim
    for i in range(mask.shape[0]):
        acc = mask[i].copy()
        wsum = 0.0
        for j in range(i, mask.shape[0]):
            if j > i:
                acc &= mask[j]
            if not acc.any():
                break
            wsum += w0[j]
            bound_rest = float((rest_cell * acc).sum())
            if tail[i] * bound_rest <= best:
                break  # no longer slab from i can beat the best any more
            if wsum * bound_rest <= best:
                continue
            sub_vol, sub_ranges = _largest_true_box(acc, widths[1:])
            if wsum * sub_vol > best:
                best, best_ranges = wsum * sub_vol, [(i, j + 1)] + sub_ranges
    return best, best_ranges


def intersect_all(regions: Iterable[Region]) -> Region:
    """Intersection of several regions (Algorithm 1, line 9)."""
    it = iter(regions)
    try:
        out = next(it)
    except StopIteration:
        raise SbaesValueError("intersect_all needs at least one region.") from None
    for r in it:
        out = out.intersect(r)
    return out


__all__ = ["Box", "Distance", "Region", "intersect_all"]
