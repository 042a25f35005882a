"""The sample store: layout, manifest, refusal of other configurations, resume and repair."""
from __future__ import annotations

import json
import logging

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from support.sampling import (
    LIMITS,
    LIMITS_BY_SIZE,
    all_rows,
    run,
    shifted_ids_labeller,
    wrong_type_labeller,
)

from sbaes.errors import SbaesValueError, StoreError
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.sampling import (
    RESULT_SCHEMA,
    ChunkTask,
    SampleStore,
    validate_result,
)
from sbaes.io.canonical import config_changes, config_hash
from support.analytic import analytic_labeller


def chunk_files(run_dir, size="small"):
    return sorted((run_dir / "samples" / size).glob("chunk-*.parquet"))


def test_layout_and_manifest(tmp_path):
    summary = run(tmp_path)
    assert not summary.nothing_to_do and summary.chunks_labelled == 12
    assert [p.name for p in chunk_files(tmp_path)] == [f"chunk-{i:06d}.parquet" for i in range(4)]
    manifest = json.loads((tmp_path / "samples" / "manifest.json").read_text())
    assert manifest["format"] == "sbaes.samples/1"
    assert manifest["seed"] == 7 and manifest["chunk_size"] == 300
    assert manifest["samples_per_size"] == {"small": 1000, "middle": 1000, "large": 1000}
    assert manifest["config_hash"] == config_hash(manifest["config"])
    assert "samples_per_size" not in manifest["config"]
    assert manifest["config"]["limits"]["small"]["x"] == [-0.4, 0.4]
    last = [c for c in manifest["chunks"] if c["size"] == "large"][-1]
    assert (last["index"], last["rows"], last["first_id"], last["last_id"]) == (3, 100, 900, 999)
    assert not list((tmp_path / "samples").rglob(".tmp-*"))

    store = SampleStore(tmp_path)
    assert store.counts() == {"small": 1000, "middle": 1000, "large": 1000}
    table = store.read("middle")
    assert table.schema == RESULT_SCHEMA
    assert table.column("sample_id").to_pylist() == list(range(1000))
    assert set(table.column("run_id").to_pylist()) == {"run-1"}
    streamed = list(store.iter_chunks("middle", columns=["sample_id", "label"]))
    assert [len(t) for t in streamed] == [300, 300, 300, 100]
    assert streamed[0].column_names == ["sample_id", "label"]
    tally = store.summary().sizes["middle"]
    labels = table.column("label").to_numpy()
    assert tally.rows == 1000 and tally.successes == int((labels == 1).sum())
    assert tally.timeouts == table.column("status").cast(pa.string()).to_pylist().count("timeout") > 0
    assert store.summary().complete


def test_rerun_does_nothing(tmp_path):
    run(tmp_path)
    before = {p: p.stat().st_mtime_ns for p in (tmp_path / "samples").rglob("*.parquet")}
    summary = run(tmp_path)
    assert summary.nothing_to_do and summary.chunks_labelled == 0 and summary.new_releases == 0
    assert summary.line().startswith("already complete: nothing to do")
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "samples").rglob("*.parquet")} == before


def test_another_configuration_is_refused_naming_what_changed(tmp_path):
    run(tmp_path)
    changed = {**LIMITS_BY_SIZE, "small": dict(LIMITS, x=(-0.5, 0.5))}
    with pytest.raises(StoreError, match=r"was labelled with another configuration "
                                         r"\(changed: limits\.small\.x, seed\); use --run another directory, or delete .*samples"):
        run(tmp_path, limits_by_size=changed, seed=8)
    with pytest.raises(StoreError, match=r"changed: labeller") as caught:
        run(tmp_path, config_for_hash={"labeller": "physics"})
    assert caught.value.path == str(tmp_path)
    assert caught.value.message.endswith("(changed: labeller)")
    assert caught.value.hint == f"use --run another directory, or delete {tmp_path / 'samples'}"
    with pytest.raises(StoreError, match=r"changed: chunk_size"):
        run(tmp_path, chunk_size=200)
    assert SampleStore(tmp_path).counts()["small"] == 1000


def test_fewer_samples_than_stored_are_refused(tmp_path):
    run(tmp_path)
    with pytest.raises(StoreError, match="already holds more samples per size") as caught:
        run(tmp_path, samples=500)
    assert caught.value.hint == "pass --samples 1000 (or more) to use them, or --run another directory"


def test_config_changes_lists_dotted_leaves():
    old = {"a": 1, "limits": {"small": {"x": [0, 1], "y": [0, 1]}}, "gone": 2}
    new = {"a": 1, "limits": {"small": {"x": [0, 2], "y": [0, 1]}}, "added": 3}
    assert config_changes(old, new) == ["added", "gone", "limits.small.x"]


