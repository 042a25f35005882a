"""Off-the-shelf planners solve the household example through the exported regions.

Classical form: pyperplan (up-pyperplan); numeric form: ENHSP (up-enhsp, Java).
The chosen release poses must lie in the region, and the die's must succeed
when simulated.
"""
from __future__ import annotations

import shutil
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

up = pytest.importorskip("unified_planning")
from support.export import die_document, pencil_document, release_from, write_run  # noqa: E402
from unified_planning.io import PDDLReader  # noqa: E402
from unified_planning.shortcuts import (  # noqa: E402
    OneshotPlanner,
    SequentialSimulator,
    get_environment,
)

from sbaes.io.safe_region import load_safe_region  # noqa: E402
from sbaes.planning import PDDLWriter  # noqa: E402
from sbaes.planning.household import Household, household  # noqa: E402
from sbaes.planning.pddl import FLUENTS, named_poses  # noqa: E402
from sbaes.stages import Run

pytestmark = pytest.mark.planning
get_environment().credits_stream = None
PARAMS = ("x", "y", "z", "roll", "pitch", "yaw")
# up-enhsp's default (hadd, gbfs) wanders for minutes over the disjunctive region;
# helpful actions with jumping solve it in well under a second (docs/planning.md).
ENHSP = {"name": "enhsp", "params": {"params": "-planner sat-hmrphj"}}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    die_run = write_run(base / "die_on_table", die_document())
    pencil_run = write_run(base / "pencil_into_box", pencil_document())
    return {"die": (die_run, release_from(die_run, "die_on_table")),
            "pencil": (pencil_run, release_from(pencil_run, "pencil_into_box"))}


def _household(runs, form, tmp_path):
    h = Household(held=runs["die"][1], later=runs["pencil"][1],
                  # carry brings each object to a pose outside its safe region
                  approach={"table": {"x": 0.33, "y": -0.33, "z": 0.86, "roll": 0.0,
                                      "pitch": 0.0, "yaw": 0.0},
                            "box": {"x": 0.05, "y": 0.0, "z": 0.9, "roll": 0.3,
                                    "pitch": 0.0, "yaw": 0.0}})
    domain, problem = household(h, form)
    writer = PDDLWriter(domain, problem)
    d = writer.write_domain(tmp_path / f"{form}_domain.pddl")
    p = writer.write_problem(tmp_path / f"{form}_problem.pddl")
    return d, p


def _simulate_die(runs, poses: np.ndarray, tmp_path: Path) -> np.ndarray:
    from sbaes.io.experiments import load_setup
    from sbaes.labeller import LabelConfig, label_states

    setup = load_setup("die_on_table")
    end = Run(setup, tmp_path / "describe").description.end
    labels = label_states(LabelConfig(simulation=setup.experiment.source,
                                      end_atoms=tuple(end)), "middle", poses)
    return labels.labels


def _inside(run_dir: Path, pose: dict[str, float]) -> bool:
    region = load_safe_region(run_dir / "safe_region.json").all
    return bool(region.contains(np.array([[pose[p] for p in PARAMS]]))[0])


def test_classical_household_is_solved_by_pyperplan(runs, tmp_path):
    d, p = _household(runs, "classical", tmp_path)
    problem = PDDLReader().parse_problem(str(d), str(p))
    with OneshotPlanner(name="pyperplan") as planner:
        result = planner.solve(problem)
    assert result.status.name.startswith("SOLVED"), result.status
    actions = [(a.action.name, [str(x) for x in a.actual_parameters]) for a in result.plan.actions]
    names = [n for n, _ in actions]
    assert names.index("release_on") < names.index("pick") < names.index("drop_into")
    poses = named_poses([runs["die"][1], runs["pencil"][1]])
    die_pose = None
    for name, args in actions:
        if name in ("release_on", "drop_into"):
            release, pose = poses[args[2]]
            si = {k: v / 1000 for k, v in pose.items()}
            run_dir = runs["die" if release.object == "die" else "pencil"][0]
            assert release.object == args[0] and release.target == args[1]
            assert _inside(run_dir, si), (name, args, si)
            if name == "release_on":
                die_pose = si
    labels = _simulate_die(runs, np.array([[die_pose[k] for k in PARAMS]]), tmp_path)
    assert labels.tolist() == [1]


def _release_states(problem, plan) -> list[tuple[str, str, dict[str, float]]]:
    """Replay the plan; the held object's fluents at every release action."""
    out = []
    with SequentialSimulator(problem) as sim:
        state = sim.get_initial_state()
        for ai in plan.actions:
            if ai.action.name in ("release_on", "drop_into"):
                obj = ai.actual_parameters[0].object()
                values = {p: Fraction(str(state.get_value(
                    problem.fluent(FLUENTS[p])(obj)).constant_value())) for p in PARAMS}
                out.append((ai.action.name, obj.name, {p: float(v) for p, v in values.items()}))
            state = sim.apply(state, ai)
            assert state is not None, f"{ai} not applicable"
    return out


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("java") is None, reason="ENHSP needs a Java runtime (java on PATH)")
def test_numeric_household_is_solved_by_enhsp(runs, tmp_path):
    d, p = _household(runs, "numeric", tmp_path)
    problem = PDDLReader().parse_problem(str(d), str(p))
    with OneshotPlanner(**ENHSP) as planner:
        result = planner.solve(problem, timeout=60)
    assert result.status.name.startswith("SOLVED"), result.status
    releases = _release_states(problem, result.plan)
    assert [name for name, _, _ in releases] == ["release_on", "drop_into"]
    shifts = [a.action.name for a in result.plan.actions if a.action.name.startswith("shift")]
    assert shifts, "the approach poses are unsafe, so the planner must shift"
    for name, obj, pose in releases:
        assert _inside(runs[obj][0], pose), (name, obj, pose)
    die = releases[0][2]
    labels = _simulate_die(runs, np.array([[die[k] for k in PARAMS]]), tmp_path)
    assert labels.tolist() == [1]


@pytest.mark.slow
def test_unsafe_approach_without_shift_moves_is_unsolvable(runs, tmp_path):
    """Control: the region really constrains the plan (no shift moves, unsafe approach)."""
    d, p = _household(runs, "numeric", tmp_path)
    text = d.read_text()
    cut = text.index("  (:action shift-up-x")
    d.write_text(text[:cut] + ")\n")
    problem = PDDLReader().parse_problem(str(d), str(p))
    with OneshotPlanner(**ENHSP) as planner:
        result = planner.solve(problem, timeout=60)
    assert result.status.name == "UNSOLVABLE_PROVEN", result.status
    assert result.plan is None, result.plan
