"""Physics fidelity for small objects: time step, collision margin, solver iterations.

For the small (5 mm), middle (10 mm) and large (15 mm) die of ``die_on_table``
this measures, per simulator setting:

* success rate of random releases (x, y ~ U[-0.4, 0.4], centre z ~ U[0.74 + h,
  1.04], roll/pitch/yaw ~ U[-pi, pi], zero velocity; success iff at rest with
  |x|, |y| <= 0.3 and the centre within 2 mm of 0.74 + h), its difference to the
  finest reference (1/8000 s) with a paired standard error, and the per-label
  agreement with that reference.  The same releases are used for every setting.
* drops ending below the table top: releases over the table whose die ends with
  its centre below z = 0.74 although it went through the top inside the table
  (tunnelling, or stuck in the top);
* the deepest penetration on impact: drops from 1-30 cm (lowest point above the
  top) onto the table centre with a uniformly random orientation; the lowest
  corner's depth below z = 0.74 from the pose, and the deepest negative contact
  distance from pybullet.getContactPoints;
* thin bodies: drops into the pencil box (4 mm floor and walls) from 1-30 cm
  above its floor; the share that ends outside the cavity.

Settings: the steps 1/240 ... 1/8000 s at the physics.yaml margin and solver
iterations; at the step physics.yaml chooses for the size, collision margins of
1 mm (Bullet's default) and 0, and the release height shifted by 1 um (chaos);
1/240 s with a 1 mm margin (Bullet's defaults); 1/8000 s with margin 0; for the
middle die the other of 10 and 50 solver iterations at 1/240 s and the chosen step.

Run: python bench/fidelity.py [--releases N] [--drops M] [--json] [--out FILE]
     [--sizes small,middle,large] [--steps 240,1000,2000,4000,8000] [--steps-only]
Defaults (3000 releases, 200 drops, 2 processes) take about 7 minutes on 2 cores.
With --json the JSON document is the only thing on stdout (the table and the
summary go to stderr).  The last line is a one-line summary.
Results and the recommendation: docs/experiments.md, "Physics fidelity for small objects".
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

SIZES = ("small", "middle", "large")
STEPS = (240, 1000, 2000, 4000, 8000)    # 1/s
REFERENCE = 8000                          # the finest step: the reference
FLOOR = 4000                              # next finest: how well the reference is converged
TABLE_TOP = 0.74
TABLE_HALF = 0.3
RELEASE_HALF = 0.4
RELEASE_TOP = 0.3                         # m above the table top, highest centre
FLAT_TOL = 0.002                          # m, centre height tolerance of "lying flat"
MAX_TIME = 3.0                            # s
DROP_HEIGHTS = (0.01, 0.30)               # m, lowest point above the surface hit
PERTURB = 1e-6                            # m, release height shift of the chaos check
CHUNK = 40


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


# -- releases -----------------------------------------------------------------------------
def releases(n: int, seed: int, half_edge: float) -> np.ndarray:
    """(n, 6) x y z roll pitch yaw; the same uniforms for every size and setting."""
    u = np.random.default_rng(seed).random((n, 6))
    out = np.empty_like(u)
    out[:, 0] = -RELEASE_HALF + 2 * RELEASE_HALF * u[:, 0]
    out[:, 1] = -RELEASE_HALF + 2 * RELEASE_HALF * u[:, 1]
    lo = TABLE_TOP + half_edge
    out[:, 2] = lo + (TABLE_TOP + RELEASE_TOP - lo) * u[:, 2]
    out[:, 3:] = -math.pi + 2 * math.pi * u[:, 3:]
    return out


def random_quaternions(n: int, rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def lowest_offset(orn, half_extents) -> float:
    """Height of the centre above the box's lowest corner."""
    from sbaes.sim.physics import rotation
    r = rotation(orn)
    return float(sum(abs(r[2, i]) * half_extents[i] for i in range(3)))


# -- worker -------------------------------------------------------------------------------
_W: dict = {}


def _init() -> None:
    from sbaes.io.experiments import load_setup
    _W["setup"] = load_setup("die_on_table")
    _W["scenes"] = {}


