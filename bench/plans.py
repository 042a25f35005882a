"""Plans executed: the release states each planner chose, simulated under the uncertainty model.

    python bench/plans.py [--json] [--n 1000] [--die RUN] [--pencil RUN] [--workers 2]

The household example (the robot holds the die, releases it on the table,
then picks the pencil up and drops it into the box) is planned through each
exported form of the two learned regions:

- ``clingo_safe_release``: clingo with ``safe_release.lp`` and the regions'
  facts chooses, among seeded candidate states, the safe one nearest the
  carry's approach pose (half the candidates uniform in the limits, half in the
  bounds of the boxes the facts name) (a #minimize over mm/mrad);
- ``numeric_enhsp``: the numeric household, ENHSP through up-enhsp; the
  release states are replayed from the plan;
- ``classical_pyperplan`` and ``classical_fast_downward``: the classical
  household, pyperplan and Fast Downward through unified-planning; the named
  poses of the plan;
- ``stream_certified``: the certified poses the PDDLStream generator
  ``sample-safe-release`` yields (``CertifiedRegion.stream_generator``).

Every unified-planning plan passes unified-planning's own plan validator
first.  Each chosen release state is then executed ``--n`` times in pybullet,
each time with a fresh perturbation of the domain's uncertainty model
(``domain/uncertainty.yaml``; the stream's poses are cycled through), so a form
has ``n = 2 * N`` executions (die and pencil).  Its success rate must reach the
threshold by the Wilson lower bound.  ``--json`` prints only
``{"forms": {FORM: {"n", "success_rate", "wilson95", "threshold"}}}``.

The run directories must hold regions learned under that model; by default
those of ``bench/uncertainty_cost.py`` (``runs/uncertainty/<experiment>/robust``).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from fractions import Fraction
from pathlib import Path

import clingo
import numpy as np

from sbaes.errors import InputError
from sbaes.io.experiments import load_setup
from sbaes.learn.validation import wilson
from sbaes.logic.postconditions import required_end_atoms
from sbaes.model.constants import PARAMETERS
from sbaes.model.streams import EXECUTION_STREAM
from sbaes.model.uncertainty import Nominal, draw
from sbaes.planning import PDDLWriter
from sbaes.planning.asp import RULES, get_asp
from sbaes.planning.certified import CertifiedRegion
from sbaes.planning.household import Household, household
from sbaes.planning.pddl import FLUENTS, named_poses
from sbaes.labeller import LabelConfig, label_states
from sbaes.stages.export import load_release
from sbaes.units import from_fact, to_fact
from sbaes.stages import Run

EXPERIMENTS = {"die": "die_on_table", "pencil": "pencil_into_box"}
# carry brings each object to a pose outside its safe region: the planner must fix it
APPROACH = {"table": {"x": 0.33, "y": -0.33, "z": 0.86, "roll": 0.0, "pitch": 0.0, "yaw": 0.0},
            "box": {"x": 0.05, "y": 0.0, "z": 0.9, "roll": 0.3, "pitch": 0.0, "yaw": 0.0}}
ENHSP = {"name": "enhsp", "params": {"params": "-planner sat-hmrphj"}}
CANDIDATES = 4000


def _si(pose_mm: dict[str, int]) -> dict[str, float]:
    return {p: from_fact(v) for p, v in pose_mm.items()}


# -- the planners ----------------------------------------------------------------------

def plan_clingo(releases, seed: int) -> dict[str, dict[str, float]]:
    """One clingo solve: per release, the safe candidate nearest its approach pose."""
    rng = np.random.default_rng(seed)
    lines = []
    for r in releases:
        region = r.regions["all"]
        # Half the candidates anywhere within the limits, half within the boxes' bounds
        # (a planner reads the safe_interval facts too); safe_release.lp decides.
        lo = np.array([region.limits[p][0] for p in PARAMETERS])
        hi = np.array([region.limits[p][1] for p in PARAMETERS])
        cands = [rng.integers(lo, hi + 1, size=(CANDIDATES // 2, len(PARAMETERS)))]
        if region.boxes:
            blo, bhi = lo.copy(), hi.copy()
            for j, p in enumerate(PARAMETERS):
                if p in region.dims:
                    blo[j] = min(b[p][0] for b in region.boxes)
                    bhi[j] = max(b[p][1] for b in region.boxes)
            cands.append(rng.integers(blo, bhi + 1, size=(CANDIDATES // 2, len(PARAMETERS))))
        cands = np.vstack(cands)
        approach = [to_fact(APPROACH[r.target][p]) for p in PARAMETERS]
        lines.append(f"approach({r.object},{r.target},{','.join(map(str, approach))}).")
        lines += [f"release_candidate({r.object},{r.target},{','.join(map(str, c))})." for c in cands]
    planner = """
        goal(O, S) :- approach(O, S, _, _, _, _, _, _).
        1 { release(O, S, X, Y, Z, R, P, W) : safe_release(O, S, X, Y, Z, R, P, W) } 1 :- goal(O, S).
        #minimize { |X-AX| + |Y-AY| + |Z-AZ| + |R-AR| + |P-AP| + |W-AW|, O, S :
                    release(O, S, X, Y, Z, R, P, W), approach(O, S, AX, AY, AZ, AR, AP, AW) }.
        #show release/8.
    """
    ctl = clingo.Control(["--opt-mode=opt"])
    ctl.load(str(RULES))
    ctl.add("base", [], get_asp(releases) + "\n".join(lines) + planner)
    ctl.ground([("base", [])])
    best = []
    ctl.solve(on_model=lambda m: best.__setitem__(slice(None), m.symbols(shown=True)))
    chosen = {}
    for sym in best:
        if sym.name == "release":
            obj = sym.arguments[0].name
            chosen[obj] = _si({p: a.number for p, a in zip(PARAMETERS, sym.arguments[2:])})
    if set(chosen) != {r.object for r in releases}:
        raise RuntimeError(f"clingo chose no safe candidate for {sorted({r.object for r in releases} - set(chosen))}")
    return chosen


def _household_problem(releases, form: str, tmp: Path):
    from unified_planning.io import PDDLReader
    h = Household(held=releases[0], later=releases[1], approach=APPROACH)
    domain, problem = household(h, form)
    writer = PDDLWriter(domain, problem)
    d = writer.write_domain(tmp / f"{form}_domain.pddl")
    p = writer.write_problem(tmp / f"{form}_problem.pddl")
    return PDDLReader().parse_problem(str(d), str(p))


def _solve_and_validate(problem, planner: dict):
    from unified_planning.engines import ValidationResultStatus
    from unified_planning.shortcuts import OneshotPlanner, PlanValidator
    with OneshotPlanner(**planner) as engine:
        result = engine.solve(problem, timeout=120)
    if not result.status.name.startswith("SOLVED"):
        raise RuntimeError(f"{planner['name']} did not solve the household: {result.status.name}")
    with PlanValidator(problem_kind=problem.kind, plan_kind=result.plan.kind) as validator:
        check = validator.validate(problem, result.plan)
    if check.status != ValidationResultStatus.VALID:
        raise RuntimeError(f"the plan of {planner['name']} is not valid: {check.status.name}")
    return result.plan


def plan_numeric(releases, tmp: Path) -> dict[str, dict[str, float]]:
    from unified_planning.shortcuts import SequentialSimulator
    problem = _household_problem(releases, "numeric", tmp)
    plan = _solve_and_validate(problem, ENHSP)
    chosen = {}
    with SequentialSimulator(problem) as sim:
        state = sim.get_initial_state()
        for ai in plan.actions:
            if ai.action.name in {r.operator.name for r in releases}:
                obj = ai.actual_parameters[0].object()
                chosen[obj.name] = {p: float(Fraction(str(state.get_value(
                    problem.fluent(FLUENTS[p])(obj)).constant_value()))) for p in PARAMETERS}
            state = sim.apply(state, ai)
    return chosen


def plan_classical(releases, tmp: Path, planner: str) -> dict[str, dict[str, float]]:
    problem = _household_problem(releases, "classical", tmp)
    plan = _solve_and_validate(problem, {"name": planner})
    poses = named_poses(list(releases))
    chosen = {}
    for ai in plan.actions:
        args = [str(a) for a in ai.actual_parameters]
        if ai.action.name in {r.operator.name for r in releases}:
            release, pose = poses[args[2]]
            chosen[release.object] = _si(pose)
    return chosen


# -- execution ---------------------------------------------------------------------------

def execute(name: str, states: np.ndarray, key: tuple[int, ...], seed: int) -> np.ndarray:
    """Labels of ``states`` (one row per execution), each under a fresh perturbation."""
    setup = load_setup(name)
    exp = setup.experiment
    model = setup.world.uncertainty
    if model is None:
        raise InputError("the domain defines no 'uncertainty' section to execute under",
                         path=setup.world.source)
    with tempfile.TemporaryDirectory() as tmp:
        end = required_end_atoms(exp, Run(setup, Path(tmp)).description.end)
    config = LabelConfig(simulation=str(Path(exp.source).resolve()), end_atoms=end, uncertainty=model)
    perturbation = draw(model, Nominal.of(setup.world, exp.object, exp.target), seed, key,
                        np.arange(len(states)))
    return label_states(config, "middle", states, perturbation=perturbation).labels


def _job(args):
    return execute(*args)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000, help="executions per chosen release state")
    parser.add_argument("--die", default="runs/uncertainty/die_on_table/robust")
    parser.add_argument("--pencil", default="runs/uncertainty/pencil_into_box/robust")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.n < 1:
        parser.error("--n must be >= 1")
    from unified_planning.shortcuts import get_environment
    get_environment().credits_stream = None

    runs = {"die": Path(args.die), "pencil": Path(args.pencil)}
    try:
        releases = [load_release(Run(load_setup(EXPERIMENTS[k]), runs[k])) for k in ("die", "pencil")]
        regions = {k: CertifiedRegion.load(runs[k] / "safe_region.json") for k in runs}
    except InputError as exc:
        print(f"error: {exc}\n(make the regions with: python bench/uncertainty_cost.py "
              f"die_on_table pencil_into_box)", file=sys.stderr)
        return 2
    threshold = min(r.threshold for r in releases)

    chosen: dict[str, dict[str, np.ndarray]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        plans = {
            "clingo_safe_release": lambda: plan_clingo(releases, args.seed),
            "numeric_enhsp": lambda: plan_numeric(releases, tmp),
            "classical_pyperplan": lambda: plan_classical(releases, tmp, "pyperplan"),
            "classical_fast_downward": lambda: plan_classical(releases, tmp, "fast-downward"),
        }
        for form, plan in plans.items():
            picked = plan()
            chosen[form] = {k: np.array([[picked[k][p] for p in PARAMETERS]]) for k in runs}
    streams = {k: regions[k].stream_generator("middle", seed=args.seed)(regions[k].object,
                                                                         regions[k].target)
               for k in runs}
    # The stream speaks world poses; every other form the region's parameters (its frame).
    chosen["stream_certified"] = {
        k: regions[k].to_parameters(np.array([next(streams[k])[0][0] for _ in range(10)]), "middle")
        for k in runs}

    jobs, where = [], {}
    for f, (form, per) in enumerate(chosen.items()):
        for r, k in enumerate(("die", "pencil")):
            states = np.resize(per[k], (args.n, len(PARAMETERS)))   # cycles the stream's poses
            for start in range(0, args.n, 500):
                jobs.append((EXPERIMENTS[k], states[start:start + 500],
                             (EXECUTION_STREAM, f, r, start), args.seed))
                where[(EXECUTION_STREAM, f, r, start)] = (form, k)
    from sbaes.sampling.executors import make_executor
    results = {form: {k: [] for k in runs} for form in chosen}
    with make_executor("local", args.workers) as pool:
        done = list(pool.map_unordered(_job, jobs))
    for job, labels in sorted(done, key=lambda d: d[0][2]):
        form, k = where[job[2]]
        results[form][k].append(labels)

    forms, detail = {}, {}
    for form, per in results.items():
        labels = np.concatenate([np.concatenate(per[k]) for k in runs])
        n, s = len(labels), int(np.sum(labels == 1))
        lo, hi = wilson(s, n)
        forms[form] = {"n": n, "success_rate": s / n, "wilson95": [float(lo), float(hi)],
                       "threshold": threshold}
        detail[form] = {k: {"success_rate": float(np.mean(np.concatenate(per[k]) == 1)),
                            "states": chosen[form][k][:3].round(4).tolist()} for k in runs}
    if not args.json:
        print(json.dumps(detail, indent=2), file=sys.stderr)
    print(json.dumps({"forms": forms}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
