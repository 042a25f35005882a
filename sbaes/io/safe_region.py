"""``safe_region.json``: the one owner of the document every consumer reads.

:class:`SafeRegionDocument` is the document as typed values; ``to_json`` and
``from_json`` are its only serial form, :data:`FORMAT` its only format name.
``learn`` builds it, ``export``, ``diagnose``, ``predict`` and ``plot`` load it
through :func:`load_safe_region`, so a corrupt, foreign or hand-edited file gets
one message naming the file and the key.  The layout is documented for third
parties in docs/formats.md.

A document is checked against itself, not only field by field: strict JSON (no
duplicate key, no NaN), no key the format does not have, validation numbers that
are probabilities and counts, a releasing-state frame the scene agrees with, and
``regions.all`` inside the per-size regions it is the intersection of.  Reading is
bounded: a regular file of at most :data:`MAX_BYTES`, at most :data:`MAX_BOXES`
boxes per region.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sbaes.errors import InputError, SbaesValueError
from sbaes.io.fields import identifier_problem, is_count
from sbaes.io.files import write_json
from sbaes.io.stamps import Stamps
from sbaes.model.constants import (MAX_RELEASES, PARAMETERS, RANGE, REGION_NAMES, SAMPLE_SETS,
                                   SIZES)
from sbaes.model.frame import WORLD, Frame
from sbaes.model.region import Region

FORMAT = "sbaes.safe_region/2"
FORMAT_1 = "sbaes.safe_region/1"   # still read: world-frame, without the frame block
MAX_BYTES = 32 * 1024 * 1024  # a learned document is kilobytes (10,000 boxes a region: ~20 MB)
# Per region. FIND-HIST makes at most one box per safe cell of its grid (about one cell per
# 50 samples: 1,200 at 60,000 samples), the adaptive strategy a few dozen confirmed boxes;
# learned documents hold tens. The cap keeps a tampered file from costing minutes.
MAX_BOXES = 10_000
# Float slack (m, rad) when checking that regions.all lies inside the per-size regions: the
# intersection is computed exactly from the written edges, so a nanometre is plenty.
CONTAINMENT_TOLERANCE = 1e-9
_CONTAINMENT_WORK = 2_000_000    # box fragments the containment check may make in all

SIZE_MODES = ("categories", "continuous")
LEARNING_KEYS = ("size_mode", "certified", "grid", "samples_per_bin", "min_count", "strategy",
                 "adaptive", "best_threshold")
# Every top-level key the format has, in the order to_json writes them.
KEYS = ("format", "frame", "experiment", "operator", "object", "target", "threshold",
        *LEARNING_KEYS, "parameters", "limits", "limits_by_size", "weights", "weights_by_size",
        "regions", "coverage", "largest_box", "recall", "samples", "validation", "scene")
VALIDATION_KEYS = ("n", "planned", "success_rate", "wilson95", "threshold", "passed", "by_size")

Interval = tuple[float, float]


def _fail(path: Path | None, key: str, message: str) -> InputError:
    return InputError(message, path=path, key=key)


def _number(value: Any, path: Path | None, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(path, key, f"expected a finite number, got {json.dumps(value)[:40]}")
    return float(value)


def _mapping(value: Any, path: Path | None, key: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise _fail(path, key, f"expected an object, got {type(value).__name__}")
    return value


def _limits(value: Any, parameters: tuple[str, ...], path: Path | None,
            key: str) -> dict[str, Interval]:
    raw = _mapping(value, path, key)
    out = {}
    for p in parameters:
        iv = raw.get(p)
        if not isinstance(iv, (list, tuple)) or len(iv) != 2:
            raise _fail(path, f"{key}.{p}", "expected [lo, hi]")
        lo, hi = (_number(v, path, f"{key}.{p}") for v in iv)
        if not lo <= hi:
            raise _fail(path, f"{key}.{p}", f"expected lo <= hi, got [{lo:g}, {hi:g}]")
        out[p] = (lo, hi)
    return out


def _weights(value: Any, path: Path | None, key: str) -> dict[str, float]:
    raw = _mapping(value, path, key)
    unknown = sorted(set(map(str, raw)) - set(PARAMETERS))
    if unknown:
        raise _fail(path, f"{key}.{unknown[0]}", f"unknown parameter; expected some of "
                                                 f"{', '.join(PARAMETERS)}")
    return {str(p): _number(w, path, f"{key}.{p}") for p, w in raw.items()}


def _known(raw: Mapping[str, Any], allowed, path: Path | None, key: str) -> None:
    """Refuse a key the format does not have (a typo or an edit would be ignored)."""
    for k in raw:
        if k not in allowed:
            where = f"{key}.{k}" if key else str(k)
            raise _fail(path, where, f"unknown key; expected some of {', '.join(allowed)}")


def _count(value: Any, path: Path | None, key: str) -> int:
    if not is_count(value):
        raise _fail(path, key, f"expected a count (an integer in [0, {MAX_RELEASES:.0e}]), "
                               f"got {json.dumps(value)[:40]}")
    return value


def _probability(value: Any, path: Path | None, key: str) -> float:
    p = _number(value, path, key)
    if not 0.0 <= p <= 1.0:
        raise _fail(path, key, f"expected a probability in [0, 1], got {p:g}")
    return p


def _check_verdict(entry: Any, path: Path | None, key: str, nested: bool) -> dict[str, Any]:
    """One validation entry: counts are counts, rates and bounds probabilities with
    lo <= rate <= hi, ``passed`` a bool.  Returned unchanged (the document round-trips)."""
    v = _mapping(entry, path, key)
    _known(v, VALIDATION_KEYS if nested else VALIDATION_KEYS[:-1], path, key)
    n = _count(v["n"], path, f"{key}.n") if "n" in v else None
    if "planned" in v:
        _count(v["planned"], path, f"{key}.planned")
    rate = None
    if v.get("success_rate") is not None:
        rate = _probability(v["success_rate"], path, f"{key}.success_rate")
    elif "success_rate" in v and n:
        raise _fail(path, f"{key}.success_rate", f"expected a probability ({n} releases), got null")
    if "wilson95" in v:
        bounds = v["wilson95"]
        if not isinstance(bounds, list) or len(bounds) != 2:
            raise _fail(path, f"{key}.wilson95", "expected [lo, hi]")
        lo, hi = (_probability(b, path, f"{key}.wilson95") for b in bounds)
        if not lo <= hi:
            raise _fail(path, f"{key}.wilson95", f"expected lo <= hi, got [{lo:g}, {hi:g}]")
        # The Wilson interval holds its own rate; 1e-9 is float slack, not a margin.
        if rate is not None and not lo - 1e-9 <= rate <= hi + 1e-9:
            raise _fail(path, f"{key}.success_rate", f"{rate:g} lies outside its own interval "
                                                     f"wilson95 [{lo:g}, {hi:g}]")
    if "threshold" in v:
        t = _number(v["threshold"], path, f"{key}.threshold")
        if not 0 < t < 1:
            raise _fail(path, f"{key}.threshold", f"expected a probability in (0, 1), got {t:g}")
    if "passed" in v and not isinstance(v["passed"], bool):
        raise _fail(path, f"{key}.passed", "expected true or false")
    # A size's verdict passes only when its Wilson lower bound reaches the threshold (the
    # staged looks' bounds are wider than the 95 % one written): a pass below it is no pass.
    if not nested and v.get("passed") and "wilson95" in v and "threshold" in v \
            and v["wilson95"][0] < v["threshold"] - 1e-9:
        raise _fail(path, f"{key}.passed", f"true, but its Wilson lower bound "
                                           f"{v['wilson95'][0]:g} is below its threshold "
                                           f"{v['threshold']:g}")
    if nested and "by_size" in v:
        subs = {size: _check_verdict(sub, path, f"{key}.by_size.{size}", nested=False)
                for size, sub in _mapping(v["by_size"], path, f"{key}.by_size").items()}
        # The region's verdict is its sizes': it passes only if every size passed.
        if subs and "passed" in v and v["passed"] != (bool(n) and all(s.get("passed") for s in subs.values())):
            raise _fail(path, f"{key}.passed", f"is {json.dumps(v['passed'])}, but its sizes' "
                                               "verdicts say otherwise (it passes only if every "
                                               "size passed)")
        if subs and n is not None and all("n" in s for s in subs.values()) \
                and n != sum(s["n"] for s in subs.values()):
            raise _fail(path, f"{key}.n", f"{n} is not the sum of its sizes' releases")
    return dict(v)


def _box_arrays(region: Region, limits: Mapping[str, Interval]) -> tuple[np.ndarray, np.ndarray]:
    """A region's boxes as (k, 6) lo/hi arrays over all parameters (free ones: the limits)."""
    k = len(region.boxes)
    lo, hi = np.empty((k, len(PARAMETERS))), np.empty((k, len(PARAMETERS)))
    for j, p in enumerate(PARAMETERS):
        if p in region.dims:
            lo[:, j] = [b[p][0] for b in region.boxes]
            hi[:, j] = [b[p][1] for b in region.boxes]
        else:
            lo[:, j], hi[:, j] = limits[p]
    return lo, hi


