"""The ``plot`` verb: figures of a run."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from sbaes.cli.args import json_option, positive_int, run_option, simulation, verb


def _plot_args(parser: argparse.ArgumentParser) -> None:
    simulation(parser)
    run_option(parser)
    parser.add_argument("--figures", metavar="DIR", help="where the PNGs go (default RUN/figures/)")
    parser.add_argument("--points", type=positive_int, default=20000, metavar="N",
                        help="training samples drawn behind each panel (default 20000)")
    json_option(parser, "the written paths")


@verb("plot", "draw the safe regions over the training samples, and the scene", _plot_args)
def _plot(args: argparse.Namespace) -> int:
    from sbaes.figures import plot_run
    from sbaes.io.experiments import load_setup
    from sbaes.stages import run_dir_for

    setup = load_setup(args.simulation)
    run_dir = run_dir_for(setup, args.run)
    paths = plot_run(setup, run_dir, Path(args.figures) if args.figures else None,
                     points=args.points)
    if args.json:
        print(json.dumps([str(p) for p in paths]))
    else:
        print(f"{setup.experiment.name}: {len(paths)} figures")
        for p in paths:
            print(f"  {p}")
    return 0
