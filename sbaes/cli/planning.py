"""The ``export`` verb: the learned safe region as ASP facts and PDDL for planners."""
from __future__ import annotations

import argparse
import sys

from sbaes.cli.args import run_option, simulation, verb


def _export_args(parser: argparse.ArgumentParser) -> None:
    simulation(parser)
    run_option(parser)


@verb("export", "write ASP facts and PDDL for planners", _export_args)
def _export(args: argparse.Namespace) -> int:
    from sbaes.io.experiments import load_setup
    from sbaes.stages import export_step, run_dir_for

    setup = load_setup(args.simulation)
    result = export_step(setup, run_dir_for(setup, args.run))
    if not result.passed:
        print("sbaes: warning: the safe region failed validation; exported anyway, marked "
              "in every file's header", file=sys.stderr)
    for path in result.paths:
        print(path)
    return 0