class _TooFragmented(Exception):
    pass


def _uncovered(lo: np.ndarray, hi: np.ndarray, slo: np.ndarray, shi: np.ndarray,
               budget: list[int]) -> bool:
    """Whether box [lo, hi] holds a part (thicker than the tolerance in every parameter)
    outside the union of the boxes [slo, shi]: subtract each in turn, keep what is left."""
    tol = CONTAINMENT_TOLERANCE
    left_lo, left_hi = lo[None, :].copy(), hi[None, :].copy()
    for s_lo, s_hi in zip(slo, shi):
        cut = np.all(np.minimum(left_hi, s_hi) - np.maximum(left_lo, s_lo) > tol, axis=1)
        if not cut.any():
            continue
        keep_lo, keep_hi = [left_lo[~cut]], [left_hi[~cut]]
        r_lo, r_hi = left_lo[cut].copy(), left_hi[cut].copy()
        for j in range(lo.size):
            below = s_lo[j] - r_lo[:, j] > tol          # a slab under the box on parameter j
            piece_lo, piece_hi = r_lo[below].copy(), r_hi[below].copy()
            piece_hi[:, j] = s_lo[j]
            keep_lo.append(piece_lo), keep_hi.append(piece_hi)
            r_lo[:, j] = np.maximum(r_lo[:, j], s_lo[j])
            above = r_hi[:, j] - s_hi[j] > tol
            piece_lo, piece_hi = r_lo[above].copy(), r_hi[above].copy()
            piece_lo[:, j] = s_hi[j]
            keep_lo.append(piece_lo), keep_hi.append(piece_hi)
            r_hi[:, j] = np.minimum(r_hi[:, j], s_hi[j])
        left_lo, left_hi = np.concatenate(keep_lo), np.concatenate(keep_hi)
        budget[0] -= len(left_lo)
        if budget[0] < 0:
            raise _TooFragmented
        if not len(left_lo):
            return False
    return bool(len(left_lo))


