"""Diagnosis measured: failed releases with a known cause, each handed to ``diagnose``.

    python bench/diagnosis.py [--json] [--n 500] [--runs DIR] [--workers 2] [--seed 0]

A case starts from a release drawn uniformly inside the learned region
``all``, then moves exactly one parameter into the failing part of its limits,
the part no box of the region reaches along that parameter from the start; the
case is kept if the start succeeds and the moved release fails when simulated
(a region promises its threshold on average, so some starts fail: their
failure has no single known cause).
The moved parameter is the known cause.  Four kinds, a quarter of the cases
each:

- die_on_table, past the edge: x or y;
- die_on_inclined_table, too high on the incline: z, moved up only (a
  ``--region`` of one size holds the cases against that size's own region, with
  the object at that size, where the intersection is empty);
- pencil_into_box, tilted into the holder's wall: roll or pitch;
- die_on_cluttered_table, onto the clutter: x or y, moved onto the can's top
  from a start already level with it on the other axis.

Per case ``diagnose`` runs as the CLI runs it (default jittered trials).  Then:

- ``cause_named``: the first violated parameter it names, repaired alone as
  deep as ``diagnose`` repaired the violated parameters (a margin inside the
  box; where that fell short of the threshold, its middle, then a margin inside
  its far face: the first that reaches the threshold, else the best), makes
  the release succeed in re-simulation (one exact release, no jitter; the dump
  also records the margin's own answer, ``cause_named_at_margin``);
- ``repair_succeeds``: the suggested release succeeds at a rate >= the
  region's threshold over fresh jittered trials (``--check-trials``, another
  seed than the diagnosis used);
- ``seconds_per_diagnosis``: wall time of ``diagnose`` per case, the workers
  sharing the machine's cores (without ``--json``, stderr also gives the CPU
  time, which a machine shared with other work does not inflate).

``--json`` prints only ``{"n", "cause_named", "repair_succeeds",
"seconds_per_diagnosis"}``.  RUN DIR holds one run directory per experiment
(``sbaes run`` writes ``runs/<experiment>``); ``--run NAME=DIR`` overrides one.
``--dump FILE`` writes every case (JSON lines, as they come); ``--summarize
FILE`` prints the figures of a dump (several dumps: concatenate them).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sbaes.diagnosis.core import diagnose, estimate, label_config
from sbaes.diagnosis.repair import ALONG, ExportedRegions, repair_nearest
from sbaes.errors import InputError
from sbaes.io.experiments import load_setup
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.model.experiment import Release
from sbaes.labeller import label_states
from sbaes.model.streams import CASE_STREAM
from sbaes.stages import Run

# kind: what goes wrong, the parameters moved, which side of the start they go
# (+1: up only, 0: either), the region held against and the object's size.
KINDS = {"die_on_table": ("past the edge", ("x", "y"), 0, "all", "middle"),
         "die_on_inclined_table": ("too high on the incline", ("z",), +1, "all", "middle"),
         "pencil_into_box": ("tilted into the holder's wall", ("roll", "pitch"), 0, "all", "middle"),
         "die_on_cluttered_table": ("onto the clutter", ("x", "y"), 0, "all", "middle")}


@dataclass(frozen=True, slots=True)
class Job:
    experiment: str
    run_dir: str
    count: int
    seed: int
    index: int
    check_trials: int
    region: str = "all"          # the region the cases are held against


def _free_part(region, start: np.ndarray, j: int) -> list[tuple[float, float]]:
    """Intervals of parameter j's limits no box of ``region`` reaches from ``start``."""
    p = PARAMETERS[j]
    lo, hi = region.limits[p]
    if p not in region.dims:
        return []
    covered = []
    for box in region.boxes:
        if all(box[d][0] <= start[PARAMETERS.index(d)] <= box[d][1] for d in region.dims if d != p):
            covered.append(box[p])
    out, at = [], lo
    for a, b in sorted(covered):
        if a > at:
            out.append((at, a))
        at = max(at, b)
    if at < hi:
        out.append((at, hi))
    return [(a, b) for a, b in out if b - a > 1e-6]


