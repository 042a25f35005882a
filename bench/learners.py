"""Compare the learners on one synthetic task, and time FindHist at 10^7 samples.

Usage:
    .venv/bin/python bench/learners.py [--samples 200000] [--validate 20000]
        [--big 10000000] [--chunk 1000000] [--skip-big] [--json] [--seed 0]

For each learner (same training samples): fit time; validated success rate
inside the learned set on fresh synthetic draws (Wilson 95 % interval, passed
= lower bound >= threshold); share of the true safe volume the set covers;
share of the set that is truly unsafe.  Then FindHist.fit_chunks on
``--big`` samples x 6 parameters, streamed in chunks generated from
SeedSequence(seed).spawn(n_chunks) (two passes), in a fresh subprocess so
that its peak RSS (resource.getrusage) is its own.

With --json stdout holds one JSON object only (the summary goes to stderr);
otherwise the last line is a one-line summary.
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sbaes.learn import (  # noqa: E402
    EnclosingEllipsoid,
    FindHist,
    KDESuccess,
    NBins,
    validate_predicate,
)
from sbaes.io.files import json_text  # noqa: E402
from sbaes.learn.synthetic import SyntheticTask  # noqa: E402

THRESHOLD = 0.9


def compare(samples: int, n_validate: int, seed: int) -> list[dict]:
    task = SyntheticTask(coupling=True, noise=0.05)
    ss = np.random.SeedSequence(seed)
    train_rng, mc_rng, val_rng, lab_rng = (np.random.default_rng(s) for s in ss.spawn(4))
    X, y = task.sample(samples, train_rng)
    mc = task.draw(400_000, mc_rng)
    truth = task.truth(mc)
    learners = {
        "FindHist": FindHist(threshold=THRESHOLD),
        "FindHist(certified)": FindHist(threshold=THRESHOLD, certified=True),
        "FindHist(bins=10)": FindHist(threshold=THRESHOLD, bins=10),
        "NBins": NBins(),
        "EnclosingEllipsoid": EnclosingEllipsoid(),
        "EnclosingEllipsoid(tol=0.1)": EnclosingEllipsoid(tolerance=0.1),
        "KDESuccess": KDESuccess(threshold=THRESHOLD),
    }
    rows = []
    for name, est in learners.items():
        t0 = time.perf_counter()
        est.fit(X, y, task.limits)
        fit_s = time.perf_counter() - t0
        pred = est.predict(mc)
        val = validate_predicate(est.predict, task.limits, lambda s: task.label(s, lab_rng),
                                 n_validate, val_rng, threshold=THRESHOLD)
        rows.append({
            "learner": name,
            "fit_s": round(fit_s, 4),
            "dims": list(getattr(est, "dims_", est.region_.dims)),
            "set_fraction": round(float(pred.mean()), 5),
            "true_safe_covered": round(float((pred & truth).sum() / truth.sum()), 4),
            "unsafe_share": (round(float((pred & ~truth).sum() / pred.sum()), 4)
                             if pred.any() else None),
            "validated_n": val.n,
            "success_rate": None if val.n == 0 else round(val.success_rate, 4),
            "wilson95": [round(v, 4) for v in val.wilson95],
            "passed": val.passed,
            "boxes": len(est.region_.boxes),
        })
    return rows


class _Chunks:
    """Re-iterable synthetic chunks: chunk i always comes from spawn(n)[i]."""

    def __init__(self, task: SyntheticTask, total: int, chunk: int, seed: int) -> None:
        self.task, self.total, self.chunk = task, total, chunk
        self.n_chunks = -(-total // chunk)
        self.seeds = np.random.SeedSequence(seed).spawn(self.n_chunks)

    def __iter__(self):
        for i, s in enumerate(self.seeds):
            m = min(self.chunk, self.total - i * self.chunk)
            yield self.task.sample(m, np.random.default_rng(s))


def big(total: int, chunk: int, seed: int) -> dict:
    task = SyntheticTask(coupling=True, noise=0.05)
    chunks = _Chunks(task, total, chunk, seed)
    t0 = time.perf_counter()
    for _ in chunks:
        pass
    gen_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    est = FindHist(threshold=THRESHOLD).fit_chunks(chunks, task.limits)
    total_s = time.perf_counter() - t0
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "samples": total, "parameters": len(task.parameters), "chunk": chunk,
        "fit_chunks_s": round(total_s, 2),
        "data_generation_s_per_pass": round(gen_s, 2),
        "learning_s_excluding_generation": round(total_s - 2 * gen_s, 2),
        "peak_rss_mb": round(rss_mb, 1),
        "bins": list(est.grid_.bins), "dims": list(est.dims_),
        "weights": {p: round(w, 4) for p, w in est.weights_.items()},
        "region_fraction": round(est.region_.fraction(), 5),
        "true_fraction": round(task.true_fraction(), 5),
        "boxes": len(est.region_.boxes),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=200_000)
    ap.add_argument("--validate", type=int, default=20_000)
    ap.add_argument("--big", type=int, default=10_000_000)
    ap.add_argument("--chunk", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-big", action="store_true")
    ap.add_argument("--big-only", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    if args.big_only:
        print(json.dumps(big(args.big, args.chunk, args.seed)))
        return 0

    rows = compare(args.samples, args.validate, args.seed)
    scale = None
    if not args.skip_big:
        out = subprocess.run([sys.executable, __file__, "--big-only", "--big", str(args.big),
                              "--chunk", str(args.chunk), "--seed", str(args.seed)],
                             capture_output=True, text=True, check=True)
        scale = json.loads(out.stdout.strip().splitlines()[-1])

    fh = next(r for r in rows if r["learner"] == "FindHist")
    summary = (f"learners on {args.samples} samples: FindHist covers "
               f"{fh['true_safe_covered']:.0%} of the true safe volume at success "
               f"{fh['success_rate']}; " +
               ", ".join(f"{r['learner']} {r['true_safe_covered']:.1%}/{r['success_rate']}"
                         for r in rows if r is not fh))
    if scale:
        summary += (f" | fit_chunks {scale['samples']:.0e}x{scale['parameters']}: "
                    f"{scale['fit_chunks_s']} s, peak RSS {scale['peak_rss_mb']:.0f} MB")
    if args.json:
        print(json_text({"threshold": THRESHOLD, "samples": args.samples,
                         "learners": rows, "scale": scale}, indent=None), end="")
        print(summary, file=sys.stderr)
        return 0
    else:
        cols = ["learner", "fit_s", "dims", "set_fraction", "true_safe_covered",
                "unsafe_share", "success_rate", "wilson95", "passed", "boxes"]
        print(" | ".join(cols))
        for r in rows:
            print(" | ".join(str(r[c]) for c in cols))
        if scale:
            print(json.dumps(scale, indent=1))
    print(summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