def _first_outside(inner: Region, inner_limits: Mapping[str, Interval], outer: Region,
                   outer_limits: Mapping[str, Interval], budget: list[int]) -> int | None:
    """The index of the first box of ``inner`` not inside ``outer`` (within the tolerance)."""
    if not inner.boxes:
        return None
    lo, hi = _box_arrays(inner, inner_limits)
    if not outer.boxes:
        return 0
    slo, shi = _box_arrays(outer, outer_limits)
    tol = CONTAINMENT_TOLERANCE
    # Sorted by their lower edge on the parameter where they differ most, the boxes that can
    # meet a box are a window: a search, not a scan of every pair's six intervals.
    j = max(range(slo.shape[1]), key=lambda c: len(np.unique(slo[:, c])))
    order = np.argsort(slo[:, j], kind="stable")
    slo, shi = slo[order], shi[order]
    starts = slo[:, j]
    widest = float(np.max(shi[:, j] - slo[:, j]))   # a box starting further down ends below
    for i in range(len(lo)):
        a_lo, a_hi = lo[i], hi[i]
        first = int(np.searchsorted(starts, a_lo[j] - widest - tol, side="left"))
        m = int(np.searchsorted(starts, a_hi[j] - tol, side="left"))
        c_lo, c_hi = slo[first:m], shi[first:m]
        near = np.all(np.minimum(c_hi, a_hi) - np.maximum(c_lo, a_lo) > tol, axis=1)
        c_lo, c_hi = c_lo[near], c_hi[near]
        if np.all((c_lo <= a_lo + tol) & (a_hi <= c_hi + tol), axis=1).any():
            continue          # inside one box: the common case, no subtraction needed
        if _uncovered(a_lo, a_hi, c_lo, c_hi, budget):
            return i
    return None


