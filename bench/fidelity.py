"""Physics fidelity for small objects: time step, collision margin, solver iterations.

For the small (5 mm), middle (10 mm) and large (15 mm) die of an experiment
(``die_on_table`` by default) this measures, per simulator setting:

* success rate of random releases (x, y ~ U over the target's top widened by the
  world's edge margin, centre z ~ U[top + h, top + 0.3], roll/pitch/yaw ~ U[-pi, pi],
  zero velocity; success is the experiment's own postcondition, as labelling
  decides it: at rest, on the table, upright), its difference to the finest
  reference (1/8000 s) with a paired standard error, and the per-label agreement
  with that reference.  The same releases are used for every setting.
* drops ending below the table top: releases whose die ends with its centre below
  the top and over it (tunnelling, or stuck in the top: the engine ends a fall
  past the table's edge once it is below the table, beside it);
* the deepest penetration on impact: drops from 1-30 cm (lowest point above the
  top) onto the table centre with a uniformly random orientation; the lowest
  corner's depth below the top from the pose, and the deepest negative contact
  distance of the die's contact points with the table;
* thin bodies: drops into the box of ``pencil_into_box`` (4 mm floor and walls)
  from 1-30 cm above its floor; the share that ends outside the cavity.

The releases run through the engine that labels every training release
(``sbaes.sim.engine.BatchEngine``: the fall computed ahead, the rest checks, the
early end of plain failures, ``overlap`` and ``skipped``), and are labelled by
the experiment's ``Postcondition.check`` as the labeller does (a timeout fails).
The impact and box drops step a ``sbaes.sim.scene.Scene`` by hand.

Settings: the steps 1/240 ... 1/8000 s at the physics.yaml margin and solver
iterations; at the step physics.yaml chooses for the size, collision margins of
1 mm (Bullet's default) and 0, and the release height shifted by 1 um (chaos);
1/240 s with a 1 mm margin (Bullet's defaults); 1/8000 s with margin 0; for the
middle die the other of 10 and 50 solver iterations at 1/240 s and the chosen step.

Run: python bench/fidelity.py [--releases N] [--drops M] [--json] [--out FILE]
     [--sizes small,middle,large] [--steps 240,1000,2000,4000,8000] [--steps-only]
     [--experiment die_on_table]
Defaults (3000 releases, 200 drops, 2 processes) take about 7 minutes on 2 cores.
With --json the JSON document is the only thing on stdout (the table, progress
and the summary go to stderr).  The last line is a one-line summary.
Results and the recommendation: docs/experiments.md, "Physics fidelity for small objects".
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

SIZES = ("small", "middle", "large")
STEPS = (240, 1000, 2000, 4000, 8000)    # 1/s
RELEASE_TOP = 0.3                         # m above the table top, highest centre
DROP_HEIGHTS = (0.01, 0.30)               # m, lowest point above the surface hit
PERTURB = 1e-6                            # m, release height shift of the chaos check
CHUNK = 40
SIMULATED = ("ok", "timeout", "diverged")   # the engine's statuses of releases it simulated
BOX_EXPERIMENT = "pencil_into_box"        # whose container the thin-body drops use


@dataclass(frozen=True)
class Plan:
    """What to run: the experiment, the die sizes and the steps (the finest is the reference)."""

    experiment: str = "die_on_table"
    sizes: tuple[str, ...] = SIZES
    steps: tuple[int, ...] = STEPS

    @property
    def reference(self) -> int:
        return self.steps[-1]

    @property
    def floor(self) -> int:
        """The next finest step: how well the reference is converged."""
        return self.steps[-2]


@dataclass(frozen=True)
class Variant:
    size: str
    rate: int                 # steps per second
    margin: float             # m, collision margin of the die
    iterations: int
    perturb: float = 0.0      # m added to each release height z (chaos check)

    @property
    def dt(self) -> float:
        return 1.0 / self.rate

    @property
    def label(self) -> str:
        s = f"1/{self.rate} s  margin {self.margin * 1e3:.1f} mm  {self.iterations:>2d} it"
        if self.perturb:
            s += f"  z+{self.perturb * 1e6:.0f} um"
        return s

    def key(self) -> str:
        return f"{self.size}:{self.rate}:{self.margin:g}:{self.iterations}:{self.perturb:g}"


@dataclass(frozen=True)
class ReleaseOutcome:
    index: int
    success: bool
    status: str               # the engine's: ok, timeout, diverged, skipped, overlap
    below_top: bool
    settle_time: float
    sink: float               # m, centre height - (top + h) of a success (nan otherwise)
    travel: float             # m, release to rest of a success (nan otherwise)


@dataclass(frozen=True)
class ImpactOutcome:
    index: int
    height: float             # m, lowest corner above the top at release
    deepest: float            # m, lowest corner's deepest point below the top
    contact: float            # m, deepest negative contact distance with the table


@dataclass(frozen=True)
class BoxOutcome:
    index: int
    escaped: bool


@dataclass(frozen=True)
class Task:
    kind: str                 # success, impact, box
    variant: Variant
    start: int
    stop: int
    experiment: str
    seed: int = 0
    releases: np.ndarray | None = None


# -- the experiment ----------------------------------------------------------------------
@lru_cache(maxsize=4)
def _context(experiment: str):
    """Setup, postcondition and target surface of an experiment (once per process)."""
    from sbaes.stages.describe import describe
    from sbaes.io.experiments import load_setup
    from sbaes.logic.postconditions import Postcondition, required_end_atoms
    setup = load_setup(experiment)
    exp = setup.experiment
    end = required_end_atoms(exp, describe(setup).end)
    post = Postcondition.compile(setup.operator, exp.object, exp.target, end, setup.world.physics)
    return setup, post


def _table(setup):
    """The experiment's target surface: the die lands on its level top."""
    surface = setup.world.surfaces.get(setup.experiment.target)
    if surface is None or surface.tilted:
        raise SystemExit(f"{setup.experiment.name}: the fidelity study needs a level surface "
                         "as the target")
    return surface


