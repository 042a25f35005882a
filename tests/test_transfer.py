"""Shape categories: a run's region validated on another object of the same shape."""
from __future__ import annotations

import json

import pytest

from sbaes.cli import main
from sbaes.io.experiments import PROJECT_ROOT, load_setup
from sbaes.model.frame import frame_of
from support.documents import document, write_run

SIMULATION = str(PROJECT_ROOT / "simulations" / "can_on_table.yaml")
LIMITS = {"x": [-0.4, 0.4], "y": [-0.4, 0.4], "z": [0.0, 0.3],
          "roll": [0.0, 0.5236], "pitch": [0.0, 0.5236], "yaw": [0.0, 1.5708]}


def _run(tmp_path, box):
    setup = load_setup(SIMULATION)
    doc = document("can_on_table", "release_on", "crisp_can", "table", LIMITS,
                   (tuple(box), [box]), frame=frame_of(setup.world, "table", "target"))
    return write_run(tmp_path / "run", doc)


def test_a_gentle_upright_region_transfers_to_the_ketchup_bottle(tmp_path, capsys):
    run = _run(tmp_path, {"x": [-0.1, 0.1], "y": [-0.1, 0.1], "z": [0.0, 0.01],
                          "roll": [0.0, 0.03], "pitch": [0.0, 0.03]})
    code = main(["transfer", SIMULATION, "--object", "ketchup_bottle", "--run", str(run),
                 "--samples", "25", "--workers", "1", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert result["object"] == "ketchup_bottle" and result["learned_on"] == "crisp_can"
    assert set(result["by_size"]) == {"small", "middle", "large"}
    assert result["extents"]["middle"] == pytest.approx(0.2)
    for r in result["by_size"].values():
        assert r["n"] == 25 and r["success_rate"] == 1.0
    assert result["pooled"]["n"] == 75
    assert code == 1                      # 25 successes of 25 cannot certify 0.9 (Wilson)


def test_a_region_of_tilts_past_the_tipping_angle_does_not_transfer(tmp_path, capsys):
    run = _run(tmp_path, {"z": [0.0, 0.01], "roll": [0.45, 0.5236], "pitch": [0.45, 0.5236]})
    main(["transfer", SIMULATION, "--object", "ketchup_bottle", "--run", str(run),
          "--samples", "15", "--workers", "1", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert result["holds"] is False and result["pooled"]["success_rate"] < 0.2


def test_another_shape_is_refused(tmp_path, capsys):
    run = _run(tmp_path, {"z": [0.0, 0.01]})
    assert main(["transfer", SIMULATION, "--object", "die", "--run", str(run)]) == 2
    err = capsys.readouterr().err
    assert "die is a box" in err and "crisp_can" in err


def test_a_gentle_upright_region_carries_over_to_the_mug_across_the_mesh_boundary(tmp_path, capsys):
    # A mesh has no shape category: the can's region is measured on the mug, not refused;
    # released standing and low, the mug stands (and lying would fail: upright(mug)).
    run = _run(tmp_path, {"x": [-0.1, 0.1], "y": [-0.1, 0.1], "z": [0.0, 0.005],
                          "roll": [0.0, 0.03], "pitch": [0.0, 0.03]})
    main(["transfer", SIMULATION, "--object", "mug", "--run", str(run),
          "--samples", "10", "--workers", "1", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert result["object"] == "mug"
    assert result["extents"]["middle"] == pytest.approx(0.121633)
    assert result["pooled"]["n"] == 30 and result["pooled"]["success_rate"] >= 0.9
