"""The ``transfer`` verb: a run's region validated on another object of the same shape."""
from __future__ import annotations

import argparse
import json

from sbaes.cli.args import (json_option, open_run, positive_int, run_option, seed, simulation,
                            verb, workers_option)


def _transfer_args(parser: argparse.ArgumentParser) -> None:
    simulation(parser)
    parser.add_argument("--object", required=True, metavar="NAME",
                        help="another object of domain/objects.yaml with the same shape "
                             "(or a mesh object)")
    run_option(parser)
    parser.add_argument("--samples", type=positive_int, default=2000, metavar="N",
                        help="fresh releases inside the region per size of the object (default 2000)")
    parser.add_argument("--seed", type=seed, default=0, help="seed of the releases (default 0)")
    workers_option(parser)
    json_option(parser, "the result")


@verb("transfer", "validate a run's safe region on another object of the same shape",
      _transfer_args)
def _transfer(args: argparse.Namespace) -> int:
    from sbaes.stages.transfer import transfer, transfer_text

    result = transfer(open_run(args, create=False), args.object, n=args.samples, seed=args.seed,
                      workers=args.workers)
    print(json.dumps(result.to_json(), indent=2) if args.json else transfer_text(result))
    return 0 if result.holds else 1
