"""The ``export`` verb: the learned safe region as ASP facts and PDDL for planners."""
from __future__ import annotations

import argparse
import sys

from sbaes.cli.args import open_run, run_option, simulation, verb


def _export_args(parser: argparse.ArgumentParser) -> None:
    simulation(parser)
    run_option(parser)


@verb("export", "write ASP facts and PDDL for planners", _export_args)
def _export(args: argparse.Namespace) -> int:
    from sbaes.stages import export_step

    result = export_step(open_run(args, create=False))
    if not result.passed:
        print("sbaes: warning: the safe region failed validation; exported anyway, marked "
              "in every file's header", file=sys.stderr)
    for path in result.paths:
        print(path)
    return 0
