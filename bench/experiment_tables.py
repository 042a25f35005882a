"""The numbers of docs/experiments.md, from real runs, so the page cannot drift.

A run directory is reduced to a *record* (``docs/results/<experiment>.json``): what
its store, ``safe_region.json`` and ``report.md`` say (samples, seeds, success rates,
weights, FIND-HIST's steps, regions, validation, recall), the command and the commit
that made it, and the hash of the store's labelling configuration.  Each record is
rendered into the section of docs/experiments.md between

    <!-- generated from docs/results/<experiment>.json by bench/experiment_tables.py -->
    <!-- end of generated section -->

Rendering reads the record only, so ``tests/test_experiment_tables.py`` checks that
every marked section is exactly what its record gives, and that the record's labelling
configuration is today's (a change of physics, world or postcondition that changes the
labels makes the test fail until the experiment is run again).

    .venv/bin/python bench/experiment_tables.py --record die_on_table=RUN_DIR \\
        --command "sbaes run die_on_table --samples 60000 --seed 3 --workers 2 --run DIR"
    .venv/bin/python bench/experiment_tables.py            # re-render docs/experiments.md
    .venv/bin/python bench/experiment_tables.py --check    # exit 1 if a section differs

``bench/reference_runs.py`` runs the reference experiments and calls this.
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from sbaes.errors import SbaesError
from sbaes.io.experiments import PROJECT_ROOT, load_setup
from sbaes.io.files import write_json
from sbaes.io.safe_region import load_safe_region
from sbaes.model.constants import SIZES
from sbaes.sampling.labelling import run_config
from sbaes.io.canonical import config_hash
from sbaes.sampling.store import SampleStore
from sbaes.sim.engine import EngineSettings
from sbaes.stages.label import label_config_hash
from sbaes.stages.report import size_label
from sbaes.stages import Run

FORMAT = "sbaes.experiment_record/1"
RESULTS = PROJECT_ROOT / "docs" / "results"
DOC = PROJECT_ROOT / "docs" / "experiments.md"
BEGIN = "<!-- generated from docs/results/{name}.json by bench/experiment_tables.py -->"
END = "<!-- end of generated section -->"
SECTION = re.compile(r"^<!-- generated from docs/results/(\w+)\.json by bench/experiment_tables\.py -->\n"
                     r"(.*?)^<!-- end of generated section -->$", re.S | re.M)
STEP = re.compile(r"\(([^)]*)\): ([0-9.]+|n/a)")


# -- a run directory -> a record ------------------------------------------------------------

def _history(report: str) -> dict[str, list]:
    """FIND-HIST's steps per region from report.md's table (docs/formats.md)."""
    steps: dict[str, list] = {}
    for line in report.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[0] in (*SIZES, "all") and cells[1].startswith(("(", "-")):
            steps[cells[0]] = [[[d.strip() for d in dims.split(",")], None if f == "n/a" else float(f)]
                               for dims, f in STEP.findall(cells[1])]
    return steps


def _hull(region) -> dict[str, list[float]]:
    return {d: [min(b[d][0] for b in region.boxes), max(b[d][1] for b in region.boxes)]
            for d in region.dims}


def store_hash_today(experiment: str, seed: int, chunk_size: int) -> str:
    """The configuration hash a store of ``experiment`` labelled today would have."""
    setup = load_setup(experiment)
    with tempfile.TemporaryDirectory() as tmp:
        run = Run(setup, tmp)
        return config_hash(run_config(run_id=experiment, experiment=experiment,
                                      limits_by_size=run.limits, seed=seed, chunk_size=chunk_size,
                                      config_for_hash=label_config_hash(run, EngineSettings())))


def record(run_dir: Path, *, command: str, commit: str) -> dict[str, Any]:
    """What the docs say of the run in ``run_dir`` (``SbaesError`` if it is incomplete)."""
    store = SampleStore(run_dir)
    summary = store.summary()
    if not summary.complete:
        raise SbaesError(f"{run_dir}: the run is not complete; finish it before recording it")
    doc = load_safe_region(run_dir / "safe_region.json")
    raw = json.loads((run_dir / "safe_region.json").read_text(encoding="utf-8"))
    history = _history((run_dir / "report.md").read_text(encoding="utf-8"))
    setup = load_setup(doc.experiment)
    extents = {s: setup.world.sizes(setup.experiment.object)[s].largest_extent for s in SIZES}
    if store.config_hash != store_hash_today(doc.experiment, store.seed, store.chunk_size):
        raise SbaesError(f"{run_dir} was labelled with another configuration than today's "
                         f"{doc.experiment}; run it again")
    regions = {}
    for name, region in doc.regions.items():
        regions[name] = {"dims": list(region.dims), "boxes": len(region.boxes),
                         "share": region.fraction(), "hull": _hull(region) if region.boxes else {},
                         "steps": history.get(name, [])}
    tallies = {s: summary.sizes[s] for s in SIZES}
    return {
        "format": FORMAT, "experiment": doc.experiment, "command": command, "commit": commit,
        "store_config_hash": store.config_hash, "seed": store.seed, "chunk_size": store.chunk_size,
        "validation_seed": _validation_seed(run_dir), "threshold": doc.threshold,
        "grid": raw.get("grid"), "certified": raw.get("certified"), "frame": doc.frame.name,
        "extents": extents,
        "samples": {s: tallies[s].rows for s in SIZES},
        "successes": {s: tallies[s].successes for s in SIZES},
        "skipped": {s: tallies[s].skipped for s in SIZES},
        "overlap": {s: tallies[s].overlap for s in SIZES},
        "timeouts": {s: tallies[s].timeouts for s in SIZES},
        "weights": {s: dict(raw["weights_by_size"][s]) for s in SIZES},
        "regions": regions,
        "validation": {name: {"passed": v["passed"],
                              "by_size": {k: {"n": r["n"], "rate": r["success_rate"],
                                              "wilson95": list(r["wilson95"]),
                                              **({"planned": r["planned"]} if "planned" in r else {})}
                                          for k, r in v["by_size"].items()}}
                       for name, v in raw["validation"].items()},
        "recall": dict(raw.get("recall", {})),
    }


def _validation_seed(run_dir: Path) -> int | None:
    try:
        stamps = json.loads((run_dir / "stamps.json").read_text(encoding="utf-8"))
        return stamps["steps"]["learn"]["inputs"]["options"]["seed"]
    except (OSError, ValueError, KeyError):
        return None


# -- a record -> markdown --------------------------------------------------------------------

def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _share(share: float) -> str:
    if share <= 0:
        return "0 %"
    return "< 0.01 %" if share < 1e-4 else f"{100 * share:.2g} %"


def _num(x: float, digits: int = 3) -> str:
    text = f"{x:.{digits}f}"
    text = text[1:] if text.startswith("-") and float(text) == 0 else text
    return text.replace("-", "−")


def _interval(d: str, lo: float, hi: float) -> str:
    if d in ("roll", "pitch", "yaw"):
        return f"{d} in [{_num(lo, 2)}, {_num(hi, 2)}] rad"
    return f"{d} in [{_num(lo)}, {_num(hi)}] m"


def _region(r: dict) -> str:
    if not r["boxes"]:
        return "empty"
    boxes = f"{r['boxes']} {'box' if r['boxes'] == 1 else 'boxes'}"
    return f"{boxes} over ({', '.join(r['dims'])}), {_share(r['share'])} of the limits"


def _steps(r: dict) -> str:
    return "; ".join(f"({', '.join(d)}): {'n/a' if f is None else f'{f:.2f}'}" for d, f in r["steps"]) or "–"


def _valid(v: dict) -> str:
    return f"{v['rate']:.3f} [{v['wilson95'][0]:.3f}, {v['wilson95'][1]:.3f}]"


def _weights(w: dict) -> str:
    shown = sorted((p for p in w if w[p] > 0), key=lambda p: -w[p])
    return ", ".join(f"{p} {w[p]:.2f}" for p in shown) or "all 0"


def render(rec: dict) -> str:
    """The markdown of one record (pure: reads nothing else)."""
    extents = rec["extents"]
    cols = [size_label(s, extents) for s in SIZES]
    rows = [("success over the limits", [_pct(rec["successes"][s] / rec["samples"][s]) for s in SIZES]),
            ("not simulated: fell past every body / started inside a body",
             [f"{_pct(rec['skipped'][s] / rec['samples'][s])} / {_pct(rec['overlap'][s] / rec['samples'][s])}"
              for s in SIZES]),
            ("timeouts (not at rest after the maximum time)", [str(rec["timeouts"][s]) for s in SIZES]),
            ("weights (WEIGHT-INDEXES, non-zero)", [_weights(rec["weights"][s]) for s in SIZES]),
            ("FIND-HIST steps (dims: best trusted F)", [_steps(rec["regions"][s]) for s in SIZES]),
            ("the size's own region", [_region(rec["regions"][s]) for s in SIZES]),
            ("its validation (Wilson 95 %)",
             ["–" if not rec["regions"][s]["boxes"] else
              _valid(rec["validation"][s]["by_size"][s]) + ("" if rec["validation"][s]["passed"] else " (fails)")
              for s in SIZES]),
            ("recall of the intersection", [f"{rec['recall'][s]:.3f}" if s in rec["recall"] else "–"
                                            for s in SIZES])]
    lines = ["| | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    lines += [f"| {name} | " + " | ".join(cells) + " |" for name, cells in rows]
    inter, v = rec["regions"]["all"], rec["validation"]["all"]
    lines.append("")
    if inter["boxes"]:
        hull = ", ".join(_interval(d, *inter["hull"][d]) for d in inter["dims"])
        at = "; ".join(f"{size_label(k, extents)} {_valid(r)}" for k, r in v["by_size"].items())
        verdict = "passed at every size" if v["passed"] else "**failed**"
        lines.append(f"**Intersection:** {_region(inter)}, within {hull}. Validated on fresh "
                     f"releases inside it: {at}; {verdict}.")
    else:
        lines.append("**Intersection:** empty; nothing to validate.")
    failed = [name for name, x in rec["validation"].items() if not x["passed"]]
    n = sorted({r["n"] for x in rec["validation"].values() for r in x["by_size"].values()})
    planned = sorted({r["planned"] for x in rec["validation"].values() for r in x["by_size"].values()
                      if "planned" in r})
    vseed = rec["validation_seed"]
    seeds = "" if vseed is None else f", seed {vseed} (the intersection {vseed + 1})"
    lines += ["", ("Every region passed its validation. " if not failed else
                   f"Failed their validation: {', '.join(failed)}. ")
              + f"{rec['samples']['middle']:,} samples per size, labelled with seed {rec['seed']}; "
              + (f"validation: staged, at most {', '.join(f'{k:,}' for k in planned)} fresh releases "
                 f"per region and size ({', '.join(f'{k:,}' for k in n)} used)" if planned else
                 f"validation: {', '.join(f'{k:,}' for k in n)} fresh releases per region and size")
              + f"{seeds}; threshold {rec['threshold']}, grid `{rec['grid']}`"
              f"{', certified cells' if rec['certified'] else ''}, {rec['frame']} frame. "
              f"Recorded at commit {rec['commit']} from the run `{rec['command']}`."]
    return "\n".join(lines) + "\n"


def sections(text: str) -> dict[str, str]:
    """``{experiment: body}`` of the marked sections of ``text``."""
    return {m.group(1): m.group(2) for m in SECTION.finditer(text)}


def rewrite(text: str, records: dict[str, dict]) -> str:
    """``text`` with every marked section whose record is given rendered anew."""
    def replace(m: re.Match) -> str:
        rec = records.get(m.group(1))
        if rec is None:
            return m.group(0)
        return f"{BEGIN.format(name=m.group(1))}\n{render(rec)}{END}"
    return SECTION.sub(replace, text)


def load_records(folder: Path = RESULTS) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text(encoding="utf-8")) for p in sorted(folder.glob("*.json"))}


def head_commit() -> str:
    """HEAD's short hash, flagged if the code or the world model has uncommitted changes."""
    out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=PROJECT_ROOT,
                         capture_output=True, text=True)
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "sbaes", "domain",
                            "simulations", "operators"], cwd=PROJECT_ROOT, capture_output=True, text=True)
    return out.stdout.strip() + (" (with uncommitted changes)" if dirty.stdout.strip() else "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--record", action="append", default=[], metavar="EXPERIMENT=RUN_DIR",
                    help="write docs/results/EXPERIMENT.json from a complete run directory")
    ap.add_argument("--command", action="append", default=[],
                    help="the command that made the run (one per --record, in order)")
    ap.add_argument("--commit", help="the commit the run was made at (default: HEAD)")
    ap.add_argument("--doc", type=Path, default=DOC, help="the page to rewrite")
    ap.add_argument("--results", type=Path, default=RESULTS, help="the folder of the records")
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 if a section differs")
    args = ap.parse_args(argv)
    if len(args.command) != len(args.record):
        ap.error("give one --command per --record")
    try:
        for spec, command in zip(args.record, args.command):
            name, _, run_dir = spec.partition("=")
            rec = record(Path(run_dir), command=command, commit=args.commit or head_commit())
            if rec["experiment"] != name:
                raise SbaesError(f"{run_dir} is a run of {rec['experiment']}, not {name}")
            write_json(args.results / f"{name}.json", rec)
            print(f"wrote docs/results/{name}.json", file=sys.stderr)
    except SbaesError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = args.doc.read_text(encoding="utf-8")
    new = rewrite(text, load_records(args.results))
    differ = [name for name, body in sections(text).items() if sections(new).get(name) != body]
    for name in differ:
        print(f"{args.doc}: the section of {name} {'differs from' if args.check else 'rewritten from'} "
              f"docs/results/{name}.json", file=sys.stderr)
    if args.check:
        return 1 if differ else 0
    if new != text:
        args.doc.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
