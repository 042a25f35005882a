"""``report.md``: the learned safe region for a person to read."""
from __future__ import annotations


def _fmt(v: float) -> str:
    return "n/a" if v is None or v != v else f"{v:.3f}"


def report(doc: dict, history: dict[str, list], recall: dict[str, float],
           pieces: dict[str, int] | None = None) -> str:
    """``report.md``: weights, importance order, dims, boxes, validation, verdict."""
    params = doc["parameters"]
    lines = [f"# Safe region of {doc['experiment']}",
             "",
             f"Operator `{doc['operator']}({doc['object']}, {doc['target']})`, threshold "
             + (f"{doc['threshold']}, adaptive rounds (cells certified, boxes confirmed on fresh "
                f"releases; docs/learning.md)." if doc.get("strategy") == "adaptive" else
                f"{doc['threshold']}, {'certified (Wilson 95% lower bound)' if doc['certified'] else 'plain success rate'}, "
                f"grid `{doc['grid']}`."),
             ""]
    failing = [name for name, v in doc["validation"].items() if not v.get("passed")]
    if not failing:
        verdict = "**Validation: PASSED**"
    else:
        advice = ("do not use the intersection as a precondition" if "all" in failing
                  else "the exported intersection itself passed")
        verdict = f"**Validation: FAILED** for {', '.join(failing)}; {advice}."
    lines += [verdict, ""]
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
            kept = sum(c["passed"] for c in a["confirmation"])
            tested = sum(c["n"] > 0 for c in a["confirmation"])
            lines.append(f"| {size} | {a['used']} ({a['budget']}) | {a['rounds']} | "
                         f"({', '.join(a['dims'])}) | "
                         + "/".join(str(cells.get(k, 0)) for k in ("safe", "unsafe", "open", "exhausted"))
                         + f" | {kept} ({tested}) |")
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
    lb = doc.get("largest_box")
    if lb:
        lines += ["", "Largest single box inside the intersection (a conjunctive precondition): "
                  + ", ".join(f"{d} in [{lo:.4f}, {hi:.4f}]" for d, (lo, hi) in lb.items())]
    lines += ["", "## Validation on fresh releases inside the regions", "",
              "| region | size | n | success rate | Wilson 95% | passed |", "|---|---|---|---|---|---|"]
    for name, v in doc["validation"].items():
        for size, r in v.get("by_size", {}).items():
            lines.append(f"| {name} | {size} | {r['n']} | {_fmt(r['success_rate'])} | "
                         f"[{_fmt(r['wilson95'][0])}, {_fmt(r['wilson95'][1])}] | "
                         f"{'yes' if r['passed'] else 'NO'} |")
    if recall:
        lines += ["", "## Recall", "",
                  "Share of the training releases that succeeded which the intersection contains:", ""]
        lines += [f"- {size}: {_fmt(r)}" for size, r in recall.items()]
    lines += ["", "Samples per size: " + ", ".join(f"{k} {v}" for k, v in doc["samples"].items()), ""]
    return "\n".join(lines)
