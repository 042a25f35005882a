"""Step 3's machinery apart from physics: sampling releasing states, running chunks on an
executor, storing labelled results in a resumable Parquet store.

The physics labeller is injected into ``label_run`` as a callable
``labeller(task: ChunkTask) -> pyarrow.Table`` (see ``RESULT_SCHEMA``).
"""
from sbaes.sampling.executors import Executor, LocalExecutor, RayExecutor, make_executor
from sbaes.sampling.labelling import LabelSummary, label_run, run_config
from sbaes.sampling.progress import Progress, summary_line
from sbaes.sampling.sampler import (
    ChunkTask,
    chunk_layout,
    chunk_rng,
    normalize_limits,
    sample_uniform,
)
from sbaes.sampling.schema import RESULT_SCHEMA, STATUSES, result_table, validate_result
from sbaes.sampling.store import SampleStore, SizeTally, StoreSummary

__all__ = [
    "RESULT_SCHEMA", "STATUSES", "ChunkTask", "Executor", "LabelSummary",
    "LocalExecutor", "Progress", "RayExecutor", "SampleStore", "SizeTally", "StoreSummary",
    "chunk_layout", "chunk_rng", "label_run", "make_executor", "normalize_limits",
    "result_table", "run_config", "sample_uniform", "summary_line", "validate_result",
]