def _world(setup, v: Variant):
    """The experiment's world with the variant's collision margin."""
    world = setup.world
    return dataclasses.replace(world, physics=dataclasses.replace(world.physics,
                                                                  collision_margin=v.margin))


def _engine(setup, post, v: Variant):
    """The labelling engine of the experiment at the variant's settings."""
    from sbaes.sim.engine import BatchEngine, EngineSettings
    exp = setup.experiment
    # As the labeller: skipping releases that miss every body is sound only if success
    # needs the target.
    skip = post.mentions("on", exp.object, exp.target) or post.mentions("inside", exp.object,
                                                                         exp.target)
    settings = EngineSettings(time_step=v.dt, solver_iterations=v.iterations, skip_misses=skip)
    engine = BatchEngine(_world(setup, v), exp.scene, exp.object, v.size, settings,
                         max_time=exp.max_time, target=exp.target, clutter=exp.clutter)
    got = engine.physics.collision_margin(engine.slots[0].cell.object)
    if abs(got - v.margin) > 1e-12:
        engine.close()
        raise RuntimeError(f"collision margin {v.margin} not applied (pybullet reports {got})")
    return engine


def _scene(setup, v: Variant, scene_names: tuple[str, ...], obj: str):
    from sbaes.sim.scene import build_scene
    sc = build_scene(_world(setup, v), scene_names, obj, v.size,
                     time_step=v.dt, solver_iterations=v.iterations)
    got = sc.physics.collision_margin(sc.object_id)
    if abs(got - v.margin) > 1e-12:
        raise RuntimeError(f"collision margin {v.margin} not applied (pybullet reports {got})")
    return sc


def _clear(sc) -> None:
    """Park the die far away and step once: drops contact manifolds and warm starts.

    A reused scene then gives bit-identical trajectories to a fresh one (checked
    on 300 releases at 1/240 and 1/2000 s), at 1/20 of the cost of a new client.
    """
    sc.physics.reset_pose(sc.object_id, (0.0, 0.0, 10.0), (0, 0, 0, 1))
    sc.physics.step()


# -- releases -----------------------------------------------------------------------------
def releases(setup, n: int, seed: int, half_edge: float) -> np.ndarray:
    """(n, 6) x y z roll pitch yaw; the same uniforms for every size and setting."""
    table = _table(setup)
    reach = np.asarray(table.size) / 2 + setup.world.limits.edge_margin
    cx, cy, top = table.top_centre
    u = np.random.default_rng(seed).random((n, 6))
    out = np.empty_like(u)
    out[:, 0] = cx - reach[0] + 2 * reach[0] * u[:, 0]
    out[:, 1] = cy - reach[1] + 2 * reach[1] * u[:, 1]
    lo = top + half_edge
    out[:, 2] = lo + (top + RELEASE_TOP - lo) * u[:, 2]
    out[:, 3:] = -math.pi + 2 * math.pi * u[:, 3:]
    return out