def _check_intersection(regions: Mapping[str, Region], limits: Mapping[str, Interval],
                        by_size: Mapping[str, Mapping[str, Interval]], raw: Mapping[str, Any],
                        continuous: bool, path: Path | None) -> None:
    """``all`` is what planners get: it must not promise more than the regions it comes
    from.  A category run's ``all`` is the intersection of the three sizes' regions, so each
    of its boxes lies inside every size's region; a continuous run writes its one region,
    ``range``, as every region, unchanged."""
    if continuous:
        if dict(by_size.get(RANGE, limits)) != dict(limits):
            raise _fail(path, "limits", "differs from limits_by_size.range; a continuous run's "
                                        "limits are the range's sampling box")
        for name in REGION_NAMES:
            if raw[name] != raw[RANGE]:
                raise _fail(path, f"regions.{name}", "differs from regions.range; a continuous "
                                                     "run writes its one region as every region")
        return
    budget = [_CONTAINMENT_WORK]
    for size in SIZES:
        try:
            i = _first_outside(regions["all"], limits, regions[size],
                               by_size.get(size, limits), budget)
        except _TooFragmented:
            raise _fail(path, "regions.all", f"too fragmented to check against the {size} "
                                             "region (more than "
                                             f"{_CONTAINMENT_WORK:,} box pieces)") from None
        if i is not None:
            raise _fail(path, f"regions.all.boxes[{i}]",
                        f"reaches outside the {size} region; 'all' is the intersection of "
                        "the per-size regions and cannot hold more than any of them")


def _check_frame(frame: Frame, scene: Mapping[str, Any], path: Path | None) -> None:
    """The scene's releasing-state frame (what a re-simulation reads) is the document's."""
    release = scene.get("release")
    if release is None:
        return
    release = _mapping(release, path, "scene.release")
    block = release.get("frame")
    if block is None:
        return
    block = _mapping(block, path, "scene.release.frame")
    try:
        said = Frame.from_dict({k: block[k] for k in ("name", "origin", "height") if k in block})
    except SbaesValueError as exc:
        raise _fail(path, "scene.release.frame", str(exc)) from None
    if said != frame:
        raise _fail(path, "scene.release.frame",
                    f"says the {said.name} frame at origin {list(said.origin)}, but 'frame' "
                    f"says the {frame.name} frame at origin {list(frame.origin)}")