def _cases(setup, region, rng, count, config, size):
    """``count`` failing releases with their known cause, as (Release, parameter)."""
    name = setup.experiment.name
    causes, side = KINDS[name][1], KINDS[name][2]
    out, idle = [], 0
    while len(out) < count:
        if idle == 25:              # a region that leaves no failing part: say so, not loop
            raise InputError(f"{name}: no failing release {KINDS[name][0]} found from 25 rounds "
                             f"of starts in the region (its boxes reach the limits)")
        want = 4 * (count - len(out)) + 8
        starts = region.sample(want, rng, PARAMETERS)
        moved, cause, kept = [], [], []
        for s in starts:
            start = s
            j = PARAMETERS.index(causes[int(rng.integers(len(causes)))])
            if name == "die_on_cluttered_table":
                can = setup.experiment.clutter[0]
                radius = setup.world.objects[can.object].geometry.radius
                other = 1 - j                                   # x <-> y
                if abs(s[other] - can.position[other]) > 0.6 * radius:
                    continue                                    # not level with the can
                s = s.copy()
                s[j] = can.position[j] + rng.uniform(-0.6, 0.6) * radius
                if region.contains(s[None], PARAMETERS)[0]:
                    continue                                    # the region says it is safe
            else:
                parts = _free_part(region, s, j)
                if side > 0:                                    # only above the start
                    parts = [(max(a, s[j]), b) for a, b in parts if b > s[j]]
                if not parts:
                    continue
                widths = np.array([b - a for a, b in parts])
                a, b = parts[int(rng.choice(len(parts), p=widths / widths.sum()))]
                s = s.copy()
                s[j] = rng.uniform(a, b)
            moved.append(s)
            cause.append(PARAMETERS[j])
            kept.append(start)
        found = len(out)
        if moved:
            # The moved parameter is the known cause only if the start succeeds (a
            # region promises its threshold, not every release) and the moved one fails.
            labels = label_states(config, size, np.array(kept + moved)).labels
            ok, failed = labels[:len(kept)] == 1, labels[len(kept):] == -1
            out += [(Release(*m), c) for m, c, a, b in zip(moved, cause, ok, failed) if a and b]
        idle = 0 if len(out) > found else idle + 1
    return out[:count]


def _repair_alone(d, region, params: Release, parameter: str, depth: str) -> Release:
    """The release (the frame's parameters) with only ``parameter`` moved into its
    violated interval, as ``diagnose`` moves it to ``depth`` (one of ``ALONG``)."""
    v = next(v for v in d.region.violations if v.parameter == parameter)
    alone = dataclasses.replace(d.region, violations=(v,))
    return repair_nearest(region, params, alone, depth)[0]


def _depth(d) -> str:
    """How deep ``diagnose`` moved the violated parameters: the first of its repairs
    along them that reaches the threshold, else the best of them."""
    along = [s for s in d.suggestions if s.kind in ALONG]
    good = [s for s in along if s.estimate.rate >= d.threshold]
    return (good[0] if good else max(along, key=lambda s: s.estimate.rate)).kind


