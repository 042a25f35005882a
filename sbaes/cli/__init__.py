"""The ``sbaes`` command: thin verbs over the library; no logic lives here.

Each verb module registers its verbs in :data:`sbaes.cli.args.VERBS`;
:func:`main` parses, dispatches and turns an :class:`SbaesError` into one
line on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import sys
from typing import Sequence

from sbaes import __version__
from sbaes.cli import diagnosis, figures, pipeline, planning, transfer, witness  # noqa: F401  (register the verbs)
from sbaes.cli.args import VERBS
from sbaes.errors import SbaesError

ORDER = ("run", "describe", "limits", "label", "learn", "validate", "export", "predict", "diagnose",
         "plot", "transfer")


class Parser(argparse.ArgumentParser):
    """Mistakes in the arguments: one line and exit status 2; the usage only on --help."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="sbaes", description="Learn safe releasing regions from an example simulation.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for name in sorted(VERBS, key=lambda n: ORDER.index(n) if n in ORDER else len(ORDER)):
        help_, arguments, handler = VERBS[name]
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
    except OSError as exc:  # the file system refused: a full disk, a read-only or missing folder
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"sbaes: error: {where}{exc.strerror or exc}; completed work is kept",
              file=sys.stderr)
        return 2
    except MemoryError:
        print("sbaes: error: out of memory; completed work is kept", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sbaes: interrupted; completed work is kept", file=sys.stderr)
        return 130
