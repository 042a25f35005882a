"""Family 1 at the writers, and family 5 for safe_region.json: an edited document is
refused naming the key, and nothing a user wrote reaches a logic or PDDL file raw."""
from __future__ import annotations

import json

import pytest

from sbaes.errors import InputError
from sbaes.io.experiments import load_setup
from sbaes.io.safe_region import load_safe_region
from sbaes.stages import Run
from support.export import die_document, write_run


@pytest.mark.parametrize("edit, key", [
    (lambda d: d.update(threshold=2.0), "threshold"),
    (lambda d: d.update(threshold="high"), "threshold"),
    (lambda d: d.update(limits_by_size=[]), "limits_by_size"),
    (lambda d: d.update(weights="heavy"), "weights"),
    (lambda d: d.update(weights={"mass": 1.0}), "weights.mass"),
    (lambda d: d.update(experiment="die\nsafe_box(release_on,die,table,x)."), "experiment"),
    (lambda d: d.update(target="table)) (:init"), "target"),
    (lambda d: d.update(operator=7), "operator"),
    (lambda d: d.update(parameters=["x", "y"]), "parameters"),
    (lambda d: d["limits"].update(x=[1.0, float("inf")]), "limits.x"),
])
def test_edited_documents_are_refused_naming_the_key(tmp_path, edit, key):
    doc = die_document()
    edit(doc)
    write_run(tmp_path, doc)
    with pytest.raises(InputError) as info:
        load_safe_region(tmp_path / "safe_region.json")
    assert info.value.key == key and "\n" not in str(info.value)


@pytest.mark.parametrize("data", [b"\x00\xff" * 100, b"[" * 100_000 + b"]" * 100_000,
                                  b'{"format": "sbaes.safe_region/1"'])
def test_binary_deep_or_truncated_documents_are_refused(tmp_path, data):
    (tmp_path / "safe_region.json").write_bytes(data)
    with pytest.raises(InputError):
        load_safe_region(tmp_path / "safe_region.json")


def test_a_hostile_run_directory_exports_files_clingo_and_unified_planning_read(tmp_path):
    import clingo
    from sbaes.planning.asp import RULES
    from sbaes.stages import export_step

    run = tmp_path / "run\nsafe_box(release_on,die,table,evil).\n(:init (evil))\n%"
    write_run(run, die_document())
    setup = load_setup("die_on_table")
    paths = export_step(Run(setup, run)).paths
    texts = {p.suffix: p.read_text() for p in paths}
    assert all("evil" not in line or line.lstrip().startswith((";", "%"))
               for text in texts.values() for line in text.splitlines())

    lp = [p for p in paths if p.suffix == ".lp"]
    assert lp
    for path in lp:
        ctl = clingo.Control(["--warn=none"])
        ctl.load(str(path))
        ctl.load(str(RULES))
        ctl.ground([("base", [])])
        atoms = []
        ctl.solve(on_model=lambda m: atoms.extend(m.symbols(atoms=True)))
        boxes = [a for a in atoms if a.name == "safe_box"]
        assert boxes and all("evil" not in str(a) for a in boxes)
        assert len(boxes) == len(die_document()["regions"]["all"]["boxes"])

    up = pytest.importorskip("unified_planning")
    from unified_planning.io import PDDLReader
    domains = sorted(p for p in paths if p.suffix == ".pddl" and "domain" in p.name)
    assert domains
    for domain in domains:
        problem = domain.with_name(domain.name.replace("domain", "problem"))
        if problem.exists():
            parsed = PDDLReader().parse_problem(str(domain), str(problem))
        else:
            parsed = PDDLReader().parse_problem(str(domain))
        assert "evil" not in str(parsed)
    assert up


def test_documents_learned_by_the_pipeline_still_load(tmp_path):
    doc = die_document()
    write_run(tmp_path, json.loads(json.dumps(doc)))
    assert load_safe_region(tmp_path / "safe_region.json").experiment == "die_on_table"
