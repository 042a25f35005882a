"""Labelling throughput and fidelity on die_on_table (issue: labelling at scale).

For each die size: releases labelled per second by a naive loop (one world,
one die, reset the pose, step a fixed 1 s, read the final pose) and by the
engine, both over the default number of workers; their ratio; the share of
labelling time spent in the clingo postcondition check; peak memory; and the
engine's fidelity against a reference at a 4x finer step with 200 solver
iterations, beside the agreement of two references (4x and 8x) with each other.

    python bench/throughput.py [--releases N] [--fidelity N] [--workers W] [--json]
        [--experiments NAME...] [--exp-releases N] [--exp-fidelity N]
        [--lever [EXPERIMENT:]KEY=VALUE ...]

``--experiments`` (default: die_on_table alone) adds, for each experiment named, its
engine rate over the three sizes (``--exp-releases`` per size), the agreement of its
labels with the reference (a 4x finer step, 200 solver iterations; ``--exp-fidelity``
releases per size) and the references' floor (4x against 8x), and its rate as a share
of the die's: the JSON's ``experiments`` mapping.  The die's own figures (the naive
loop, the check's share, memory, each size) stay as they were.  ``--lever [EXPERIMENT:]KEY=VALUE``
sets an ``EngineSettings`` field (a lever, or ``time_step``) for the experiment named, or
for every experiment other than the die; the references keep the world's step and no lever.

With --json the JSON document is the only thing on stdout; the summary line goes
to stderr.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from sbaes.io.experiments import load_setup
from sbaes.sampling.sampler import chunk_rng, sample_uniform
from sbaes.labeller import LabelConfig, label_states
from sbaes.sim.engine import EngineSettings
from sbaes.sim.physics import quaternion
from sbaes.sim.scene import build_scene
from sbaes.stages import Run, label_step

SIZES = ("small", "middle", "large")
EXPERIMENT = "die_on_table"


def _naive(args) -> int:
    """One world, one die: reset, step a fixed 1 s, read the pose."""
    size, states = args
    setup = load_setup(EXPERIMENT)
    scene = build_scene(setup.world, setup.experiment.scene, "die", size)
    steps = round(1.0 / scene.physics.time_step)
    for row in states:
        scene.physics.reset_pose(scene.object_id, tuple(row[:3]), quaternion(row[3:]))
        scene.physics.step(steps)
        scene.physics.pose(scene.object_id)
    scene.physics.close()
    return len(states)


def naive_rate(size, states, workers) -> float:
    parts = np.array_split(states, workers)
    start = time.perf_counter()
    with ProcessPoolExecutor(workers, mp_context=get_context("forkserver")) as pool:
        done = sum(pool.map(_naive, [(size, p) for p in parts]))
    return done / (time.perf_counter() - start)


def engine_rates(setup, releases, workers, out: Path) -> dict[str, float]:
    """Releases/s of a real labelling run, per size (each size labelled on its own)."""
    rates = {}
    for size in SIZES:
        run_dir = out / size
        start = time.perf_counter()
        label_step(Run(setup, run_dir), budget=releases, seed=11, workers=workers, progress=False,
                   sizes=(size,))
        rates[size] = releases / (time.perf_counter() - start)
    return rates


def _label_part(args):
    config, size, states = args
    return label_states(config, size, states).labels


def _labels(config, size, states, workers):
    """Labels of ``states``, split over ``workers`` processes (the order kept)."""
    if workers <= 1 or len(states) < 2 * workers:
        return label_states(config, size, states).labels
    parts = np.array_split(states, workers)
    with ProcessPoolExecutor(workers, mp_context=get_context("forkserver")) as pool:
        return np.concatenate(list(pool.map(_label_part, [(config, size, p) for p in parts])))


def experiment_rate(setup, releases, workers, out: Path, engine: EngineSettings) -> dict[str, float]:
    """Releases/s of a real labelling run over the three sizes (chunks small enough
    that every worker has several)."""
    chunk = max(50, releases // (2 * workers))
    rates = {}
    for size in SIZES:
        start = time.perf_counter()
        label_step(Run(setup, out / size), budget=releases, seed=11, workers=workers,
                   progress=False, sizes=(size,), chunk_size=min(chunk, 2000), engine=engine)
        rates[size] = releases / (time.perf_counter() - start)
    return rates


def experiment_fidelity(setup, config, size, n, workers, engine: EngineSettings,
                        seed=21) -> dict[str, float]:
    """``fidelity`` for any experiment, the engine run with ``engine``'s settings."""
    limits = json.loads((Path(config.run_dir) / "limits.json").read_text())[size]
    states = sample_uniform({k: tuple(v) for k, v in limits.items()}, n, chunk_rng(seed, 0, 0))
    obj = setup.experiment.object
    dt = setup.world.physics.time_step(setup.world.sizes(obj)[size])
    labels = _labels(LabelConfig(config.simulation, config.end_atoms, engine), size, states, workers)
    refs = [_labels(LabelConfig(config.simulation, config.end_atoms,
                                EngineSettings(time_step=dt / f, solver_iterations=200)),
                    size, states, workers) for f in (4, 8)]
    return {"success_rate": float(np.mean(labels == 1)),
            "reference_success_rate": float(np.mean(refs[0] == 1)),
            "agreement": float(np.mean(labels == refs[0])),
            "reference_floor": float(np.mean(refs[0] == refs[1]))}


