"""``make demo``: the whole pipeline on a small default, then where the results are."""
from __future__ import annotations

import sys

from sbaes.cli import main

EXPERIMENTS = ("die_on_table", "die_on_inclined_table", "pencil_into_box")
DEMO_SAMPLES = "20000"


def run() -> int:
    for name in EXPERIMENTS:
        code = main(["describe", name])
        if code:
            return code
    print(f"\nThe whole pipeline on die_on_table, {DEMO_SAMPLES} releases per size:")
    code = main(["run", "die_on_table", "--samples", DEMO_SAMPLES, "--seed", "3"])
    print("\nResults: runs/die_on_table/ (safe_region.json, report.md, safe_region.lp, pddl/, "
          "figures/, samples/); descriptions: runs/<experiment>/description.lp")
    return code


if __name__ == "__main__":
    sys.exit(run())
