"""``make demo``: the whole pipeline on a small default, then where the results are and how
to go on (the seed is the default one, so the commands of the docs extend this run)."""
from __future__ import annotations

import sys
from pathlib import Path

from sbaes.cli import main

EXPERIMENTS = ("die_on_table", "die_on_inclined_table", "pencil_into_box")
DEMO_SAMPLES = "20000"


def command() -> str:
    """How to call ``sbaes`` from here: the console script next to this interpreter."""
    script = Path(sys.executable).parent / "sbaes"
    try:
        return str(script.relative_to(Path.cwd())) if script.exists() else "sbaes"
    except ValueError:
        return str(script)


def run(argv: list[str] | None = None) -> int:
    """``argv``: the samples per size, then further options of ``run`` (the tests pass fewer)."""
    samples, *extra = argv or [DEMO_SAMPLES]
    for name in EXPERIMENTS:
        code = main(["describe", name])
        if code:
            return code
    print(f"\nThe whole pipeline on die_on_table, {samples} releases per size:")
    code = main(["run", "die_on_table", "--samples", samples, *extra])
    sbaes = command()
    print("\nResults: runs/die_on_table/ (safe_region.json, report.md, safe_region.lp, pddl/, "
          "figures/, samples/); descriptions: runs/<experiment>/description.lp")
    print(f"The command is {sbaes} (or activate the environment, "
          f". {Path(sys.executable).parent}/activate, and type sbaes). Next, e.g.:\n"
          f"  {sbaes} predict die_on_table --release x=0,y=0,z=0.8\n"
          f"  {sbaes} run die_on_table --samples 60000     # grows this run to 60000 per size")
    return code


if __name__ == "__main__":
    sys.exit(run(sys.argv[1:]))
