"""``report.md``: the learned safe region for a person to read."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sbaes.model.constants import RANGE, SIZES

ANGLES = frozenset({"roll", "pitch", "yaw"})
SHOWN_BOXES = 12        # per region; every box is in safe_region.json


def _fmt(v: float) -> str:
    return "n/a" if v is None or v != v else f"{v:.3f}"


def unit(parameter: str) -> str:
    return "rad" if parameter in ANGLES else "m"


def _interval(parameter: str, lo: float, hi: float) -> str:
    return f"[{lo:.4f}, {hi:.4f}] {unit(parameter)}"


def size_label(key: str, extents: Mapping[str, float]) -> str:
    """``small (5 mm)`` for a size category, ``7.5 mm (held out)`` for a held-out size,
    ``random in 5-15 mm`` for releases each of its own size in the range."""
    if key == RANGE:
        lo, hi = extents.get("small"), extents.get("large")
        return "random sizes" if lo is None or hi is None else \
            f"random in {lo * 1000:g}-{hi * 1000:g} mm"
    if key in SIZES:
        extent = extents.get(key)
        return key if extent is None else f"{key} ({extent * 1000:g} mm)"
    return f"{float(key) * 1000:g} mm (held out)"


def _verdict(doc: dict) -> str:
    failing = [name for name, v in doc["validation"].items() if not v.get("passed")]
    if "all" in failing:
        return (f"**Validation: FAILED** for {', '.join(failing)}; do not use the intersection "
                "as a precondition.")
    sizes = len(doc["validation"]["all"].get("by_size", {}))
    verdict = f"**Validation: PASSED**: the exported intersection, at all {sizes} sizes"
    if not failing:
        return verdict + "."
    return (f"{verdict}; the per-size regions of {', '.join(failing)} failed their own validation "
            "(they only feed the intersection; see below).")


def _limits(doc: dict) -> list[str]:
    params = doc["parameters"]
    lines = ["## Limits of the releasing state", "",
             "Each size is sampled uniformly in its own limits (metres, radians); the intersection "
             "lives in the limits common to all sizes.", "",
             "| size | " + " | ".join(params) + " |", "|---|" + "---|" * len(params)]
    rows = [*doc["limits_by_size"].items(), ("common", doc["limits"])]
    for size, per in rows:
        lines.append(f"| {size} | " + " | ".join(f"[{per[p][0]:.4g}, {per[p][1]:.4g}]" for p in params) + " |")
    return lines + [""]


def _boxes(doc: dict) -> list[str]:
    lines = ["## Boxes", "",
             "Each region is a union of boxes over its dims (the parameters it constrains; the "
             "others may take any value within the limits).", ""]
    for name, region in doc["regions"].items():
        boxes, dims = region["boxes"], region["dims"]
        if not boxes:
            lines += [f"- **{name}**: empty (no box)"]
            continue
        lines += [f"- **{name}** over ({', '.join(dims)}): {len(boxes)} "
                  f"{'box' if len(boxes) == 1 else 'boxes'}"]
        for i, box in enumerate(boxes[:SHOWN_BOXES]):
            lines.append(f"  - box {i + 1}: " + ", ".join(f"{d} in {_interval(d, *box[d])}" for d in dims))
        if len(boxes) > SHOWN_BOXES:
            lines.append(f"  - ... and {len(boxes) - SHOWN_BOXES} more (all in safe_region.json)")
    return lines + [""]


def _strips(strips: Mapping[str, Mapping[str, Any]], threshold: float,
            extents: Mapping[str, float]) -> list[str]:
    lines = ["", "## The boundary strips", "",
             "A region's bound is its *average* success over each box; a planner that moves a "
             "release to the nearest safe pose puts it just inside a face.  Fresh releases "
             "drawn in the inner strip along the region's boundary faces (1 cm, 0.05 rad wide) "
             "measure that part; a strip whose Wilson upper bound lies below the threshold "
             "fails more often than the region's average promises.", "",
             "| region | size | n | success rate | Wilson 95% | |", "|---|---|---|---|---|---|"]
    for name, by_size in strips.items():
        for size, r in by_size.items():
            if not r.n:
                continue
            lo, hi = r.wilson95
            mark = "below the threshold" if hi < threshold else \
                ("at or above" if lo >= threshold else "undecided")
            lines.append(f"| {name} | {size_label(size, extents)} | {r.n} | {_fmt(r.success_rate)} "
                         f"| [{_fmt(lo)}, {_fmt(hi)}] | {mark} |")
    return lines


def _share(v: float) -> str:
    return f"{v:.2%}" if v < 0.001 else f"{v:.1%}"


def _best(best, threshold: float, asked: bool, adaptive: bool) -> list[str]:
    """The best threshold table: per size and for the intersection."""
    def row(name: str, b) -> str:
        if b.threshold is None:
            return f"| {name} | none (empty at every threshold) | - | - |"
        recall = ", ".join(f"{s} {_fmt(r)}" for s, r in b.recall.items())
        return f"| {name} | {b.threshold:.2f} | {_share(b.share)} | {recall} |"
    rule = ("a cell of the rounds counts when its own releases' Wilson lower bound (z of the "
            "rounds) reaches it, and up to the labelling threshold the boxes the confirmation "
            "round confirmed count too" if adaptive else
            "FIND-HIST on these labels, " + ("a cell's Wilson 95% lower bound" if best.certified
                                             else "a cell's success rate") + " above it")
    lines = ["", "## The best threshold these labels allow", "",
             f"The highest threshold (in steps of 0.01) at which each region is non-empty: {rule}. "
             "It is the best this learner finds on these labels, the highest of many noisy cell "
             "rates, so it is optimistic: only a region validated on fresh releases at that "
             "threshold carries it (docs/learning.md).", "",
             "| region | best threshold | share of limits | recall |", "|---|---|---|---|"]
    lines += [row(size, b) for size, b in best.sizes.items()]
    lines.append(row("all (best common threshold)", best.all))
    if asked:
        lines += ["", f"Learned at the best common threshold {threshold:.2f} (--threshold best)"
                  + ("; the regions are the rounds' cells at that threshold (with the boxes "
                     "confirmed at the labelling threshold if it is at least as high), validated "
                     "above on fresh releases." if adaptive else ".")]
    return lines


def _face_strips(doc: dict) -> list[str]:
    """The adaptive confirmation's face strips, per size: what became of the boxes and the
    lowest face strip not shown below the threshold."""
    parts = []
    for size, a in doc["adaptive"].items():
        entries = a.get("strips") or []
        if not entries:
            continue
        verdicts = [e["verdict"] for e in entries]       # each box ends kept, dropped or untested
        full = a.get("options", {}).get("strip_samples", 0)
        # Faces judged on all their releases, or cleared by a first look all of which succeeded.
        faces = [(f["successes"], f["n"]) for e in entries for f in e.get("faces", [])
                 if f["n"] and not f["shown_below"] and (f["n"] >= full or f["successes"] == f["n"])]
        low = min(faces, key=lambda f: f[0] / f[1]) if faces else None
        parts.append(f"{size}: {verdicts.count('kept')} boxes kept after {verdicts.count('shrunk')} cuts, "
                     f"{verdicts.count('dropped') + verdicts.count('untested')} dropped, "
                     f"{verdicts.count('unplanned')} not worth a test"
                     + (f"; lowest face strip not shown below {low[0]}/{low[1]}" if low else ""))
    if not parts:
        return []
    return ["", "Face strips (fresh releases in the 1 cm, 0.05 rad inner strip along every face of "
            "every box the confirmation tests, before it; a face whose Wilson upper bound lies below the "
            "threshold is cut off and the box tested again; half the releases first, a face "
            "all of them succeed on is cleared, the others judged on all): " + "; ".join(parts) + "."]


def report(doc: dict, history: dict[str, list], recall: dict[str, float],
           pieces: dict[str, int] | None = None, *, seed: int | None = None,
           validation_seed: int | None = None, extents: Mapping[str, float] | None = None,
           why: Sequence[str] = (), advice: str = "",
           strips: Mapping[str, Mapping[str, Any]] | None = None, best=None,
           asked_best: bool = False) -> str:
    """``report.md``: settings and seeds, verdict (and why), limits, weights, FIND-HIST, boxes,
    validation, recall.

    ``pieces`` counts each region's connected pieces; ``extents`` maps each size category
    to the object's largest extent in metres; ``why``
    and ``advice`` explain an empty or failing region (``sbaes.learn.advice``); ``strips``
    holds, per region and size, the measured success inside its boundary strip; ``best``
    the best thresholds the labels allow (``sbaes.learn.best_threshold``), ``asked_best``
    whether the regions were learned at its common one.
    """
    params = doc["parameters"]
    extents = extents or {}
    seeds = []
    if seed is not None:
        seeds.append(f"samples labelled with seed {seed}")
    if validation_seed is not None:
        seeds.append(f"validation draws with seed {validation_seed} (intersection: {validation_seed + 1})")
    lines = [f"# Safe region of {doc['experiment']}",
             "",
             f"Operator `{doc['operator']}({doc['object']}, {doc['target']})`, threshold "
             + (f"{doc['threshold']}, adaptive rounds (cells certified, boxes confirmed on fresh "
                f"releases; docs/learning.md)." if doc.get("strategy") == "adaptive" else
                f"{doc['threshold']}, {'certified (Wilson 95% lower bound)' if doc['certified'] else 'plain success rate'}, "
                f"grid `{doc['grid']}`.")
             + (f" Samples per size: {', '.join(f'{k} {v}' for k, v in doc['samples'].items())}; "
                f"{'; '.join(seeds)}." if seeds else ""),
             "",
             _verdict(doc), ""]
    if why:
        lines += ["## Why, and what to do", ""] + [f"- {line}" for line in why]
        lines += ([f"- {advice}"] if advice else []) + [""]
    lines += _limits(doc)
    lines += ["## Weights (WEIGHT-INDEXES)", "",
              "| size | " + " | ".join(params) + " | importance order |",
              "|---|" + "---|" * (len(params) + 1)]
    for size, w in doc["weights_by_size"].items():
        order = ", ".join(p for p in sorted(params, key=lambda p: -w[p]) if w[p] > 0)
        lines.append(f"| {size} | " + " | ".join(f"{w[p]:.3f}" for p in params) + f" | {order} |")
    if doc.get("strategy") == "adaptive":
        lines += ["", "## Adaptive rounds", "",
                  "| size | releases (of budget) | rounds | split dims | cells safe/unsafe/open/exhausted "
                  "| boxes confirmed (tested) |", "|---|---|---|---|---|---|"]
        for size, a in doc["adaptive"].items():
            cells = a["history"][-1]["cells"] if a["history"] else {}
            kept = sum(len(c["boxes"]) for c in a["confirmation"] if c["passed"])
            tested = sum(len(c["boxes"]) for c in a["confirmation"] if c["n"] > 0)
            lines.append(f"| {size} | {a['used']} ({a['budget']}) | {a['rounds']} | "
                         f"({', '.join(a['dims'])}) | "
                         + "/".join(str(cells.get(k, 0)) for k in ("safe", "unsafe", "open", "exhausted"))
                         + f" | {kept} ({tested}) |")
        lines += _face_strips(doc)
    lines += ["", "## Regions" if doc.get("strategy") == "adaptive" else "## FIND-HIST", "",
              "| size | steps (dims: max trusted F) | final dims | boxes | share of limits |",
              "|---|---|---|---|---|"]
    for size, region in doc["regions"].items():
        steps = "; ".join(f"({', '.join(d)}): {_fmt(f)}" for d, f in history.get(size, []))
        lines.append(f"| {size} | {steps or '-'} | ({', '.join(region['dims'])}) | "
                     f"{len(region['boxes'])} | {_fmt(doc['coverage'].get(size, float('nan')))} |")
    if pieces:
        lines += ["", "Connected pieces (boxes that overlap or share a face form one piece): "
                  + ", ".join(f"{name} {n}" for name, n in pieces.items())]
    lines.append("")
    lines += _boxes(doc)
    lb = doc.get("largest_box")
    if lb:
        lines += ["Largest single box inside the intersection (a conjunctive precondition): "
                  + ", ".join(f"{d} in {_interval(d, lo, hi)}" for d, (lo, hi) in lb.items()), ""]
    lines += ["## Validation on fresh releases inside the regions", "",
              "Sizes are the object's largest extent; the held-out sizes lie between the "
              "categories and were never sampled for training.", "",
              "| region | size | n | success rate | Wilson 95% | passed |", "|---|---|---|---|---|---|"]
    for name, v in doc["validation"].items():
        empty = not doc["regions"][name]["boxes"]
        for size, r in v.get("by_size", {}).items():
            rate = "n/a (region empty)" if empty else _fmt(r['success_rate'])
            lines.append(f"| {name} | {size_label(size, extents)} | {r['n']} | {rate} | "
                         f"[{_fmt(r['wilson95'][0])}, {_fmt(r['wilson95'][1])}] | "
                         f"{'yes' if r['passed'] else 'NO'} |")
    if strips:
        lines += _strips(strips, doc["threshold"], extents)
    if best is not None:
        lines += _best(best, doc["threshold"], asked_best, doc.get("strategy") == "adaptive")
    if recall:
        lines += ["", "## Recall", "",
                  "Share of the training releases that succeeded which the intersection contains:", ""]
        lines += [f"- {size}: {_fmt(r)}" for size, r in recall.items()]
    lines += ["", "Samples per size: " + ", ".join(f"{k} {v}" for k, v in doc["samples"].items()), ""]
    return "\n".join(lines)