def _check_origin(frame: Frame, target: str, scene: Mapping[str, Any], path: Path | None) -> None:
    """A target frame's origin is the centre of its surface's top face (a URDF surface's
    ``top`` box), or the centre of its container's cavity floor, as the scene's own body
    of that target places it: a frame moved apart from its table or tray is refused."""
    if frame.is_world or not isinstance(scene.get("bodies"), list):
        return
    body = next((b for b in scene["bodies"] if isinstance(b, Mapping) and b.get("name") == target
                 and b.get("kind") in ("surface", "container")), None)
    if body is None:
        return
    if body.get("kind") == "container":
        _check_cavity_origin(frame, target, body, path)
        return
    if body.get("shape") == "urdf":
        body = body.get("top")
        if not isinstance(body, Mapping):
            raise _fail(path, f"scene.bodies.{target}.top", "expected the support face's box")
    try:
        centre = np.asarray(body["position"], dtype=float).reshape(3)
        half = np.asarray(body["half_extents"], dtype=float).reshape(3)
        roll, pitch, yaw = (float(v) for v in body["orientation_rpy"])
    except (KeyError, TypeError, ValueError):
        raise _fail(path, f"scene.bodies.{target}", "expected position, half_extents and "
                                                    "orientation_rpy of three numbers") from None
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    # the local z axis of pybullet's extrinsic x-y-z rotation: the top face's normal
    up = np.array([cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr])
    top = centre + up * half[2]
    if not np.allclose(top, frame.origin, atol=1e-6):
        raise _fail(path, "frame.origin", f"{list(frame.origin)} is not the top centre "
                                          f"{[round(float(v), 6) for v in top]} of the "
                                          f"{target} the scene block places")


def _check_cavity_origin(frame: Frame, target: str, body: Mapping[str, Any],
                         path: Path | None) -> None:
    if "cavity" not in body and body.get("shape") != "urdf":
        return        # a document from before the cavity was written out
    try:
        (x1, x2), (y1, y2), (z1, _) = (tuple(float(v) for v in axis) for axis in body["cavity"])
    except (KeyError, TypeError, ValueError):
        raise _fail(path, f"scene.bodies.{target}.cavity", "expected three [lo, hi] intervals "
                                                           "of numbers") from None
    floor = [(x1 + x2) / 2, (y1 + y2) / 2, z1]
    if not np.allclose(floor, frame.origin, atol=1e-6):
        raise _fail(path, "frame.origin", f"{list(frame.origin)} is not the cavity floor's centre "
                                          f"{[round(v, 6) for v in floor]} of the {target} the "
                                          "scene block places")


