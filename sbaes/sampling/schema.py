"""The table every labeller returns for a chunk, and the check the store applies to it.

One row per release: the run and size it belongs to, its sample id, the
releasing state, the label, the final pose, how long it took to settle, and
how the simulation ended (``STATUSES``).  A continuous-size run adds the
object's largest extent each release ran with (``extent``, m; see
``sbaes.model.size_range``), and a run under physical uncertainty the
perturbation each release ran with (``PERTURBATION_FIELDS``, the applied
values of ``sbaes.model.uncertainty.PERTURBATION``), in that order, after those.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from sbaes.errors import StoreError
from sbaes.model.constants import PARAMETERS
from sbaes.model.uncertainty import PERTURBATION
from sbaes.sampling.sampler import ChunkTask

STATUSES = ("ok", "timeout", "diverged", "skipped", "overlap")
FINAL_POSE = ("final_x", "final_y", "final_z", "final_qx", "final_qy", "final_qz", "final_qw")
STATUS_TYPE = pa.dictionary(pa.int8(), pa.string())

RESULT_SCHEMA = pa.schema(
    [pa.field("run_id", pa.string(), nullable=False),
     pa.field("size", pa.string(), nullable=False),
     pa.field("sample_id", pa.int64(), nullable=False)]
    + [pa.field(name, pa.float64(), nullable=False) for name in PARAMETERS]
    + [pa.field("label", pa.int8(), nullable=False)]
    + [pa.field(name, pa.float64(), nullable=False) for name in FINAL_POSE]
    + [pa.field("settle_time", pa.float32(), nullable=False),
       pa.field("status", STATUS_TYPE, nullable=False)])

PERTURBATION_FIELDS = tuple(pa.field(name, pa.float64(), nullable=False) for name in PERTURBATION)
PERTURBED_SCHEMA = pa.schema(list(RESULT_SCHEMA) + list(PERTURBATION_FIELDS))
EXTENT = "extent"
EXTENT_FIELD = pa.field(EXTENT, pa.float64(), nullable=False)
COLUMNS = pa.schema(list(RESULT_SCHEMA) + [EXTENT_FIELD]
                    + list(PERTURBATION_FIELDS)).names   # every column a chunk may hold


def schema_for(sized: bool, perturbed: bool) -> pa.Schema:
    """The result schema of a chunk with per-release sizes and/or perturbations."""
    return pa.schema(list(RESULT_SCHEMA) + ([EXTENT_FIELD] if sized else [])
                     + (list(PERTURBATION_FIELDS) if perturbed else []))

_STATUS_DICTIONARY = pa.array(STATUSES, pa.string())


def status_array(statuses: Sequence[str] | np.ndarray | pa.Array) -> pa.DictionaryArray:
    """Statuses encoded against the fixed dictionary ``STATUSES`` (so every chunk shares it)."""
    values = pa.array(statuses, pa.string()) if not isinstance(statuses, pa.Array) else statuses
    if pa.types.is_dictionary(values.type):
        values = values.cast(pa.string())
    indices = pc.index_in(values, value_set=_STATUS_DICTIONARY)
    if indices.null_count:
        bad = sorted(set(pc.filter(values, pc.is_null(indices)).to_pylist()), key=str)
        raise StoreError(f"status values must be one of {list(STATUSES)}; got {bad}")
    return pa.DictionaryArray.from_arrays(indices.cast(pa.int8()), _STATUS_DICTIONARY)


def result_table(task: ChunkTask, states: np.ndarray, labels: np.ndarray, final_pose: np.ndarray,
                 settle_time: np.ndarray, status: Sequence[str] | np.ndarray,
                 perturbation: np.ndarray | None = None,
                 extents: np.ndarray | None = None) -> pa.Table:
    """Build a chunk's result table in ``RESULT_SCHEMA`` from numpy arrays.

    Parameters
    ----------
    task:
        The chunk; supplies run id, size and sample ids.
    states:
        (count, 6) releasing states, normally ``task.states()``.
    labels:
        (count,) +1 (success) or -1 (failure).
    final_pose:
        (count, 7) final position and quaternion ``x y z qx qy qz qw``.
    settle_time:
        (count,) seconds simulated until at rest (or until the time-out).
    status:
        (count,) one of ``STATUSES`` per release.
    perturbation:
        (count, len(PERTURBATION)) applied perturbation per release, or None (nominal).
    extents:
        (count,) the object's largest extent (m) per release, or None (the size category's).
    """
    n = task.count
    states = np.asarray(states, dtype=np.float64).reshape(n, len(PARAMETERS))
    final_pose = np.asarray(final_pose, dtype=np.float64).reshape(n, len(FINAL_POSE))
    columns = {"run_id": pa.array([task.run_id] * n, pa.string()),
               "size": pa.array([task.size] * n, pa.string()),
               "sample_id": pa.array(task.sample_ids())}
    columns.update({name: pa.array(states[:, i]) for i, name in enumerate(PARAMETERS)})
    columns["label"] = pa.array(np.asarray(labels).astype(np.int8).reshape(n))
    columns.update({name: pa.array(final_pose[:, i]) for i, name in enumerate(FINAL_POSE)})
    columns["settle_time"] = pa.array(np.asarray(settle_time, dtype=np.float32).reshape(n))
    columns["status"] = status_array(list(status) if isinstance(status, np.ndarray) else status)
    if extents is not None:
        columns[EXTENT] = pa.array(np.asarray(extents, dtype=np.float64).reshape(n))
    if perturbation is not None:
        perturbation = np.asarray(perturbation, dtype=np.float64).reshape(n, len(PERTURBATION))
        columns.update({name: pa.array(perturbation[:, i]) for i, name in enumerate(PERTURBATION)})
    return pa.Table.from_pydict(columns, schema=schema_for(extents is not None,
                                                           perturbation is not None))


def validate_result(table: pa.Table, where: str, task: ChunkTask | None = None) -> pa.Table:
    """Check a chunk table against ``RESULT_SCHEMA`` (and ``task``, if given); return it canonical.

    ``where`` names the chunk file in every message. With a task, the run id,
    size, sample ids, row count and releasing states must be the task's own,
    which catches a labeller that returns another chunk or reorders rows.
    Raises ``StoreError`` naming the offending column.
    """
    def fail(column: str, problem: str) -> StoreError:
        return StoreError(f"chunk file {where}: column '{column}' {problem}", path=where)

    if not isinstance(table, pa.Table):
        raise StoreError(f"chunk file {where}: expected a pyarrow Table, got {type(table).__name__}",
                         path=where)
    names = table.column_names
    for f in RESULT_SCHEMA:
        if f.name not in names:
            raise fail(f.name, "is missing")
        actual = table.schema.field(f.name).type
        if actual != f.type:
            raise fail(f.name, f"has type {actual}, expected {f.type}")
    extra = [name for name in names if name not in COLUMNS]
    if extra:
        raise fail(extra[0], f"is not part of the result schema (expected only {COLUMNS})")
    if len(set(names)) != len(names):
        raise fail(next(n for n in names if names.count(n) > 1), "appears more than once")
    perturbed = any(name in PERTURBATION for name in names)
    sized = EXTENT in names
    schema = schema_for(sized, perturbed)
    if sized and table.schema.field(EXTENT).type != EXTENT_FIELD.type:
        raise fail(EXTENT, f"has type {table.schema.field(EXTENT).type}, expected {EXTENT_FIELD.type}")
    for f in PERTURBATION_FIELDS if perturbed else ():
        if f.name not in names:
            raise fail(f.name, "is missing (a perturbed chunk holds every perturbation column)")
        if table.schema.field(f.name).type != f.type:
            raise fail(f.name, f"has type {table.schema.field(f.name).type}, expected {f.type}")
    table = table.select(schema.names)
    for name in schema.names:
        if table.column(name).null_count:
            raise fail(name, f"has {table.column(name).null_count} null values")

    labels = table.column("label")
    if len(table) and not pc.all(pc.is_in(labels, value_set=pa.array([-1, 1], pa.int8()))).as_py():
        raise fail("label", "must hold only +1 and -1")
    status = table.column("status").combine_chunks()
    try:
        status = status_array(status)
    except StoreError as exc:
        raise fail("status", str(exc)) from None

    if task is not None:
        if len(table) != task.count:
            raise fail("sample_id", f"has {len(table)} rows, expected {task.count} ({task.name})")
        for column, expected in (("run_id", task.run_id), ("size", task.size)):
            values = table.column(column)
            if len(table) and not pc.all(pc.equal(values, expected)).as_py():
                raise fail(column, f"must be {expected!r} in every row")
        ids = table.column("sample_id").to_numpy()
        if not np.array_equal(ids, task.sample_ids()):
            raise fail("sample_id", f"must be {task.start_id}..{task.stop_id - 1} in order ({task.name})")
        states = task.states()
        for i, name in enumerate(PARAMETERS):
            if not np.array_equal(table.column(name).to_numpy(), states[:, i]):
                raise fail(name, f"does not match the sampled states of {task.name}")

    if sized:
        extents = table.column(EXTENT).to_numpy()
        if not (np.isfinite(extents) & (extents > 0)).all():
            raise fail(EXTENT, "must hold finite extents > 0 (m)")
    if perturbed:
        values = np.column_stack([table.column(n).to_numpy() for n in PERTURBATION])
        if not np.isfinite(values).all():
            raise fail(PERTURBATION[int(np.nonzero(~np.isfinite(values).all(0))[0][0])],
                       "must hold finite numbers")
    columns = [table.column(n).combine_chunks() if n != "status" else status for n in schema.names]
    return pa.Table.from_arrays(columns, schema=schema)