def _scene(v: Variant, scene_names: tuple[str, ...]):
    """One scene per setting and worker, reused across releases (see _clear)."""
    from sbaes.sim._bullet import pybullet as p
    from sbaes.sim.scene import build_scene
    key = (v.key(), scene_names)
    sc = _W["scenes"].get(key)
    if sc is None:
        for old in _W["scenes"].values():     # one live client per worker is enough
            old.physics.close()
        _W["scenes"].clear()
        sc = build_scene(_W["setup"].world, scene_names, "die", v.size, time_step=v.dt,
                         solver_iterations=v.iterations)
        p.changeDynamics(sc.object_id, -1, collisionMargin=v.margin,
                         physicsClientId=sc.physics.client)
        got = p.getDynamicsInfo(sc.object_id, -1, physicsClientId=sc.physics.client)[-1]
        if abs(got - v.margin) > 1e-12:
            raise RuntimeError(f"collision margin {v.margin} not applied (pybullet reports {got})")
        _W["scenes"][key] = sc
    return sc


def _clear(sc) -> None:
    """Park the die far away and step once: drops contact manifolds and warm starts.

    A reused scene then gives bit-identical trajectories to a fresh one (checked
    on 300 releases at 1/240 and 1/2000 s), at 1/20 of the cost of a new client.
    """
    sc.physics.reset_pose(sc.object_id, (0.0, 0.0, 10.0), (0, 0, 0, 1))
    sc.physics.step()


def _success_chunk(v: Variant, rel: np.ndarray, start: int) -> list[tuple]:
    from sbaes.model.experiment import Release
    from sbaes.sim.settle import settle
    world = _W["setup"].world
    phys = world.physics
    g = world.sizes("die")[v.size]
    h, hd = g.half_extents[2], g.half_diagonal
    out = []
    sc = None
    for i, r in enumerate(rel):
        x, y = float(r[0]), float(r[1])
        if abs(x) - hd > TABLE_HALF or abs(y) - hd > TABLE_HALF:
            # Straight down past the edge, never touching the table: a certain failure.
            out.append((start + i, 0, "off", 0, 0.0, math.nan, math.nan))
            continue
        sc = sc or _scene(v, ("table",))
        _clear(sc)
        # (A shift in x or y would not do: the table top is translation invariant, so
        # only rounding would change.  A shift in z moves the impact on the step grid.)
        sc.release(Release(x, y, float(r[2]) + v.perturb, float(r[3]), float(r[4]), float(r[5])))
        res = settle(sc, rest_speed=phys.rest_speed, window=phys.rest_window, max_time=MAX_TIME,
                     record_every=0.001)
        pos, _ = sc.physics.pose(sc.object_id)
        on = abs(pos[0]) <= TABLE_HALF and abs(pos[1]) <= TABLE_HALF
        ok = res.status == "at_rest" and on and abs(pos[2] - (TABLE_TOP + h)) <= FLAT_TOL
        below = 0
        if pos[2] < TABLE_TOP:
            # Where did the whole die first get below the top?  Inside the footprint is
            # tunnelling; past the edge is an honest fall (it may roll under the table).
            cross = next((f for _, f in res.frames if f[2] < TABLE_TOP - hd), None)
            if cross is None:
                below = int(on)                       # stuck in the top
            else:
                below = int(abs(cross[0]) < TABLE_HALF - hd and abs(cross[1]) < TABLE_HALF - hd)
        sink = pos[2] - (TABLE_TOP + h) if ok else math.nan
        # How far it tumbled and slid: release to rest, for those at rest on the table.
        travel = math.hypot(pos[0] - x, pos[1] - y) if ok else math.nan
        out.append((start + i, int(ok), res.status, below, float(res.time), sink, travel))
    return out