@dataclass(frozen=True, slots=True)
class SafeRegionDocument:
    """A learned safe region with everything needed to use it and to re-simulate it.

    ``regions`` maps ``small``, ``middle``, ``large`` and ``all`` (their
    intersection, the one planners get) to regions; ``limits`` are the limits
    common to all sizes, ``limits_by_size`` each size's own sampling box.
    ``validation`` holds, per region name, the fresh-release check
    (``n``, ``success_rate``, ``wilson95``, ``threshold``, ``passed``, ``by_size``);
    ``scene`` the complete physical set-up (docs/formats.md).  ``frame`` says what the
    parameters of limits and regions mean (``sbaes.model.frame``).
    """

    experiment: str
    operator: str
    object: str
    target: str
    threshold: float
    regions: Mapping[str, Region]
    limits: Mapping[str, Interval]
    parameters: tuple[str, ...] = PARAMETERS
    limits_by_size: Mapping[str, Mapping[str, Interval]] = field(default_factory=dict)
    weights: Mapping[str, float] = field(default_factory=dict)
    weights_by_size: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    learning: Mapping[str, Any] = field(default_factory=dict)  # certified, grid, ...; strategy, adaptive
    recall: Mapping[str, float] = field(default_factory=dict)
    samples: Mapping[str, int] = field(default_factory=dict)
    validation: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    scene: Mapping[str, Any] = field(default_factory=dict)
    frame: Frame = WORLD
    path: Path | None = None  # where it was read from, if it was

    @property
    def all(self) -> Region:
        return self.regions["all"]

    @property
    def passed(self) -> bool:
        """The intersection, the region planners get, passed its validation."""
        return bool(self.validation.get("all", {}).get("passed", False))

    def region_limits(self, name: str) -> dict[str, Interval]:
        """The sampling box of region ``name``: its size's own, or the common one."""
        return dict(self.limits_by_size.get(name, self.limits))

    # -- serial form ---------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        """The document as JSON values, keys in their documented order."""
        box = self.all.largest_box()
        doc: dict[str, Any] = {
            "format": FORMAT,
            "frame": self.frame.to_dict(),
            "experiment": self.experiment, "operator": self.operator, "object": self.object,
            "target": self.target, "threshold": self.threshold,
            **dict(self.learning),
            "parameters": list(self.parameters),
            "limits": {p: list(v) for p, v in self.limits.items()},
            "limits_by_size": {s: {p: list(v) for p, v in per.items()}
                               for s, per in self.limits_by_size.items()},
            "weights": dict(self.weights),
            "weights_by_size": {s: dict(w) for s, w in self.weights_by_size.items()},
            "regions": {name: r.to_dict() for name, r in self.regions.items()},
            "coverage": {name: r.fraction() for name, r in self.regions.items()},
            "largest_box": None if box is None else {d: list(v) for d, v in box.bounds.items()},
            "recall": dict(self.recall),
            "samples": dict(self.samples),
            "validation": dict(self.validation),
            "scene": dict(self.scene),
        }
        return doc

    def write(self, path: str | Path) -> Path:
        return write_json(path, self.to_json())

    @classmethod
    def from_json(cls, doc: Any, path: Path | None = None) -> "SafeRegionDocument":
        """Check every field a consumer uses; one :class:`InputError` naming the key."""
        doc = _mapping(doc, path, "<document>")
        if doc.get("format") not in (FORMAT, FORMAT_1):
            raise _fail(path, "format", f"expected {FORMAT!r} (or {FORMAT_1!r}), "
                                        f"got {json.dumps(doc.get('format'))[:60]}")
        _known(doc, KEYS if doc["format"] == FORMAT else tuple(k for k in KEYS if k != "frame"),
               path, "")
        if doc["format"] == FORMAT_1:
            frame = WORLD
        elif "frame" not in doc:
            raise _fail(path, "frame", "missing required key")
        else:
            try:
                frame = Frame.from_dict(doc["frame"])
            except SbaesValueError as exc:
                raise _fail(path, "frame", str(exc)) from None
            _known(doc["frame"], ("name", "origin", "height"), path, "frame")
            if not all(math.isfinite(v) for v in frame.origin):
                raise _fail(path, "frame.origin", "expected three finite numbers")
        for key in ("experiment", "parameters", "limits", "regions"):
            if key not in doc:
                raise _fail(path, key, "missing required key")
        names = {}
        for key in ("experiment", "operator", "object", "target"):
            value = doc.get(key, "")
            # These names are written into ASP and PDDL files: one grammar, no escapes.
            problem = identifier_problem(value) if value != "" or key == "experiment" else None
            if problem:
                raise _fail(path, key, problem)
            names[key] = value
        parameters = doc["parameters"]
        if (not isinstance(parameters, list) or sorted(parameters) != sorted(PARAMETERS)):
            raise _fail(path, "parameters", f"expected all of {list(PARAMETERS)}")
        parameters = tuple(parameters)
        threshold = _number(doc.get("threshold", 0.9), path, "threshold")
        if not 0 < threshold < 1:
            raise _fail(path, "threshold", f"expected a probability in (0, 1), got {threshold:g}")
        mode = doc.get("size_mode", "categories")
        if mode not in SIZE_MODES:
            raise _fail(path, "size_mode", f"expected one of {', '.join(SIZE_MODES)}, "
                                           f"got {json.dumps(mode)[:40]}")
        continuous = mode == "continuous"
        sets = SAMPLE_SETS if continuous else SIZES
        _known(_mapping(doc["limits"], path, "limits"), parameters, path, "limits")
        limits = _limits(doc["limits"], parameters, path, "limits")
        raw_by_size = _mapping(doc.get("limits_by_size", {}), path, "limits_by_size")
        _known(raw_by_size, sets, path, "limits_by_size")
        for s, v in raw_by_size.items():
            _known(_mapping(v, path, f"limits_by_size.{s}"), parameters, path, f"limits_by_size.{s}")
        by_size = {s: _limits(v, parameters, path, f"limits_by_size.{s}")
                   for s, v in raw_by_size.items()}
        raw_regions = _mapping(doc["regions"], path, "regions")
        region_names = (*REGION_NAMES, *([RANGE] if continuous else []))
        _known(raw_regions, region_names, path, "regions")
        regions = {}
        for name in region_names:
            if name not in raw_regions:
                raise _fail(path, f"regions.{name}", "missing region")
            raw = raw_regions[name]
            if isinstance(raw, Mapping):
                _known(raw, ("dims", "boxes"), path, f"regions.{name}")
                if isinstance(raw.get("boxes"), list) and len(raw["boxes"]) > MAX_BOXES:
                    raise _fail(path, f"regions.{name}.boxes",
                                f"{len(raw['boxes']):,} boxes; a region holds at most "
                                f"{MAX_BOXES:,} (docs/formats.md)")
            try:
                regions[name] = Region.from_dict(raw, by_size.get(name, limits))
            except (SbaesValueError, KeyError, TypeError, ValueError) as exc:
                raise _fail(path, f"regions.{name}", f"bad region: {exc}") from None
            unknown = sorted(set(regions[name].dims) - set(parameters))
            if unknown:
                raise _fail(path, f"regions.{name}.dims", f"unknown parameters {unknown}")
        _check_intersection(regions, limits, by_size, raw_regions, continuous, path)
        raw_validation = _mapping(doc.get("validation", {}), path, "validation")
        _known(raw_validation, region_names, path, "validation")
        validation = {str(name): _check_verdict(v, path, f"validation.{name}", nested=True)
                      for name, v in raw_validation.items()}
        raw_samples = _mapping(doc.get("samples", {}), path, "samples")
        _known(raw_samples, sets, path, "samples")
        samples = {str(s): _count(n, path, f"samples.{s}") for s, n in raw_samples.items()}
        learning = {k: doc[k] for k in LEARNING_KEYS if k in doc}
        if "best_threshold" in doc:
            _check_best(doc["best_threshold"], threshold, path)
        raw_recall = _mapping(doc.get("recall", {}), path, "recall")
        _known(raw_recall, sets, path, "recall")
        recall = {str(s): (math.nan if r is None else _probability(r, path, f"recall.{s}"))
                  for s, r in raw_recall.items()}
        raw_weights_by_size = _mapping(doc.get("weights_by_size", {}), path, "weights_by_size")
        _known(raw_weights_by_size, sets, path, "weights_by_size")
        scene = dict(_mapping(doc.get("scene", {}), path, "scene"))
        _check_frame(frame, scene, path)
        _check_origin(frame, names["target"], scene, path)
        return cls(
            experiment=names["experiment"], operator=names["operator"], object=names["object"],
            target=names["target"], threshold=threshold, regions=regions, limits=limits,
            parameters=parameters, limits_by_size=by_size,
            weights=_weights(doc.get("weights", {}), path, "weights"),
            weights_by_size={s: _weights(w, path, f"weights_by_size.{s}")
                             for s, w in raw_weights_by_size.items()},
            learning=learning, recall=recall, samples=samples, validation=validation,
            scene=scene, frame=frame, path=path)


