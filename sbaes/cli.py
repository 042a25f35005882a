"""The ``sbaes`` command: thin verbs over the library; no logic lives here."""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Callable, Sequence

from sbaes.errors import SbaesError

Handler = Callable[[argparse.Namespace], int]
_VERBS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], Handler]] = {}


def verb(name: str, help_: str, arguments: Callable[[argparse.ArgumentParser], None]):
    def register(handler: Handler) -> Handler:
        _VERBS[name] = (help_, arguments, handler)
        return handler
    return register


def _simulation(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("simulation", metavar="SIMULATION",
                        help="a file in simulations/ or its bare name, e.g. die_on_table")


def _out(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", metavar="DIR", help="run directory (default runs/<experiment>/)")


def _printing(what: str) -> Callable[[argparse.ArgumentParser], None]:
    """Arguments of a verb that prints ``what`` (as JSON with --json) and writes a run dir."""
    def arguments(parser: argparse.ArgumentParser) -> None:
        _simulation(parser)
        parser.add_argument("--json", action="store_true", help=f"print {what} as JSON")
        _out(parser)
    return arguments


_describe_args = _printing("the description")


@verb("describe", "run the example simulation and print its start and end sentences", _describe_args)
def _describe(args: argparse.Namespace) -> int:
    from sbaes.describe import describe, write_description
    from sbaes.io.experiments import load_setup
    from sbaes.pipeline import run_dir_for

    setup = load_setup(args.simulation)
    description = describe(setup)
    path = write_description(description, run_dir_for(setup, args.out))
    if args.json:
        print(json.dumps(description.to_json()))
    else:
        tr = description.trajectory
        print(f"{description.experiment}: example release {tr.status} after {tr.settle_time:.2f} s")
        print("  start: " + ", ".join(description.start))
        print("  end:   " + ", ".join(description.end))
        print(f"  written to {path}")
    return 0


_limits_args = _printing("the limits (SI units)")


@verb("limits", "derive the limits of the releasing state per size category", _limits_args)
def _limits(args: argparse.Namespace) -> int:
    from sbaes.io.experiments import load_setup
    from sbaes.pipeline import ensure_description, limits_step, postcondition, run_dir_for

    setup = load_setup(args.simulation)
    run_dir = run_dir_for(setup, args.out)
    limits = limits_step(setup, run_dir)
    if args.json:
        print(json.dumps({size: {p: list(v) for p, v in per.items()} for size, per in limits.items()}))
        return 0
    post = postcondition(setup, ensure_description(setup, run_dir))
    print(f"{setup.experiment.name}: limits of the releasing state (m, rad)")
    for size, per in limits.items():
        print(f"  {size:<6} " + "  ".join(f"{p} [{lo:.4g}, {hi:.4g}]" for p, (lo, hi) in per.items()))
    print("  success requires: " + ", ".join(post.required)
          + ("; and not " + ", ".join(post.forbidden) if post.forbidden else ""))
    print(f"  written to {run_dir / 'limits.json'}")
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {value}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a seed >= 0, got {value}")
    return value


def _label_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--samples", type=_positive_int, required=True, metavar="N",
                        help="releases per size category (with --strategy adaptive: the whole "
                             "simulation budget per size, every round included)")
    parser.add_argument("--strategy", choices=("uniform", "adaptive"), default="uniform",
                        help="'uniform': the paper's uniform releases, learnt by FIND-HIST (default); "
                             "'adaptive': rounds concentrated where the answer is undecided, "
                             "certified cell by cell (docs/learning.md)")
    parser.add_argument("--seed", type=_seed, default=0, help="the run's seed (default 0)")
    parser.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1,
                        help="worker processes (default: one per core)")
    parser.add_argument("--executor", choices=("local", "ray"), default="local")
    parser.add_argument("--address", help="address of a running Ray cluster (with --executor ray)")
    _out(parser)


def _label_args(parser: argparse.ArgumentParser) -> None:
    _simulation(parser)
    _label_options(parser)
    parser.add_argument("--threshold", type=_threshold, default=0.9,
                        help="with --strategy adaptive: the success probability the rounds "
                             "certify (default 0.9); learn with the same")


def _label_into(setup, run_dir: Path, args: argparse.Namespace) -> None:
    """Label with the command line's options and print the summary line."""
    from sbaes.pipeline import label_step

    from sbaes.learn.adaptive import AdaptiveOptions

    summary = label_step(setup, run_dir, samples=args.samples, seed=args.seed,
                         workers=args.workers, executor=args.executor, address=args.address,
                         strategy=args.strategy, adaptive=AdaptiveOptions(threshold=args.threshold))
    print(summary.line())


