"""Where the time of a release goes, per experiment (issue 23, part 1).

For each experiment named, releases drawn uniformly in one size's limits run in one
batched engine in this process, instrumented: simulated steps per release (the fall
computed ahead left out), the share of them after the object first touches the
target (rocking and settling), the contact points of the object at each check, the
share of wall time inside ``stepSimulation``, how releases end (at rest, plainly
failed early, stalled or tipped by a lever, timed out at max_time, skipped or
overlapping without simulation), and the rate.  ``--bullet-timings N`` runs the first
N releases again under Bullet's own profiler (``STATE_LOGGING_PROFILE_TIMINGS``) and
splits a step into its phases (broadphase, narrowphase, solver, integration).
``--agreement`` labels the same releases with the engine (and its levers) and with the
references (4x and 8x finer step, 200 solver iterations), split over ``--workers``
processes; ``--refs DIR`` keeps the references' labels for the next lever.

    python bench/profile_release.py [--experiments NAME...] [--size middle] [--releases N]
        [--lever KEY=VALUE ...] [--agreement] [--refs DIR] [--bullet-timings N] [--json]
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import re
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from sbaes.io.experiments import load_setup
from sbaes.labeller import LabelConfig, label_states
from sbaes.sampling.sampler import chunk_rng, sample_uniform
from sbaes.sim._bullet import pybullet as bullet
from sbaes.sim.engine import BatchEngine, EngineSettings
from sbaes.stages import Run

EXPERIMENTS = ("die_on_table", "pencil_into_box", "can_on_table", "pencil_into_full_box")


class ProfiledEngine(BatchEngine):
    """The batched engine, recording per release how it ran."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.step_seconds = 0.0
        self.record: dict[int, dict] = {}
        self.contacts: list[int] = []
        step = self.physics.step

        def timed(n: int = 1) -> None:
            t = time.perf_counter()
            step(n)
            self.step_seconds += time.perf_counter() - t
        self.physics.step = timed
        self._target_body = {slot.cell.object: slot.cell.statics.get(self.target)
                             for slot in self.slots}

    def _spawn(self, cell, batch, out) -> bool:
        started = super()._spawn(cell, batch, out)
        if started:
            slot = self.slots[cell]
            self.record[slot.index] = {"spawn": self.physics.steps, "touch": None}
        return started

    def _check(self, slot):
        body, client = slot.cell.object, self.physics.client
        rec = self.record[slot.index]
        points = bullet.getContactPoints(bodyA=body, physicsClientId=client)
        self.contacts.append(len(points))
        target = slot.cell.statics.get(self.target)
        if rec["touch"] is None and any(pt[2] == target for pt in points):
            rec["touch"] = self.physics.steps - self.check_steps
        outcome = super()._check(slot)
        if outcome is not None:
            rec["end"] = self.physics.steps
            if outcome != "ok":
                rec["how"] = outcome
            elif slot.decided:
                rec["how"] = "decided"
            elif slot.stalled is not None:
                rec["how"] = "stalled"
            elif slot.quiet >= self.window_checks:
                rec["how"] = "rest"
            else:
                rec["how"] = "failed_early"
        return outcome


def _lever(text: str) -> tuple[str, object]:
    key, _, value = text.partition("=")
    if key not in EngineSettings.__dataclass_fields__:
        raise argparse.ArgumentTypeError(f"no EngineSettings field {key!r}")
    if value in ("true", "false"):
        return key, value == "true"
    return key, None if value == "none" else float(value)


def _setup(name: str, tmp: Path):
    setup = load_setup(name)
    run = Run(setup, tmp / name)
    return setup, run.description.end, run.limits


def _states(limits, size: str, n: int) -> np.ndarray:
    return sample_uniform({k: tuple(v) for k, v in limits[size].items()}, n, chunk_rng(21, 0, 0))


