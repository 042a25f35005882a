"""Resume after the hardest stop: SIGKILL of the labelling process at an arbitrary moment."""
from __future__ import annotations

import signal

import numpy as np
import pytest
from support.sampling import LIMITS_BY_SIZE, all_rows, count_chunks, kill_after_chunks, run

from sbaes.model.constants import SIZES
from sbaes.sampling import SampleStore

SAMPLES, CHUNK = 1000, 50

CHILD = """
import sys
from sbaes.sampling import LocalExecutor, label_run
from support.analytic import AnalyticConfig
label_run(sys.argv[1], run_id="run-1", experiment="die_on_table", limits_by_size={limits!r},
          budget={samples}, seed=7, chunk_size={chunk}, labeller=__import__(
              "support.analytic", fromlist=["x"]).analytic_labeller,
          labeller_config=AnalyticConfig(delay=0.02, timeout_z=1.15), config_for_hash={{"labeller": "analytic"}},
          executor=LocalExecutor(1), progress=False)
"""


@pytest.mark.slow
@pytest.mark.parametrize("kill_after", [5, 23])
def test_sigkill_mid_run_then_resume(tmp_path, kill_after):
    run_dir = tmp_path / "killed"
    code = CHILD.format(limits=LIMITS_BY_SIZE, samples=SAMPLES, chunk=CHUNK)
    assert kill_after_chunks(code, run_dir, kill_after, 30) == -signal.SIGKILL
    written = count_chunks(run_dir)
    assert kill_after <= written < 3 * SAMPLES // CHUNK

    summary = run(run_dir, samples=SAMPLES, chunk_size=CHUNK)
    assert 0 < summary.chunks_labelled <= 3 * SAMPLES // CHUNK - written + 1
    store = SampleStore(run_dir)
    assert store.counts() == {size: SAMPLES for size in SIZES}
    for size in SIZES:
        ids = store.read(size, columns=["sample_id"]).column("sample_id").to_numpy()
        assert len(np.unique(ids)) == len(ids) == SAMPLES
        assert np.array_equal(np.sort(ids), np.arange(SAMPLES))
    assert not list((run_dir / "samples").rglob(".tmp-*"))

    reference = tmp_path / "reference"
    run(reference, samples=SAMPLES, chunk_size=CHUNK)
    assert all_rows(store).equals(all_rows(SampleStore(reference)))
