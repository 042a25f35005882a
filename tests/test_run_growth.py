"""A run grows from any number of samples, and a refused run says what to do."""
from __future__ import annotations

import pyarrow as pa
import pytest

from sbaes.cli import main
from sbaes.errors import StoreError
from sbaes.sampling.store import SampleStore
from sbaes.stages import Run, label_step
from sbaes.stages.label import DEFAULT_CHUNK


def _table(run_dir):
    store = SampleStore(run_dir)
    return pa.concat_tables([store.read(s) for s in ("small", "middle", "large")])


def test_a_small_run_grows_and_holds_the_samples_of_a_fresh_one(setups, tmp_path):
    setup = setups["die_on_table"]
    label_step(Run(setup, tmp_path / "grown"), budget=30, seed=5, workers=1)
    grown = label_step(Run(setup, tmp_path / "grown"), budget=70, seed=5, workers=1)
    assert not grown.nothing_to_do and grown.new_releases == 3 * 70   # the partial chunk is redone
    label_step(Run(setup, tmp_path / "fresh"), budget=70, seed=5, workers=1)
    assert SampleStore(tmp_path / "grown").chunk_size == DEFAULT_CHUNK
    assert _table(tmp_path / "grown").equals(_table(tmp_path / "fresh"))


def test_fewer_samples_than_held_names_the_count_not_the_chunk_size(setups, tmp_path):
    setup = setups["die_on_table"]
    label_step(Run(setup, tmp_path), budget=40, seed=5, workers=1)
    with pytest.raises(StoreError) as caught:
        label_step(Run(setup, tmp_path), budget=20, seed=5, workers=1)
    message = str(caught.value)
    assert "chunk_size" not in message and "--samples 40" in message


def test_another_seed_is_refused_with_the_seed_to_pass(tmp_path, capsys):
    base = ["label", "die_on_table", "--samples", "20", "--workers", "1", "--run", str(tmp_path)]
    assert main([*base, "--seed", "3"]) == 0
    capsys.readouterr()
    assert main(base) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "labelled with seed 3, not 0" in err and "--seed 3" in err and "--run another directory" in err