def bullet_phases(engine_args, states) -> dict[str, float]:
    """Bullet's own profile of a run: seconds per phase (names without their ids)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "timings.json")
        with ProfiledEngine(*engine_args[0], **engine_args[1]) as engine:
            log = bullet.startStateLogging(bullet.STATE_LOGGING_PROFILE_TIMINGS, path,
                                           physicsClientId=engine.physics.client)
            engine.run(states)
            # Bullet says "Writing N timings" on the C stdout: keep stdout for --json.
            sys.stdout.flush()
            saved = os.dup(1)
            os.dup2(2, 1)
            try:
                bullet.stopStateLogging(log, physicsClientId=engine.physics.client)
            finally:
                os.dup2(saved, 1)
                os.close(saved)
        events = []
        for f in Path(tmp).glob("timings.json*"):
            events += json.loads(f.read_text())["traceEvents"]
    total, open_ = collections.Counter(), collections.defaultdict(list)
    for e in events:
        name = re.sub(r"\d+$", "", e["name"])
        if e["ph"] == "B":
            open_[name].append(e["ts"])
        elif e["ph"] == "E" and open_[name]:
            total[name] += (e["ts"] - open_[name].pop()) * 1e-6
    return dict(total.most_common(40))


def _label_part(args):
    config, size, states = args
    return label_states(config, size, states).labels


def labels_of(config, size, states, workers) -> np.ndarray:
    parts = np.array_split(states, max(1, workers))
    with ProcessPoolExecutor(len(parts), mp_context=get_context("forkserver")) as pool:
        return np.concatenate(list(pool.map(_label_part, [(config, size, p) for p in parts])))


def agreement(setup, end, size, states, settings, workers, refs: Path | None) -> dict:
    source = str(Path(setup.experiment.source).resolve())
    obj = setup.experiment.object
    dt = setup.world.physics.time_step(setup.world.sizes(obj)[size])
    t = time.perf_counter()
    labels = labels_of(LabelConfig(source, end, settings), size, states, workers)
    seconds = time.perf_counter() - t
    ref = []
    for factor in (4, 8):
        cached = None if refs is None else \
            refs / f"{setup.experiment.name}_{size}_{len(states)}_x{factor}.npy"
        if cached is not None and cached.exists():
            ref.append(np.load(cached))
            continue
        fine = EngineSettings(time_step=dt / factor, solver_iterations=200)
        ref.append(labels_of(LabelConfig(source, end, fine), size, states, workers))
        if cached is not None:
            cached.parent.mkdir(parents=True, exist_ok=True)
            np.save(cached, ref[-1])
    cached = None if refs is None else refs / f"{setup.experiment.name}_{size}_{len(states)}_engine.npy"
    if cached is not None and cached.exists():
        default = np.load(cached)
    else:
        default = labels_of(LabelConfig(source, end), size, states, workers)
        if cached is not None:
            np.save(cached, default)
    return {"labelled_rate": len(states) / seconds, "success_rate": float(np.mean(labels == 1)),
            "same_as_default_engine": float(np.mean(labels == default)),
            "reference_success_rate": float(np.mean(ref[0] == 1)),
            "agreement": float(np.mean(labels == ref[0])),
            "agreement_x8": float(np.mean(labels == ref[1])),
            "reference_floor": float(np.mean(ref[0] == ref[1]))}


def profile(name, size, n, settings, args, tmp) -> dict:
    setup, end, limits = _setup(name, tmp)
    exp = setup.experiment
    states = _states(limits, size, n)
    from sbaes.model.frame import frame_of
    frame = frame_of(setup.world, exp.target, exp.frame)
    engine_args = ((setup.world, exp.scene, exp.object, size, settings),
                   dict(max_time=exp.max_time, target=exp.target, clutter=exp.clutter))
    t = time.perf_counter()
    with ProfiledEngine(*engine_args[0], **engine_args[1]) as engine:
        world = frame.to_world(states, engine.geometry)
        result = engine.run(world)
        dt = engine.time_step
    seconds = time.perf_counter() - t
    rec = engine.record
    simulated = [r for r in rec.values() if "end" in r]
    steps = np.array([r["end"] - r["spawn"] for r in simulated])
    touched = [r for r in simulated if r["touch"] is not None]
    after = sum(r["end"] - max(r["touch"], r["spawn"]) for r in touched)
    hows = collections.Counter(r["how"] for r in simulated)
    hows.update(s for s in result.status if s in ("skipped", "overlap"))
    out = {"experiment": name, "size": size, "releases": n, "time_step": dt,
           "max_time": exp.max_time, "rate_one_process": n / seconds,
           "steps_per_release": float(steps.mean()) if len(steps) else 0.0,
           "steps_median": float(np.median(steps)) if len(steps) else 0.0,
           "share_steps_after_touch": after / max(1, steps.sum()),
           "touched_target": len(touched) / max(1, len(simulated)),
           "contacts_per_check": float(np.mean(engine.contacts)) if engine.contacts else 0.0,
           "contacts_per_check_touching": float(np.mean([c for c in engine.contacts if c]))
           if any(engine.contacts) else 0.0,
           "step_share_of_wall": engine.step_seconds / seconds,
           "us_per_release_step": 1e6 * engine.step_seconds / max(1, steps.sum()),
           "endings": {k: v / n for k, v in sorted(hows.items())}}
    if args.bullet_timings:
        phases = bullet_phases(((setup.world, exp.scene, exp.object, size, settings),
                                engine_args[1]), world[:args.bullet_timings])
        base = phases.get("stepSimulation") or phases.get("internalSingleStepSimulation") or 1.0
        out["bullet_phases_share_of_step"] = {k: v / base for k, v in phases.items()
                                              if v / base > 0.02}
    if args.agreement:
        out.update(agreement(setup, end, size, states, settings, args.workers,
                             Path(args.refs) if args.refs else None))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiments", nargs="+", default=list(EXPERIMENTS), metavar="NAME")
    parser.add_argument("--size", default="middle")
    parser.add_argument("--releases", type=int, default=300)
    parser.add_argument("--lever", type=_lever, action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--agreement", action="store_true")
    parser.add_argument("--refs", default=None, help="directory keeping the references' labels")
    parser.add_argument("--bullet-timings", type=int, default=0, metavar="N")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    settings = EngineSettings(**dict(args.lever))
    with tempfile.TemporaryDirectory() as tmp:
        rows = [profile(name, args.size, args.releases, settings, args, Path(tmp))
                for name in args.experiments]
    doc = {"levers": dict(args.lever), "rows": rows}
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        for r in rows:
            print(json.dumps(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
