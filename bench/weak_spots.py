"""How diagnose tells a region's weak spots from a changed world.

A box of a safe region passes on average; a strip along its faces may fail more
often.  A release that fails there, in the world the region was learned in, is a
*weak spot*, never a *changed world*; the same releases into a world where the
table has moved must still be told a changed world.  This bench draws releases
from the inner boundary strips of a run's intersection (where the demo region's
successes fall short), diagnoses each in today's world and in a world with the
table moved, and counts the verdicts.

    python bench/weak_spots.py --run runs/die_on_table --releases 200 --json

Needs a learned run of die_on_table (e.g. ``sbaes run die_on_table --samples 20000``).
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from sbaes.diagnosis import diagnose
from sbaes.io.experiments import PROJECT_ROOT, load_setup
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.model.experiment import Release
from sbaes.stages import Run
from sbaes.stages.validate import STRIP_WIDTH

EXPERIMENT = "die_on_table"
MOVE = 0.05          # m along x: the table moved, the region not learned again


def _moved_project(tmp: Path) -> Path:
    for folder in ("domain", "operators", "simulations"):
        shutil.copytree(PROJECT_ROOT / folder, tmp / folder)
    surfaces = tmp / "domain" / "surfaces.yaml"
    text = surfaces.read_text()
    old = "top_centre: [0.0, 0.0, 0.74]"
    assert old in text, "the table's top_centre moved in domain/surfaces.yaml"
    surfaces.write_text(text.replace(old, f"top_centre: [{MOVE}, 0.0, 0.74]", 1))
    return tmp / "simulations" / f"{EXPERIMENT}.yaml"


def _world_releases(run: Run, n: int, seed: int) -> list[tuple[Release, str]]:
    """Releases drawn in the intersection's boundary strip, as world poses, with a size."""
    region = run.region().all
    rng = np.random.default_rng(seed)
    params = region.sample_strip(n, rng, STRIP_WIDTH, PARAMETERS)
    sizes = rng.choice(SIZES, size=n)
    out = []
    for row, size in zip(params, sizes):
        geometry = run.world.geometry(run.experiment.object, str(size))
        world = run.frame.to_world(row[None, :], geometry)[0]
        out.append((Release(*(float(v) for v in world)), str(size)))
    return out


def _verdict(job) -> str:
    simulation, run_dir, release, size, trials, shift = job
    moved = Release(release.x + shift, *release.as_tuple()[1:])
    run = Run(load_setup(simulation), run_dir, writable=False)
    return diagnose(run, moved, size, trials=trials, seed=7).verdict


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", default=f"runs/{EXPERIMENT}", help="a learned run of die_on_table")
    parser.add_argument("--releases", type=int, default=200)
    parser.add_argument("--trials", type=int, default=40, help="jittered copies per release")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)

    run = Run.open(EXPERIMENT, args.run, writable=False)
    releases = _world_releases(run, args.releases, args.seed)
    counts = {}
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(args.workers) as pool:
        moved = _moved_project(Path(tmp))
        # In the moved world the same places on the table: shifted with it.
        for name, simulation, shift in (("same world", run.experiment.source, 0.0),
                                        ("table moved", str(moved), MOVE)):
            jobs = [(simulation, args.run, r, s, args.trials, shift) for r, s in releases]
            counts[name] = dict(Counter(pool.map(_verdict, jobs)))
    if args.json:
        print(json.dumps({"run": args.run, "releases": args.releases, "trials": args.trials,
                          "strip": STRIP_WIDTH, "move_m": MOVE, "verdicts": counts}, indent=1))
    else:
        for name, c in counts.items():
            print(f"{name}: " + ", ".join(f"{k} {v}" for k, v in sorted(c.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
