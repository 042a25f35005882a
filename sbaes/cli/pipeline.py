"""The pipeline verbs: ``describe``, ``limits``, ``label``, ``learn`` and ``run``."""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

from sbaes.cli.args import (
    json_option,
    positive_int,
    probability,
    run_option,
    seed,
    simulation,
    verb,
    workers_option,
)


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
    from sbaes.io.experiments import load_setup
    from sbaes.stages import describe, run_dir_for
    from sbaes.stages.describe import write_description

    from sbaes.stages.identity import claim_run

    setup = load_setup(args.simulation)
    run_dir = run_dir_for(setup, args.run)
    claim_run(setup, run_dir)
    description = describe(setup)
    path = write_description(description, run_dir)
    if args.json:
        print(json.dumps(description.to_json()))
    else:
        tr = description.trajectory
        print(f"{description.experiment}: example release {tr.status} after {tr.settle_time:.2f} s")
        print("  start: " + ", ".join(description.start))
        print("  end:   " + ", ".join(description.end))
        print(f"  written to {path}")
    return 0


@verb("limits", "derive the limits of the releasing state per size category",
      _printing("the limits (SI units)"))
def _limits(args: argparse.Namespace) -> int:
    from sbaes.io.experiments import load_setup
    from sbaes.stages import ensure_description, limits_step, postcondition, run_dir_for

    setup = load_setup(args.simulation)
    run_dir = run_dir_for(setup, args.run)
    limits = limits_step(setup, run_dir)
    if args.json:
        print(json.dumps({size: {p: list(v) for p, v in per.items()} for size, per in limits.items()}))
        return 0
    post = postcondition(setup, ensure_description(setup, run_dir))
    print(f"{setup.experiment.name}: limits of the releasing state (m, rad)")
    if setup.experiment.frame == "target":
        from sbaes.model.frame import target_origin
        origin = ", ".join(f"{v:.4g}" for v in target_origin(setup.world, setup.experiment.target))
        print(f"  target frame: x, y from {setup.experiment.target}'s origin ({origin}), "
              "z the clearance of the object's lowest point above it")
    for size, per in limits.items():
        print(f"  {size:<6} " + "  ".join(f"{p} [{lo:.4g}, {hi:.4g}]" for p, (lo, hi) in per.items()))
    print("  success requires: " + ", ".join(post.required)
          + ("; and not " + ", ".join(post.forbidden) if post.forbidden else ""))
    print(f"  written to {run_dir / 'limits.json'}")
    return 0


def _label_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--samples", type=positive_int, required=True, metavar="N",
                        help="releases per size category (with --strategy adaptive: the whole "
                             "simulation budget per size, every round included)")
    parser.add_argument("--strategy", choices=("uniform", "adaptive"), default="uniform",
                        help="'uniform': the paper's uniform releases, learnt by FIND-HIST (default); "
                             "'adaptive': rounds concentrated where the answer is undecided, "
                             "certified cell by cell (docs/learning.md)")
    parser.add_argument("--sizes", choices=("categories", "continuous"), default="categories",
                        help="'categories': the paper's three sets (smallest graspable, actual, "
                             "largest graspable size) and their intersection (default); "
                             "'continuous': one set in which every release draws its own size "
                             "uniformly in the graspable range, so the region is certified for "
                             "every size in it; --samples is then the size of that set "
                             "(docs/sampling.md)")
    parser.add_argument("--seed", type=seed, default=0, help="the run's seed (default 0)")
    workers_option(parser)
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="where chunks run: a local process pool or a Ray cluster")
    parser.add_argument("--address", help="address of a running Ray cluster (with --executor ray)")
    run_option(parser)


def _label_args(parser: argparse.ArgumentParser) -> None:
    simulation(parser)
    _label_options(parser)
    parser.add_argument("--threshold", type=probability, default=0.9,
                        help="with --strategy adaptive: the success probability the rounds "
                             "certify (default 0.9); learn with the same")


def _label_into(setup, run_dir: Path, args: argparse.Namespace) -> None:
    """Label with the command line's options and print the summary line."""
    from sbaes.learn.adaptive import AdaptiveOptions
    from sbaes.stages import label_step

    summary = label_step(setup, run_dir, samples=args.samples, seed=args.seed,
                         workers=args.workers, executor=args.executor, address=args.address,
                         strategy=args.strategy, adaptive=AdaptiveOptions(threshold=args.threshold),
                         size_mode=args.sizes)
    print(summary.line())
    if summary.legend():
        print(f"  {summary.legend()}")


@verb("label", "simulate random releases and label them by the postconditions", _label_args)
def _label(args: argparse.Namespace) -> int:
    from sbaes.io.experiments import load_setup
    from sbaes.stages import run_dir_for

    setup = load_setup(args.simulation)
    run_dir = run_dir_for(setup, args.run)
    _label_into(setup, run_dir, args)
    print(f"samples in {run_dir / 'samples'}")
    return 0


def _learn_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--threshold", type=probability, default=0.9,
                        help="desired success probability inside the region (default 0.9)")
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
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="where validation releases run: a local process pool or Ray")
    parser.add_argument("--address", help="address of a running Ray cluster (with --executor ray)")
    parser.add_argument("--seed", type=seed, default=0, help="seed of the validation draws")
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
        return f"{doc.experiment}: the safe region over ({', '.join(doc.all.dims)}) is empty"
    share = doc.all.fraction()
    shown = f"{share:.1%}" if share >= 0.001 or share == 0 else f"{share:.2%}"
    return (f"{doc.experiment}: safe region over ({', '.join(doc.all.dims)}), "
            f"{n} {'box' if n == 1 else 'boxes'}, {shown} of the limits")


