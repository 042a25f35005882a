"""Recall and validated success against the number of simulations: uniform + FIND-HIST vs adaptive.

    python bench/sample_efficiency.py [--experiments die_on_table,...] [--uniform 6000,20000]
        [--adaptive 1500,3000,6000,20000] [--test 20000] [--reference 60000]
        [--validation 1000] [--workers 2] [--seed 0] [--test-seed 0] [--no-held-out]
        [--cache DIR] [--figure PATH] [--json]

Per experiment and strategy, for each budget (simulations per size), a run is
labelled (``sbaes label``'s ``label_step``) and learnt (``learn_step``: the
regions, their intersection and the validation on fresh releases inside them).
It is then scored on data it has never seen:

- **recall**: the share of the successful releases of a fresh uniform test set (``--test``
  per size, labelled once) that the intersection contains, per size, and at the two
  held-out sizes between them (7.5 and 12.5 mm for dice: uniform over the limits the
  three sizes share; ``held_out`` in the JSON, included in ``recall_min``);
- **validated success**: the Wilson 95 % lower bound of fresh releases simulated inside
  the intersection at the three sizes and the two held-out sizes (``--validation`` per
  size), and whether every size passed;
- **oracle**: the share of the test set's successes whose *local* success probability is
  at least the threshold. The local probability of a test release is the success rate of
  its ``--neighbours`` (100) nearest releases of a dense uniform reference (``--reference``
  per size, labelled once). Distances are in the parameters WEIGHT-INDEXES finds relevant
  on the reference, each scaled to its range. Smoothing over the neighbours blurs a sharp
  boundary, so near it the oracle errs on both sides; the radius it smooths over is printed.
  ``--reference 0`` uses the test set itself (each release left out of its own neighbours).
  A region safe for every size cannot keep a success where another size's local probability
  is under the threshold, nor one outside another size's limits (in the world frame a larger
  die's centre starts higher): **the oracle of the intersection**, the bar for its recall,
  counts the successes whose local probability reaches the threshold at every size (each
  size's reference queried at the same releasing state, inside every size's limits).

``--test-seed K`` draws other test sets (and held-out sets) than the default 0, to check a
result again on releases it has never been scored on.

Every labelled run is cached under ``--cache`` (default ``bench/.cache/sample_efficiency``)
and resumed, so a rerun only computes what is missing. ``--json`` prints only JSON.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from sbaes.io.experiments import load_setup
from sbaes.sampling.executors import make_executor
from sbaes.labeller import label_states
from sbaes.stages.label import label_config, shared_limits
from sbaes.stages.validate import held_out_extents, size_key
from sbaes.learn.weights import weight_indexes
from sbaes.model.experiment import PARAMETERS
from sbaes.model.constants import SIZES as SIZE_CATEGORIES
from sbaes.model.region import Region
from sbaes.stages import LearnOptions, Run, label_step, learn_step
from sbaes.sampling.store import SampleStore

THRESHOLD = 0.9
TEST_SEED, REFERENCE_SEED, HELD_OUT_SEED = 1_000_001, 1_000_002, 1_000_003
# --test-seed K moves the test and held-out seeds by K strides: a stride of 1 would make
# test set 1 the reference's own stream (TEST_SEED + 1 == REFERENCE_SEED), its first releases.
TEST_SEED_STRIDE = 10
CHUNK = 1000


def _test_seeds(test_seed: int) -> tuple[int, int]:
    """The seeds of the test sets and of the held-out sets of ``--test-seed``."""
    return TEST_SEED + TEST_SEED_STRIDE * test_seed, HELD_OUT_SEED + TEST_SEED_STRIDE * test_seed


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",") if v.strip()]


def _load(run_dir: Path, size: str) -> tuple[np.ndarray, np.ndarray]:
    X, y = SampleStore(run_dir).xy(size)
    return X, y == 1


def _uniform(setup, run_dir: Path, n: int, seed: int, workers: int) -> float:
    start = time.perf_counter()
    label_step(Run(setup, run_dir), budget=n, seed=seed, workers=workers, progress=False)
    return time.perf_counter() - start


def _label_chunk(job) -> np.ndarray:
    config, extent, _, states = job
    return label_states(config, extent, states).labels == 1


def _seed_tag(test_seed: int) -> str:
    """The cache names' suffix of a test seed (none for the recorded sets, seed 0)."""
    return f"-seed{test_seed}" if test_seed else ""


def _test_dir(cache: Path, name: str, test_seed: int) -> Path:
    return cache / name / f"test{_seed_tag(test_seed)}"