def other_experiment(name, args, engine: EngineSettings, tmp: Path) -> dict:
    setup = load_setup(name)
    run = Run(setup, tmp / name / "ref")
    description, _ = run.description, run.limits
    config = _Config(str(Path(setup.experiment.source).resolve()), description.end, tmp / name / "ref")
    rates = experiment_rate(setup, args.exp_releases, args.workers, tmp / name, engine)
    sizes = {s: {"engine_rate": rates[s],
                 **experiment_fidelity(setup, config, s, args.exp_fidelity, args.workers, engine)}
             for s in SIZES}
    return {"engine_rate": 3 / sum(1 / rates[s] for s in SIZES),
            "agreement": float(np.mean([sizes[s]["agreement"] for s in SIZES])),
            "reference_floor": float(np.mean([sizes[s]["reference_floor"] for s in SIZES])),
            "releases_per_size": args.exp_releases, "fidelity_per_size": args.exp_fidelity,
            "sizes": sizes}


def _lever(text: str) -> tuple[str | None, str, object]:
    """``[EXPERIMENT:]KEY=VALUE``: an EngineSettings field, for one experiment or all."""
    name, _, setting = text.rpartition(":")
    key, _, value = setting.partition("=")
    if key not in EngineSettings.__dataclass_fields__:
        raise argparse.ArgumentTypeError(f"no EngineSettings field {key!r}")
    if value in ("true", "false"):
        return name or None, key, value == "true"
    return name or None, key, None if value == "none" else float(value)


def levers_for(name: str, levers) -> EngineSettings:
    return EngineSettings(**{key: value for exp, key, value in levers if exp in (None, name)})


def fidelity(setup, config, size, n, seed=21) -> dict[str, float]:
    limits = json.loads((Path(config.run_dir) / "limits.json").read_text())[size]
    states = sample_uniform({k: tuple(v) for k, v in limits.items()}, n, chunk_rng(seed, 0, 0))
    base = LabelConfig(config.simulation, config.end_atoms)
    dt = setup.world.physics.time_step(setup.world.sizes("die")[size])
    engine = label_states(base, size, states).labels
    refs = []
    for factor in (4, 8):
        fine = LabelConfig(config.simulation, config.end_atoms,
                           EngineSettings(time_step=dt / factor, solver_iterations=200))
        refs.append(label_states(fine, size, states).labels)
    return {"success_rate": float(np.mean(engine == 1)),
            "reference_success_rate": float(np.mean(refs[0] == 1)),
            "agreement": float(np.mean(engine == refs[0])),
            "reference_floor": float(np.mean(refs[0] == refs[1]))}