def test_truncated_chunk_is_reported_once_and_recomputed(tmp_path, caplog):
    run(tmp_path)
    reference = all_rows(SampleStore(tmp_path))
    victim = chunk_files(tmp_path, "middle")[1]
    victim.write_bytes(victim.read_bytes()[:1000])
    with pytest.raises(StoreError, match=f"chunk file {victim} does not match its checksum"):
        SampleStore(tmp_path).read("middle")
    with caplog.at_level(logging.WARNING, logger="sbaes.sampling.store"):
        summary = run(tmp_path)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert warnings == [f"chunk file {victim} is corrupt (checksum mismatch); recomputing it"]
    assert summary.chunks_labelled == 1 and summary.new["middle"].rows == 300
    assert all_rows(SampleStore(tmp_path)).equals(reference)


def test_unreadable_unlisted_chunk_is_recomputed(tmp_path, caplog):
    run(tmp_path)
    reference = all_rows(SampleStore(tmp_path))
    manifest_path = tmp_path / "samples" / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["chunks"] = [c for c in manifest["chunks"] if (c["size"], c["index"]) != ("small", 0)]
    manifest_path.write_text(json.dumps(manifest))
    victim = chunk_files(tmp_path)[0]
    victim.write_bytes(b"not parquet at all")
    with caplog.at_level(logging.WARNING, logger="sbaes.sampling.store"):
        summary = run(tmp_path)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and warnings[0].startswith(f"chunk file {victim} is unreadable")
    assert summary.chunks_labelled == 1
    assert all_rows(SampleStore(tmp_path)).equals(reference)


def test_chunk_missing_from_manifest_is_adopted(tmp_path, caplog):
    run(tmp_path)
    manifest_path = tmp_path / "samples" / "manifest.json"
    original = json.loads(manifest_path.read_text())
    manifest = dict(original, chunks=[c for c in original["chunks"] if (c["size"], c["index"]) != ("large", 2)])
    manifest_path.write_text(json.dumps(manifest))
    with caplog.at_level(logging.WARNING):
        summary = run(tmp_path)
    assert summary.nothing_to_do and not caplog.records
    assert json.loads(manifest_path.read_text())["chunks"] == original["chunks"]


def test_whole_manifest_lost_chunks_adopted(tmp_path):
    run(tmp_path)
    reference = all_rows(SampleStore(tmp_path))
    (tmp_path / "samples" / "manifest.json").unlink()
    assert run(tmp_path).nothing_to_do
    assert all_rows(SampleStore(tmp_path)).equals(reference)


def test_foreign_unlisted_chunk_is_not_adopted(tmp_path, caplog):
    other = tmp_path / "other"
    run(other, seed=99)
    run(tmp_path / "run", samples=600)
    target = tmp_path / "run" / "samples" / "small" / "chunk-000002.parquet"
    assert not target.exists()
    target.write_bytes(chunk_files(other)[2].read_bytes())
    with caplog.at_level(logging.WARNING, logger="sbaes.sampling.store"):
        run(tmp_path / "run", samples=1000)
    assert any("column 'x' does not match the sampled states" in r.getMessage() for r in caplog.records)
    reference = tmp_path / "reference"
    run(reference)
    assert all_rows(SampleStore(tmp_path / "run")).equals(all_rows(SampleStore(reference)))


def test_growing_the_run_keeps_finished_chunks(tmp_path):
    run(tmp_path, samples=1000)
    before = {p.name: p.read_bytes() for p in chunk_files(tmp_path)}
    mtimes = {p.name: p.stat().st_mtime_ns for p in chunk_files(tmp_path)}
    summary = run(tmp_path, samples=2000)
    assert summary.new["small"].rows == 1100  # the partial chunk 3 is redone at full size, 4..6 are new
    after = {p.name: p for p in chunk_files(tmp_path)}
    assert len(after) == 7
    for name in ("chunk-000000.parquet", "chunk-000001.parquet", "chunk-000002.parquet"):
        assert after[name].read_bytes() == before[name] and after[name].stat().st_mtime_ns == mtimes[name]
    store = SampleStore(tmp_path)
    assert store.counts() == {s: 2000 for s in SIZES}
    assert store.read("small").column("sample_id").to_pylist() == list(range(2000))
    reference = tmp_path / "reference"
    run(reference, samples=2000)
    assert all_rows(store).equals(all_rows(SampleStore(reference)))


def test_a_second_labelling_process_is_refused(tmp_path):
    run(tmp_path)
    store = SampleStore(tmp_path)
    with store.lock():
        with pytest.raises(StoreError, match="is being labelled by another process"):
            run(tmp_path)


