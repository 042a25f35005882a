"""Shared pieces of the sampling tests: limits, a run helper, labellers that misbehave on purpose.

Labellers are module-level so they pickle into process pools and Ray workers.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pyarrow as pa

from sbaes.model.constants import SIZES
from sbaes.sampling import ChunkTask, LocalExecutor, label_run
from support.analytic import AnalyticConfig, analytic_labeller

LIMITS = {"x": (-0.4, 0.4), "y": (-0.4, 0.4), "z": (0.75, 1.2),
          "roll": (-3.1416, 3.1416), "pitch": (-3.1416, 3.1416), "yaw": (-3.1416, 3.1416)}
LIMITS_BY_SIZE = {size: dict(LIMITS) for size in SIZES}


def run(run_dir, *, executor=None, samples=1000, chunk_size=300, seed=7, limits_by_size=None,
        labeller=analytic_labeller, labeller_config=None, config_for_hash=None, run_id="run-1"):
    """``label_run`` with the test defaults; an in-process executor unless one is given."""
    executor = executor or LocalExecutor(1)
    with executor:
        return label_run(run_dir, run_id=run_id, experiment="die_on_table",
                         limits_by_size=LIMITS_BY_SIZE if limits_by_size is None else limits_by_size,
                         budget=samples, seed=seed, chunk_size=chunk_size, labeller=labeller,
                         labeller_config=AnalyticConfig(timeout_z=1.15) if labeller_config is None
                         else labeller_config,
                         config_for_hash={"labeller": "analytic"} if config_for_hash is None
                         else config_for_hash,
                         executor=executor, progress=False)


def all_rows(store) -> pa.Table:
    """Every size's rows, sorted by (size, sample_id), status as plain strings."""
    table = pa.concat_tables([store.read(size) for size in SIZES])
    table = table.set_column(table.schema.get_field_index("status"), "status",
                             table.column("status").cast(pa.string()))
    return table.sort_by([("size", "ascending"), ("sample_id", "ascending")])


def interrupting_labeller(task: ChunkTask) -> pa.Table:
    """Like the analytic labeller, but Ctrl-C strikes at chunk 3."""
    if task.chunk_index == 3:
        raise KeyboardInterrupt
    return analytic_labeller(task)


def failing_labeller(task: ChunkTask) -> pa.Table:
    """Fails at chunk 2, as a diverging simulation would."""
    if task.chunk_index == 2:
        raise RuntimeError("simulated failure")
    return analytic_labeller(task)


def shifted_ids_labeller(task: ChunkTask) -> pa.Table:
    """Returns the right rows under wrong sample ids."""
    table = analytic_labeller(task)
    ids = pa.array(np.arange(task.count, dtype=np.int64) + task.start_id + 1)
    return table.set_column(table.schema.get_field_index("sample_id"), "sample_id", ids)


def wrong_type_labeller(task: ChunkTask) -> pa.Table:
    """Returns labels as int64 instead of int8."""
    table = analytic_labeller(task)
    return table.set_column(table.schema.get_field_index("label"), "label",
                            table.column("label").cast(pa.int64()))


def child_pythonpath() -> str:
    """``PYTHONPATH`` under which a process the tests start (a ``python -c`` child, a Ray
    worker) imports the test labellers (``support.*``) as the tests do."""
    tests = str(Path(__file__).resolve().parents[1])
    return os.pathsep.join(filter(None, [tests, os.environ.get("PYTHONPATH")]))


def count_chunks(run_dir) -> int:
    """Chunk files written under ``run_dir/samples`` so far."""
    return len(list((run_dir / "samples").glob("*/chunk-*.parquet")))


def kill_after_chunks(code: str, run_dir, kill_after: int, timeout: float) -> int:
    """Run ``python -c code run_dir``, SIGKILL it once it wrote ``kill_after`` chunks;
    returns its exit status (``-SIGKILL`` when the kill landed)."""
    import signal
    import subprocess
    import sys
    import time

    child = subprocess.Popen([sys.executable, "-c", code, str(run_dir)],
                             env={**os.environ, "PYTHONPATH": child_pythonpath()},
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + timeout
    try:
        while count_chunks(run_dir) < kill_after:
            assert child.poll() is None, child.communicate()
            assert time.monotonic() < deadline, "the child wrote no chunks"
            time.sleep(0.002)
        os.kill(child.pid, signal.SIGKILL)
    finally:
        child.wait()
    return child.returncode
