"""diagnose and predict: against a hand-made safe region with a known box, never a shipped run."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sbaes.cli import main
from support.documents import write_region_run as write_run
from sbaes.cli.args import parse_atoms, parse_release, parse_size
from sbaes.errors import InputError
from sbaes.io.experiments import PROJECT_ROOT

SIMULATION = str(PROJECT_ROOT / "simulations" / "die_on_table.yaml")
CENTRE = "x=0,y=0,z=0.8,roll=0,pitch=0,yaw=0"
OFF_EDGE = "x=0.35,y=0,z=0.8,roll=0,pitch=0,yaw=0"


@pytest.fixture()
def run(tmp_path: Path) -> Path:
    return write_run(tmp_path / "run")


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_release_off_the_edge_is_explained_and_repaired(run, capsys):
    code, out, _ = run_cli(capsys, "diagnose", SIMULATION, "--release", OFF_EDGE, "--json",
                           "--run", str(run))
    result = json.loads(out)
    assert code == 1
    assert result["reproduced"] is True
    assert "on(die,table)" in result["failed_atoms"]
    assert [v["parameter"] for v in result["violations"]] == ["x"]
    v = result["violations"][0]
    assert v["value"] == pytest.approx(0.35)
    assert v["interval"] == pytest.approx([-0.25, 0.25])
    assert v["distance"] == pytest.approx(0.10)
    s = result["suggestion"]
    assert -0.25 <= s["release"]["x"] <= 0.25 and -0.25 <= s["release"]["y"] <= 0.25
    assert s["changed"] == ["x"]                       # only the violated parameter moves
    assert s["release"]["x"] < 0.25                    # a margin inside, not on the edge
    assert s["estimate"]["n"] == 200
    assert s["success_rate"] >= 0.9
    lo, hi = s["estimate"]["wilson95"]
    assert lo <= s["success_rate"] <= hi
    b = "box(release_on,die,table,all,1)"
    assert result["facts"][0] == f"safe_box(release_on,die,table,{b})."
    assert f"safe_interval({b},x,-250,250)." in result["facts"]
    assert f"safe_interval({b},y,-250,250)." in result["facts"]
    assert "release_limit(release_on,die,table,z,0,300)." in result["facts"]   # clearance (mm)
    assert result["given"]["success_rate"] < 0.5       # the failed release is not a fluke


def test_release_at_the_table_centre_exits_0(run, capsys):
    code, out, _ = run_cli(capsys, "diagnose", SIMULATION, "--release", CENTRE, "--json",
                           "--run", str(run))
    result = json.loads(out)
    assert code == 0
    assert result["reproduced"] is False
    assert result["violations"] == [] and result["failed_atoms"] == []
    assert result["in_region"] is True


def test_violations_are_ordered_by_weight(run, capsys):
    # y misses by more, but x weighs more
    code, out, _ = run_cli(capsys, "diagnose", SIMULATION, "--release", "x=0.3,y=0.38,z=0.8",
                           "--json", "--run", str(run), "--trials", "20")
    result = json.loads(out)
    assert code == 1
    assert [v["parameter"] for v in result["violations"]] == ["x", "y"]
    assert result["suggestion"]["changed"] == ["x", "y"]


def test_observed_atoms_that_contradict_the_expectation(run, capsys):
    code, out, _ = run_cli(capsys, "diagnose", SIMULATION, "--release", OFF_EDGE, "--json",
                           "--run", str(run), "--observed", "on_floor(die),at_rest(die)",
                           "--trials", "20")
    result = json.loads(out)
    assert result["contradicting"] == ["on_floor(die)"]
    assert "on(die,table)" in result["not_observed"]


def test_text_output_names_the_parameter_and_the_facts(run, capsys):
    code, out, _ = run_cli(capsys, "diagnose", SIMULATION, "--release", OFF_EDGE,
                           "--run", str(run), "--trials", "20")
    assert code == 1
    assert "fault reproduced" in out
    assert "x = 0.350 is outside [-0.250, 0.250] by 0.100 m" in out
    assert "safe_box(release_on,die,table,box(release_on,die,table,all,1))." in out


def test_without_a_region_it_says_how_to_make_one(tmp_path, capsys):
    code, out, _ = run_cli(capsys, "diagnose", SIMULATION, "--release", OFF_EDGE, "--json",
                           "--run", str(tmp_path / "empty"), "--trials", "20")
    result = json.loads(out)
    assert code == 1                    # reproduced, though not explained by a region
    assert result["region"] is None and result["violations"] == []
    assert "sbaes run die_on_table --samples 60000" in result["hint"]
    assert not (tmp_path / "empty").exists()        # diagnosing writes nothing


def test_region_of_another_experiment_is_refused(tmp_path, capsys):
    run = write_run(tmp_path / "other", experiment="pencil_into_box")
    code, _, err = run_cli(capsys, "diagnose", SIMULATION, "--release", CENTRE, "--run", str(run))
    assert code == 2
    assert "experiment" in err and "pencil_into_box" in err


@pytest.mark.parametrize("release, key", [
    ("x=abc,y=0,z=0.8", "--release x"),
    ("x=0,y=0,z=0.8,w=1", "--release w"),
    ("y=0,z=0.8", "--release x"),
    ("x=0,y=0,z=0.8,yaw=nan", "--release yaw"),
    ("x=0,x=0.1,y=0,z=0.8", "--release x"),
])
def test_bad_release_is_one_line_naming_the_key(run, capsys, release, key):
    code, out, err = run_cli(capsys, "diagnose", SIMULATION, "--release", release, "--run", str(run))
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and key in err


@pytest.mark.slow
def test_bad_release_from_the_shell_has_no_traceback(run):
    proc = subprocess.run([sys.executable, "-m", "sbaes", "diagnose", SIMULATION, "--release",
                           "x=abc,y=0,z=0.8", "--run", str(run)],
                          capture_output=True, text=True, cwd=PROJECT_ROOT, timeout=60)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == ["sbaes: error: --release x: expected a number "
                                                "(metres or radians), got 'abc'"]


@pytest.mark.parametrize("argv, key", [
    (["--size", "huge"], "--size"),
    (["--size", "-0.01"], "--size"),
    (["--observed", "flying(die)"], "--observed"),
    (["--observed", "on(die,table"], "--observed"),
])
def test_bad_options_exit_2(run, capsys, argv, key):
    code, _, err = run_cli(capsys, "diagnose", SIMULATION, "--release", CENTRE, "--run", str(run),
                           *argv)
    assert code == 2 and key in err


def test_predict_at_the_table_centre_holds(run, capsys):
    code, out, _ = run_cli(capsys, "predict", SIMULATION, "--release", CENTRE, "--json",
                           "--run", str(run))
    result = json.loads(out)
    assert code == 0
    assert result["postcondition_holds"] is True
    assert result["status"] == "at_rest"
    assert "on(die,table)" in result["end"]
    assert result["final_pose"]["z"] == pytest.approx(0.745, abs=0.002)   # top + half edge
    assert result["in_region"] is True


def test_predict_off_the_edge_fails_outside_the_region(run, capsys):
    code, out, _ = run_cli(capsys, "predict", SIMULATION, "--release", OFF_EDGE, "--run", str(run))
    assert code == 1
    assert "postcondition: FAILS" in out and "OUTSIDE" in out


def test_predict_at_another_edge_length(run, capsys):
    code, out, _ = run_cli(capsys, "predict", SIMULATION, "--release", CENTRE, "--size", "0.012",
                           "--json", "--run", str(run))
    result = json.loads(out)
    assert code == 0 and result["size"] == pytest.approx(0.012)
    assert result["final_pose"]["z"] == pytest.approx(0.746, abs=0.002)


def test_parsers():
    r = parse_release("x=0.1, y=-0.2, z=0.9, yaw=0.5")
    assert r.as_tuple() == (0.1, -0.2, 0.9, 0.0, 0.0, 0.5)
    assert parse_size("large") == "large" and parse_size("0.02") == 0.02
    assert parse_atoms("on(die,table), at_rest(die)") == ("on(die,table)", "at_rest(die)")
    with pytest.raises(InputError, match="--release z"):
        parse_release("x=0,y=0")


@pytest.mark.slow
def test_learn_makes_a_region_first(tmp_path, capsys):
    run = tmp_path / "fresh"
    code, out, err = run_cli(capsys, "diagnose", SIMULATION, "--release", OFF_EDGE, "--json",
                             "--run", str(run), "--learn", "--samples", "300", "--workers", "1",
                             "--trials", "20")
    result = json.loads(out)
    assert (run / "safe_region.json").exists() and "learning one" in err
    assert result["region"]["path"] == str(run / "safe_region.json")
    assert code == 1 and result["reproduced"] is True


def test_predict_inside_the_table_says_overlap_as_the_labeller_does(run, capsys):
    """A release starting inside the table top is not simulated: it fails as 'overlap'."""
    code, out, _ = run_cli(capsys, "predict", SIMULATION, "--release", "x=0,y=0,z=0.72",
                           "--json", "--run", str(run))
    result = json.loads(out)
    assert code == 1
    assert result["status"] == "overlap" and result["postcondition_holds"] is False
    code, out, _ = run_cli(capsys, "predict", SIMULATION, "--release", "x=0,y=0,z=0.72",
                           "--run", str(run))
    assert "starts inside another body" in out


def test_a_size_outside_the_graspable_range_is_refused(run, capsys):
    code, _, err = run_cli(capsys, "predict", SIMULATION, "--release", CENTRE, "--size", "0.03",
                           "--run", str(run))
    assert code == 2
    assert "--size" in err and "graspable range [0.005, 0.015]" in err
    assert len(err.strip().splitlines()) == 1
