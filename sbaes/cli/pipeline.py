"""The pipeline verbs: ``describe``, ``limits``, ``label``, ``learn`` and ``run``."""
from __future__ import annotations

import argparse
import json
import sys

from sbaes.errors import InputError

from sbaes.cli.args import (
    BEST,
    executor_options,
    json_option,
    open_run,
    positive_int,
    run_option,
    seed,
    simulation,
    threshold_option,
    verb,
    workers_option,
)
from sbaes.io.scene_bodies import geometry_lines


def _printing(what: str):
    """Arguments of a verb that prints ``what`` (as JSON with --json) and writes a run dir."""
    def arguments(parser: argparse.ArgumentParser) -> None:
        simulation(parser)
        json_option(parser, what)
        run_option(parser)
    return arguments


@verb("describe", "run the example simulation and print its start and end sentences",
      _printing("the description"))
def _describe(args: argparse.Namespace) -> int:
    run = open_run(args)
    description, path = run.describe()
    if args.json:
        print(json.dumps(description.to_json()))
        return 0
    tr = description.trajectory
    print(f"{description.experiment}: example release {tr.status} after {tr.settle_time:.2f} s")
    print("  start: " + ", ".join(description.start))
    print("  end:   " + ", ".join(description.end))
    for line in geometry_lines(run.world, run.experiment.scene):
        print(f"  {line}")
    print(f"  written to {path}")
    return 0


@verb("limits", "derive the limits of the releasing state per size category",
      _printing("the limits (SI units)"))
def _limits(args: argparse.Namespace) -> int:
    run = open_run(args)
    limits = run.limits
    if args.json:
        print(json.dumps({size: {p: list(v) for p, v in per.items()} for size, per in limits.items()}))
        return 0
    print(f"{run.name}: limits of the releasing state (m, rad)")
    if run.frame.name == "target":
        origin = ", ".join(f"{v:.4g}" for v in run.frame.origin)
        print(f"  target frame: x, y from {run.experiment.target}'s origin ({origin}), "
              "z the clearance of the object's lowest point above it")
    for size, per in limits.items():
        print(f"  {size:<6} " + "  ".join(f"{p} [{lo:.4g}, {hi:.4g}]" for p, (lo, hi) in per.items()))
    caps = run.reach_caps()
    if caps:
        print("  the robot's reach caps: " + ", ".join(f"{size} {p} ({side})"
                                                       for size, p, side in caps))
    post = run.postcondition
    print("  success requires: " + ", ".join(post.required)
          + ("; and not " + ", ".join(post.forbidden) if post.forbidden else ""))
    print(f"  in {run.path('limits.json')}")
    return 0


def _label_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--samples", type=positive_int, required=True, metavar="N",
                        help="the budget: releases per sample set (per size category, or of "
                             "the one continuous-size set); with --strategy adaptive at most "
                             "that many, every round included")
    parser.add_argument("--strategy", choices=("uniform", "adaptive"), default="uniform",
                        help="'uniform': the paper's uniform releases, learnt by FIND-HIST (default); "
                             "'adaptive': rounds concentrated where the answer is undecided, "
                             "certified cell by cell (docs/learning.md)")
    parser.add_argument("--sizes", choices=("categories", "continuous"), default="categories",
                        help="'categories': the paper's three sets (smallest graspable, actual, "
                             "largest graspable size) and their intersection (default); "
                             "'continuous': one set in which every release draws its own size "
                             "uniformly in the graspable range, so one region speaks for the "
                             "whole range (its average success over sizes drawn uniformly in "
                             "it, validated at random, category and held-out sizes); --samples "
                             "is then the size of that set "
                             "(docs/sampling.md)")
    parser.add_argument("--seed", type=seed, default=0, help="the run's seed (default 0)")
    workers_option(parser)
    executor_options(parser)
    run_option(parser)


def _label_args(parser: argparse.ArgumentParser) -> None:
    simulation(parser)
    _label_options(parser)
    threshold_option(parser)


