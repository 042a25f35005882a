"""``sbaes validate --engine mujoco``: the verdict, its exit status, witness.json, report.md."""
from __future__ import annotations

import json

import pytest

pytest.importorskip("mujoco")

from sbaes.cli import main  # noqa: E402
from sbaes.io.experiments import load_setup  # noqa: E402
from sbaes.sim.engine import EngineSettings  # noqa: E402
from sbaes.sim.scene_spec import scene_block  # noqa: E402
from sbaes.stages.describe import describe  # noqa: E402
from sbaes.logic.postconditions import Postcondition, required_end_atoms  # noqa: E402

from support.documents import DIE_TABLE_FRAME, DIE_TABLE_LIMITS, document, write_run  # noqa: E402
from support.frames import experiment_frame  # noqa: E402

SAMPLES = 40        # 40 of 40 give a Wilson lower bound of 0.912: a pass at 0.9


@pytest.fixture(scope="module")
def block() -> dict:
    setup = load_setup("die_on_table")
    exp = setup.experiment
    end = required_end_atoms(exp, describe(setup).end)
    post = Postcondition.compile(setup.operator, exp.object, exp.target, end, setup.world.physics)
    assert experiment_frame(setup) == DIE_TABLE_FRAME
    return json.loads(json.dumps(scene_block(
        setup, experiment_frame(setup), {"required": list(post.required),
                                         "forbidden": list(post.forbidden)}, EngineSettings(), {})))


def _run(tmp_path, block, box, name="run"):
    doc = document("die_on_table", "release_on", "die", "table", DIE_TABLE_LIMITS,
                   (("x", "y", "z"), [box]), passed=True, frame=DIE_TABLE_FRAME)
    doc["scene"] = block
    run = write_run(tmp_path / name, doc)
    (run / "report.md").write_text("# Safe region of die_on_table\n\nBullet's report.\n")
    return run


def _validate(run, capsys, *extra):
    code = main(["validate", str(run), "--engine", "mujoco", "--samples", str(SAMPLES),
                 "--workers", "1", *extra])
    out, err = capsys.readouterr()
    return code, out, err


def test_a_region_that_holds_in_both_engines_is_confirmed(tmp_path, block, capsys):
    run = _run(tmp_path, block, {"x": [-0.05, 0.05], "y": [-0.05, 0.05], "z": [0.0, 0.01]})
    code, out, err = _validate(run, capsys)
    assert code == 0, (out, err)
    assert "region 'all' in mujoco: confirmed" in out
    witness = json.loads((run / "witness.json").read_text())
    assert witness["verdict"] == "confirmed"
    assert set(witness["by_size"]) == {"small", "middle", "large"}
    assert all(v["n"] == SAMPLES and v["success_rate"] == 1.0 for v in witness["by_size"].values())
    assert "**Witness: CONFIRMED**" in (run / "report.md").read_text()


def test_a_region_bullet_passed_that_fails_in_the_witness_is_engine_fragile(tmp_path, block, capsys):
    # Past the table's edge: the document claims Bullet passed it; the witness sees it fall.
    run = _run(tmp_path, block, {"x": [0.303, 0.306], "y": [-0.05, 0.05], "z": [0.0, 0.01]})
    code, out, err = _validate(run, capsys)
    assert code == 1
    assert "ENGINE-FRAGILE" in err and err.count("\n") == 1
    witness = json.loads((run / "witness.json").read_text())
    assert witness["verdict"] == "engine-fragile"
    assert all(v["success_rate"] < 0.5 for v in witness["by_size"].values())
    report = (run / "report.md").read_text()
    assert report.startswith("# Safe region of die_on_table\n\nBullet's report.\n")
    assert "**Witness: ENGINE-FRAGILE**" in report and "small, middle, large" in report
    # A second validation replaces the section; the same seed gives the same verdict.
    first = (run / "witness.json").read_text()
    assert _validate(run, capsys)[0] == 1
    assert (run / "witness.json").read_text() == first
    assert (run / "report.md").read_text().count("## Witness:") == 1


def test_a_hostile_scene_block_is_refused_by_validate_with_one_line(tmp_path, block, capsys):
    bad = json.loads(json.dumps(block))
    bad["bodies"][1]["name"] = "Table<"
    run = _run(tmp_path, bad, {"x": [-0.05, 0.05], "y": [-0.05, 0.05], "z": [0.0, 0.01]})
    code, out, err = _validate(run, capsys)
    assert code == 2 and err.count("\n") == 1
    assert "safe_region.json" in err and "scene.bodies[1].name" in err
