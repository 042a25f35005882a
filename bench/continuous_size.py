"""The three size sets and their intersection against one set over the continuous range.

    python bench/continuous_size.py [--experiment die_on_table] [--categories 20000]
        [--continuous 20000] [--strategy uniform|adaptive] [--test 20000]
        [--validation 2000] [--workers 2] [--cache DIR] [--json]
    python bench/continuous_size.py --throughput N [--json]

Two runs of the same experiment, both learnt by the same strategy:

- **categories**: the paper's three sets (``--categories`` releases per size: smallest
  graspable, actual, largest graspable) and the intersection of their regions;
- **continuous**: one set of ``--continuous`` releases in all, each of its own size drawn
  uniformly in the graspable range (``sbaes label --sizes continuous``).

Both are scored on data neither has seen: a fresh test set of ``--test`` releases drawn
uniformly in the union of the sizes' limits, each at a random size in the range (seed
1000001, labelled once). **Recall** is the share of its successes the exported region
(``all``) contains, overall and per quarter of the range; **validated success** is the
learn step's own validation inside ``all`` (``--validation`` fresh releases at each of the
three sizes, the two held-out sizes, and at random sizes). The region's size is its share
the share of the test releases inside it (both runs measured alike) and its largest box.

Every run is cached under ``--cache`` (default ``bench/.cache/continuous_size``) and
resumed, so a rerun only computes what is missing. ``--json`` prints only JSON.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path

import numpy as np

from sbaes.io.experiments import load_setup
from sbaes.model.constants import PARAMETERS, RANGE
from sbaes.sampling.store import SampleStore
from sbaes.stages import LearnOptions, Run, label_step, learn_step

TEST_SEED = 1_000_001
QUARTERS = 4


def _test_set(setup, cache: Path, n: int, workers: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    run = cache / "test"
    label_step(Run(setup, run), budget=n, seed=TEST_SEED, workers=workers, progress=False,
               size_mode="continuous")
    store = SampleStore(run)
    X, y = store.xy(RANGE)
    return X, y == 1, store.read(RANGE, ["extent"]).column("extent").to_numpy()


def _score(doc, X, ok, extents, lo, hi) -> dict:
    region = doc.all
    inside = region.contains(X, PARAMETERS)
    edges = np.linspace(lo, hi, QUARTERS + 1)
    quarter = np.clip(np.searchsorted(edges, extents, side="right") - 1, 0, QUARTERS - 1)
    by_quarter = {}
    for q in range(QUARTERS):
        pos = ok & (quarter == q)
        by_quarter[f"{edges[q] * 1000:.1f}-{edges[q + 1] * 1000:.1f} mm"] = \
            float(inside[pos].mean()) if pos.any() else None
    box = region.largest_box()
    v = doc.validation["all"]
    return {
        "boxes": len(region.boxes), "dims": list(region.dims),
        "share_of_limits": region.fraction(),          # of its own limits
        "share_of_test_inside": float(inside.mean()),  # the same measure for both runs
        "largest_box": None if box is None else {d: list(b) for d, b in box.bounds.items()},
        "recall_random_sizes": float(inside[ok].mean()) if ok.any() else None,
        "recall_by_size": by_quarter,
        "test_success_inside": float(ok[inside].mean()) if inside.any() else None,
        "validation": {"passed": v["passed"], "n": v["n"], "wilson95": v["wilson95"],
                       "by_size": {k: {"n": r["n"], "success_rate": r["success_rate"],
                                       "wilson95": r["wilson95"], "passed": r["passed"]}
                                   for k, r in v["by_size"].items()}},
    }


def throughput(setup, n: int) -> dict:
    """Engine releases per second (one process) at each fixed size and over the range.

    The same ``n`` states each time. ``range`` draws every size in the whole range (its
    releases run in the three fidelity tiers); ``middle tier`` draws them inside the
    middle size's tier only (7.5-12.5 mm], so against ``middle`` it isolates the cost of
    giving every release its own body."""
    from sbaes.sampling.sampler import chunk_rng, sample_uniform
    from sbaes.sim.engine import BatchEngine
    import tempfile

    from sbaes.stages import Run
    from sbaes.stages.label import sample_limits

    exp = setup.experiment
    with tempfile.TemporaryDirectory() as tmp:
        limits = sample_limits(Run(setup, tmp).limits, "continuous")[RANGE]
    states = sample_uniform(limits, n, chunk_rng(TEST_SEED, 3, 0))
    rng = np.random.default_rng(TEST_SEED)
    cases = {"small": None, "middle": None, "large": None,
             "range": rng.uniform(0.005, 0.015, n), "middle tier": rng.uniform(0.0075001, 0.0125, n)}
    out = {}
    for name, sizes in cases.items():
        with BatchEngine(setup.world, exp.scene, exp.object, name if sizes is None else "middle",
                         max_time=exp.max_time, target=exp.target, clutter=exp.clutter) as engine:
            t0 = time.perf_counter()
            engine.run(states, sizes=sizes)
            out[name] = round(n / (time.perf_counter() - t0), 1)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", default="die_on_table")
    ap.add_argument("--categories", type=int, default=20000, help="releases per size category")
    ap.add_argument("--continuous", type=int, default=20000, help="releases over the range, in all")
    ap.add_argument("--strategy", choices=("uniform", "adaptive"), default="uniform")
    ap.add_argument("--test", type=int, default=20000, help="fresh test releases at random sizes")
    ap.add_argument("--validation", type=int, default=2000, help="fresh releases per validated size")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=Path("bench/.cache/continuous_size"))
    ap.add_argument("--throughput", type=int, default=0, metavar="N",
                    help="only time the engine: N releases at each fixed size and over the range")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    setup = load_setup(args.experiment)
    if args.throughput:
        rates = throughput(setup, args.throughput)
        print(json.dumps({"experiment": args.experiment, "releases": args.throughput,
                          "releases_per_second": rates}) if args.json else rates)
        return 0
    cache = args.cache / args.experiment
    sizes = setup.world.sizes(setup.experiment.object)
    lo, hi = sizes["small"].largest_extent, sizes["large"].largest_extent
    out = {"experiment": args.experiment, "strategy": args.strategy, "test": args.test,
           "validation_per_size": args.validation, "runs": {}}
    # Progress and the steps' own lines go to stderr, so --json prints only JSON.
    with contextlib.redirect_stdout(sys.stderr):
        X, ok, extents = _test_set(setup, cache, args.test, args.workers)
        out["test_success_rate"] = float(ok.mean())
        for mode, n in (("categories", args.categories), ("continuous", args.continuous)):
            run = cache / f"{mode}-{args.strategy}-{n}"
            t0 = time.perf_counter()
            label_step(Run(setup, run), budget=n, seed=0, workers=args.workers, progress=False,
                       strategy=args.strategy, size_mode=mode)
            t1 = time.perf_counter()
            result = learn_step(Run(setup, run), LearnOptions(validation_samples=args.validation,
                                                         workers=args.workers, seed=0))
            t2 = time.perf_counter()
            total = sum(SampleStore(run).counts().values())
            out["runs"][mode] = {"releases": total, "label_seconds": round(t1 - t0, 1),
                                 "learn_seconds": round(t2 - t1, 1),
                                 **_score(result.document, X, ok, extents, lo, hi)}
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        for mode, r in out["runs"].items():
            print(f"{mode:>10}: {r['releases']} releases, {r['boxes']} boxes over {r['dims']}, "
                  f"{r['share_of_limits']:.3f} of the limits, recall at random sizes "
                  f"{r['recall_random_sizes']:.3f}, validation passed {r['validation']['passed']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
