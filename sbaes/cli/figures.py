"""The ``plot`` verb: figures of a run."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from sbaes.cli.args import json_option, open_run, positive_int, run_option, simulation, verb
from sbaes.errors import SbaesError


NO_PLOT = "figures need matplotlib, the 'plot' extra: pip install 'sbaes[plot]'"


def plotter():
    """``(sbaes.figures.plot_run, "")``, or ``(None, why)`` when the ``plot`` extra is missing."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return None, NO_PLOT
    from sbaes.figures import plot_run
    return plot_run, ""


def _plot_args(parser: argparse.ArgumentParser) -> None:
    simulation(parser)
    run_option(parser)
    parser.add_argument("--figures", metavar="DIR", help="where the PNGs go (default RUN/figures/)")
    parser.add_argument("--points", type=positive_int, default=20000, metavar="N",
                        help="training samples drawn behind each panel (default 20000)")
    json_option(parser, "the written paths")


@verb("plot", "draw the safe regions over the training samples, and the scene", _plot_args)
def _plot(args: argparse.Namespace) -> int:
    plot, no_plot = plotter()
    if plot is None:
        raise SbaesError(no_plot)
    run = open_run(args, create=False)
    paths = plot(run, Path(args.figures) if args.figures else None, points=args.points)
    if args.json:
        print(json.dumps([str(p) for p in paths]))
    else:
        print(f"{run.name}: {len(paths)} figures")
        for p in paths:
            print(f"  {p}")
    return 0