def _impact_chunk(v: Variant, seed: int, start: int, n: int) -> list[tuple]:
    """Drops onto the table centre: deepest corner depth and contact penetration."""
    from sbaes.sim._bullet import pybullet as p
    from sbaes.sim.physics import rotation
    world = _W["setup"].world
    g = world.sizes("die")[v.size]
    he = np.asarray(g.half_extents)
    rng = np.random.default_rng([seed, 1, start])
    heights = rng.uniform(*DROP_HEIGHTS, size=n)
    quats = random_quaternions(n, rng)
    sc = _scene(v, ("table",))
    ph, body, table = sc.physics, sc.object_id, sc.ids["table"]
    out = []
    for k in range(n):
        q = tuple(float(c) for c in quats[k])
        z0 = TABLE_TOP + heights[k] + lowest_offset(q, he)
        _clear(sc)
        ph.reset_pose(body, (0.0, 0.0, z0), q)
        steps = int(math.ceil((math.sqrt(2 * heights[k] / 9.81) + 0.15) / ph.time_step))
        deepest = contact = 0.0
        for _ in range(steps):
            ph.step()
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=ph.client)
            r = rotation(orn)
            low = pos[2] - float(np.abs(r[2]) @ he)
            deepest = max(deepest, TABLE_TOP - low)
            for pt in p.getContactPoints(body, table, physicsClientId=ph.client):
                contact = max(contact, -pt[8])
        out.append((start + k, float(heights[k]), deepest, contact))
    return out


def _box_chunk(v: Variant, seed: int, start: int, n: int) -> list[tuple]:
    """Drops into the pencil box onto its 4 mm floor: does the die end outside the cavity?"""
    from sbaes.model.experiment import Release
    world = _W["setup"].world
    box = world.containers["box"]
    g = world.sizes("die")[v.size]
    hd = g.half_diagonal
    (xl, xh), (yl, yh), (zl, zh) = box.cavity
    rng = np.random.default_rng([seed, 2, start])
    sc = _scene(v, ("table", "box"))
    ph, body = sc.physics, sc.object_id
    out = []
    for k in range(n):
        hgt = rng.uniform(*DROP_HEIGHTS)
        x = rng.uniform(xl + hd + 0.001, xh - hd - 0.001)
        y = rng.uniform(yl + hd + 0.001, yh - hd - 0.001)
        rpy = rng.uniform(-math.pi, math.pi, size=3)
        _clear(sc)
        sc.release(Release(x, y, zl + hd + hgt, *map(float, rpy)))
        ph.step(int(math.ceil((math.sqrt(2 * hgt / 9.81) + 0.5) / ph.time_step)))
        pos, _ = ph.pose(body)
        inside = xl <= pos[0] <= xh and yl <= pos[1] <= yh and pos[2] >= zl
        out.append((start + k, int(not inside)))
    return out


def _task(task):
    kind, v, a, b = task[:4]
    if kind == "success":
        return kind, v, _success_chunk(v, task[4], a)
    if kind == "impact":
        return kind, v, _impact_chunk(v, task[4], a, b - a)
    return kind, v, _box_chunk(v, task[4], a, b - a)


# -- plan and statistics --------------------------------------------------------------------
def variants(world, full: bool = True) -> tuple[list[Variant], dict[str, int]]:
    """The settings to run, and the step physics.yaml chooses per size."""
    phys = world.physics
    m0, it0 = phys.collision_margin, phys.solver_iterations
    chosen = {s: int(round(1.0 / phys.time_step(g))) for s, g in world.sizes("die").items()}
    vs = []
    for s in SIZES:
        vs += [Variant(s, r, m0, it0) for r in STEPS]
        if not full:
            continue
        c = chosen[s]
        for m in (0.001, 0.0):
            vs.append(Variant(s, c, m, it0))
        vs.append(Variant(s, 240, 0.001, it0))                  # Bullet's defaults
        vs.append(Variant(s, c, m0, it0, PERTURB))              # pure chaos at the chosen step
        vs.append(Variant(s, REFERENCE, 0.0, it0))              # is the reference's margin harmless?
    c = chosen["middle"]
    other = 50 if it0 != 50 else 10
    if full and "middle" in SIZES:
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


