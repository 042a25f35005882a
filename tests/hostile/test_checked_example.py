"""The example must do what its operator promises, and its description stays as written:
a failed example or an edited description.lp never becomes the success condition."""
from __future__ import annotations

from pathlib import Path

import pytest

from hostile._edit import append, edit

from sbaes.cli import main


def _sbaes(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _simulation(project: Path) -> Path:
    return project / "simulations" / "die_on_table.yaml"


def test_an_example_that_falls_off_the_table_is_refused_by_describe(capsys, project_copy):
    sim = edit(_simulation(project_copy), "release: {x: 0.0,", "release: {x: 0.45,")
    code, out, err = _sbaes(capsys, "describe", sim, "--run", project_copy / "run")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "release_on" in err
    assert "on(die,table) does not hold" in err and "on_floor(die)" in err
    assert str(sim) in err and "release" in err
    assert not (project_copy / "run" / "description.lp").exists()


def test_a_failed_example_never_becomes_the_success_rule_of_limits(capsys, project_copy):
    sim = edit(_simulation(project_copy), "release: {x: 0.0,", "release: {x: 0.45,")
    code, out, err = _sbaes(capsys, "limits", sim, "--run", project_copy / "run")
    assert code == 2 and "success requires" not in out
    assert not (project_copy / "run" / "limits.json").exists()


def test_an_example_that_starts_below_the_table_top_breaks_the_precondition(capsys, project_copy):
    sim = edit(_simulation(project_copy), "z: 0.755,", "z: 0.2,")
    code, _, err = _sbaes(capsys, "describe", sim, "--run", project_copy / "run")
    assert code == 2 and "above(die,table)" in err


def test_an_edited_description_is_refused_not_learned_from(capsys, project_copy):
    sim, run = _simulation(project_copy), project_copy / "run"
    assert _sbaes(capsys, "limits", sim, "--run", run)[0] == 0
    append(run / "description.lp", "end(on_floor(die)).\n")
    code, out, err = _sbaes(capsys, "limits", sim, "--run", run)
    assert code == 2 and out == ""
    assert "description.lp" in err and "changed since sbaes wrote it" in err
    # describe writes it again, and the run is usable once more
    assert _sbaes(capsys, "describe", sim, "--run", run)[0] == 0
    code, out, _ = _sbaes(capsys, "limits", sim, "--run", run)
    assert code == 0 and "on_floor" not in out


def test_an_unchanged_description_and_limits_are_read_back_not_derived_again(capsys, project_copy):
    sim, run = _simulation(project_copy), project_copy / "run"
    assert _sbaes(capsys, "limits", sim, "--run", run)[0] == 0
    first = (run / "limits.json").stat().st_mtime_ns
    assert _sbaes(capsys, "limits", sim, "--run", run)[0] == 0
    assert (run / "limits.json").stat().st_mtime_ns == first
    # limits.json edited by hand: derived again, not believed
    (run / "limits.json").write_text('{"small": {}}')
    code, out, _ = _sbaes(capsys, "limits", sim, "--run", run, "--json")
    assert code == 0 and '"small": {"x"' in out


def test_a_region_of_another_object_is_refused_by_export_and_diagnose(capsys, tmp_path):
    from support.export import die_document, write_run
    for key, value in (("object", "pencil"), ("operator", "drop_into"), ("target", "box")):
        run = write_run(tmp_path / key, {**die_document(), key: value})
        code, out, err = _sbaes(capsys, "export", "die_on_table", "--run", run)
        assert code == 2 and out == "" and err.count("\n") == 1
        assert f"names {key} '{value}'" in err and "safe_region.json" in err
        assert not (run / "safe_region.lp").exists()
        code, _, err = _sbaes(capsys, "predict", "die_on_table", "--release", "x=0,y=0,z=0.76",
                              "--run", run)
        assert code == 2 and f"names {key}" in err


@pytest.mark.parametrize("link", ["pddl", "figures", "samples", "samples/.lock", "report.md"])
def test_no_step_writes_through_a_link_out_of_the_run(capsys, tmp_path, link):
    from support.export import die_document, write_run
    run = write_run(tmp_path / "run", die_document())
    outside = tmp_path / "elsewhere"
    if "/" in link:
        (run / "samples").mkdir()
    else:
        outside.mkdir()
    (run / link).symlink_to(outside)          # dangling for the lock: open() would create it
    for argv in (["export", "die_on_table"], ["label", "die_on_table", "--samples", "5"]):
        code, out, err = _sbaes(capsys, *argv, "--run", run)
        assert code == 2 and err.count("\n") == 1 and "outside the run directory" in err
    assert not outside.exists() or not any(outside.iterdir())


def test_a_body_twice_in_the_scene_is_refused(project_copy):
    from hostile._edit import refused
    edit(_simulation(project_copy), "scene: [table]", "scene: [table, table]")
    assert refused(project_copy, match="'table' is in the scene twice").key == "scene.1"


@pytest.mark.parametrize("release, what", [
    ("()", "leaves out x y z roll pitch yaw"),
    ("(x x x)", "names x twice"),
    ("(x y z)", "leaves out roll pitch yaw"),
])
def test_a_release_list_other_than_the_six_parameters_is_refused(project_copy, release, what):
    from hostile._edit import refused
    edit(project_copy / "operators" / "release_on.pddl", ":release (x y z roll pitch yaw)",
         f":release {release}")
    error = refused(project_copy, match=what)
    assert error.path.endswith("release_on.pddl") and error.line is not None


def test_time_step_tiers_that_stop_short_of_a_size_are_refused(project_copy):
    from hostile._edit import refused
    edit(project_copy / "domain" / "physics.yaml", "{up_to_extent: .inf, step: 0.001}",
         "{up_to_extent: 0.02, step: 0.001}")
    error = refused(project_copy, match="the last tier ends at up_to_extent 0.02 m")
    assert error.key == "physics.time_steps" and error.path.endswith("physics.yaml")


@pytest.mark.parametrize("key", ["domain", "operators"])
def test_a_missing_folder_says_how_to_name_it(project_copy, key):
    import shutil
    from hostile._edit import refused
    shutil.rmtree(project_copy / key)
    error = refused(project_copy, match=f"the {key} folder .* is not found")
    assert error.key == key and f"'{key}: PATH'" in str(error)


@pytest.fixture(scope="module")
def small_store(tmp_path_factory):
    run = tmp_path_factory.mktemp("store") / "run"
    assert main(["label", "die_on_table", "--samples", "5", "--workers", "1", "--run", str(run)]) == 0
    return run


@pytest.mark.parametrize("corrupt", [
    lambda m: m["samples_per_size"].update(small="many"),
    lambda m: m.update(seed="3"),
    lambda m: m["chunks"][0].update(rows="5"),
    lambda m: m["chunks"][0].update(file="../../../elsewhere.parquet"),
    lambda m: m["chunks"][0].update(size="../small"),
    lambda m: m["chunks"].append(dict(m["chunks"][0])),
])
def test_a_corrupt_manifest_is_refused_by_label_and_learn(capsys, tmp_path, small_store, corrupt):
    import json
    import shutil
    run = tmp_path / "run"
    shutil.copytree(small_store, run)
    manifest = run / "samples" / "manifest.json"
    data = json.loads(manifest.read_text())
    corrupt(data)
    manifest.write_text(json.dumps(data))
    for argv in (["label", "die_on_table", "--samples", "5"], ["learn", "die_on_table"]):
        code, _, err = _sbaes(capsys, *argv, "--workers", "1", "--run", run)
        assert code == 2 and err.count("\n") <= 2 and "manifest.json" in err
        assert "Traceback" not in err


def test_limits_says_where_the_robots_reach_caps_a_range(capsys, project_copy):
    sim, run = _simulation(project_copy), project_copy / "run"
    code, out, _ = _sbaes(capsys, "limits", sim, "--run", run)
    assert code == 0 and "reach caps" not in out
    edit(project_copy / "domain" / "robot.yaml", "z: [0.6, 1.3]", "z: [0.6, 0.9]")
    code, out, _ = _sbaes(capsys, "limits", sim, "--run", project_copy / "capped")
    assert code == 0 and "the robot's reach caps: large z (high)" in out


def test_a_link_out_behind_a_link_inside_the_run_is_refused_too(capsys, tmp_path):
    from support.export import die_document, write_run
    run = write_run(tmp_path / "run", die_document())
    (run / "sub").mkdir()
    outside = tmp_path / "outside.png"
    outside.write_bytes(b"keep")
    (run / "sub" / "scene.png").symlink_to(outside)
    (run / "figures").symlink_to(run / "sub")
    code, _, err = _sbaes(capsys, "plot", "die_on_table", "--run", run)
    assert code == 2 and "outside the run directory" in err
    assert outside.read_bytes() == b"keep"


def test_a_loop_of_links_in_the_run_is_one_line_not_a_traceback(capsys, tmp_path):
    from support.export import die_document, write_run
    run = write_run(tmp_path / "run", die_document())
    (run / "loop1").symlink_to(run / "loop2")
    (run / "loop2").symlink_to(run / "loop1")
    code, _, err = _sbaes(capsys, "export", "die_on_table", "--run", run)
    assert code in (0, 2) and "Traceback" not in err and err.count("\n") <= 1


def test_export_to_a_mistyped_run_leaves_nothing_behind(capsys, tmp_path):
    code, _, err = _sbaes(capsys, "export", "die_on_table", "--run", tmp_path / "typo")
    assert code == 2 and "safe_region.json" in err
    assert not (tmp_path / "typo").exists()


def test_diagnose_against_a_region_that_bounds_no_parameter(capsys, tmp_path, small_store):
    import json
    import shutil
    from support.documents import document
    run = tmp_path / "run"
    shutil.copytree(small_store, run)
    limits = {"x": [-0.4, 0.4], "y": [-0.4, 0.4], "z": [0.0, 0.3], "roll": [-3.1416, 3.1416],
              "pitch": [-3.1416, 3.1416], "yaw": [-3.1416, 3.1416]}
    from support.documents import DIE_TABLE_FRAME
    doc = document("die_on_table", "release_on", "die", "table", limits, ((), [{}]),
                   frame=DIE_TABLE_FRAME)
    (run / "safe_region.json").write_text(json.dumps(doc))
    code, out, err = _sbaes(capsys, "diagnose", "die_on_table", "--release", "x=0,y=0,z=0.755",
                            "--trials", "10", "--run", run)
    assert code in (0, 1) and "Traceback" not in err and "verdict" in out


def test_an_edited_adaptive_setting_in_the_manifest_is_refused(capsys, tmp_path, small_store):
    import json
    import shutil
    run = tmp_path / "run"
    shutil.copytree(small_store, run)
    manifest = run / "samples" / "manifest.json"
    data = json.loads(manifest.read_text())
    data["config"]["bogus"] = 1                      # its config_hash no longer matches
    manifest.write_text(json.dumps(data))
    code, _, err = _sbaes(capsys, "learn", "die_on_table", "--workers", "1", "--run", run)
    assert code == 2 and "config_hash" in err and "manifest.json" in err


def test_a_region_learned_under_an_impossible_uncertainty_names_the_document(capsys, tmp_path):
    from support.export import die_document, write_run
    doc = die_document()
    doc["scene"] = {"uncertainty": {"ranges": {"position": [-5.0, 5.0]}}}
    run = write_run(tmp_path / "run", doc)
    code, _, err = _sbaes(capsys, "diagnose", "die_on_table", "--release", "x=0,y=0,z=0.755",
                          "--trials", "5", "--run", run)
    assert code == 2 and err.count("\n") == 1
    assert "safe_region.json" in err and "scene.uncertainty" in err and "±0.5 m" in err


def test_a_region_edited_after_learn_is_refused(capsys, tmp_path, small_store):
    import shutil
    run = tmp_path / "run"
    shutil.copytree(small_store, run)
    assert main(["learn", "die_on_table", "--workers", "1", "--validation-samples", "40",
                 "--run", str(run)]) in (0, 1)
    capsys.readouterr()
    path = run / "safe_region.json"
    path.write_text(path.read_text().replace('"threshold": 0.9', '"threshold": 0.5', 1))
    for verb in (["export"], ["predict", "--release", "x=0,y=0,z=0.755"]):
        code, _, err = _sbaes(capsys, verb[0], "die_on_table", *verb[1:], "--run", run)
        assert code == 2 and "changed since 'sbaes learn' wrote it" in err


@pytest.mark.parametrize("tamper, key", [
    (lambda d: d["validation"]["all"].update(passed=True), "validation.all.passed"),
    (lambda d: d["validation"]["all"].update(n=10**30), "validation.all.n"),
    (lambda d: d["regions"]["all"]["boxes"][0].update(x=["-0.1", 0.1]), "regions.all"),
])
def test_a_region_whose_numbers_contradict_themselves_is_refused(capsys, tmp_path, tamper, key):
    from support.export import die_document, write_run
    doc = die_document(passed=False)
    doc["validation"]["all"]["by_size"] = {
        "small": {"n": 50, "success_rate": 0.5, "wilson95": [0.37, 0.63], "threshold": 0.9,
                  "passed": False}}
    doc["validation"]["all"]["n"] = 50
    tamper(doc)
    run = write_run(tmp_path / "run", doc)
    code, _, err = _sbaes(capsys, "export", "die_on_table", "--run", run)
    assert code == 2 and key in err and err.count("\n") == 1


def test_an_empty_run_path_is_refused(capsys):
    with pytest.raises(SystemExit) as info:
        main(["describe", "die_on_table", "--run", ""])
    assert info.value.code == 2 and "empty path" in capsys.readouterr().err


@pytest.mark.parametrize("edit_text", [
    lambda t: t.replace('"seed": ', '"seed": 1, "seed": ', 1),
    lambda t: t.replace('"seed": ', '"extra": 1, "seed": ', 1),
    lambda t: __import__("re").sub(r'"large": \d+', '"large": 100000000000000000000', t, count=1),
])
def test_a_manifest_with_a_duplicate_unknown_or_huge_entry_is_refused(capsys, tmp_path,
                                                                      small_store, edit_text):
    import shutil
    run = tmp_path / "run"
    shutil.copytree(small_store, run)
    manifest = run / "samples" / "manifest.json"
    manifest.write_text(edit_text(manifest.read_text()))
    for argv in (["label", "die_on_table", "--samples", "5"], ["learn", "die_on_table"]):
        code, _, err = _sbaes(capsys, *argv, "--workers", "1", "--run", run)
        assert code == 2 and "manifest.json" in err


def test_a_frame_moved_apart_from_its_table_is_refused_by_the_api(tmp_path, setups):
    import json
    from sbaes.errors import InputError
    from sbaes.planning.certified import CertifiedRegion
    from sbaes.sim.engine import EngineSettings
    from sbaes.sim.scene_spec import scene_block
    from support.export import die_document
    from support.frames import experiment_frame
    setup = setups["die_on_table"]
    frame = experiment_frame(setup)
    doc = die_document()
    doc["scene"] = json.loads(json.dumps(scene_block(
        setup, frame, {"required": ["on(die,table)"], "forbidden": []}, EngineSettings(), {})))
    path = tmp_path / "safe_region.json"
    path.write_text(json.dumps(doc))
    CertifiedRegion.load(path)                              # the honest one loads
    doc["frame"]["origin"] = [0.0, 0.0, 0.2]                # moved in both places,
    doc["scene"]["release"]["frame"]["origin"] = [0.0, 0.0, 0.2]   # not with the table
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="frame.origin"):
        CertifiedRegion.load(path)


