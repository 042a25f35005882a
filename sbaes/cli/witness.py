"""The ``validate`` verb: a learned region judged by a second physics engine (the witness)."""
from __future__ import annotations

import argparse
import json
import sys

from sbaes.cli.args import json_option, positive_int, seed, verb, workers_option
from sbaes.model.constants import REGION_NAMES


def _validate_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", metavar="RUN",
                        help="a run directory (or its safe_region.json) that 'sbaes learn' wrote")
    parser.add_argument("--engine", choices=("mujoco",), required=True,
                        help="the witness engine (needs the mujoco extra: pip install "
                             "'sbaes[mujoco]')")
    parser.add_argument("--samples", type=positive_int, default=400, metavar="N",
                        help="fresh releases drawn inside the region per size (default 400)")
    parser.add_argument("--seed", type=seed, default=0, help="seed of the draws (default 0)")
    parser.add_argument("--region", choices=REGION_NAMES, default="all",
                        help="which region to judge (default all: the intersection planners "
                             "get, at every size of the scene block)")
    workers_option(parser)
    json_option(parser, "the verdict")


@verb("validate", "judge a learned region in a second physics engine: is it physics, or an "
                  "artefact of Bullet?", _validate_args)
def _validate(args: argparse.Namespace) -> int:
    from sbaes.stages.witness import witness_validate
    from sbaes.witness import require_mujoco

    require_mujoco()

    result = witness_validate(args.run, engine=args.engine, samples=args.samples,
                              seed=args.seed, region=args.region, workers=args.workers)
    if args.json:
        print(json.dumps(result.to_json()))
        return result.exit_code
    doc = result.document
    print(f"{doc.experiment}: region '{result.region}' in {result.engine}: {result.verdict}")
    for size, r in result.by_size.items():
        bullet = result.bullet.get(size)
        rate = "n/a" if not r.n else f"{r.success_rate:.3f}"
        print(f"  {size:<7} {rate} (Wilson 95% [{r.wilson95[0]:.3f}, {r.wilson95[1]:.3f}]) over "
              f"{r.n} releases, threshold {r.threshold}: {'passed' if r.passed else 'FAILED'}"
              f"; Bullet {'n/a' if bullet is None else 'passed' if bullet else 'FAILED'}")
    for note in result.notes:
        print(f"  note: {note}")
    shown = result.path if result.report_path is None else f"{result.path} and {result.report_path}"
    print(f"  written to {shown}")
    if result.verdict == "engine-fragile":
        print(f"sbaes: the region is ENGINE-FRAGILE: it passed in Bullet but fails in "
              f"{result.engine} at {', '.join(result.fragile_sizes)}", file=sys.stderr)
    elif result.verdict == "failed":
        print("sbaes: the region failed its own validation in Bullet", file=sys.stderr)
    return result.exit_code
