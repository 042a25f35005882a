"""The ``export`` verb: the learned safe region as ASP facts and PDDL for planners."""
from __future__ import annotations

import argparse
import sys

from sbaes.cli import _simulation, verb


def _export_args(parser: argparse.ArgumentParser) -> None:
    _simulation(parser)
    parser.add_argument("--run", metavar="DIR", help="run directory (default runs/<experiment>/)")


@verb("export", "write ASP facts and PDDL for planners", _export_args)
def _export(args: argparse.Namespace) -> int:
    from sbaes.export import export_run
    from sbaes.io.experiments import load_setup
    from sbaes.pipeline import run_dir_for

    setup = load_setup(args.simulation)
    result = export_run(setup, run_dir_for(setup, args.run))
    if not result.passed:
        print("sbaes: warning: the safe region failed validation; exported anyway, marked "
              "in every file's header", file=sys.stderr)
    for path in result.paths:
        print(path)
    return 0