def test_the_python_api_refuses_a_region_edited_after_learn_too(tmp_path, small_store):
    import shutil
    from sbaes.errors import InputError
    from sbaes.planning.certified import CertifiedRegion
    run = tmp_path / "run"
    shutil.copytree(small_store, run)
    assert main(["learn", "die_on_table", "--workers", "1", "--validation-samples", "40",
                 "--run", str(run)]) in (0, 1)
    CertifiedRegion.load(run / "safe_region.json")
    path = run / "safe_region.json"
    path.write_text(path.read_text() + "\n")              # even a byte is an edit
    with pytest.raises(InputError, match="changed since 'sbaes learn' wrote it"):
        CertifiedRegion.load(path)


def test_limits_solves_the_limits_program_once(capsys, project_copy, monkeypatch):
    from sbaes.logic import limits as limits_module
    solved = []
    real = limits_module.solve

    def counting(programs, *args, **kwargs):
        solved.extend(str(p) for p in programs)
        return real(programs, *args, **kwargs)

    monkeypatch.setattr(limits_module, "solve", counting)
    run = project_copy / "run"
    for _ in range(2):                  # derived, then read back from limits.json
        solved.clear()
        code, out, _ = _sbaes(capsys, "limits", _simulation(project_copy), "--run", run)
        assert code == 0 and "success requires" in out
        assert solved == [str(limits_module.LIMITS_PROGRAM)]
