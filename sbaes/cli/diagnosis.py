"""The ``diagnose`` and ``predict`` verbs: one release against the simulation and the region."""
from __future__ import annotations

import argparse
import json
import sys

from sbaes.cli.args import (
    json_option,
    open_run,
    parse_atoms,
    parse_release,
    parse_size,
    positive_int,
    region_option,
    run_option,
    seed,
    simulation,
    verb,
    workers_option,
)


def _release_options(parser: argparse.ArgumentParser) -> None:
    simulation(parser)
    parser.add_argument("--release", required=True, metavar="x=..,y=..,z=..[,roll=..,pitch=..,yaw=..]",
                        help="the releasing state as a world pose: the centre's position "
                             "(m) and orientation (rad), as a robot observes it, also in a "
                             "target-frame run (whose limits and regions speak clearance); "
                             "missing angles are 0")
    parser.add_argument("--size", default="middle", metavar="small|middle|large|EDGE",
                        help="size category, or the object's largest extent in metres "
                             "(default middle)")
    run_option(parser)
    region_option(parser)
    json_option(parser, "the result")


def _diagnose_args(parser: argparse.ArgumentParser) -> None:
    _release_options(parser)
    parser.add_argument("--observed", metavar="ATOMS", default="",
                        help='what the robot saw after the failure, e.g. "on_floor(die),at_rest(die)"')
    parser.add_argument("--trials", type=positive_int, default=200, metavar="N",
                        help="jittered simulations per success-rate estimate (default 200)")
    parser.add_argument("--seed", type=seed, default=0, help="seed of the jitter (default 0)")
    parser.add_argument("--learn", action="store_true",
                        help="if no safe region was learned yet, label and learn one first")
    parser.add_argument("--samples", type=positive_int, default=4000, metavar="N",
                        help="with --learn: releases per size category (default 4000)")
    workers_option(parser, "with --learn: ")


def _context(args: argparse.Namespace):
    """The release, its size and the run, opened for reading: nothing is written into it."""
    release = parse_release(args.release)
    size = parse_size(args.size)
    run = open_run(args, writable=False)
    if not isinstance(size, str):
        _check_graspable(run.setup, size)
    return run, release, size


def _check_graspable(setup, extent: float) -> None:
    """Regions speak for the graspable sizes only: refuse an extent outside them."""
    from sbaes.errors import InputError

    sizes = setup.world.sizes(setup.experiment.object)
    lo, hi = sizes["small"].largest_extent, sizes["large"].largest_extent
    if not lo - 1e-9 <= extent <= hi + 1e-9:
        raise InputError(f"{extent:g} m is outside the graspable range [{lo:g}, {hi:g}] m of "
                         f"the {setup.experiment.object}, for which the region was learned",
                         key="--size")


def _learn_first(args: argparse.Namespace) -> None:
    """``--learn``: label and learn a small region into the run (the one writing case)."""
    from sbaes.stages import LearnOptions, label_step, learn_step

    run = open_run(args)
    print(f"sbaes: no safe region in {run.dir}; learning one from {args.samples} releases per "
          f"size (for a precise one: sbaes run {run.name} --samples 60000)", file=sys.stderr)
    label_step(run, budget=args.samples, seed=args.seed, workers=args.workers, progress=False)
    learn_step(run, LearnOptions(validation_samples=500, seed=args.seed, workers=args.workers))


@verb("diagnose", "explain a failed release by the safe region and propose a repaired one",
      _diagnose_args)
def _diagnose(args: argparse.Namespace) -> int:
    from sbaes.diagnosis import diagnose, diagnosis_text

    run, release, size = _context(args)
    observed = parse_atoms(args.observed) if args.observed else ()
    if args.learn and not run.path("safe_region.json").exists():
        _learn_first(args)
        run, release, size = _context(args)
    result = diagnose(run, release, size, observed=observed, region_name=args.region,
                      trials=args.trials, seed=args.seed)
    print(json.dumps(result.to_json()) if args.json else diagnosis_text(result))
    return result.exit_code


@verb("predict", "simulate one release: its outcome, end sentence, postcondition, region",
      _release_options)
def _predict(args: argparse.Namespace) -> int:
    from sbaes.diagnosis import predict, prediction_text

    run, release, size = _context(args)
    result = predict(run, release, size, region_name=args.region)
    print(json.dumps(result.to_json()) if args.json else prediction_text(result))
    return result.exit_code