def _check_best(value: Any, threshold: float, path: Path | None) -> None:
    """A region learned with ``--threshold best`` records the search; the threshold it
    learned at is the intersection's best common one."""
    best = _mapping(value, path, "best_threshold")
    common = _mapping(best.get("all"), path, "best_threshold.all")
    found = _number(common.get("threshold"), path, "best_threshold.all.threshold")
    if abs(found - threshold) > 1e-12:
        raise _fail(path, "best_threshold.all.threshold",
                    f"{found:g} is not the document's threshold {threshold:g}")


class _Duplicated(dict):
    """A JSON object that named one key twice (``json`` keeps the last silently)."""

    __slots__ = ("key",)


def _object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) == len(pairs):
        return out
    seen: set[str] = set()
    twice = next(k for k, _ in pairs if k in seen or seen.add(k))
    marked = _Duplicated(out)
    marked.key = twice
    return marked


def _first_suspect(doc: Any) -> tuple[str, str] | None:
    """The dotted key of the first duplicated key or non-finite number, and what it is."""
    stack: list[tuple[str, Any]] = [("", doc)]
    while stack:
        where, value = stack.pop()
        if isinstance(value, _Duplicated):
            key = f"{where}.{value.key}" if where else value.key
            return key, "appears twice in one object; a duplicated key is refused"
        if isinstance(value, float) and not math.isfinite(value):
            # Named by its key (limits.x), not by its place in the key's list.
            return re.sub(r"(\[\d+\])+$", "", where) or "<document>", \
                f"{value} is not a JSON number (NaN and Infinity are not JSON)"
        if isinstance(value, dict):
            stack += [(f"{where}.{k}" if where else str(k), v)
                      for k, v in reversed(list(value.items()))]
        elif isinstance(value, list):
            stack += [(f"{where}[{i}]", v) for i, v in reversed(list(enumerate(value)))]
    return None