class _Config:
    def __init__(self, simulation, end_atoms, run_dir):
        self.simulation, self.end_atoms, self.run_dir = simulation, end_atoms, run_dir


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--releases", type=int, default=10000, help="engine releases per size")
    parser.add_argument("--naive", type=int, default=1000, help="naive-loop releases per size")
    parser.add_argument("--fidelity", type=int, default=2000, help="fidelity releases per size")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--experiments", nargs="+", default=[EXPERIMENT], metavar="NAME",
                        help="experiments of simulations/ to measure (the die's figures always)")
    parser.add_argument("--exp-releases", type=int, default=2000,
                        help="engine releases per size of each other experiment")
    parser.add_argument("--exp-fidelity", type=int, default=300,
                        help="fidelity releases per size of each other experiment")
    parser.add_argument("--lever", type=_lever, action="append", default=[],
                        metavar="[EXPERIMENT:]KEY=VALUE",
                        help="an EngineSettings field for the other experiments' engine "
                             "(or for the one named)")
    args = parser.parse_args()
    levers = {name: levers_for(name, args.lever) for name in args.experiments}

    setup = load_setup(EXPERIMENT)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        description = Run(setup, tmp / "ref").description
        limits = Run(setup, tmp / "ref").limits
        config = _Config(str(Path(setup.experiment.source).resolve()), description.end, tmp / "ref")
        rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        engine = engine_rates(setup, args.releases, args.workers, tmp)
        rss_parent = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        rss_children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        # The check's share, measured in this process on one chunk per size.
        shares = []
        for size in SIZES:
            states = sample_uniform(limits[size], 2000, chunk_rng(5, 0, 0))
            t = label_states(LabelConfig(config.simulation, config.end_atoms), size, states)
            shares.append(t.check_seconds / (t.check_seconds + t.simulate_seconds))
        sizes = {}
        naive = {}
        for size in SIZES:
            states = sample_uniform(limits[size], args.naive, chunk_rng(6, 0, 0))
            naive[size] = naive_rate(size, states, args.workers)
            sizes[size] = {"engine_rate": engine[size], "naive_rate": naive[size],
                           **fidelity(setup, config, size, args.fidelity)}
        others = {name: other_experiment(name, args, levers[name], tmp)
                  for name in args.experiments if name != EXPERIMENT}
    # Over the three sizes: total releases / total time.
    engine_rate = 3 / sum(1 / engine[s] for s in SIZES)
    naive_all = 3 / sum(1 / naive[s] for s in SIZES)
    result = {"engine_rate": engine_rate, "naive_rate": naive_all, "ratio": engine_rate / naive_all,
              "check_share": float(np.mean(shares)), "peak_rss_mb": max(rss_parent, rss_children),
              "peak_rss_parent_mb": rss_parent, "rss_before_mb": rss_before,
              "workers": args.workers, "releases_per_size": args.releases, "sizes": sizes}
    die = {"engine_rate": engine_rate,
           "agreement": float(np.mean([sizes[s]["agreement"] for s in SIZES])),
           "reference_floor": float(np.mean([sizes[s]["reference_floor"] for s in SIZES])),
           "ratio_to_die": 1.0}
    result["experiments"] = {EXPERIMENT: die}
    for name, r in others.items():
        result["experiments"][name] = {**r, "ratio_to_die": r["engine_rate"] / engine_rate}
    for name, r in others.items():
        result["experiments"][name]["levers"] = {
            k: v for k, v in levers[name].identity().items()
            if v != getattr(EngineSettings(), k)}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"{'size':<8}{'engine/s':>10}{'naive/s':>10}{'success':>9}{'ref':>7}"
              f"{'agree':>7}{'floor':>7}")
        for size, r in sizes.items():
            print(f"{size:<8}{r['engine_rate']:>10.0f}{r['naive_rate']:>10.0f}"
                  f"{r['success_rate']:>9.3f}{r['reference_success_rate']:>7.3f}"
                  f"{r['agreement']:>7.3f}{r['reference_floor']:>7.3f}")
        if others:
            print(f"{'experiment':<22}{'engine/s':>10}{'x die':>7}{'agree':>7}{'floor':>7}")
            for name, r in result["experiments"].items():
                print(f"{name:<22}{r['engine_rate']:>10.0f}{r['ratio_to_die']:>7.3f}"
                      f"{r['agreement']:>7.3f}{r['reference_floor']:>7.3f}")
    # With --json, stdout holds the JSON document alone.
    print(f"engine {engine_rate:,.0f} releases/s vs naive {naive_all:,.0f}/s on {args.workers} "
          f"workers (x{engine_rate / naive_all:.1f}); check {np.mean(shares):.1%} of labelling; "
          f"peak RSS {max(rss_parent, rss_children):.0f} MB",
          file=sys.stderr if args.json else sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
