"""The ``diagnose``, ``predict`` and ``plot`` verbs: thin wrappers over sbaes.diagnosis and sbaes.plot."""
from __future__ import annotations

import argparse
import json
import os
import sys

from sbaes.cli import _positive_int, _seed, _simulation, verb

_REGIONS = ("small", "middle", "large", "all")


def _release_options(parser: argparse.ArgumentParser) -> None:
    _simulation(parser)
    parser.add_argument("--release", required=True, metavar="x=..,y=..,z=..[,roll=..,pitch=..,yaw=..]",
                        help="the releasing state (m, rad); missing angles are 0")
    parser.add_argument("--size", default="middle", metavar="small|middle|large|EDGE",
                        help="size category, or the object's largest extent in metres "
                             "(default middle)")
    parser.add_argument("--run", metavar="DIR", help="run directory (default runs/<experiment>/)")
    parser.add_argument("--region", choices=_REGIONS, default="all",
                        help="which learned region to hold the release against (default all: "
                             "the intersection the planner gets)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def _diagnose_args(parser: argparse.ArgumentParser) -> None:
    _release_options(parser)
    parser.add_argument("--observed", metavar="ATOMS", default="",
                        help='what the robot saw after the failure, e.g. "on_floor(die),at_rest(die)"')
    parser.add_argument("--trials", type=_positive_int, default=200, metavar="N",
                        help="jittered simulations per success-rate estimate (default 200)")
    parser.add_argument("--seed", type=_seed, default=0, help="seed of the jitter (default 0)")
    parser.add_argument("--learn", action="store_true",
                        help="if no safe region was learned yet, label and learn one first")
    parser.add_argument("--samples", type=_positive_int, default=4000, metavar="N",
                        help="with --learn: releases per size category (default 4000)")
    parser.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1,
                        help="with --learn: worker processes (default: one per core)")


def _context(args: argparse.Namespace):
    from sbaes.diagnosis import parse_release, parse_size
    from sbaes.io.experiments import load_setup
    from sbaes.pipeline import run_dir_for

    release = parse_release(args.release)
    size = parse_size(args.size)
    setup = load_setup(args.simulation)
    return setup, release, size, run_dir_for(setup, args.run)


def _learn_first(setup, run_dir, args: argparse.Namespace) -> None:
    from sbaes.pipeline import LearnOptions, label_step, learn_step

    print(f"sbaes: no safe region in {run_dir}; learning one from {args.samples} releases per "
          f"size (for a precise one: sbaes run {setup.experiment.name} --samples 60000)",
          file=sys.stderr)
    label_step(setup, run_dir, samples=args.samples, seed=args.seed, workers=args.workers,
               progress=False)
    learn_step(setup, run_dir, LearnOptions(validation_samples=500, seed=args.seed,
                                            workers=args.workers))


@verb("diagnose", "explain a failed release by the safe region and propose a repaired one",
      _diagnose_args)
def _diagnose(args: argparse.Namespace) -> int:
    from sbaes.diagnosis import diagnose, diagnosis_text, parse_atoms

    setup, release, size, run_dir = _context(args)
    observed = parse_atoms(args.observed) if args.observed else ()
    if args.learn and not (run_dir / "safe_region.json").exists():
        _learn_first(setup, run_dir, args)
    result = diagnose(setup, release, size, run_dir, observed=observed, region_name=args.region,
                      trials=args.trials, seed=args.seed)
    print(json.dumps(result.to_json()) if args.json else diagnosis_text(result))
    return result.exit_code


@verb("predict", "simulate one release: its outcome, end sentence, postcondition, region",
      _release_options)
def _predict(args: argparse.Namespace) -> int:
    from sbaes.diagnosis import predict, prediction_text

    setup, release, size, run_dir = _context(args)
    result = predict(setup, release, size, run_dir, region_name=args.region)
    print(json.dumps(result.to_json()) if args.json else prediction_text(result))
    return result.exit_code


def _plot_args(parser: argparse.ArgumentParser) -> None:
    _simulation(parser)
    parser.add_argument("--run", metavar="DIR", help="run directory (default runs/<experiment>/)")
    parser.add_argument("--out", metavar="DIR", help="where the PNGs go (default RUN/figures/)")
    parser.add_argument("--points", type=_positive_int, default=20000, metavar="N",
                        help="training samples drawn behind each panel (default 20000)")
    parser.add_argument("--json", action="store_true", help="print the written paths as JSON")


@verb("plot", "draw the safe regions over the training samples, and the scene", _plot_args)
def _plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from sbaes.io.experiments import load_setup
    from sbaes.pipeline import run_dir_for
    from sbaes.plot import plot_run

    setup = load_setup(args.simulation)
    run_dir = run_dir_for(setup, args.run)
    paths = plot_run(setup, run_dir, Path(args.out) if args.out else None, points=args.points)
    if args.json:
        print(json.dumps([str(p) for p in paths]))
    else:
        print(f"{setup.experiment.name}: {len(paths)} figures")
        for p in paths:
            print(f"  {p}")
    return 0