def _read_regular(path: Path) -> bytes:
    """The file's bytes, if it is a regular file of at most MAX_BYTES: a FIFO, a device
    (a link to /dev/zero) or a directory is refused before a byte is read, so nothing blocks
    or reads without end."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise InputError("no learned safe region here; run 'sbaes learn' or 'sbaes run' first",
                         path=path) from None
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path=path) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise InputError("not a regular file (a FIFO, device or directory); not a safe "
                             "region document", path=path)
        if info.st_size > MAX_BYTES:
            raise InputError(f"larger than {MAX_BYTES // 2**20} MiB; not a safe region document",
                             path=path)
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path=path) from None
    finally:
        os.close(fd)
    if len(data) > MAX_BYTES:      # it grew while we read
        raise InputError(f"larger than {MAX_BYTES // 2**20} MiB; not a safe region document",
                         path=path)
    return data


def load_safe_region(path: str | Path) -> SafeRegionDocument:
    """Read and check ``safe_region.json``; :class:`InputError` naming file and key.

    A document that ``sbaes learn`` wrote has its digest in ``stamps.json`` beside it:
    one edited since (by hand, widened, a verdict forged) is refused, whoever reads it."""
    path = Path(path)
    data = _read_regular(path)
    recorded = Stamps(path.parent).output_digest("region", path.name)
    if recorded is not None and hashlib.sha256(data).hexdigest() != recorded:
        raise InputError("was changed since 'sbaes learn' wrote it (its digest in stamps.json "
                         "differs); learn it again", path=path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("not UTF-8 text; not a safe region document", path=path) from None
    try:
        doc = json.loads(text, object_pairs_hook=_object)
    except json.JSONDecodeError as exc:
        raise InputError(f"corrupt JSON: {exc.msg}", path=path, line=exc.lineno,
                         column=exc.colno) from None
    except RecursionError:
        raise InputError("nested too deeply; not a safe region document", path=path) from None
    suspect = _first_suspect(doc)
    if suspect is not None:
        raise InputError(suspect[1], path=path, key=suspect[0])
    return SafeRegionDocument.from_json(doc, path)


__all__ = ["FORMAT", "FORMAT_1", "MAX_BOXES", "MAX_BYTES", "SafeRegionDocument",
           "load_safe_region"]
