"""predict, diagnose and export of a target-frame region: world poses in, world facts out."""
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


def test_export_gives_world_facts_per_size_and_the_size_free_form(run, capsys):
    from sbaes.logic.solver import solve
    from sbaes.planning.asp import RULES
    run_dir, origin = run
    assert main(["export", SIMULATION, "--run", str(run_dir)]) == 0
    text = (run_dir / "safe_region.lp").read_text()
    o = [round(v * 1000) for v in origin]
    assert f"safe_frame(drop_into,pencil,box,target,{o[0]},{o[1]},{o[2]})." in text
    assert "safe_box(drop_into,pencil,box,box(drop_into,pencil,box,all,1))." in text
    for size in ("small", "middle", "large"):
        assert f"safe_box_size(drop_into,pencil,box,{size}_world," in text

    def accepted(region, x, z):
        candidate = f"release_candidate(pencil,box,{x},0,{z},0,0,0)."
        program = run_dir / "candidate.lp"
        program.write_text(text + candidate + "\n")
        atoms = {str(a) for a in solve([RULES, program], [])}
        if region == "all":
            return f"safe_release(pencil,box,{x},0,{z},0,0,0)" in atoms
        return f"safe_release_size(pencil,box,{region},{x},0,{z},0,0,0)" in atoms

    # The middle pencil upright 2 cm above the floor: clearance 20 mm, centre 87.5 mm higher.
    centre = o[2] + 20 + 88
    assert accepted("middle_world", o[0] + 5, centre)
    assert not accepted("middle_world", o[0] + 5, centre + 60)      # 8 cm clearance: outside
    assert not accepted("large_world", o[0] + 5, centre)            # the large pencil's centre is higher
    assert accepted("large_world", o[0] + 5, o[2] + 20 + 125)
    assert accepted("all", 5, 20)                                   # the size-free form: clearance