@verb("label", "simulate random releases and label them by the postconditions", _label_args)
def _label(args: argparse.Namespace) -> int:
    from sbaes.io.experiments import load_setup
    from sbaes.pipeline import run_dir_for

    setup = load_setup(args.simulation)
    run_dir = run_dir_for(setup, args.out)
    _label_into(setup, run_dir, args)
    print(f"samples in {run_dir / 'samples'}")
    return 0


def _threshold(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {text!r}") from None
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {value:g}")
    return value


def _learn_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--threshold", type=_threshold, default=0.9,
                        help="desired success probability inside the region (default 0.9)")
    parser.add_argument("--certified", action="store_true",
                        help="a cell is safe only if the Wilson 95%% lower bound of its success "
                             "rate exceeds the threshold")
    parser.add_argument("--grid", choices=("relevant", "paper"), default="relevant",
                        help="bins per dimension: 'paper' from all six parameters, 'relevant' "
                             "from those with a non-zero weight (default)")
    parser.add_argument("--validation-samples", type=_positive_int, default=2000, metavar="N",
                        help="fresh releases simulated inside each region and size (default 2000)")


def _learn_args(parser: argparse.ArgumentParser) -> None:
    _simulation(parser)
    parser.add_argument("--run", metavar="DIR", help="run directory (default runs/<experiment>/)")
    parser.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1)
    parser.add_argument("--seed", type=_seed, default=0, help="seed of the validation draws")
    _learn_options(parser)


def _learn_report(result, run_dir: Path) -> int:
    doc = result.document
    print(f"{doc['experiment']}: safe region over ({', '.join(doc['regions']['all']['dims'])}), "
          f"{len(doc['regions']['all']['boxes'])} boxes, {doc['coverage']['all']:.1%} of the limits")
    v = doc["validation"]["all"]
    print(f"  validation inside the intersection: {v['success_rate']:.3f} "
          f"(Wilson 95% [{v['wilson95'][0]:.3f}, {v['wilson95'][1]:.3f}]) over {v['n']} releases "
          f"at {len(v['by_size'])} sizes: {'passed' if result.passed else 'FAILED'}")
    print(f"  written to {result.path} and {result.report_path}")
    if not result.passed:
        failing = [n for n, v in doc["validation"].items() if not v["passed"]]
        print(f"sbaes: regions failed validation: {', '.join(failing)}; see {result.report_path}",
              file=sys.stderr)
    return 0 if result.passed else 1


def _options(args: argparse.Namespace):
    from sbaes.pipeline import LearnOptions
    return LearnOptions(threshold=args.threshold, certified=args.certified, grid=args.grid,
                        validation_samples=args.validation_samples, seed=args.seed,
                        workers=args.workers, executor=getattr(args, "executor", "local"),
                        address=getattr(args, "address", None))


@verb("learn", "learn the safe region from the labelled samples (WEIGHT-INDEXES + FIND-HIST)",
      _learn_args)
def _learn(args: argparse.Namespace) -> int:
    from sbaes.io.experiments import load_setup
    from sbaes.pipeline import learn_step, run_dir_for

    setup = load_setup(args.simulation)
    run_dir = run_dir_for(setup, args.run)
    return _learn_report(learn_step(setup, run_dir, _options(args)), run_dir)


def _run_args(parser: argparse.ArgumentParser) -> None:
    _simulation(parser)
    _label_options(parser)
    _learn_options(parser)


@verb("run", "describe, limits, label, learn and export in one go, resuming what exists", _run_args)
def _run(args: argparse.Namespace) -> int:
    from sbaes.io.experiments import load_setup
    from sbaes.pipeline import ensure_description, learn_step, run_dir_for

    setup = load_setup(args.simulation)
    run_dir = run_dir_for(setup, args.out)
    description = ensure_description(setup, run_dir)
    print(f"{setup.experiment.name}: example ends in " + ", ".join(description.end))
    _label_into(setup, run_dir, args)
    code = _learn_report(learn_step(setup, run_dir, _options(args)), run_dir)
    from sbaes.export import export_all
    from sbaes.plot import plot_run
    paths = export_all(setup, run_dir)
    print(f"  exported for planners: {', '.join(str(p.relative_to(run_dir)) for p in paths)}")
    figures = plot_run(setup, run_dir)
    print(f"  figures: {', '.join(str(p.relative_to(run_dir)) for p in figures)}")
    return code


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sbaes", description="Learn safe releasing regions from an example simulation.")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for name, (help_, arguments, handler) in _VERBS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        arguments(p)
        p.set_defaults(handler=handler)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except SbaesError as exc:
        print(f"sbaes: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sbaes: interrupted; completed work is kept", file=sys.stderr)
        return 130

from sbaes import cli_diagnose  # noqa: E402,F401  (registers diagnose, predict, plot)
from sbaes import cli_export  # noqa: E402,F401  (registers the export verb)


if __name__ == "__main__":
    sys.exit(main())
