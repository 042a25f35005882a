"""Compare the learners on real labelled releases of one size (die_on_table by default).

    python bench/learners_physics.py RUN_DIR [--size middle] [--validate 1000] [--json]

RUN_DIR is a labelled run (``sbaes label``/``sbaes run``).  Its samples are split
by chunk: the first 80 % train every learner, the last 20 % are the dense
reference of which releases truly succeed.  Per learner: fit time; recall (share
of the held-out successes inside the learned set); precision (success rate of
the held-out releases inside it); and the validated success rate of fresh
releases simulated inside the set (Wilson 95 %, passed = lower bound >= 0.9).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from sbaes.io.experiments import load_setup
from sbaes.io.files import json_text
from sbaes.learn import (
    EnclosingEllipsoid,
    FindHist,
    KDESuccess,
    NBins,
    validate_predicate,
)
from sbaes.sampling.store import SampleStore
from sbaes.labeller import LabelConfig, label_states
from sbaes.stages import Run

THRESHOLD = 0.9


def _load(store, size):
    chunks = list(store.iter_xy(size))
    return [X for X, _ in chunks], [y for _, y in chunks]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--experiment", default="die_on_table")
    ap.add_argument("--size", default="middle")
    ap.add_argument("--validate", type=int, default=1000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    setup = load_setup(args.experiment)
    description = Run(setup, args.run_dir).description
    limits = {k: tuple(v) for k, v in
              json.loads((args.run_dir / "limits.json").read_text())[args.size].items()}
    Xs, ys = _load(SampleStore(args.run_dir), args.size)
    cut = max(1, int(len(Xs) * 0.8))
    X, y = np.concatenate(Xs[:cut]), np.concatenate(ys[:cut])
    Xh, yh = np.concatenate(Xs[cut:]), np.concatenate(ys[cut:])
    config = LabelConfig(setup.experiment.source, description.end)

    def simulate(states):
        return label_states(config, args.size, states).labels

    learners = {
        "FindHist(relevant)": FindHist(threshold=THRESHOLD, grid="relevant"),
        "FindHist(relevant, certified)": FindHist(threshold=THRESHOLD, grid="relevant",
                                                   certified=True),
        "FindHist(paper grid)": FindHist(threshold=THRESHOLD),
        "NBins": NBins(),
        "EnclosingEllipsoid(tol=0.05)": EnclosingEllipsoid(tolerance=0.05),
        "KDESuccess": KDESuccess(threshold=THRESHOLD),
    }
    rows = []
    for name, est in learners.items():
        t0 = time.perf_counter()
        est.fit(X, y, limits)
        fit = time.perf_counter() - t0
        inside = est.predict(Xh)
        pos = yh == 1
        recall = float(inside[pos].mean()) if pos.any() else float("nan")
        precision = float((yh[inside] == 1).mean()) if inside.any() else float("nan")
        rng = np.random.default_rng(12)
        try:
            v = validate_predicate(est.predict, limits, simulate, args.validate, rng,
                                   threshold=THRESHOLD, max_draws=5_000_000)
            val = v.to_dict()
        except Exception as exc:  # an empty learned set has nothing to validate
            val = {"n": 0, "success_rate": float("nan"), "wilson95": [0, 0], "passed": False,
                   "note": str(exc).splitlines()[0]}
        rows.append({"learner": name, "fit_s": fit, "recall": recall, "precision": precision,
                     "validation": val})
    best = max(rows, key=lambda r: (r["validation"]["passed"], r["recall"]))
    summary = (f"{args.experiment} {args.size}: {len(y)} training releases; best validated "
               f"recall: {best['learner']} ({best['recall']:.3f})")
    if args.json:
        print(json_text({"experiment": args.experiment, "size": args.size,
                         "train": int(len(y)), "held_out": int(len(yh)), "rows": rows},
                        indent=None), end="")
        print(summary, file=sys.stderr)
        return 0
    print(f"{'learner':<32}{'fit s':>7}{'recall':>8}{'prec.':>7}{'valid.':>8}  Wilson95       pass")
    for r in rows:
        v = r["validation"]
        print(f"{r['learner']:<32}{r['fit_s']:>7.2f}{r['recall']:>8.3f}{r['precision']:>7.3f}"
              f"{v['success_rate']:>8.3f}  [{v['wilson95'][0]:.3f}, {v['wilson95'][1]:.3f}]"
              f"  {'yes' if v['passed'] else 'no'}")
    print(summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
