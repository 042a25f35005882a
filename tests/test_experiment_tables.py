"""docs/experiments.md's generated sections are what their records in docs/results/ render,
the records are of today's labels, and a real run is recorded as its files say."""
from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

from sbaes.cli import main as sbaes
from sbaes.io.experiments import PROJECT_ROOT
from sbaes.io.safe_region import load_safe_region
from sbaes.sampling.store import SampleStore

BENCH = PROJECT_ROOT / "bench"


def _module(name: str):
    sys.path.insert(0, str(BENCH))
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module              # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


tables = _module("experiment_tables")
REGENERATE = ("regenerate it: .venv/bin/python bench/reference_runs.py EXPERIMENT --runs DIR "
              "(bench/experiment_tables.py)")


def test_every_generated_section_is_what_its_record_renders():
    found = tables.sections(tables.DOC.read_text(encoding="utf-8"))
    records = tables.load_records()
    assert {"die_on_table", "die_on_inclined_table"} <= set(found)
    assert set(found) == set(records), "a generated section without its record or the reverse"
    for name, body in found.items():
        assert body == tables.render(records[name]), \
            f"docs/experiments.md: the section of {name} was edited by hand; {REGENERATE}"


@pytest.mark.slow
def test_the_recorded_runs_hold_the_labels_todays_code_gives():
    for name, rec in tables.load_records().items():
        today = tables.store_hash_today(name, rec["seed"], rec["chunk_size"])
        assert rec["store_config_hash"] == today, \
            f"docs/results/{name}.json: the labels changed since the run was made; {REGENERATE}"


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("exp") / "die"
    code = sbaes(["run", "die_on_table", "--samples", "600", "--validation-samples", "40",
                  "--workers", "1", "--points", "300", "--run", str(run_dir)])
    assert code in (0, 1)
    return run_dir


@pytest.mark.slow
def test_a_run_is_recorded_as_its_store_region_and_report_say(small_run):
    rec = tables.record(small_run, command="sbaes run die_on_table --samples 600", commit="abc1234")
    doc = json.loads((small_run / "safe_region.json").read_text())
    store = SampleStore(small_run)
    assert rec["samples"] == {s: 600 for s in ("small", "middle", "large")}
    assert rec["successes"] == {s: store.tally(s).successes for s in rec["samples"]}
    assert rec["seed"] == store.seed == 0 and rec["validation_seed"] == 0
    for name, region in load_safe_region(small_run / "safe_region.json").regions.items():
        assert rec["regions"][name]["boxes"] == len(region.boxes)
        assert rec["regions"][name]["share"] == pytest.approx(region.fraction())
        if name != "all":
            steps = rec["regions"][name]["steps"]
            assert steps, f"FIND-HIST's steps of {name} not read from report.md"
            assert steps[-1][0] == list(region.dims) or not region.boxes
    got = rec["validation"]["all"]["by_size"]
    assert {k: v["rate"] for k, v in got.items()} == \
        {k: v["success_rate"] for k, v in doc["validation"]["all"]["by_size"].items()}
    text = tables.render(rec)
    assert "abc1234" in text and "`sbaes run die_on_table --samples 600`" in text
    assert "small (5 mm)" in text and "7.5 mm (held out)" in text


@pytest.mark.slow
def test_a_hand_edited_section_is_found_and_rewritten(small_run, tmp_path):
    rec = tables.record(small_run, command="sbaes run die_on_table --samples 600", commit="abc1234")
    results = tmp_path / "results"
    results.mkdir()
    (results / "die_on_table.json").write_text(json.dumps(rec))
    page = tmp_path / "page.md"
    begin = tables.BEGIN.format(name="die_on_table")
    page.write_text(f"# before\n\n{begin}\n| stale | 0.988 |\n{tables.END}\n\nafter\n")
    assert tables.main(["--check", "--doc", str(page), "--results", str(results)]) == 1
    assert tables.main(["--doc", str(page), "--results", str(results)]) == 0
    text = page.read_text()
    assert text.startswith("# before\n\n") and text.endswith(f"{tables.END}\n\nafter\n")
    assert tables.sections(text)["die_on_table"] == tables.render(rec)
    assert tables.main(["--check", "--doc", str(page), "--results", str(results)]) == 0


@pytest.mark.slow
def test_a_run_of_other_labels_is_refused(small_run, tmp_path, capsys):
    import shutil

    from sbaes.io.canonical import config_hash
    stale = tmp_path / "stale"
    shutil.copytree(small_run, stale)
    manifest = stale / "samples" / "manifest.json"
    doc = json.loads(manifest.read_text())
    # labelled under another configuration, consistently (the manifest's hash is its config's)
    doc["config"]["max_time"] = 9.0
    doc["config_hash"] = config_hash(doc["config"])
    manifest.write_text(json.dumps(doc))
    code = tables.main(["--record", f"die_on_table={stale}", "--command", "x",
                        "--results", str(tmp_path), "--doc", str(tmp_path / "none.md")])
    assert code == 2
    assert "another configuration" in capsys.readouterr().err
    assert not (tmp_path / "die_on_table.json").exists()


def test_every_figure_in_the_docs_is_drawn_by_a_script():
    refs = _module("reference_runs").REFERENCES
    drawn = {f"{name}_{figure}" for name, ref in refs.items() for figure in ref.figures}
    benches = {p.name: p.read_text(encoding="utf-8") for p in BENCH.glob("*.py")}
    folder = PROJECT_ROOT / "docs" / "figures"
    pages = [PROJECT_ROOT / "README.md", *sorted((PROJECT_ROOT / "docs").glob("*.md"))]
    shown = {m for page in pages for m in re.findall(r"figures/(\w+\.png)", page.read_text(encoding="utf-8"))}
    for name in shown | {p.name for p in folder.glob("*.png")}:
        assert (folder / name).exists(), f"the docs show docs/figures/{name}, which does not exist"
        assert name in drawn or any(f"docs/figures/{name}" in text for text in benches.values()), \
            f"docs/figures/{name} is drawn by no script (bench/reference_runs.py REFERENCES)"
