"""The reference runs behind docs/figures/ and docs/experiments.md, made again.

For each experiment below: ``sbaes run`` with the sample count the docs quote (seed 3 unless the reference names another;
a complete run does nothing, a partial one resumes), then its figures copied into
docs/figures/ under the names the docs show, and, for the experiments whose numbers
docs/experiments.md generates, the run recorded in docs/results/ and the page's
sections rewritten (``bench/experiment_tables.py``).  Each run takes minutes on two
cores (all of them about an hour); ``make reference`` runs them all:

    .venv/bin/python bench/reference_runs.py --runs runs/reference
    .venv/bin/python bench/reference_runs.py die_on_table --runs runs/reference --no-run

``--no-run`` uses the run directories as they are (refused unless complete).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from experiment_tables import DOC, RESULTS, head_commit, load_records, record, rewrite

from sbaes.errors import SbaesError
from sbaes.io.experiments import PROJECT_ROOT
from sbaes.io.files import write_json

FIGURES = PROJECT_ROOT / "docs" / "figures"


@dataclass(frozen=True)
class Reference:
    samples: int
    validation: int = 2000
    figures: tuple[str, ...] = ("safe_region.png",)   # of RUN/figures/, shown as <name>_<file>
    recorded: bool = False                           # docs/experiments.md generates its numbers
    seed: int = 3
    strategy: str = "uniform"


REFERENCES = {
    "die_on_table": Reference(60000, figures=("safe_region.png", "scene.png"), recorded=True),
    "die_on_inclined_table": Reference(60000, recorded=True),
    "pencil_into_box": Reference(40000, recorded=True),
    "die_on_cluttered_table": Reference(60000, figures=("safe_region.png", "scene.png"), recorded=True),
    "can_on_table": Reference(20000, figures=("safe_region.png", "scene.png"), recorded=True, seed=0),
    # Meshes rock long (about 10x the die's time per release): an adaptive budget of 3000.
    "mug_into_tray": Reference(3000, figures=("safe_region.png", "scene.png"), seed=0,
                               strategy="adaptive"),
}


def command(name: str, ref: Reference, workers: int) -> str:
    return (f"sbaes run {name} --samples {ref.samples} --seed {ref.seed} --workers {workers}"
            + ("" if ref.strategy == "uniform" else f" --strategy {ref.strategy}")
            + ("" if ref.validation == 2000 else f" --validation-samples {ref.validation}")
            + " --run DIR")


def run(name: str, ref: Reference, run_dir: Path, workers: int) -> tuple[int, float]:
    argv = command(name, ref, workers).replace("sbaes ", "", 1).replace("DIR", str(run_dir)).split()
    start = time.monotonic()
    code = subprocess.call([sys.executable, "-m", "sbaes", *argv], cwd=PROJECT_ROOT)
    return code, time.monotonic() - start


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("experiments", nargs="*", default=list(REFERENCES),
                    help=f"which (default all: {', '.join(REFERENCES)})")
    ap.add_argument("--runs", type=Path, required=True, help="folder of the run directories (RUNS/<experiment>)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes per run (default 2)")
    ap.add_argument("--no-run", action="store_true", help="use the run directories as they are")
    ap.add_argument("--commit", help="the commit the runs were made at (default: HEAD)")
    args = ap.parse_args(argv)
    unknown = [n for n in args.experiments if n not in REFERENCES]
    if unknown:
        ap.error(f"no reference run of {', '.join(unknown)}; choose from {', '.join(REFERENCES)}")
    for name in args.experiments:
        ref, run_dir = REFERENCES[name], args.runs / name
        if not args.no_run:
            load = os.getloadavg()[0]
            code, seconds = run(name, ref, run_dir, args.workers)
            print(f"{name}: exit status {code} after {seconds:.0f} s (load average {load:.1f} at the start)",
                  file=sys.stderr)
            if code == 2:
                return 2
        missing = [f for f in ref.figures if not (run_dir / "figures" / f).exists()]
        if missing:
            print(f"error: {run_dir}/figures lacks {', '.join(missing)} (is the plot extra installed?)",
                  file=sys.stderr)
            return 2
        for figure in ref.figures:
            shutil.copyfile(run_dir / "figures" / figure, FIGURES / f"{name}_{figure}")
            print(f"docs/figures/{name}_{figure}", file=sys.stderr)
        if ref.recorded:
            try:
                rec = record(run_dir, command=command(name, ref, args.workers), commit=args.commit or head_commit())
            except SbaesError as exc:
                print(f"error: {exc}", file=sys.stderr)
                return 2
            write_json(RESULTS / f"{name}.json", rec)
            print(f"docs/results/{name}.json", file=sys.stderr)
    DOC.write_text(rewrite(DOC.read_text(encoding="utf-8"), load_records()), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