def over_table(setup, rel: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether each release's (x, y) lies over the table top shrunk by ``margin``."""
    table = _table(setup)
    half = np.asarray(table.size) / 2 - margin
    cx, cy, _ = table.top_centre
    return (np.abs(rel[:, 0] - cx) <= half[0]) & (np.abs(rel[:, 1] - cy) <= half[1])


def random_quaternions(n: int, rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def lowest_offset(orn, half_extents) -> float:
    """Height of the centre above the box's lowest corner."""
    from sbaes.sim.physics import rotation
    r = rotation(orn)
    return float(sum(abs(r[2, i]) * half_extents[i] for i in range(3)))


# -- worker -------------------------------------------------------------------------------
def _success_chunk(task: Task) -> list[ReleaseOutcome]:
    """Releases through the labelling engine, labelled as the labeller labels them."""
    setup, post = _context(task.experiment)
    v, rel = task.variant, task.releases
    top = _table(setup).top_centre[2]
    h = setup.world.sizes(setup.experiment.object)[v.size].half_extents[2]
    states = rel.copy()
    # (A shift in x or y would not do: the table top is translation invariant, so only
    # rounding would change.  A shift in z moves the impact on the step grid.)
    states[:, 2] += v.perturb
    with _engine(setup, post, v) as engine:
        result = engine.run(states)
        labels, _ = post.check(result.end_states, engine.scene_state())
    out = []
    for k, status in enumerate(result.status):
        ok = status == "ok" and labels[k] == 1           # a timeout fails
        pos = result.final[k, :3]
        below = bool(status in SIMULATED and pos[2] < top and over_table(setup, pos[None, :2])[0])
        out.append(ReleaseOutcome(
            task.start + k, bool(ok), status, below, float(result.settle_time[k]),
            pos[2] - (top + h) if ok else math.nan,
            # How far it tumbled and slid: release to rest, for those at rest on the table.
            math.hypot(pos[0] - rel[k, 0], pos[1] - rel[k, 1]) if ok else math.nan))
    return out


def _impact_chunk(task: Task) -> list[ImpactOutcome]:
    """Drops onto the table centre: deepest corner depth and contact penetration."""
    from sbaes.sim.physics import rotation
    setup, _ = _context(task.experiment)
    v, n = task.variant, task.stop - task.start
    exp = setup.experiment
    table = _table(setup)
    cx, cy, top = table.top_centre
    g = setup.world.sizes(exp.object)[v.size]
    he = np.asarray(g.half_extents)
    gravity = abs(setup.world.physics.gravity[2])
    rng = np.random.default_rng([task.seed, 1, task.start])
    heights = rng.uniform(*DROP_HEIGHTS, size=n)
    quats = random_quaternions(n, rng)
    sc = _scene(setup, v, exp.scene, exp.object)
    ph, body, table_id = sc.physics, sc.object_id, sc.ids[exp.target]
    out = []
    try:
        for k in range(n):
            q = tuple(float(c) for c in quats[k])
            _clear(sc)
            ph.reset_pose(body, (cx, cy, top + heights[k] + lowest_offset(q, he)), q)
            steps = int(math.ceil((math.sqrt(2 * heights[k] / gravity) + 0.15) / ph.time_step))
            deepest = contact = 0.0
            for _ in range(steps):
                ph.step()
                pos, orn = ph.pose(body)
                low = pos[2] - float(np.abs(rotation(orn)[2]) @ he)
                deepest = max(deepest, top - low)
                for other, _, distance in ph.contacts(body):
                    if other == table_id:
                        contact = max(contact, -distance)
            out.append(ImpactOutcome(task.start + k, float(heights[k]), deepest, contact))
    finally:
        ph.close()
    return out


def _box_chunk(task: Task) -> list[BoxOutcome]:
    """Drops into the box onto its 4 mm floor: does the die end outside the cavity?"""
    from sbaes.model.experiment import Release
    setup, _ = _context(task.experiment)
    boxed, _ = _context(BOX_EXPERIMENT)
    v, n = task.variant, task.stop - task.start
    box = boxed.world.containers[boxed.experiment.target]
    g = setup.world.sizes(setup.experiment.object)[v.size]
    hd = g.half_diagonal
    gravity = abs(setup.world.physics.gravity[2])
    (xl, xh), (yl, yh), (zl, zh) = box.cavity
    rng = np.random.default_rng([task.seed, 2, task.start])
    # The die of this experiment, in the box's scene.
    sc = _scene(boxed, v, boxed.experiment.scene, setup.experiment.object)
    ph, body = sc.physics, sc.object_id
    out = []
    try:
        for k in range(n):
            hgt = rng.uniform(*DROP_HEIGHTS)
            x = rng.uniform(xl + hd + 0.001, xh - hd - 0.001)
            y = rng.uniform(yl + hd + 0.001, yh - hd - 0.001)
            rpy = rng.uniform(-math.pi, math.pi, size=3)
            _clear(sc)
            sc.release(Release(x, y, zl + hd + hgt, *map(float, rpy)))
            ph.step(int(math.ceil((math.sqrt(2 * hgt / gravity) + 0.5) / ph.time_step)))
            pos, _ = ph.pose(body)
            inside = xl <= pos[0] <= xh and yl <= pos[1] <= yh and pos[2] >= zl
            out.append(BoxOutcome(task.start + k, not inside))
    finally:
        ph.close()
    return out


def _task(task: Task):
    run = {"success": _success_chunk, "impact": _impact_chunk, "box": _box_chunk}[task.kind]
    return task, run(task)


# -- plan and statistics --------------------------------------------------------------------
def variants(world, plan: Plan, full: bool = True) -> tuple[list[Variant], dict[str, int]]:
    """The settings to run, and the step physics.yaml chooses per size."""
    phys = world.physics
    m0, it0 = phys.collision_margin, phys.solver_iterations
    chosen = {s: int(round(1.0 / phys.time_step(g))) for s, g in world.sizes("die").items()}
    vs = []
    for s in plan.sizes:
        vs += [Variant(s, r, m0, it0) for r in plan.steps]
        if not full:
            continue
        c = chosen[s]
        for m in (0.001, 0.0):
            vs.append(Variant(s, c, m, it0))
        vs.append(Variant(s, 240, 0.001, it0))                  # Bullet's defaults
        vs.append(Variant(s, c, m0, it0, PERTURB))              # pure chaos at the chosen step
        vs.append(Variant(s, plan.reference, 0.0, it0))         # is the reference's margin harmless?
    c = chosen["middle"]
    other = 50 if it0 != 50 else 10
    if full and "middle" in plan.sizes:
        vs += [Variant("middle", c, m0, other), Variant("middle", 240, m0, other)]
    seen, out = set(), []
    for v in vs:
        if v not in seen:
            seen.add(v)
            out.append(v)
    return out, chosen


def paired(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Success-rate difference a - b in points and its paired standard error."""
    n = len(a)
    d = a.astype(float) - b.astype(float)
    return 100 * d.mean(), 100 * d.std(ddof=1) / math.sqrt(n) if n > 1 else math.nan


def run(plan: Plan, n_rel: int, n_drops: int, seed: int, procs: int, progress,
        full: bool = True) -> dict:
    setup, _ = _context(plan.experiment)
    world = setup.world
    vs, chosen = variants(world, plan, full)
    sizes = world.sizes(setup.experiment.object)
    rels = {s: releases(setup, n_rel, seed, sizes[s].half_extents[2]) for s in plan.sizes}
    tasks = []
    for v in vs:
        for a in range(0, n_rel, CHUNK):
            b = min(n_rel, a + CHUNK)
            tasks.append(Task("success", v, a, b, plan.experiment, releases=rels[v.size][a:b]))
        if v.perturb == 0.0:
            for a in range(0, n_drops, CHUNK):
                b = min(n_drops, a + CHUNK)
                tasks.append(Task("impact", v, a, b, plan.experiment, seed))
                tasks.append(Task("box", v, a, b, plan.experiment, seed))
    tasks.sort(key=lambda t: -t.variant.rate * (t.stop - t.start) * (3 if t.kind == "success" else 1))
    res = {v: {"success": [], "impact": [], "box": []} for v in vs}
    t0 = time.time()
    ctx = mp.get_context("forkserver")
    with ctx.Pool(procs) as pool:
        for k, (task, rows) in enumerate(pool.imap_unordered(_task, tasks), 1):
            res[task.variant][task.kind] += rows
            if progress and (k % max(1, len(tasks) // 20) == 0 or k == len(tasks)):
                print(f"  {k}/{len(tasks)} chunks, {time.time() - t0:.0f} s", file=sys.stderr,
                      flush=True)
    wall = time.time() - t0

    doc = {"experiment": plan.experiment, "releases": n_rel, "drops": n_drops, "seed": seed,
           "processes": procs, "wall_seconds": round(wall, 1), "steps": list(plan.steps),
           "reference_rate": plan.reference, "floor_rate": plan.floor,
           "chosen_rate": chosen, "physics_yaml": {
               "time_steps": [list(t) for t in world.physics.time_steps],
               "collision_margin": world.physics.collision_margin,
               "solver_iterations": world.physics.solver_iterations,
               "rest_speed": world.physics.rest_speed, "rest_window": world.physics.rest_window},
           "sizes": {}}
    for s in plan.sizes:
        ref = next(v for v in vs if v.size == s and v.rate == plan.reference and v.perturb == 0
                   and v.margin == world.physics.collision_margin
                   and v.iterations == world.physics.solver_iterations)
        rows = {}
        outcomes = {v: sorted(res[v]["success"], key=lambda r: r.index) for v in vs if v.size == s}
        labels = {v: np.array([r.success for r in sr], dtype=int) for v, sr in outcomes.items()}
        rl = labels[ref]
        sim = np.array([r.status in SIMULATED for r in outcomes[ref]])
        over = over_table(setup, rels[s])
        for v, sr in outcomes.items():
            lab = labels[v]
            d, se = paired(lab, rl)
            below = np.array([r.below_top for r in sr])
            sinks = np.array([r.sink for r in sr if not math.isnan(r.sink)])
            travel = np.array([r.travel for r in sr if not math.isnan(r.travel)])
            imp = sorted(res[v]["impact"], key=lambda r: r.index)
            box = res[v]["box"]
            row = {
                "rate": v.rate, "margin": v.margin, "iterations": v.iterations,
                "perturb": v.perturb, "label": v.label,
                "success": round(100 * lab.mean(), 2),
                "success_se": round(100 * math.sqrt(lab.mean() * (1 - lab.mean()) / len(lab)), 2),
                "diff_ref": round(d, 2), "diff_ref_se": round(se, 2),
                "diff_ref_over_table": round(100 * (lab[over].mean() - rl[over].mean()), 2),
                "agree_all": round(100 * (lab == rl).mean(), 2),
                "agree_simulated": round(100 * (lab[sim] == rl[sim]).mean(), 2),
                "below_top_over_table": round(100 * below[over].mean(), 3),
                "below_top_count": int(below.sum()),
                "timeouts": int(sum(r.status == "timeout" for r in sr)),
                "rest_sink_mm": round(1e3 * float(np.median(sinks)), 3) if len(sinks) else None,
                "travel_mean_mm": round(1e3 * float(travel.mean()), 1) if len(travel) else None,
                "settle_mean_s": round(float(np.mean([r.settle_time for r in sr
                                                      if r.status in SIMULATED])), 3),
            }
            if imp:
                deep = np.array([r.deepest for r in imp])
                cont = np.array([r.contact for r in imp])
                row.update({"impact_max_mm": round(1e3 * deep.max(), 2),
                            "impact_p95_mm": round(1e3 * float(np.percentile(deep, 95)), 2),
                            "impact_median_mm": round(1e3 * float(np.median(deep)), 2),
                            "contact_max_mm": round(1e3 * cont.max(), 2)})
            if box:
                row["box_escape"] = round(100 * np.mean([r.escaped for r in box]), 2)
            # Against the same step with the default margin and iterations, unperturbed:
            # what this one change alone does to the labels.
            base = Variant(v.size, v.rate, ref.margin, ref.iterations)
            if base != v and base in labels:
                row["base"] = base.key()
                row["agree_base_simulated"] = round(100 * (lab[sim] == labels[base][sim]).mean(), 2)
                row["flips_base"] = int((lab != labels[base]).sum())
            rows[v.key()] = row
        fl = next(v for v in vs if v.size == s and v.rate == plan.floor and v.perturb == 0
                  and v.margin == ref.margin and v.iterations == ref.iterations)
        doc["sizes"][s] = {
            "edge_mm": round(2e3 * sizes[s].half_extents[2], 2),
            "simulated_releases": int(sim.sum()), "over_table": int(over.sum()),
            "reference": ref.key(), "floor": fl.key(),
            "floor_agree_simulated": rows[fl.key()]["agree_simulated"],
            "chaos_agree_simulated": next(
                (r.get("agree_base_simulated") for r in rows.values() if r["perturb"]), None),
            "variants": rows}
    doc["recommendation"] = recommend(doc)
    doc["summary"] = summary(doc)
    return doc


def recommend(doc: dict) -> dict:
    """Per size, the coarsest step (default margin and iterations) within the noise.

    ``rate``: |success - reference| <= 2 paired SE + |success(floor) - success(reference)|
    (the last term: how far the two finest steps themselves disagree, i.e. how well
    the reference is converged), and no drop ends below the table top or escapes
    the 4 mm box.  ``labels``: in addition, the share of labels that differ from
    the reference is at most the floor-vs-reference share plus two binomial SE.
    """
    out = {}
    py = doc["physics_yaml"]
    reference = doc["reference_rate"]
    for s, d in doc["sizes"].items():
        n = d["simulated_releases"]
        floor_row = d["variants"][d["floor"]]
        jitter = abs(floor_row["diff_ref"])
        floor = 1 - d["floor_agree_simulated"] / 100
        allowed = 100 * (floor + 2 * math.sqrt(max(floor * (1 - floor), 1e-12) / n))
        rate_ok = labels_ok = None
        for rate in doc["steps"][:-1]:
            row = next((r for r in d["variants"].values() if r["rate"] == rate and not r["perturb"]
                        and r["margin"] == py["collision_margin"]
                        and r["iterations"] == py["solver_iterations"]), None)
            if row is None:
                continue
            ok = (abs(row["diff_ref"]) <= 2 * row["diff_ref_se"] + jitter
                  and row["below_top_count"] == 0 and not row.get("box_escape"))
            if ok and rate_ok is None:
                rate_ok = rate
            if ok and labels_ok is None and 100 - row["agree_simulated"] <= allowed:
                labels_ok = rate
        out[s] = {"rate": rate_ok or reference, "labels": labels_ok or reference,
                  "reference_jitter_pts": round(jitter, 2), "allowed_flips_pct": round(allowed, 2)}
    return out


def summary(doc: dict) -> str:
    parts = []
    coarsest = doc["steps"][0]
    for s, d in doc["sizes"].items():
        v = d["variants"]
        coarse = next(r for r in v.values() if r["rate"] == coarsest and not r["perturb"]
                      and r["margin"] == doc["physics_yaml"]["collision_margin"]
                      and r["iterations"] == doc["physics_yaml"]["solver_iterations"])
        ch = doc["chosen_rate"][s]
        cho = next((r for r in v.values() if r["rate"] == ch and not r["perturb"]
                    and r["margin"] == doc["physics_yaml"]["collision_margin"]
                    and r["iterations"] == doc["physics_yaml"]["solver_iterations"]), None)
        if cho is None:
            cho = coarse
            ch = coarsest
        rec = doc["recommendation"][s]
        parts.append(f"{s} {d['edge_mm']:g} mm: 1/{coarsest} {coarse['diff_ref']:+.1f} pts, "
                     f"yaml 1/{ch} {cho['diff_ref']:+.1f}±{cho['diff_ref_se']:.1f} pts "
                     f"(agree {cho['agree_simulated']:.1f}% vs floor {d['floor_agree_simulated']:.1f}%, "
                     f"chaos {d['chaos_agree_simulated'] or math.nan:.1f}%), "
                     f"coarsest within noise: rate 1/{rec['rate']}, labels 1/{rec['labels']}")
    return (f"fidelity ({doc['releases']} releases, {doc['wall_seconds']:.0f} s): " + "; ".join(parts))


def table(doc: dict) -> str:
    lines = []
    for s, d in doc["sizes"].items():
        lines.append("")
        lines.append(f"die {s} ({d['edge_mm']:g} mm): {doc['releases']} releases, "
                     f"{d['simulated_releases']} simulated (the rest pass the table's edge or start in it), "
                     f"{d['over_table']} over the table; reference 1/{doc['reference_rate']} s; "
                     f"{doc['drops']} impact and box drops")
        hdr = (f"{'setting':<38} {'success%':>9} {'Δref pts':>12} {'Δover':>6} {'agree%':>7} {'agree':>6} "
               f"{'below':>6} {'tmo':>4} {'sink':>6} {'imp max':>7} {'p95':>5} {'med':>5} "
               f"{'contact':>7} {'box esc%':>8} {'vs base':>7}")
        lines.append(hdr)
        lines.append(f"{'':<38} {'':>9} {'':>12} {'table':>6} {'sim':>7} {'all':>6} {'top%':>6} {'':>4} "
                     f"{'mm':>6} {'mm':>5} {'mm':>7} {'mm':>5} {'mm':>5} {'mm':>7} {'':>8} {'agree%':>7}")
        for r in d["variants"].values():
            def f(k, fmt):
                return format(r[k], fmt) if r.get(k) is not None else "-"
            lines.append(
                f"{r['label']:<38} {r['success']:>6.2f}±{r['success_se']:<4.1f}"
                f"{r['diff_ref']:>+7.2f}±{r['diff_ref_se']:<4.2f} {r['diff_ref_over_table']:>+6.2f} "
                f"{r['agree_simulated']:>7.2f} "
                f"{r['agree_all']:>6.2f} {r['below_top_over_table']:>6.2f} {r['timeouts']:>4d} "
                f"{f('rest_sink_mm', '6.3f'):>6} {f('travel_mean_mm', '5.1f'):>5} "
                f"{f('impact_max_mm', '7.2f'):>7} "
                f"{f('impact_p95_mm', '5.2f'):>5} {f('impact_median_mm', '5.2f'):>5} "
                f"{f('contact_max_mm', '7.2f'):>7} {f('box_escape', '8.2f'):>8} "
                f"{f('agree_base_simulated', '7.2f'):>7}")
    lines.append("")
    lines.append("success±SE (the experiment's postcondition); Δref = success - reference (paired "
                 "SE); Δover table = the same among the releases over the table; agree = same "
                 "label as the reference (sim: releases that touch the table, all: every "
                 "release); below top = releases ending with the centre below the top and over "
                 "it (through it or stuck in it); tmo = timeouts; sink = median centre "
                 "height - (top + h) of successes; trav = mean distance from release to rest of "
                 "successes (tumbling); imp = deepest corner depth below the top during impact; "
                 "contact = deepest negative contact distance; box esc = drops into the box "
                 "ending outside its cavity; vs base = label agreement (sim) with the same step "
                 "at the default margin, iterations and release.")
    for s, r in doc["recommendation"].items():
        lines.append(f"coarsest step within the noise, {s}: success rate 1/{r['rate']} s "
                     f"(reference jitter {r['reference_jitter_pts']:.2f} pts), labels "
                     f"1/{r['labels']} s (allowed flips {r['allowed_flips_pct']:.2f}%)")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", default=Plan.experiment,
                    help="a die on a level table (die_on_table)")
    ap.add_argument("--releases", type=int, default=3000, help="random releases per size (3000)")
    ap.add_argument("--drops", type=int, default=200, help="impact and box drops per setting (200)")
    ap.add_argument("--seed", type=int, default=20240)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--json", action="store_true", help="print the JSON document on stdout")
    ap.add_argument("--out", help="also write the JSON document to this file")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    ap.add_argument("--sizes", default=",".join(SIZES), help="die sizes (small,middle,large)")
    ap.add_argument("--steps", default=",".join(map(str, STEPS)),
                    help="steps per second; the finest is the reference (240,1000,2000,4000,8000)")
    ap.add_argument("--steps-only", action="store_true",
                    help="only the time steps (no margin, iteration and perturbation settings)")
    a = ap.parse_args(argv)
    sizes = tuple(s for s in a.sizes.split(",") if s)
    steps = tuple(sorted(int(s) for s in a.steps.split(",") if s))
    if len(steps) < 2 or not sizes or not set(sizes) <= set(SIZES):
        ap.error("need at least two steps and sizes among small, middle, large")
    plan = Plan(a.experiment, sizes, steps)
    doc = run(plan, a.releases, a.drops, a.seed, a.processes, not a.quiet, not a.steps_only)
    text = sys.stderr if a.json else sys.stdout
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(doc, fh, indent=1)
    print(table(doc), file=text)
    if a.json:
        json.dump(doc, sys.stdout, indent=1)
        sys.stdout.write("\n")
        sys.stdout.flush()
    print(doc["summary"], file=text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
