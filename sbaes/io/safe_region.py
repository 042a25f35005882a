"""``safe_region.json``: the one owner of the document every consumer reads.

:class:`SafeRegionDocument` is the document as typed values; ``to_json`` and
``from_json`` are its only serial form, :data:`FORMAT` its only format name.
``learn`` builds it, ``export``, ``diagnose``, ``predict`` and ``plot`` load it
through :func:`load_safe_region`, so a corrupt, foreign or hand-edited file gets
one message naming the file and the key.  The layout is documented for third
parties in docs/formats.md.
"""
from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sbaes.errors import InputError, SbaesValueError
from sbaes.io.fields import identifier_problem
from sbaes.io.files import write_json
from sbaes.model.constants import PARAMETERS, RANGE, REGION_NAMES
from sbaes.model.frame import WORLD, Frame
from sbaes.model.region import Region

FORMAT = "sbaes.safe_region/2"
FORMAT_1 = "sbaes.safe_region/1"   # still read: world-frame, without the frame block
MAX_BYTES = 64 * 1024 * 1024  # a region document is kilobytes; refuse before parsing a huge one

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
        if doc["format"] == FORMAT_1:
            frame = WORLD
        elif "frame" not in doc:
            raise _fail(path, "frame", "missing required key")
        else:
            try:
                frame = Frame.from_dict(doc["frame"])
            except SbaesValueError as exc:
                raise _fail(path, "frame", str(exc)) from None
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
        limits = _limits(doc["limits"], parameters, path, "limits")
        by_size = {s: _limits(v, parameters, path, f"limits_by_size.{s}")
                   for s, v in _mapping(doc.get("limits_by_size", {}), path, "limits_by_size").items()}
        raw_regions = _mapping(doc["regions"], path, "regions")
        regions = {}
        for name in (*REGION_NAMES, *([RANGE] if RANGE in raw_regions else [])):
            if name not in raw_regions:
                raise _fail(path, f"regions.{name}", "missing region")
            try:
                regions[name] = Region.from_dict(raw_regions[name], by_size.get(name, limits))
            except (SbaesValueError, KeyError, TypeError, ValueError) as exc:
                raise _fail(path, f"regions.{name}", f"bad region: {exc}") from None
            unknown = sorted(set(regions[name].dims) - set(parameters))
            if unknown:
                raise _fail(path, f"regions.{name}.dims", f"unknown parameters {unknown}")
        validation = {}
        for name, v in _mapping(doc.get("validation", {}), path, "validation").items():
            v = _mapping(v, path, f"validation.{name}")
            if "passed" in v and not isinstance(v["passed"], bool):
                raise _fail(path, f"validation.{name}.passed", "expected true or false")
            validation[str(name)] = dict(v)
        samples = {}
        for s, n in _mapping(doc.get("samples", {}), path, "samples").items():
            if isinstance(n, bool) or not isinstance(n, int) or n < 0:
                raise _fail(path, f"samples.{s}", "expected a count")
            samples[str(s)] = n
        learning = {k: doc[k] for k in ("size_mode", "certified", "grid", "samples_per_bin",
                                        "min_count", "strategy", "adaptive") if k in doc}
        recall = {str(s): (math.nan if r is None else _number(r, path, f"recall.{s}"))
                  for s, r in _mapping(doc.get("recall", {}), path, "recall").items()}
        return cls(
            experiment=names["experiment"], operator=names["operator"], object=names["object"],
            target=names["target"], threshold=threshold, regions=regions, limits=limits,
            parameters=parameters, limits_by_size=by_size,
            weights=_weights(doc.get("weights", {}), path, "weights"),
            weights_by_size={s: _weights(w, path, f"weights_by_size.{s}") for s, w in
                             _mapping(doc.get("weights_by_size", {}), path,
                                      "weights_by_size").items()},
            learning=learning, recall=recall, samples=samples, validation=validation,
            scene=dict(_mapping(doc.get("scene", {}), path, "scene")), frame=frame, path=path)


def load_safe_region(path: str | Path) -> SafeRegionDocument:
    """Read and check ``safe_region.json``; :class:`InputError` naming file and key."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_BYTES:
            raise InputError(f"larger than {MAX_BYTES // 2**20} MiB; not a safe region document",
                             path=path)
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("no learned safe region here; run 'sbaes learn' or 'sbaes run' first",
                         path=path) from None
    except UnicodeDecodeError:
        raise InputError("not UTF-8 text; not a safe region document", path=path) from None
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path=path) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"corrupt JSON: {exc.msg}", path=path, line=exc.lineno,
                         column=exc.colno) from None
    except RecursionError:
        raise InputError("nested too deeply; not a safe region document", path=path) from None
    return SafeRegionDocument.from_json(doc, path)


__all__ = ["FORMAT", "FORMAT_1", "SafeRegionDocument", "load_safe_region"]