def run_job(job: Job) -> list[dict]:
    run = Run(load_setup(job.experiment), job.run_dir, writable=False)
    setup, run_dir = run.setup, run.dir
    file = ExportedRegions.load(run)
    config = label_config(run)
    rng = np.random.default_rng(np.random.SeedSequence(job.seed, spawn_key=(CASE_STREAM, job.index)))
    threshold = file.threshold
    exp = setup.experiment
    region_name = job.region
    size = region_name if region_name in SIZES else KINDS[job.experiment][4]
    if file.regions[region_name].is_empty():
        raise InputError(f"{run_dir / 'safe_region.json'}: region {region_name} is empty; "
                         f"pass --region {job.experiment}=small|middle|large")
    frame = run.frame
    geometry = setup.world.geometry(exp.object, size)
    records = []
    cases = _cases(setup, file.regions[region_name], rng, job.count, config, size)
    for k, (params, cause) in enumerate(cases):
        # diagnose takes what a robot reports: the world pose (the region speaks the frame's)
        release = Release(*frame.to_world(np.array([params.as_tuple()]), geometry)[0])
        t0, c0 = time.perf_counter(), time.process_time()
        d = diagnose(run, release, size, region_name=region_name, seed=job.seed + k)
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
        named = d.region.violations[0].parameter if d.region and d.region.violations else None
        depth, cause_ok, margin_ok = None, False, False
        if named is not None:
            region = file.regions[region_name]
            depth = _depth(d)
            tries = [_repair_alone(d, region, params, named, k) for k in dict.fromkeys(
                ("nearest", depth))]
            labels = label_states(config, size, np.array([t.as_tuple() for t in tries])).labels
            margin_ok, cause_ok = bool(labels[0] == 1), bool(labels[-1] == 1)
        s = d.suggestion
        repair_ok = False
        if s is not None:
            check = estimate(config, size, s.release, job.check_trials,
                             np.random.default_rng([job.seed, job.index, k, 1]))
            repair_ok = check.rate >= threshold
        records.append({"experiment": job.experiment, "region": region_name, "size": size,
                        "cause": cause, "named": named,
                        "cause_named": cause_ok, "cause_named_at_margin": margin_ok,
                        "depth": depth, "chosen": None if s is None else s.kind,
                        "repair_succeeds": repair_ok,
                        "seconds": seconds, "cpu_seconds": cpu, "release": release.as_dict(),
                        "suggestion": None if s is None else s.release.as_dict()})
    return records


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=500, help="cases (a quarter per experiment)")
    parser.add_argument("--runs", default="runs", help="folder with one run directory per experiment")
    parser.add_argument("--run", action="append", default=[], metavar="NAME=DIR")
    parser.add_argument("--region", action="append", default=[], metavar="NAME=REGION",
                        help="hold NAME's cases against REGION (a size: that size's own "
                             "region, with the object at that size) instead of 'all'")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--check-trials", type=int, default=200)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--experiments", nargs="+", choices=list(KINDS), default=list(KINDS),
                        help="only these kinds of case (default: all four)")
    parser.add_argument("--dump", help="write every case's record to this file (JSON lines)")
    parser.add_argument("--summarize", metavar="DUMP",
                        help="print the figures of the cases a --dump file holds, and stop")
    args = parser.parse_args()
    if args.summarize:
        lines = Path(args.summarize).read_text(encoding="utf-8").splitlines()
        return _report([json.loads(line) for line in lines if line.strip()], args.json)
    if args.n < len(args.experiments):
        parser.error(f"--n must be >= {len(args.experiments)}")
    dirs = {name: Path(args.runs) / name for name in args.experiments}
    for item in args.run:
        name, sep, path = item.partition("=")
        if not sep or name not in dirs:
            parser.error(f"--run expects NAME=DIR with NAME one of {', '.join(KINDS)}")
        dirs[name] = Path(path)
    for name, d in dirs.items():
        if not (d / "safe_region.json").is_file():
            print(f"error: {d}: no safe_region.json; make it with 'sbaes run {name} --samples "
                  f"10000 --out {d}'", file=sys.stderr)
            return 2
    regions = {name: KINDS[name][3] for name in dirs}
    for item in args.region:
        name, sep, region = item.partition("=")
        if not sep or name not in dirs or region not in ("all", *SIZES):
            parser.error(f"--region expects NAME=REGION with NAME one of {', '.join(dirs)} "
                         f"and REGION one of all, {', '.join(SIZES)}")
        regions[name] = region
    per = [args.n // len(dirs) + (i < args.n % len(dirs)) for i in range(len(dirs))]
    jobs, index = [], 0
    for (name, d), count in zip(dirs.items(), per):
        for start in range(0, count, 5):
            jobs.append(Job(name, str(d), min(5, count - start), args.seed, index,
                            args.check_trials, regions[name]))
            index += 1
    # Interleaved, so that a run stopped early has measured every kind.
    first = {}
    for j in jobs:
        first.setdefault(j.experiment, j.index)
    jobs.sort(key=lambda j: (j.index - first[j.experiment], list(dirs).index(j.experiment)))
    from sbaes.sampling.executors import make_executor
    records = []
    dump = open(args.dump, "w", encoding="utf-8") if args.dump else None
    try:
        with make_executor("local", args.workers) as pool:
            for _, out in pool.map_unordered(run_job, jobs):
                records += out
                if dump:                      # one line per case, as they come
                    dump.writelines(json.dumps(r) + "\n" for r in out)
                    dump.flush()
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if dump:
        dump.close()
    return _report(records, args.json)


def _report(records: list[dict], as_json: bool) -> int:
    n = len(records)
    if not n:
        print("error: no cases", file=sys.stderr)
        return 2
    result = {"n": n,
              "cause_named": sum(r["cause_named"] for r in records) / n,
              "repair_succeeds": sum(r["repair_succeeds"] for r in records) / n,
              "seconds_per_diagnosis": sum(r["seconds"] for r in records) / n}
    if not as_json:
        by = {}
        for r in records:
            e = by.setdefault(r["experiment"], {"n": 0, "cause_named": 0,
                                                "cause_named_at_margin": 0, "depth": {},
                                                "chosen": {}, "repair_succeeds": 0,
                                                "named_is_injected": 0})
            e["n"] += 1
            e["cause_named"] += r["cause_named"]
            e["cause_named_at_margin"] += r.get("cause_named_at_margin", r["cause_named"])
            for key in ("depth", "chosen"):
                value = str(r.get(key))
                e[key][value] = e[key].get(value, 0) + 1
            e["repair_succeeds"] += r["repair_succeeds"]
            e["named_is_injected"] += r["named"] == r["cause"]
        print(json.dumps(by, indent=2), file=sys.stderr)
        print(f"cpu seconds per diagnosis: {sum(r['cpu_seconds'] for r in records) / n:.3f} "
              f"(wall {result['seconds_per_diagnosis']:.3f} on a machine shared with other work)",
              file=sys.stderr)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
