"""Bullet against the MuJoCo witness: per-release agreement, regions judged, the mapping's sensitivity.

For each experiment (die_on_table, pencil_into_box, can_on_table, die_on_inclined_table)
and its reference run (``--runs DIR/<experiment>``, made when missing with ``sbaes run <exp> --samples N --seed 3
--validation-samples 400``: the die 1000 uniform releases per size, the others 3000 with
``--strategy adaptive``):

* over the limits, per size category, releases drawn uniformly in the size's limits are
  labelled by Bullet (sbaes's engine, one cell), by Bullet at half its time step, and by
  the witness (``sbaes.witness``, from the run's scene block alone): the per-release
  agreement of witness and Bullet beside Bullet's agreement with itself at the finer step,
  and each one's success rate;
* inside the reference region (``all``), at every size of the scene block, the witness's
  success rate and Wilson 95 % interval against the threshold, beside Bullet's recorded
  validation (``sbaes validate --engine mujoco`` on the run does the same);
* the mapping's sensitivity: restitution target x0.5 / x1.5, rolling and spinning friction
  x0.5 / x2, the witness's step halved; each variant's agreement over the limits and its
  success inside the region (pooled over the sizes).

Run: python bench/engines.py [--runs DIR] [--limits N] [--region N] [--variant N]
     [--workers W] [--json] [--experiments a,b]
With --json the JSON document is the only thing on stdout (the table goes to stderr).
Results: docs/witness.md, "Agreement, measured".
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from sbaes.io.safe_region import load_safe_region  # noqa: E402
from sbaes.learn.validation import from_counts  # noqa: E402
from sbaes.model.constants import PARAMETERS, SIZES  # noqa: E402
from sbaes.sampling.executors import LocalExecutor  # noqa: E402
from sbaes.sampling.sampler import chunk_rng, sample_uniform  # noqa: E402
from sbaes.witness.mapping import Options, sensitivity_variants  # noqa: E402

EXPERIMENTS = ("die_on_table", "pencil_into_box", "can_on_table", "die_on_inclined_table")
# The small reference runs: the die's uniform run of 1000 per size already passes; the
# others need the adaptive rounds to find a region from a few thousand releases.
ADAPTIVE = {"pencil_into_box", "can_on_table", "die_on_inclined_table"}
REFERENCE_SAMPLES = {"die_on_table": 1000, "pencil_into_box": 3000, "can_on_table": 3000,
                     "die_on_inclined_table": 3000}
SEED = 11                     # the bench's draws (not a run's stream)
CHUNK = 10_000                 # one job per measurement: each calibrates its pairs once


@dataclass(frozen=True, slots=True)
class Job:
    experiment: str
    run_dir: str
    engine: str               # "witness", "bullet", "bullet-fine"
    size: str
    states: np.ndarray
    options: Options = Options()
    tag: str = ""             # which measurement (limits, region, variant name)
    start: int = 0


def simulate(job: Job) -> np.ndarray:
    if job.engine == "witness":
        from sbaes.witness.block import read_scene
        from sbaes.witness.engine import WitnessEngine
        path = os.path.join(job.run_dir, "safe_region.json")
        doc = load_safe_region(path)
        return WitnessEngine(read_scene(doc.scene, Path(path)), job.size, job.options).run(job.states).labels
    from sbaes.labeller import LabelConfig, label_states
    from sbaes.sim.engine import EngineSettings
    from sbaes.stages import Run
    run = Run.open(job.experiment, job.run_dir, writable=False, create=False)
    settings = EngineSettings(cells=1)
    if job.engine == "bullet-fine":
        geometry = run.world.geometry(run.experiment.object, job.size)
        settings = EngineSettings(cells=1, time_step=run.world.physics.time_step(geometry) / 2)
    config = LabelConfig(str(run.experiment.source), run.end_atoms, settings)
    return label_states(config, job.size, job.states).labels


def reference_run(runs: str, experiment: str) -> str:
    path = os.path.join(runs, experiment)
    if not os.path.exists(os.path.join(path, "safe_region.json")):
        from sbaes.cli import main
        args = ["run", experiment, "--samples", str(REFERENCE_SAMPLES[experiment]), "--seed", "3",
                "--workers", "2", "--validation-samples", "400", "--run", path]
        if experiment in ADAPTIVE:
            args += ["--strategy", "adaptive"]
        print(f"making the reference run: sbaes {' '.join(args)}", file=sys.stderr)
        main(args)
    return path


def _chunks(experiment, run_dir, engine, size, states, options=Options(), tag=""):
    return [Job(experiment, run_dir, engine, size, states[i:i + CHUNK], options, tag, i)
            for i in range(0, len(states), CHUNK)]


def measure(experiment: str, run_dir: str, n_limits: int, n_region: int, n_variant: int,
            executor) -> dict:
    doc = load_safe_region(os.path.join(run_dir, "safe_region.json"))
    region = doc.regions["all"]
    from sbaes.witness.block import read_scene
    block_sizes = read_scene(doc.scene, Path(run_dir) / "safe_region.json").sizes
    limit_states = {s: sample_uniform(doc.region_limits(s), n_limits, chunk_rng(SEED, k, 0))
                    for k, s in enumerate(SIZES)}
    region_states = {s: region.sample(n_region, np.random.default_rng([SEED, 1, k]), PARAMETERS)
                     for k, s in enumerate(block_sizes)} if not region.is_empty() else {}
    variants = sensitivity_variants()
    jobs = []
    for s, states in limit_states.items():
        for engine in ("bullet", "bullet-fine", "witness"):
            jobs += _chunks(experiment, run_dir, engine, s, states, tag="limits")
        for name, opts in variants.items():
            jobs += _chunks(experiment, run_dir, "witness", s, states[:n_variant], opts, f"limits:{name}")
    for s, states in region_states.items():
        jobs += _chunks(experiment, run_dir, "witness", s, states, tag="region")
        for name, opts in variants.items():
            jobs += _chunks(experiment, run_dir, "witness", s, states[:n_variant], opts, f"region:{name}")
    pieces: dict[tuple[str, str, str], list] = {}
    for job, out in executor.map_unordered(simulate, jobs):
        pieces.setdefault((job.tag, job.engine, job.size), []).append((job.start, out))
    labels = {key: np.concatenate([out for _, out in sorted(parts, key=lambda p: p[0])])
              for key, parts in pieces.items()}
    from sbaes.witness.engine import WitnessEngine
    spec = read_scene(doc.scene, Path(run_dir) / "safe_region.json")
    result = {"experiment": experiment, "run": run_dir, "threshold": doc.threshold,
              "mapping": [row for s in block_sizes for row in WitnessEngine(spec, s).mapping_table()],
              "limits": {}, "region": {}, "sensitivity": {}}
    for s in SIZES:
        b, f, w = (labels["limits", e, s] for e in ("bullet", "bullet-fine", "witness"))
        result["limits"][s] = {"n": int(len(b)), "witness_vs_bullet": float(np.mean(w == b)),
                               "bullet_fine_vs_bullet": float(np.mean(f == b)),
                               "success_bullet": float(np.mean(b == 1)),
                               "success_bullet_fine": float(np.mean(f == 1)),
                               "success_witness": float(np.mean(w == 1))}
    bullet_val = doc.validation.get("all", {}).get("by_size", {})
    for s in region_states:
        w = labels["region", "witness", s]
        r = from_counts(int(np.sum(w == 1)), len(w), doc.threshold)
        result["region"][s] = {"n": r.n, "success_witness": r.success_rate,
                               "wilson95": list(r.wilson95), "passed": r.passed,
                               "bullet": bullet_val.get(s)}
    for name in variants:
        agree = [np.mean(labels[f"limits:{name}", "witness", s] == labels["limits", "bullet", s][:n_variant])
                 for s in SIZES]
        inside = [labels[f"region:{name}", "witness", s] for s in region_states]
        base = [labels["region", "witness", s][:n_variant] for s in region_states]
        pooled = np.concatenate(inside) if inside else np.zeros(0)
        r = from_counts(int(np.sum(pooled == 1)), len(pooled), doc.threshold)
        result["sensitivity"][name] = {
            "witness_vs_bullet": float(np.mean(agree)),
            "region_success": r.success_rate, "region_wilson95": list(r.wilson95),
            "region_success_nominal_mapping": float(np.mean(np.concatenate(base) == 1)) if base else None}
    return result


def table(results: list[dict]) -> str:
    lines = ["per-release agreement over the limits (witness vs Bullet | Bullet at half step vs Bullet; "
             "success Bullet / witness)"]
    for r in results:
        for s, v in r["limits"].items():
            lines.append(f"  {r['experiment']:<22} {s:<7} n={v['n']:<4} agree {v['witness_vs_bullet']:.3f} "
                         f"| {v['bullet_fine_vs_bullet']:.3f}; success {v['success_bullet']:.3f} / "
                         f"{v['success_witness']:.3f}")
    lines.append("the mapping per pair and size: Bullet's combined friction (sliding, rolling) and "
                 "restitution; flat-drop rebound Bullet / witness; damping ratio; witness's deepest "
                 "penetration at 1.0 and 2.4 m/s (mm)")
    for r in results:
        for row in r["mapping"]:
            pen = " / ".join(f"{v * 1000:.2f}" for v in row["penetration"].values())
            lines.append(f"  {r['experiment']:<22} {row['size']:<7} {'-'.join(row['pair']):<26} "
                         f"mu {row['sliding']:.3g} roll {row['rolling']:.3g} e {row['restitution']:.3g}; "
                         f"rebound {row['bullet_rebound']:.3f} / {row['witness_rebound']:.3f}; "
                         f"zeta {row['dampratio']:.2f}; penetration {pen}")
    lines.append("witness inside the reference region (all), threshold; Bullet's recorded validation")
    for r in results:
        for s, v in r["region"].items():
            b = v["bullet"] or {}
            lines.append(f"  {r['experiment']:<22} {s:<7} n={v['n']:<4} {v['success_witness']:.3f} "
                         f"[{v['wilson95'][0]:.3f}, {v['wilson95'][1]:.3f}] "
                         f"{'passed' if v['passed'] else 'FAILED'} (threshold {r['threshold']}); "
                         f"Bullet {b.get('success_rate', float('nan')):.3f} "
                         f"lower {b.get('wilson95', [float('nan')])[0]:.3f}")
    lines.append("sensitivity (agreement over the limits; success inside the region, pooled, "
                 "vs the nominal mapping on the same releases)")
    for r in results:
        for name, v in r["sensitivity"].items():
            nominal = v["region_success_nominal_mapping"]
            lines.append(f"  {r['experiment']:<22} {name:<22} agree {v['witness_vs_bullet']:.3f}; "
                         f"inside {v['region_success']:.3f} [{v['region_wilson95'][0]:.3f}, "
                         f"{v['region_wilson95'][1]:.3f}] vs {nominal if nominal is None else round(nominal, 3)}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="/tmp/sbaes-engines")
    parser.add_argument("--experiments", default=",".join(EXPERIMENTS))
    parser.add_argument("--limits", type=int, default=150, help="releases per size over the limits")
    parser.add_argument("--region", type=int, default=200, help="releases per size inside the region")
    parser.add_argument("--variant", type=int, default=60,
                        help="releases per size and place for each sensitivity variant")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    started = time.time()
    results = []
    with LocalExecutor(args.workers) as executor:
        for exp in args.experiments.split(","):
            run_dir = reference_run(args.runs, exp)
            t = time.time()
            results.append(measure(exp, run_dir, args.limits, args.region, min(args.variant, args.limits,
                                                                                  args.region), executor))
            results[-1]["seconds"] = round(time.time() - t, 1)
            print(f"{exp}: {results[-1]['seconds']} s", file=sys.stderr)
    text = table(results)
    print(text, file=sys.stderr if args.json else sys.stdout)
    doc = {"command": "python bench/engines.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "seconds": round(time.time() - started, 1), "results": results}
    if args.json:
        print(json.dumps(doc))
    print(f"engines: {len(results)} experiments in {doc['seconds']} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