def _size_warning(doc, failing) -> str:
    rates = ", ".join(f"{s} {doc.validation[s]['success_rate']:.3f} (Wilson 95% lower bound "
                      f"{doc.validation[s]['wilson95'][0]:.3f})" for s in failing)
    return (f"sbaes: warning: the per-size regions of {', '.join(failing)} failed their own "
            f"validation: {rates}; the exported intersection passed at every size")


def _learn_report(result) -> int:
    doc = result.document
    print(_region_line(doc))
    print(_validation_line(doc, result.passed))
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
    return 0 if result.passed else 1


def _options(args: argparse.Namespace):
    from sbaes.stages import LearnOptions
    return LearnOptions(threshold=args.threshold, certified=args.certified, grid=args.grid,
                        validation_samples=args.validation_samples, seed=args.seed,
                        workers=args.workers, executor=args.executor, address=args.address)


@verb("learn", "learn the safe region from the labelled samples (WEIGHT-INDEXES + FIND-HIST)",
      _learn_args)
def _learn(args: argparse.Namespace) -> int:
    from sbaes.io.experiments import load_setup
    from sbaes.stages import learn_step, run_dir_for

    setup = load_setup(args.simulation)
    return _learn_report(learn_step(setup, run_dir_for(setup, args.run), _options(args)))


def _run_args(parser: argparse.ArgumentParser) -> None:
    simulation(parser)
    _label_options(parser)
    _learn_options(parser)
    parser.add_argument("--points", type=positive_int, default=20000, metavar="N",
                        help="training samples drawn behind each figure panel (default 20000)")
    parser.add_argument("--force", action="store_true",
                        help="learn, validate, export and plot again even if their inputs are "
                             "unchanged (labelled samples are always kept)")


def _setup_digest(*parts) -> str:
    from sbaes.io.canonical import plain
    from sbaes.io.files import json_text
    return hashlib.sha256(json_text(plain(list(parts))).encode("utf-8")).hexdigest()


def _step(stamps, name: str, inputs, force: bool, make):
    """Run ``make() -> list[Path]`` unless the stamps say its outputs are up to date."""
    kept = None if force else stamps.fresh(name, inputs)
    if kept is not None:
        return kept, False
    stamps.forget(name)
    paths = make()
    stamps.record(name, inputs, paths)
    return paths, True


@verb("run", "describe, limits, label, learn, export and plot in one go; a rerun redoes only "
             "what changed", _run_args)
def _run(args: argparse.Namespace) -> int:
    from sbaes.cli.figures import plot_run
    from sbaes.errors import SbaesError
    from sbaes.io.experiments import load_setup
    from sbaes.io.safe_region import load_safe_region
    from sbaes.stages import ensure_description, export_step, learn_step, run_dir_for
    from sbaes.stages.stamps import Stamps, inputs_of

    setup = load_setup(args.simulation)
    run_dir = run_dir_for(setup, args.run)
    description = ensure_description(setup, run_dir)
    print(f"{setup.experiment.name}: example ends in " + ", ".join(description.end))
    _label_into(setup, run_dir, args)
    stamps = Stamps(run_dir)
    options = _options(args)
    learned = {}

    def learn():
        learned["result"] = learn_step(setup, run_dir, options)
        return [learned["result"].path, learned["result"].report_path]

    learn_inputs = inputs_of(run_dir, ("samples/manifest.json", "limits.json", "description.lp"),
                             {"threshold": options.threshold, "certified": options.certified,
                              "grid": options.grid, "samples_per_bin": options.samples_per_bin,
                              "min_count": options.min_count, "seed": options.seed,
                              "validation_samples": options.validation_samples})
    _, relearned = _step(stamps, "learn", learn_inputs, args.force, learn)
    if relearned:
        code = _learn_report(learned["result"])
    else:
        doc = load_safe_region(run_dir / "safe_region.json")
        passed = doc.passed
        print(_region_line(doc))
        print(f"  learn: samples and options unchanged, kept {run_dir / 'safe_region.json'} and "
              f"report.md ({'passed' if passed else 'FAILED, see report.md'})")
        code = 0 if passed else 1
    export_inputs = inputs_of(run_dir, ("safe_region.json",),
                              {"setup": _setup_digest(setup.operator, setup.experiment.release)})
    paths, exported = _step(stamps, "export", export_inputs, args.force,
                            lambda: list(export_step(setup, run_dir).paths))
    print(f"  {'exported' if exported else 'unchanged, kept the exports'} for planners: "
          f"{', '.join(str(p.relative_to(run_dir)) for p in paths)}")
    plot_inputs = inputs_of(run_dir, ("safe_region.json", "samples/manifest.json"),
                            {"points": args.points,
                             "setup": _setup_digest(setup.world, setup.experiment)})
    try:
        figures, plotted = _step(stamps, "plot", plot_inputs, args.force,
                                 lambda: plot_run(setup, run_dir, points=args.points))
        print(f"  {'figures' if plotted else 'unchanged, kept the figures'}: "
              f"{', '.join(str(p.relative_to(run_dir)) for p in figures)}")
    except SbaesError as exc:
        if "'plot' extra" not in str(exc):
            raise
        plotted = False
        print(f"  figures: skipped, {exc}")
    if not (relearned or exported or plotted):
        print(f"{setup.experiment.name}: already complete: nothing to do "
              f"(--force learns, validates, exports and plots again)")
    return code
