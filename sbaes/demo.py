"""``make demo``: the pipeline on small defaults, printing where the results are."""
from __future__ import annotations

import sys

from sbaes.cli import main

EXPERIMENTS = ("die_on_table", "die_on_inclined_table", "pencil_into_box")


def run() -> int:
    for name in EXPERIMENTS:
        code = main(["describe", name])
        if code:
            return code
    print("Descriptions written under runs/<experiment>/description.lp")
    return 0


if __name__ == "__main__":
    sys.exit(run())
