"""Family 4: a step refuses a run directory of another experiment or configuration,
naming what changed, and overwrites nothing."""
from __future__ import annotations

import json

import pytest

from sbaes.cli import main
from sbaes.errors import StoreError
from sbaes.io.experiments import load_setup
from sbaes.stages.identity import claim_run
from tests.hostile._edit import edit


def _setup(project, name="die_on_table"):
    return load_setup(project / "simulations" / f"{name}.yaml")


def test_a_run_of_another_experiment_is_refused(project_copy, tmp_path):
    run = tmp_path / "run"
    claim_run(_setup(project_copy), run)
    with pytest.raises(StoreError, match=r"belongs to experiment 'die_on_table', not 'pencil_into_box'"):
        claim_run(_setup(project_copy, "pencil_into_box"), run)


def test_an_edited_world_is_named(project_copy, tmp_path):
    run = tmp_path / "run"
    claim_run(_setup(project_copy), run)
    edit(project_copy / "domain" / "surfaces.yaml", "lateral_friction: 0.5", "lateral_friction: 0.9")
    with pytest.raises(StoreError, match=r"changed: scene.table.material.lateral_friction\)"):
        claim_run(_setup(project_copy), run)


def test_a_run_made_before_run_json_is_checked_by_its_description(project_copy, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "description.lp").write_text("% Description of the example simulation of die_on_table.\n"
                                        "end(at_rest(die)).\n")
    with pytest.raises(StoreError, match="belongs to experiment 'die_on_table'"):
        claim_run(_setup(project_copy, "pencil_into_box"), run)


def test_the_description_and_a_free_text_do_not_count(project_copy, tmp_path):
    run = tmp_path / "run"
    claim_run(_setup(project_copy), run)
    edit(project_copy / "simulations" / "die_on_table.yaml", "description: A 10", "description: One")
    claim_run(_setup(project_copy), run)


def test_limits_into_a_foreign_run_keeps_its_limits(project_copy, tmp_path, capsys):
    run = tmp_path / "run"
    sims = project_copy / "simulations"
    assert main(["limits", str(sims / "die_on_table.yaml"), "--run", str(run)]) == 0
    before = (run / "limits.json").read_text()
    capsys.readouterr()
    assert main(["limits", str(sims / "pencil_into_box.yaml"), "--run", str(run)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "belongs to experiment 'die_on_table'" in err
    assert (run / "limits.json").read_text() == before


@pytest.mark.slow
def test_learn_from_labels_of_an_old_configuration_is_refused(project_copy, tmp_path, capsys):
    run = tmp_path / "run"
    sim = str(project_copy / "simulations" / "die_on_table.yaml")
    assert main(["label", sim, "--samples", "8", "--workers", "1", "--run", str(run)]) == 0
    manifest = (run / "samples" / "manifest.json").read_text()
    edit(project_copy / "domain" / "surfaces.yaml", "lateral_friction: 0.5", "lateral_friction: 0.9")
    capsys.readouterr()
    for argv in (["learn", sim, "--run", str(run)], ["export", sim, "--run", str(run)],
                 ["label", sim, "--samples", "8", "--workers", "1", "--run", str(run)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "scene.table.material.lateral_friction" in err, err
    assert (run / "samples" / "manifest.json").read_text() == manifest
    # the store's own check, for a run directory without run.json
    (run / "run.json").unlink()
    assert main(["learn", sim, "--run", str(run)]) == 2
    err = capsys.readouterr().err
    assert "were labelled with another configuration" in err and "lateral_friction" in err
    assert json.loads(manifest)["config"]["scene"]["table"]["material"]["lateral_friction"] == 0.5
