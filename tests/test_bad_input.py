"""Bad input: one clear line naming the file and the key or line, exit status 2."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sbaes.cli import main
from sbaes.errors import InputError
from sbaes.logic.solver import check_program


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new, 1))


def test_malformed_yaml_names_file_and_line(project_copy, capsys):
    path = project_copy / "domain" / "objects.yaml"
    _edit(path, "    symmetry: cube", "    symmetry: [cube")
    code, out, err = _run(capsys, "describe", str(project_copy / "simulations" / "die_on_table.yaml"))
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert f"{path}:" in err and "malformed YAML" in err


def test_unknown_object_names_the_key(project_copy, capsys):
    sim = project_copy / "simulations" / "die_on_table.yaml"
    _edit(sim, "object: die", "object: dice")
    code, _, err = _run(capsys, "describe", str(sim))
    assert code == 2
    assert f"{sim}:" in err and "object: unknown object 'dice'" in err and "known: die" in err


def test_negative_size_names_the_key_and_line(project_copy, capsys):
    path = project_copy / "domain" / "objects.yaml"
    _edit(path, "size: [0.01, 0.01, 0.01]", "size: [0.01, -0.01, 0.01]")
    code, _, err = _run(capsys, "describe", str(project_copy / "simulations" / "die_on_table.yaml"))
    assert code == 2
    assert "objects.die.size.1: expected a positive number, got -0.01" in err
    assert f"{path}:5:" in err


def test_inconsistent_sizes_are_refused(project_copy, capsys):
    _edit(project_copy / "domain" / "robot.yaml", "box: [0.005, 0.015]", "box: [0.02, 0.03]")
    code, _, err = _run(capsys, "describe", str(project_copy / "simulations" / "die_on_table.yaml"))
    assert code == 2
    assert "inconsistent sizes" in err and "robot.graspable.box" in err


def test_empty_interval_is_refused(project_copy, capsys):
    _edit(project_copy / "domain" / "robot.yaml", "x: [-0.45, 0.45]", "x: [0.45, -0.45]")
    code, _, err = _run(capsys, "describe", str(project_copy / "simulations" / "die_on_table.yaml"))
    assert code == 2
    assert "robot.workspace.x: empty interval" in err


def test_operator_syntax_error_names_line_and_column(project_copy, capsys):
    path = project_copy / "operators" / "release_on.pddl"
    _edit(path, "(on ?o ?s)", "(on ?o ?s")
    code, _, err = _run(capsys, "describe", str(project_copy / "simulations" / "die_on_table.yaml"))
    assert code == 2
    assert f"{path}:" in err and "unbalanced" in err


def test_operator_unknown_variable(project_copy, capsys):
    path = project_copy / "operators" / "release_on.pddl"
    _edit(path, "(on ?o ?s)", "(on ?o ?t)")
    code, _, err = _run(capsys, "describe", str(project_copy / "simulations" / "die_on_table.yaml"))
    assert code == 2
    assert f"{path}:6:23:" in err and "variable ?t is not a parameter" in err


def test_operator_predicate_outside_the_vocabulary_is_refused_before_the_run_is_made(
        project_copy, capsys, tmp_path):
    path = project_copy / "operators" / "release_on.pddl"
    _edit(path, "(at_rest ?o)", "(lyin ?o)")
    run = tmp_path / "run"
    code, out, err = _run(capsys, "describe", str(project_copy / "simulations" / "die_on_table.yaml"),
                          "--run", str(run))
    assert code == 2 and out == ""
    assert f"{path}:6:28: unknown predicate 'lyin'" in err and "did you mean 'lying'?" in err
    assert not (run / "run.json").exists()


def test_target_of_the_wrong_type(project_copy, capsys):
    sim = project_copy / "simulations" / "pencil_into_box.yaml"
    _edit(sim, "operator: drop_into", "operator: release_on")
    code, _, err = _run(capsys, "describe", str(sim))
    assert code == 2
    assert "expects a surface, but 'box' is a container" in err


def test_unknown_simulation_lists_the_known_ones(capsys):
    code, _, err = _run(capsys, "describe", "no_such_experiment")
    assert code == 2
    assert "unknown simulation 'no_such_experiment'" in err and "die_on_table" in err


def test_an_installed_package_without_the_examples_says_where_they_are(monkeypatch, tmp_path, capsys):
    import sbaes.io.experiments as experiments
    monkeypatch.setattr(experiments, "PROJECT_ROOT", tmp_path / "site-packages")   # pip install .
    monkeypatch.chdir(tmp_path)
    code, _, err = _run(capsys, "describe", "die_on_table")
    assert code == 2 and err.count("\n") == 1
    assert "no simulations/ folder here" in err and "clone" in err and "known: \n" not in err


def test_logic_file_running_a_script_is_refused(tmp_path):
    path = tmp_path / "evil.lp"
    path.write_text("a.\n#script (python)\nimport os\n#end.\n")
    with pytest.raises(InputError, match=r"evil\.lp:2:1: logic files may not run scripts"):
        check_program(path)


def test_logic_file_including_another_is_refused(tmp_path):
    path = tmp_path / "inc.lp"
    path.write_text("a.\n#include \"other.lp\".\n")
    with pytest.raises(InputError, match=r"inc\.lp:2:1: logic files may not #include"):
        check_program(path)


@pytest.mark.slow
def test_command_line_prints_no_traceback(project_copy):
    sim = project_copy / "simulations" / "die_on_table.yaml"
    _edit(sim, "object: die", "object: 12")
    proc = subprocess.run([sys.executable, "-m", "sbaes", "describe", str(sim)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"sbaes: error: {sim}:5: object: expected a name, got 12"]