def run(n_rel: int, n_drops: int, seed: int, procs: int, progress, full: bool = True) -> dict:
    from sbaes.io.experiments import load_setup
    world = load_setup("die_on_table").world
    vs, chosen = variants(world, full)
    sizes = world.sizes("die")
    rels = {s: releases(n_rel, seed, sizes[s].half_extents[2]) for s in SIZES}
    tasks = []
    for v in vs:
        for a in range(0, n_rel, CHUNK):
            b = min(n_rel, a + CHUNK)
            tasks.append(("success", v, a, b, rels[v.size][a:b]))
        if v.perturb == 0.0:
            for a in range(0, n_drops, CHUNK):
                b = min(n_drops, a + CHUNK)
                tasks.append(("impact", v, a, b, seed))
                tasks.append(("box", v, a, b, seed))
    tasks.sort(key=lambda t: -t[1].rate * (t[3] - t[2]) * (3 if t[0] == "success" else 1))
    res = {v: {"success": [], "impact": [], "box": []} for v in vs}
    t0 = time.time()
    ctx = mp.get_context("forkserver")
    with ctx.Pool(procs, initializer=_init) as pool:
        for k, (kind, v, rows) in enumerate(pool.imap_unordered(_task, tasks), 1):
            res[v][kind] += rows
            if progress and (k % max(1, len(tasks) // 20) == 0 or k == len(tasks)):
                print(f"  {k}/{len(tasks)} chunks, {time.time() - t0:.0f} s", file=sys.stderr,
                      flush=True)
    wall = time.time() - t0

    doc = {"releases": n_rel, "drops": n_drops, "seed": seed, "processes": procs,
           "wall_seconds": round(wall, 1), "reference_rate": REFERENCE, "floor_rate": FLOOR,
           "chosen_rate": chosen, "physics_yaml": {
               "time_steps": [list(t) for t in world.physics.time_steps],
               "collision_margin": world.physics.collision_margin,
               "solver_iterations": world.physics.solver_iterations,
               "rest_speed": world.physics.rest_speed, "rest_window": world.physics.rest_window},
           "sizes": {}}
    for s in SIZES:
        ref = next(v for v in vs if v.size == s and v.rate == REFERENCE and v.perturb == 0
                   and v.margin == world.physics.collision_margin
                   and v.iterations == world.physics.solver_iterations)
        rows = {}
        labels = {}
        for v in (v for v in vs if v.size == s):
            sr = sorted(res[v]["success"])
            labels[v] = np.array([r[1] for r in sr], dtype=int)
        rl = labels[ref]
        sim = np.array([r[2] != "off" for r in sorted(res[ref]["success"])])
        over = np.array([abs(r[0]) <= TABLE_HALF and abs(r[1]) <= TABLE_HALF for r in rels[s]])
        for v in (v for v in vs if v.size == s):
            sr = sorted(res[v]["success"])
            lab = labels[v]
            d, se = paired(lab, rl)
            below = np.array([r[3] for r in sr])
            status = [r[2] for r in sr]
            sinks = np.array([r[5] for r in sr if not math.isnan(r[5])])
            travel = np.array([r[6] for r in sr if not math.isnan(r[6])])
            imp = res[v]["impact"]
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
                "timeouts": int(sum(st == "timeout" for st in status)),
                "rest_sink_mm": round(1e3 * float(np.median(sinks)), 3) if len(sinks) else None,
                "travel_mean_mm": round(1e3 * float(travel.mean()), 1) if len(travel) else None,
                "settle_mean_s": round(float(np.mean([r[4] for r in sr if r[2] != "off"])), 3),
            }
            if imp:
                deep = np.array([r[2] for r in imp])
                cont = np.array([r[3] for r in imp])
                row.update({"impact_max_mm": round(1e3 * deep.max(), 2),
                            "impact_p95_mm": round(1e3 * float(np.percentile(deep, 95)), 2),
                            "impact_median_mm": round(1e3 * float(np.median(deep)), 2),
                            "contact_max_mm": round(1e3 * cont.max(), 2)})
            if box:
                row["box_escape"] = round(100 * np.mean([r[1] for r in box]), 2)
            # Against the same step with the default margin and iterations, unperturbed:
            # what this one change alone does to the labels.
            base = Variant(v.size, v.rate, ref.margin, ref.iterations)
            if base != v and base in labels:
                row["base"] = base.key()
                row["agree_base_simulated"] = round(100 * (lab[sim] == labels[base][sim]).mean(), 2)
                row["flips_base"] = int((lab != labels[base]).sum())
            rows[v.key()] = row
        fl = next(v for v in vs if v.size == s and v.rate == FLOOR and v.perturb == 0
                  and v.margin == ref.margin and v.iterations == ref.iterations)
        doc["sizes"][s] = {
            "edge_mm": round(2e3 * sizes[s].half_extents[2], 2),
            "simulated_releases": int(sim.sum()), "over_table": int(over.sum()),
            "reference": ref.key(), "floor": fl.key(),
            "floor_agree_simulated": rows[fl.key()]["agree_simulated"],
            "chaos_agree_simulated": next(
                (r["agree_base_simulated"] for r in rows.values() if r["perturb"]), None),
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
    for s, d in doc["sizes"].items():
        n = d["simulated_releases"]
        floor_row = d["variants"][d["floor"]]
        jitter = abs(floor_row["diff_ref"])
        floor = 1 - d["floor_agree_simulated"] / 100
        allowed = 100 * (floor + 2 * math.sqrt(max(floor * (1 - floor), 1e-12) / n))
        rate_ok = labels_ok = None
        for rate in STEPS[:-1]:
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
        out[s] = {"rate": rate_ok or REFERENCE, "labels": labels_ok or REFERENCE,
                  "reference_jitter_pts": round(jitter, 2), "allowed_flips_pct": round(allowed, 2)}
    return out


def summary(doc: dict) -> str:
    parts = []
    for s, d in doc["sizes"].items():
        v = d["variants"]
        coarse = next(r for r in v.values() if r["rate"] == STEPS[0] and not r["perturb"]
                      and r["margin"] == doc["physics_yaml"]["collision_margin"]
                      and r["iterations"] == doc["physics_yaml"]["solver_iterations"])
        ch = doc["chosen_rate"][s]
        cho = next((r for r in v.values() if r["rate"] == ch and not r["perturb"]
                    and r["margin"] == doc["physics_yaml"]["collision_margin"]
                    and r["iterations"] == doc["physics_yaml"]["solver_iterations"]), None)
        if cho is None:
            cho = coarse
            ch = STEPS[0]
        rec = doc["recommendation"][s]
        parts.append(f"{s} {d['edge_mm']:g} mm: 1/{STEPS[0]} {coarse['diff_ref']:+.1f} pts, "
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
                     f"{d['simulated_releases']} simulated (the rest pass the table's edge), "
                     f"{d['over_table']} over the table; reference 1/{REFERENCE} s; "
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
    lines.append("success±SE; Δref = success - reference (paired SE); Δover table = the same among the "
                 "releases over the table (|x|,|y| <= 0.3); agree = same label as the "
                 "reference (sim: releases that touch the table, all: every release); below top = "
                 "over-table releases ending with the centre below z=0.74 after passing the top "
                 "inside the table; tmo = timeouts of 3 s; sink = median centre height - (0.74 + h) "
                 "of successes; trav = mean distance from release to rest of successes (tumbling); imp = deepest corner depth below the top during impact; contact = "
                 "deepest negative contact distance; box esc = drops into the box ending outside "
                 "its cavity; vs base = label agreement (sim) with the same step at the default margin, "
                 "iterations and release.")
    for s, r in doc["recommendation"].items():
        lines.append(f"coarsest step within the noise, {s}: success rate 1/{r['rate']} s "
                     f"(reference jitter {r['reference_jitter_pts']:.2f} pts), labels "
                     f"1/{r['labels']} s (allowed flips {r['allowed_flips_pct']:.2f}%)")
    return "\n".join(lines)


def main(argv=None) -> int:
    global SIZES, STEPS, REFERENCE, FLOOR
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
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
    SIZES = tuple(s for s in a.sizes.split(",") if s)
    STEPS = tuple(sorted(int(s) for s in a.steps.split(",") if s))
    if len(STEPS) < 2 or not set(SIZES) <= {"small", "middle", "large"}:
        ap.error("need at least two steps and sizes among small, middle, large")
    REFERENCE, FLOOR = STEPS[-1], STEPS[-2]
    doc = run(a.releases, a.drops, a.seed, a.processes, not a.quiet, not a.steps_only)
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
