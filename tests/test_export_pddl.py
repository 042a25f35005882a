"""PDDL export: independent parsers read the files, and reading gives back what was written."""
from __future__ import annotations

import io
import json
import shutil
import subprocess
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from support.export import DIE_LIMITS, DIE_TABLE_FRAME, die_document, document, release_from, write_run

from sbaes.io.safe_region import load_safe_region
from sbaes.planning import PDDLWriter, export_release, numeric_domain
from sbaes.planning.pddl import classical_domain, number, region_condition

PDDL = Path(__file__).parent / "pddl"
PARAMS = ("x", "y", "z", "roll", "pitch", "yaw")


@pytest.fixture()
def exported(tmp_path):
    run = write_run(tmp_path / "run", die_document())
    release = release_from(run, "die_on_table")
    export_release(release, run)
    return run, release


def _conjuncts(conditions) -> list:
    """Top-level conjuncts (unified-planning keeps a parsed (and ...) as one node)."""
    out = []
    for c in conditions:
        out += _conjuncts(c.args) if c.is_and() else [c]
    return out


def _body(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if not line.startswith(";"))


def test_numbers_never_negative_literals():
    assert number(-240) == ("-", "0", "0.24")
    assert number(753) == "0.753" and number(0) == "0" and number(1000) == "1"
    assert number(-3142) == ("-", "0", "3.142")


def test_no_negative_literal_in_conditions(exported):
    run, _ = exported
    for name in ("numeric_domain.pddl", "numeric_box_domain.pddl"):
        text = _body((run / "pddl" / name).read_text())
        assert "(- 0 0.2)" in text
        assert " -0" not in text and "(-0" not in text


def test_writer_wrappers_agree(exported, tmp_path):
    _, release = exported
    writer = PDDLWriter(numeric_domain("d", [release]))
    buf = io.StringIO()
    with redirect_stdout(buf):
        writer.print_domain()
    path = writer.write_domain(tmp_path / "d.pddl")
    assert buf.getvalue() == writer.get_domain() == path.read_text()


@pytest.mark.parametrize("name", ["classical_domain.pddl", "numeric_domain.pddl"])
def test_golden_files(exported, name):
    run, _ = exported
    assert _body((run / "pddl" / name).read_text()) == _body((PDDL / f"die_{name}").read_text())


def test_round_trip_through_unified_planning(exported):
    pytest.importorskip("unified_planning")
    from unified_planning.io import PDDLReader

    run, release = exported
    pddl = run / "pddl"
    cases = [("classical", classical_domain("d", [release]), "classical_domain.pddl",
              "classical_problem.pddl"),
             ("numeric", numeric_domain("d", [release]), "numeric_domain.pddl",
              "numeric_problem.pddl"),
             ("numeric", numeric_domain("d", [release], form="largest"), "numeric_box_domain.pddl",
              "numeric_problem.pddl")]
    for form, model, dom, prob in cases:
        problem = PDDLReader().parse_problem(str(pddl / dom), str(pddl / prob))
        assert sorted(a.name for a in problem.actions) == sorted(a.name for a in model.actions)
        for action in model.actions:
            assert len(_conjuncts(problem.action(action.name).preconditions)) == \
                len(action.precondition), \
                (dom, action.name)
        assert {str(g) for g in _conjuncts(problem.goals)} == {"on(die, table)", "at_rest(die)"}
        if form == "classical":
            poses = [o.name for o in problem.all_objects if o.type.name == "pose"]
            assert len(poses) == 2
    # the union form keeps one disjunct per box
    release_on = PDDLReader().parse_problem(str(pddl / "numeric_domain.pddl"),
                                            str(pddl / "numeric_problem.pddl")).action("release_on")
    ors = [p for p in _conjuncts(release_on.preconditions) if p.is_or()]
    assert len(ors) == 1 and len(ors[0].args) == len(release.region.boxes)


@pytest.mark.skipif(shutil.which("java") is None, reason="ENHSP needs a Java runtime (java on PATH)")
@pytest.mark.parametrize("domain", ["numeric_domain.pddl",
                                    pytest.param("numeric_box_domain.pddl", marks=pytest.mark.slow)])
