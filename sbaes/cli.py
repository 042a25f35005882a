"""The ``sbaes`` command: thin verbs over the library; no logic lives here."""
from __future__ import annotations

import argparse
import json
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


def _run_dir(args: argparse.Namespace, experiment: str, attr: str = "out") -> Path:
    value = getattr(args, attr, None)
    return Path(value) if value else Path("runs") / experiment


def _describe_args(parser: argparse.ArgumentParser) -> None:
    _simulation(parser)
    parser.add_argument("--json", action="store_true", help="print the description as JSON")
    parser.add_argument("--out", metavar="DIR", help="run directory (default runs/<experiment>/)")


@verb("describe", "run the example simulation and print its start and end sentences", _describe_args)
def _describe(args: argparse.Namespace) -> int:
    from sbaes.describe import describe, write_description
    from sbaes.io.experiments import load_setup

    setup = load_setup(args.simulation)
    description = describe(setup)
    path = write_description(description, _run_dir(args, setup.experiment.name))
    if args.json:
        print(json.dumps(description.to_json()))
    else:
        tr = description.trajectory
        print(f"{description.experiment}: example release {tr.status} after {tr.settle_time:.2f} s")
        print("  start: " + ", ".join(description.start))
        print("  end:   " + ", ".join(description.end))
        print(f"  written to {path}")
    return 0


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


if __name__ == "__main__":
    sys.exit(main())