def _label_into(run, args: argparse.Namespace) -> None:
    """Label with the command line's options and print the summary line."""
    from sbaes.stages import label_step

    threshold = args.threshold
    if threshold == BEST:
        if args.strategy == "adaptive":
            raise InputError("the adaptive rounds certify a number while labelling; label with "
                             "a number (default 0.9), then learn with --threshold best",
                             key="--threshold best")
        threshold = 0.9           # uniform labelling does not use it
    summary = label_step(run, budget=args.samples, seed=args.seed, workers=args.workers,
                         executor=args.executor, address=args.address, strategy=args.strategy,
                         threshold=threshold, size_mode=args.sizes)
    print(summary.line())
    if summary.legend():
        print(f"  {summary.legend()}")


@verb("label", "simulate random releases and label them by the postconditions", _label_args)
def _label(args: argparse.Namespace) -> int:
    run = open_run(args)
    _label_into(run, args)
    print(f"samples in {run.path('samples')}")
    return 0


def _learn_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--certified", action="store_true",
                        help="a cell is safe only if the Wilson 95%% lower bound of its success "
                             "rate exceeds the threshold")
    parser.add_argument("--grid", choices=("relevant", "paper"), default="relevant",
                        help="bins per dimension: 'paper' from all six parameters, 'relevant' "
                             "from those with a non-zero weight (default)")
    parser.add_argument("--validation-samples", type=positive_int, default=2000, metavar="N",
                        help="fresh releases simulated inside each region and size at most; the "
                             "validation stops at the first of its looks (N/8, N/4, N/2, N) "
                             "that decides (default 2000)")


def _learn_args(parser: argparse.ArgumentParser) -> None:
    simulation(parser)
    run_option(parser)
    workers_option(parser, "validation: ")
    executor_options(parser, "validation releases")
    parser.add_argument("--seed", type=seed, default=0, help="seed of the validation draws")
    threshold_option(parser)
    _learn_options(parser)


def _validation_line(doc, passed: bool) -> str:
    v = doc.validation["all"]
    what = "the region over the size range" if doc.learning.get("size_mode") == "continuous" \
        else "the intersection"
    if doc.all.is_empty():
        return f"  {what} is empty: no release to validate: FAILED"
    return (f"  validation inside {what}: {v['success_rate']:.3f} "
            f"(Wilson 95% [{v['wilson95'][0]:.3f}, {v['wilson95'][1]:.3f}]) over {v['n']} releases "
            f"at {len(v['by_size'])} sizes: {'passed' if passed else 'FAILED'}")


def _region_line(doc) -> str:
    n = len(doc.all.boxes)
    if not n:
        over = f" over ({', '.join(doc.all.dims)})" if doc.all.dims else ""
        return f"{doc.experiment}: the safe region{over} is empty"
    share = doc.all.fraction()
    shown = f"{share:.1%}" if share >= 0.001 or share == 0 else f"{share:.2%}"
    return (f"{doc.experiment}: safe region over ({', '.join(doc.all.dims)}), "
            f"{n} {'box' if n == 1 else 'boxes'}, {shown} of the limits")


def _size_warning(doc, failing) -> str:
    rates = ", ".join(f"{s} {doc.validation[s]['success_rate']:.3f} (Wilson 95% lower bound "
                      f"{doc.validation[s]['wilson95'][0]:.3f})" for s in failing)
    return (f"sbaes: warning: the per-size regions of {', '.join(failing)} failed their own "
            f"validation: {rates}; the exported intersection passed at every size")


def _strip_line(result) -> str | None:
    """The intersection's boundary strips, when they fall short of the threshold."""
    measured = [r for r in result.strips.get("all", {}).values() if r.n]
    threshold = result.document.threshold
    if not measured or min(r.wilson95[1] for r in measured) >= threshold:
        return None
    rates = [r.success_rate for r in measured]
    return (f"  its boundary strips (1 cm, 0.05 rad inside the faces) succeed "
            f"{min(rates):.3f}-{max(rates):.3f}, below the threshold at "
            f"{sum(r.wilson95[1] < threshold for r in measured)} of {len(measured)} sizes: the "
            "region's bound is an average over its boxes, not a rate at every pose (report.md)")


def _best_line(result) -> str:
    """What ``--threshold best`` found and learned at."""
    best = result.best
    sizes = ", ".join(f"{s} {'none' if b.threshold is None else f'{b.threshold:.2f}'}"
                      for s, b in best.sizes.items())
    return (f"  learned at the best threshold {result.document.threshold:.2f}: the highest "
            f"(in steps of 0.01) at which these labels give a non-empty intersection "
            f"(per size: {sizes}; report.md), validated on fresh releases at it")