def held_out_tests(setup, cache: Path, n: int, workers: int,
                   test_seed: int = 0) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Uniform test releases at the held-out sizes (labelled once, cached as .npz)."""
    name = setup.experiment.name
    test_dir = _test_dir(cache, name, test_seed)
    limits = json.loads((test_dir / "limits.json").read_text())
    common = shared_limits(limits)
    world = setup.world
    extents = held_out_extents(*(world.geometry(setup.experiment.object, s).largest_extent
                                 for s in SIZE_CATEGORIES))
    config = label_config(Run(setup, test_dir))
    out = {}
    for k, extent in enumerate(extents):
        path = cache / name / f"held-out-{size_key(extent)}-{n}{_seed_tag(test_seed)}.npz"
        if not path.exists():
            rng = np.random.default_rng(np.random.SeedSequence(_test_seeds(test_seed)[1], spawn_key=(k,)))
            X = np.column_stack([rng.uniform(*common[p], n) for p in PARAMETERS])
            jobs = [(config, extent, i, X[i:i + CHUNK]) for i in range(0, n, CHUNK)]
            y = np.zeros(n, dtype=bool)
            with make_executor("local", workers) as pool:
                for (_, _, start, _), labels in pool.map_unordered(_label_chunk, jobs):
                    y[start:start + len(labels)] = labels
            np.savez(path, X=X, y=y)
        data = np.load(path)
        out[size_key(extent)] = (data["X"], data["y"])
    return out


def _local_success(Xr, yr, lim: dict, neighbours: int, leave_one_out: bool):
    """Local success probability at given points: the success rate of their nearest reference releases."""
    wi = weight_indexes(Xr, yr, lim, PARAMETERS)
    dims = [p for p in PARAMETERS if wi.weights[p] > 0] or list(PARAMETERS)
    cols = [PARAMETERS.index(p) for p in dims]
    lo = np.array([lim[p][0] for p in dims])
    span = np.array([max(lim[p][1] - lim[p][0], 1e-12) for p in dims])
    tree = cKDTree((Xr[:, cols] - lo) / span)

    def local(X: np.ndarray, own: bool) -> tuple[np.ndarray, np.ndarray]:
        skip = 1 if own and leave_one_out else 0     # the test set as its own reference
        dist, idx = tree.query((X[:, cols] - lo) / span, k=neighbours + skip)
        return yr[idx[:, skip:]].mean(axis=1), dist[:, -1]
    return dims, local


def oracle(setup, cache: Path, test: int, reference: int, neighbours: int, workers: int,
           test_seed: int = 0) -> dict:
    """Local success probability from the dense reference; the oracle recall per size.

    ``oracle``: the share of a size's test successes whose local probability at that size
    reaches the threshold.  ``intersection_oracle``: the share that an intersection may keep,
    those inside every size's limits whose local probability reaches the threshold at every
    size (each size's reference queried at the same releasing state)."""
    name = setup.experiment.name
    test_dir = _test_dir(cache, name, test_seed)
    _uniform(setup, test_dir, test, _test_seeds(test_seed)[0], workers)
    if reference:
        _uniform(setup, cache / name / "reference", reference, REFERENCE_SEED, workers)
    ref_dir = cache / name / "reference" if reference else test_dir
    limits = json.loads((ref_dir / "limits.json").read_text())
    lims = {size: {p: tuple(limits[size][p]) for p in PARAMETERS} for size in SIZE_CATEGORIES}
    models = {}
    for size in SIZE_CATEGORIES:
        Xr, yr = _load(ref_dir, size)
        models[size] = (*_local_success(Xr, yr, lims[size], neighbours, not reference), len(yr))
    out = {}
    for size in SIZE_CATEGORIES:
        Xt, yt = _load(test_dir, size)
        successes = Xt[yt]
        dims, local, n_ref = models[size]
        own, radius = local(successes, True)
        keepable = own >= THRESHOLD
        for other in SIZE_CATEGORIES:
            if other != size:
                inside = Region.whole(lims[other]).contains(successes, PARAMETERS)
                keepable &= inside & (models[other][1](successes, False)[0] >= THRESHOLD)
        out[size] = {"oracle": float(np.mean(own >= THRESHOLD)) if yt.any() else float("nan"),
                     "intersection_oracle": float(np.mean(keepable)) if yt.any() else float("nan"),
                     "dims": dims, "test_successes": int(yt.sum()), "test": int(len(yt)),
                     "reference": n_ref if reference else "the test set (leave one out)",
                     "median_radius": float(np.median(radius))}
    return out


def score(setup, run_dir: Path, test_dir: Path, validation: int, workers: int,
          held_out: dict | None = None) -> dict:
    """Learn a labelled run (with validation) and score it on the test sets."""
    start = time.perf_counter()
    result = learn_step(Run(setup, run_dir), LearnOptions(threshold=THRESHOLD, validation_samples=validation,
                                                     workers=workers, seed=77))
    learn_seconds = time.perf_counter() - start
    region = result.document.all
    recall = {}
    for size in SIZE_CATEGORIES:
        Xt, yt = _load(test_dir, size)
        recall[size] = float(region.contains(Xt[yt], PARAMETERS).mean()) if yt.any() else float("nan")
    held = {k: float(region.contains(X[y], PARAMETERS).mean()) if y.any() else float("nan")
            for k, (X, y) in (held_out or {}).items()}
    v = result.document.validation["all"]
    return {"recall": recall, "held_out": held, "recall_min": min([*recall.values(), *held.values()]),
            "validation": {"n": v["n"], "success_rate": v["success_rate"], "wilson_lower": v["wilson95"][0],
                           "passed": v["passed"],
                           "by_size": {k: {"n": r["n"], "wilson_lower": r["wilson95"][0], "passed": r["passed"]}
                                       for k, r in v["by_size"].items()}},
            "all_regions_passed": result.passed, "boxes": len(result.document.all.boxes),
            "learn_seconds": learn_seconds}


def curve(setup, cache: Path, strategy: str, budgets: list[int], validation: int, workers: int,
          held_out: dict | None = None, seed: int = 0, test_seed: int = 0) -> list[dict]:
    name = setup.experiment.name
    points = []
    for budget in budgets:
        run_dir = cache / name / (f"{strategy}-{budget}" + (f"-seed{seed}" if seed else ""))
        start = time.perf_counter()
        summary = label_step(Run(setup, run_dir), budget=budget, seed=seed, workers=workers,
                             progress=False, strategy=strategy)
        label_seconds = time.perf_counter() - start
        simulations = {s: t.rows for s, t in summary.sizes.items()}
        point = {"budget": budget, "simulations": simulations,
                 "simulations_total": sum(simulations.values()),
                 "label_seconds": label_seconds, "label_cached": summary.nothing_to_do}
        point.update(score(setup, run_dir, _test_dir(cache, name, test_seed), validation, workers, held_out))
        points.append(point)
    return points


def _interpolate(points: list[dict], recall: float) -> float | None:
    """Simulations per size at which a curve first reaches ``recall`` (log-linear between points)."""
    pts = sorted((p["budget"], p["recall_min"]) for p in points)
    for (b0, r0), (b1, r1) in zip([(0, 0.0)] + pts[:-1], pts):  # noqa: B007
        if r1 >= recall:
            if b0 == 0 or r1 == r0:
                return float(b1)
            f = (recall - r0) / (r1 - r0)
            return float(np.exp(np.log(b0) + f * (np.log(b1) - np.log(b0))))
    return None


def ratio(uniform: list[dict], adaptive: list[dict]) -> dict | None:
    """Simulations uniform needs for its best recall over those adaptive needs for the same."""
    if not uniform or not adaptive:
        return None
    best = max(uniform, key=lambda p: p["recall_min"])
    target = best["recall_min"]
    needed = _interpolate(adaptive, target)
    # If adaptive's smallest budget already reaches the recall, the ratio is only a lower bound.
    bound = "at least" if needed is not None and needed <= min(p["budget"] for p in adaptive) else "equal"
    return {"recall": target, "uniform_simulations": best["budget"], "adaptive_simulations": needed,
            "ratio": None if not needed else best["budget"] / needed, "ratio_is": bound}


def figure(results: dict, path: Path) -> None:
    import matplotlib
    import matplotlib.ticker
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 4), squeeze=False)
    for ax, (name, res) in zip(axes[0], results.items()):
        for strategy, style in (("uniform", "o-"), ("adaptive", "s-")):
            pts = sorted(res["curves"].get(strategy, []), key=lambda p: p["budget"])
            if pts:
                ax.plot([p["budget"] for p in pts], [p["recall_min"] for p in pts], style, label=strategy)
                for p in pts:
                    if not p["validation"]["passed"]:
                        ax.plot(p["budget"], p["recall_min"], "x", color="red", markersize=10)
        own = any(isinstance(v["reference"], str) for v in res["oracle"].values())
        oracle_min = min(v["oracle"] for v in res["oracle"].values())
        joint_min = min(v["intersection_oracle"] for v in res["oracle"].values())
        note = ", leave one out" if own else ""
        ax.axhline(oracle_min, color="silver", ls="--", label=f"oracle of each size (min{note})")
        ax.axhline(joint_min, color="grey", ls="--", label=f"oracle of the intersection (min{note})")
        ax.axhline(0.9 * joint_min, color="grey", ls=":", label="0.9 × oracle of the intersection")
        ax.set_xscale("log")
        budgets = sorted({p["budget"] for pts in res["curves"].values() for p in pts})
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xticks(budgets, [f"{b:,}" for b in budgets])
        shown = [p["recall_min"] for pts in res["curves"].values() for p in pts] + [oracle_min]
        ax.set_ylim(0, min(1.0, 1.25 * max(shown)) or 1.0)   # the incline's recalls are a few %
        ax.set_xlabel("simulations per size")
        ax.set_ylabel("recall of the intersection (min over sizes)")
        ax.set_title(name)
        ax.legend(fontsize=8)
    fig.suptitle("red x: validation failed")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiments", default="die_on_table,die_on_inclined_table,pencil_into_box")
    ap.add_argument("--uniform", type=_ints, default=[6000, 20000])
    ap.add_argument("--adaptive", type=_ints, default=[1500, 3000, 6000, 20000])
    ap.add_argument("--test", type=int, default=20000, help="fresh uniform test releases per size")
    ap.add_argument("--reference", type=int, default=200000,
                    help="dense uniform reference per size (0: the test set, leave one out)")
    ap.add_argument("--neighbours", type=int, default=100)
    ap.add_argument("--no-held-out", dest="held_out", action="store_false",
                    help="skip the test sets at the held-out sizes")
    ap.add_argument("--validation", type=int, default=1000, help="fresh releases per size inside a region")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0, help="seed of the runs (the test sets keep theirs)")
    ap.add_argument("--test-seed", type=int, default=0,
                    help="which test sets (0: the recorded ones; others to check again on unseen releases)")
    ap.add_argument("--cache", type=Path, default=Path("bench/.cache/sample_efficiency"))
    ap.add_argument("--figure", default="docs/figures/sample_efficiency.png",
                    help="where to draw the curves ('' for no figure)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.test_seed < 0:
        ap.error(f"--test-seed: {args.test_seed} is negative (0 is the recorded test sets)")

    results = {}
    sink = sys.stderr if args.json else sys.stdout
    for name in [n for n in args.experiments.split(",") if n]:
        setup = load_setup(name)
        with contextlib.redirect_stdout(sink):
            orc = oracle(setup, args.cache, args.test, args.reference, args.neighbours, args.workers,
                         args.test_seed)
            held = (held_out_tests(setup, args.cache, args.test, args.workers, args.test_seed)
                    if args.held_out else None)
            curves = {strategy: curve(setup, args.cache, strategy, budgets, args.validation, args.workers,
                                      held, args.seed, args.test_seed)
                      for strategy, budgets in (("uniform", args.uniform), ("adaptive", args.adaptive))}
        results[name] = {"oracle": orc, "curves": curves,
                         "ratio_at_equal_recall": ratio(curves["uniform"], curves["adaptive"])}
        if not args.json:
            print(f"{name}: oracle " + ", ".join(f"{s} {v['oracle']:.3f} (radius {v['median_radius']:.3f})"
                                                 for s, v in orc.items())
                  + "; of the intersection " + ", ".join(f"{s} {v['intersection_oracle']:.3f}"
                                                           for s, v in orc.items()))
            for strategy, pts in curves.items():
                for p in pts:
                    v = p["validation"]
                    print(f"  {strategy:8s} {p['budget']:>7d}/size: recall "
                          + " ".join(f"{p['recall'][s]:.3f}" for s in SIZE_CATEGORIES)
                          + "".join(f" ({k} m: {v:.3f})" for k, v in p["held_out"].items())
                          + f"  validation {v['wilson_lower']:.3f} {'passed' if v['passed'] else 'FAILED'}"
                          f"  label {p['label_seconds']:.1f} s{' (cached)' if p['label_cached'] else ''}")
            print(f"  ratio at equal recall: {results[name]['ratio_at_equal_recall']}")
    if args.figure:
        figure(results, Path(args.figure))
    meta = {"test_per_size": args.test, "held_out": args.held_out, "seed": args.seed,
            "test_seed": args.test_seed,
            "reference_per_size": args.reference, "neighbours": args.neighbours,
            "validation_per_size": args.validation, "workers": args.workers, "threshold": THRESHOLD}
    if args.json:
        print(json.dumps({"settings": meta, "experiments": results}, allow_nan=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