def test_bad_labeller_output_names_file_and_column(tmp_path):
    with pytest.raises(StoreError, match=r"chunk file .*small/chunk-000000\.parquet: column 'sample_id' "
                                         r"must be 0\.\.299 in order"):
        run(tmp_path, labeller=shifted_ids_labeller)
    with pytest.raises(StoreError, match=r"chunk-000000\.parquet: column 'label' has type int64, expected int8"):
        run(tmp_path, labeller=wrong_type_labeller)
    assert SampleStore(tmp_path).counts()["small"] == 0


def make_task(**overrides):
    fields = dict(run_id="r", experiment="e", size="small", size_index=0, chunk_index=0, start_id=0,
                  count=20, seed=1, limits=LIMITS)
    return ChunkTask(**{**fields, **overrides})


@pytest.mark.parametrize("mutate, match", [
    (lambda t: t.drop_columns(["settle_time"]), "column 'settle_time' is missing"),
    (lambda t: t.append_column("extra", pa.array(np.zeros(len(t)))), "column 'extra' is not part of"),
    (lambda t: t.set_column(t.schema.get_field_index("label"), "label",
                            pa.array(np.zeros(len(t), np.int8))), "column 'label' must hold only"),
    (lambda t: t.set_column(t.schema.get_field_index("status"), "status",
                            pa.array(["lost"] * len(t)).dictionary_encode().cast(
                                pa.dictionary(pa.int8(), pa.string()))), "column 'status'.*'lost'"),
    (lambda t: t.set_column(t.schema.get_field_index("run_id"), "run_id", pa.array(["q"] * len(t))),
     "column 'run_id' must be 'r'"),
    (lambda t: t.slice(0, 10), "column 'sample_id' has 10 rows, expected 20"),
    (lambda t: t.set_column(t.schema.get_field_index("z"), "z", pa.array(np.zeros(len(t)))),
     "column 'z' does not match the sampled states"),
    (lambda t: t.set_column(t.schema.get_field_index("final_x"), "final_x",
                            pa.array([None] * len(t), pa.float64())), "column 'final_x' has 20 null"),
])
def test_validator_names_the_offending_column(mutate, match):
    task = make_task()
    table = analytic_labeller(task)
    assert validate_result(table, "f.parquet", task).equals(table)
    with pytest.raises(StoreError, match="chunk file f.parquet: " + match):
        validate_result(mutate(table), "f.parquet", task)


def test_validator_accepts_a_reordered_table_and_returns_it_canonical():
    task = make_task()
    table = analytic_labeller(task)
    shuffled = table.select(list(reversed(table.column_names)))
    assert validate_result(shuffled, "f", task).equals(table)


def test_chunks_are_plain_parquet(tmp_path):
    run(tmp_path)
    table = pq.read_table(chunk_files(tmp_path)[0])
    assert table.schema == RESULT_SCHEMA and len(table) == 300


def test_unreadable_manifest_is_reported(tmp_path):
    (tmp_path / "samples").mkdir()
    (tmp_path / "samples" / "manifest.json").write_text("{not json")
    with pytest.raises(StoreError, match="manifest.json is unreadable"):
        SampleStore(tmp_path)


def test_reading_an_empty_run_dir_is_a_clear_error(tmp_path):
    with pytest.raises(StoreError, match="holds no labelled samples"):
        SampleStore(tmp_path).read("small")


def test_samples_per_size_cannot_be_hashed(tmp_path):
    with pytest.raises(SbaesValueError, match="must not contain 'samples_per_size'"):
        run(tmp_path, config_for_hash={"samples_per_size": 1000})
    with pytest.raises(SbaesValueError, match=r"config_for_hash\['seed'\].*disagrees"):
        run(tmp_path, config_for_hash={"seed": 3})


def test_xy_reads_states_in_parameter_order_and_the_labels(tmp_path):
    run(tmp_path)
    store = SampleStore(tmp_path)
    table = store.read("small")
    X, y = store.xy("small")
    assert X.shape == (1000, len(PARAMETERS)) and X.dtype == np.float64 and y.dtype == np.int8
    for k, p in enumerate(PARAMETERS):
        assert np.array_equal(X[:, k], table.column(p).to_numpy())
    assert np.array_equal(y, table.column("label").to_numpy())
    chunks = list(store.iter_xy("small"))
    assert len(chunks) == len(store.records("small")) > 1
    assert np.array_equal(np.concatenate([c[0] for c in chunks]), X)
    assert np.array_equal(np.concatenate([c[1] for c in chunks]), y)