def test_enhsp_reads_the_exported_files_themselves(exported, domain):
    """unified-planning rewrites a problem before calling ENHSP; here ENHSP's own parser
    reads our text, negative init values and (- 0 v) included."""
    enhsp = pytest.importorskip("up_enhsp.enhsp_planner")
    run, _ = exported
    out = subprocess.run(["java", "-jar", enhsp.ENHSP_JAR, "-o", str(run / "pddl" / domain),
                          "-f", str(run / "pddl" / "numeric_problem.pddl"),
                          "-planner", "sat-hmrphj"],
                         capture_output=True, text=True, timeout=60)
    assert "Problem Solved" in out.stdout, out.stdout[-2000:] + out.stderr[-2000:]
    assert "(release_on die table)" in out.stdout


def test_pyperplan_reads_the_exported_files_themselves(exported):
    pytest.importorskip("pyperplan")
    from pyperplan.pddl.parser import Parser

    run, release = exported
    parser = Parser(str(run / "pddl" / "classical_domain.pddl"),
                    str(run / "pddl" / "classical_problem.pddl"))
    domain = parser.parse_domain()
    problem = parser.parse_problem(domain)
    assert set(domain.actions) == {"release_on"}
    assert len(domain.actions["release_on"].precondition) == 3
    assert {o for o, t in problem.objects.items() if t.name == "pose"} == \
        {f"die-table-p{i}" for i in (1, 2)}


def test_poses_lie_in_the_region_and_are_certified(exported):
    run, release = exported
    doc = json.loads((run / "pddl" / "poses.json").read_text())
    region = load_safe_region(run / "safe_region.json").all
    poses = np.array([[pose[p] for p in PARAMS] for pose in doc["poses"].values()])
    assert region.contains(poses).all()
    problem = (run / "pddl" / "classical_problem.pddl").read_text()
    for name in doc["poses"]:
        assert f"(safe-release die table {name})" in problem
    # free parameters take the example release (z = 0.755, upright)
    assert set(poses[:, 3:].ravel()) == {0.0}


def test_more_poses_per_box_are_distinct_and_inside(tmp_path):
    run = write_run(tmp_path, die_document())
    release = release_from(run, "die_on_table")
    poses = release.poses(per_box=5, seed=3)
    assert len(poses) == 10 and len({tuple(p.values()) for p in poses}) == 10
    assert all(release.region.contains(p) for p in poses)


def test_stream_declaration(exported):
    run, _ = exported
    text = _body((run / "pddl" / "stream.pddl").read_text())
    assert "(:stream sample-safe-release" in text
    assert ":domain (and (Graspable ?o) (Surface ?s))" in text
    assert ":certified (safe-release ?o ?s ?p)" in text
    assert text.count("(") == text.count(")")


def test_largest_box_form_is_one_conjunction(exported):
    _, release = exported
    parts = region_condition(release.region, "?o", "largest")
    assert len(parts) == 6 and not any(p[0] == "or" for p in parts)   # x, y, z bounds
    with pytest.raises(ValueError, match="'form' parameter"):
        region_condition(release.region, "?o", "hull")


def test_empty_region_allows_no_release(tmp_path):
    pytest.importorskip("unified_planning")
    from unified_planning.io import PDDLReader
    from unified_planning.shortcuts import SequentialSimulator

    doc = document("die_on_table", "release_on", "die", "table", DIE_LIMITS, (("x",), []),
                   frame=DIE_TABLE_FRAME)
    run = write_run(tmp_path, doc)
    export_release(release_from(run, "die_on_table"), run)
    problem = PDDLReader().parse_problem(str(run / "pddl" / "numeric_domain.pddl"),
                                         str(run / "pddl" / "numeric_problem.pddl"))
    with SequentialSimulator(problem) as sim:
        state = sim.get_initial_state()
        applicable = {a.name for a, _ in sim.get_applicable_actions(state)}
    assert "release_on" not in applicable and "shift-up-x" in applicable
