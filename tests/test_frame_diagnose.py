"""predict and diagnose take world poses and hold them against a target-frame region."""
from __future__ import annotations

import json

import pytest

from sbaes.cli import main
from sbaes.io.experiments import PROJECT_ROOT, load_setup
from sbaes.model.frame import frame_of
from support.documents import document, write_run

SIMULATION = str(PROJECT_ROOT / "simulations" / "pencil_into_box.yaml")
LIMITS = {"x": [-0.021, 0.021], "y": [-0.021, 0.021], "z": [0.0, 0.19],
          "roll": [0.0, 0.2], "pitch": [0.0, 0.2], "yaw": [0.0, 1.5708]}
BOX = {"x": [-0.01, 0.01], "y": [-0.01, 0.01], "z": [0.0, 0.04]}


@pytest.fixture()
def run(tmp_path):
    setup = load_setup(SIMULATION)
    frame = frame_of(setup.world, "box", "target")
    doc = document("pencil_into_box", "drop_into", "pencil", "box", LIMITS,
                   (("x", "y", "z"), [BOX]), frame=frame,
                   weights={"x": 0.3, "y": 0.3, "z": 0.4, "roll": 0, "pitch": 0, "yaw": 0})
    return write_run(tmp_path / "run", doc), frame.origin


def _release(origin, clearance, x=0.0):
    # The middle pencil upright: its centre is half its length above its lowest point.
    return f"x={origin[0] + x},y={origin[1]},z={origin[2] + clearance + 0.0875},roll=0,pitch=0,yaw=0"


def test_predict_converts_the_world_pose_into_the_region_frame(run, capsys):
    run_dir, origin = run
    assert main(["predict", SIMULATION, "--release", _release(origin, 0.02), "--json",
                 "--run", str(run_dir)]) == 0
    inside = json.loads(capsys.readouterr().out)
    assert inside["region"]["inside"] is True and inside["region"]["frame"] == "target"
    main(["predict", SIMULATION, "--release", _release(origin, 0.10), "--json",
          "--run", str(run_dir)])
    assert json.loads(capsys.readouterr().out)["region"]["inside"] is False


def test_diagnose_names_the_clearance_and_proposes_a_world_pose(run, capsys):
    run_dir, origin = run
    main(["diagnose", SIMULATION, "--release", _release(origin, 0.10, x=0.005), "--json",
          "--run", str(run_dir), "--trials", "20"])
    result = json.loads(capsys.readouterr().out)
    assert [v["parameter"] for v in result["violations"]] == ["z"]
    assert result["violations"][0]["value"] == pytest.approx(0.10, abs=1e-9)
    proposed = result["suggestion"]["release"]
    # Printed as a world pose: the centre above the holder's floor, not a clearance.
    clearance = proposed["z"] - origin[2] - 0.0875
    assert 0.0 <= clearance <= 0.04
    assert proposed["x"] == pytest.approx(origin[0] + 0.005, abs=1e-6)
