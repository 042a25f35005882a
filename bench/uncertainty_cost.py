"""How much physical uncertainty costs: the nominal and the robust region side by side.

    python bench/uncertainty_cost.py [EXPERIMENT ...] [--samples 10000] [--validate 2000]
                                     [--workers 2] [--out runs/uncertainty] [--json]

Per experiment: label and learn once in the nominal world and once under the
domain's default uncertainty model (``domain/uncertainty.yaml``), same seed and
sample count.  Reports for each region (the intersection over sizes) its size
(share of the common limits), its recall (share of each store's successes it
holds, per size, pooled), the IoU of the two, the validation of each in its own
world, and the nominal region validated under perturbed physics (fresh
releases, fresh perturbations).  A run directory that already holds the
samples is reused (the store resumes).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from sbaes.io.experiments import load_setup
from sbaes.io.safe_region import load_safe_region
from sbaes.learn.validation import pooled
from sbaes.logic.postconditions import required_end_atoms
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.sampling.executors import make_executor
from sbaes.sampling.store import SampleStore
from sbaes.labeller import LabelConfig
from sbaes.stages.label import label_step
from sbaes.stages.learn import LearnOptions, learn_step
from sbaes.stages.validate import held_out_extents, validate
from sbaes.stages import Run

EXPERIMENTS = ("die_on_table", "die_on_inclined_table", "pencil_into_box")


def _recall(region, run_dir: Path) -> float:
    store = SampleStore(run_dir)
    inside = positives = 0
    for size in SIZES:
        for X, y in store.iter_xy(size):
            pos = y == 1
            positives += int(pos.sum())
            inside += int(region.contains(X[pos], PARAMETERS).sum())
    return inside / positives if positives else float("nan")


def _iou(a, b) -> float:
    both = a.intersect(b).volume()
    union = a.volume() + b.volume() - both
    return both / union if union > 0 else float("nan")


def _brief(validation: dict) -> dict:
    return {k: validation[k] for k in ("n", "success_rate", "wilson95", "passed")}


def measure(name: str, args) -> dict:
    nominal = load_setup(name)
    model = nominal.world.uncertainty
    robust = dataclasses.replace(nominal, experiment=dataclasses.replace(nominal.experiment,
                                                                         uncertainty=model))
    options = LearnOptions(validation_samples=args.validate, workers=args.workers, seed=args.seed)
    out = {"samples_per_size": args.samples, "validation_samples": args.validate}
    dirs, files = {}, {}
    given = {"nominal": args.nominal_run, "robust": args.robust_run}
    for kind, setup in (("nominal", nominal), ("robust", robust)):
        if any(given.values()) and not given[kind]:
            continue                # measure only the runs named
        if given[kind]:             # a run learned before: measured as it is
            run_dir = Path(given[kind])
            dirs[kind], files[kind] = run_dir, load_safe_region(run_dir / "safe_region.json")
            out[kind] = {"run": str(run_dir), "samples": dict(files[kind].samples)}
            continue
        run_dir = Path(args.out) / name / kind
        t0 = time.perf_counter()
        label_step(Run(setup, run_dir), budget=args.samples, seed=args.seed, workers=args.workers,
                   progress=False)
        t1 = time.perf_counter()
        learn_step(Run(setup, run_dir), options)
        dirs[kind], files[kind] = run_dir, load_safe_region(run_dir / "safe_region.json")
        out[kind] = {"label_seconds": round(t1 - t0, 1),
                     "learn_and_validate_seconds": round(time.perf_counter() - t1, 1)}
    for kind in ("nominal", "robust"):
        if kind not in files:
            continue
        region = files[kind].all
        out[kind].update({
            "size": region.fraction(),
            "recall_of_nominal_successes": _recall(region, dirs["nominal"]) if "nominal" in dirs else None,
            "recall_of_perturbed_successes": _recall(region, dirs["robust"]) if "robust" in dirs else None,
            "success_rate_of_store": {s: _rate(dirs[kind], s) for s in SIZES},
            "validated_in_own_world": _brief(files[kind].validation["all"])})
    out["iou"] = _iou(files["nominal"].all, files["robust"].all) if len(files) == 2 else None
    if "nominal" not in files:
        return out

    exp, world = nominal.experiment, nominal.world
    description = Run(nominal, dirs["nominal"]).description
    config = LabelConfig(simulation=str(Path(exp.source).resolve()),
                         end_atoms=required_end_atoms(exp, description.end), uncertainty=model)
    geometries = world.sizes(exp.object)
    sizes = [*SIZES, *held_out_extents(*(geometries[s].largest_extent
                                                    for s in SIZES))]
    with make_executor("local", args.workers) as pool:
        perturbed = pooled(validate(files["nominal"].all, sizes, config, n=args.validate,
                                    threshold=options.threshold, seed=args.seed + 11,
                                    executor=pool, desc="nominal region, perturbed physics"),
                           options.threshold)
    out["nominal_under_perturbation"] = {**_brief(perturbed),
                                         "failure_rate": 1 - perturbed["success_rate"]}
    return out


def _rate(run_dir: Path, size: str) -> float:
    labels = np.concatenate([t.column("label").to_numpy()
                             for t in SampleStore(run_dir).iter_chunks(size, ["label"])])
    return float(np.mean(labels == 1))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiments", nargs="*", default=list(EXPERIMENTS))
    parser.add_argument("--samples", type=int, default=10_000)
    parser.add_argument("--validate", type=int, default=2000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/uncertainty")
    parser.add_argument("--nominal-run", help="an existing nominal run of the (one) experiment")
    parser.add_argument("--robust-run", help="an existing run of it under the default uncertainty")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if (args.nominal_run or args.robust_run) and len(args.experiments) != 1:
        parser.error("--nominal-run / --robust-run name the runs of one experiment")
    results = {}
    for name in args.experiments:
        results[name] = measure(name, args)
        if not args.json:
            print(name, json.dumps(results[name], indent=2), file=sys.stderr)
    print(json.dumps({"model": load_setup(args.experiments[0]).world.uncertainty.to_dict()["ranges"],
                      "experiments": results}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