def _best_failed(result) -> str:
    """An honest word when the region at the best threshold fails its validation."""
    lows = [r["wilson95"][0] for r in result.document.validation["all"]["by_size"].values()
            if r["n"]]
    down = f"; its Wilson 95% lower bounds reach {min(lows):.3f} at the weakest size" if lows else ""
    return ("the best threshold is the highest of many noisy cell rates, so its region is the "
            f"one most likely to fall short on fresh releases{down}: learn with a lower number "
            "for --threshold (the region grows, and is validated again)")


def _learn_report(result) -> int:
    doc = result.document
    print(_region_line(doc))
    if result.asked_best:
        print(_best_line(result))
    print(_validation_line(doc, result.passed))
    strip = _strip_line(result)
    if strip:
        print(strip)
    print(f"  written to {result.path} and {result.report_path}")
    failing = result.failing_sizes
    if not result.passed:
        names = ["the intersection", *failing]
        print(f"sbaes: validation FAILED for {', '.join(names)}; see {result.report_path}",
              file=sys.stderr)
    elif failing:
        print(_size_warning(doc, failing), file=sys.stderr)
    if not result.passed or failing:
        for line in result.why:
            print(f"  {line}", file=sys.stderr)
        if result.advice:
            print(f"  {result.advice}", file=sys.stderr)
        if result.asked_best and not result.passed:
            print(f"  {_best_failed(result)}", file=sys.stderr)
    return 0 if result.passed else 1


def _options(args: argparse.Namespace):
    from sbaes.stages import LearnOptions
    return LearnOptions(threshold=args.threshold, certified=args.certified, grid=args.grid,
                        validation_samples=args.validation_samples, seed=args.seed,
                        workers=args.workers, executor=args.executor, address=args.address)


@verb("learn", "learn the safe region from the labelled samples (WEIGHT-INDEXES + FIND-HIST)",
      _learn_args)
def _learn(args: argparse.Namespace) -> int:
    from sbaes.stages import learn_step
    return _learn_report(learn_step(open_run(args), _options(args)))


def _run_args(parser: argparse.ArgumentParser) -> None:
    simulation(parser)
    _label_options(parser)
    threshold_option(parser)
    _learn_options(parser)
    parser.add_argument("--points", type=positive_int, default=20000, metavar="N",
                        help="training samples drawn behind each figure panel (default 20000)")
    parser.add_argument("--force", action="store_true",
                        help="learn, validate, export and plot again even if their inputs are "
                             "unchanged (labelled samples are always kept)")


def _print_step(run, step) -> int:
    """One line (or the learn report) per step of the incremental run; its exit status."""
    if step.name == "learn":
        if step.made:
            return _learn_report(step.learned)
        print(_region_line(step.document))
        passed = step.document.passed
        print(f"  learn: samples and options unchanged, kept {run.path('safe_region.json')} and "
              f"report.md ({'passed' if passed else 'FAILED, see report.md'})")
        return 0 if passed else 1
    shown = ", ".join(str(p.relative_to(run.dir)) for p in step.paths)
    if step.name == "export":
        print(f"  {'exported' if step.made else 'unchanged, kept the exports'} for planners: {shown}")
    elif step.skipped:
        print(f"  figures: skipped, {step.skipped}")
    else:
        print(f"  {'figures' if step.made else 'unchanged, kept the figures'}: {shown}")
    return 0


@verb("run", "describe, limits, label, learn, export and plot in one go; a rerun redoes only "
             "what changed", _run_args)
def _run(args: argparse.Namespace) -> int:
    from sbaes.cli.figures import plotter
    from sbaes.stages.incremental import learn_export_plot

    run = open_run(args)
    print(f"{run.name}: example ends in " + ", ".join(run.description.end))
    _label_into(run, args)
    plot, no_plot = plotter()
    codes, made = [], False
    for step in learn_export_plot(run, _options(args), points=args.points, force=args.force,
                                  plot=plot, no_plot=no_plot):
        codes.append(_print_step(run, step))
        made = made or step.made
    if not made:
        print(f"{run.name}: already complete: nothing to do "
              f"(--force learns, validates, exports and plots again)")
    return max(codes)
