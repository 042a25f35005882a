"""The Parquet sample store of one run: chunk files plus a manifest, resumable after any crash.

Layout under ``run_dir/samples``::

    manifest.json                     format, config and its hash, seed, chunk size,
                                      samples per size, one entry per finished chunk
    <size>/chunk-<index:06d>.parquet  one chunk's result table (``RESULT_SCHEMA``)
    .lock                             held while a process labels into this store

Every file is written under a temporary name in its own folder and then
``os.replace``d, so a reader (or a process killed at any instant) only ever sees
whole files. A chunk file is trusted when the manifest lists it with the right
rows and ids and its sha256 matches; a chunk file the manifest does not list yet
(the writer died between the two renames) is re-validated against its task and
adopted.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from sbaes.errors import InputError, SbaesValueError, StoreError
from sbaes.io.canonical import config_changes, config_hash, plain
from sbaes.io.fields import is_count
from sbaes.io.files import TEMPORARY_PREFIX, atomic_write, lock_file, unlock_file
from sbaes.model.constants import MAX_RELEASES, PARAMETERS, SAMPLE_SETS
from sbaes.sampling.sampler import ChunkTask, size_index
from sbaes.sampling.schema import COLUMNS, RESULT_SCHEMA, STATUSES, schema_for, validate_result

FORMAT = "sbaes.samples/1"
MANIFEST = "manifest.json"

# The advice of a StoreError, as the command line words it.
ANOTHER_RUN = "use --run another directory"
LABEL_AGAIN = "label again to recompute it"

log = logging.getLogger(__name__)


# -- manifest entries ---------------------------------------------------------------------

MANIFEST_KEYS = ("format", "config_hash", "config", "seed", "chunk_size", "samples_per_size",
                 "chunks")


def _unique_keys(pairs):
    keys = [k for k, _ in pairs]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise ValueError(f"key {twice[0]!r} appears twice")
    return dict(pairs)


def _count(entry: Mapping[str, Any], key: str) -> int:
    """A whole number >= 0 of a manifest entry (a bool, a float or a string is refused)."""
    value = entry[key]
    if not is_count(value):
        raise ValueError(f"{key!r} must be a whole number in [0, {MAX_RELEASES:.0e}], got {value!r}")
    return value


def chunk_file(size: str, index: int) -> str:
    """A chunk's path relative to ``run_dir/samples``."""
    return f"{size}/chunk-{index:06d}.parquet"


@dataclass(frozen=True, slots=True)
class ChunkRecord:
    """The manifest entry of one finished chunk."""

    size: str
    index: int
    rows: int
    first_id: int
    last_id: int
    sha256: str
    successes: int
    statuses: Mapping[str, int] = field(hash=False)

    @property
    def file(self) -> str:
        return chunk_file(self.size, self.index)

    def to_json(self) -> dict[str, Any]:
        return {"size": self.size, "index": self.index, "file": self.file, "rows": self.rows,
                "first_id": self.first_id, "last_id": self.last_id, "sha256": self.sha256,
                "successes": self.successes, "statuses": dict(self.statuses)}

    @classmethod
    def from_json(cls, entry: Mapping[str, Any]) -> ChunkRecord:
        """A manifest entry, checked field by field (``ValueError`` naming the field)."""
        size = entry["size"]
        if size not in SAMPLE_SETS:
            raise ValueError(f"chunk size {size!r} is not one of {list(SAMPLE_SETS)}")
        record = cls(size=size, index=_count(entry, "index"), rows=_count(entry, "rows"),
                     first_id=_count(entry, "first_id"), last_id=_count(entry, "last_id"),
                     sha256=entry["sha256"], successes=_count(entry, "successes"),
                     statuses={k: _count(entry["statuses"], k) for k in entry["statuses"]})
        if entry.get("file", record.file) != record.file:
            raise ValueError(f"chunk file {entry['file']!r} is not {record.file!r}, where the "
                             "store keeps that chunk")
        if not (isinstance(record.sha256, str) and len(record.sha256) == 64
                and all(c in "0123456789abcdef" for c in record.sha256)):
            raise ValueError(f"chunk {record.file}: sha256 is not a hex digest")
        if record.successes > record.rows or sum(record.statuses.values()) != record.rows:
            raise ValueError(f"chunk {record.file}: its counts do not add up to its rows")
        return record

    @classmethod
    def of_table(cls, task: ChunkTask, table: pa.Table, sha256: str) -> ChunkRecord:
        counts = pc.value_counts(table.column("status").combine_chunks().dictionary_decode())
        statuses = {s: 0 for s in STATUSES}
        statuses.update({item["values"].as_py(): item["counts"].as_py() for item in counts})
        successes = pc.sum(pc.equal(table.column("label"), 1)).as_py() or 0
        return cls(size=task.size, index=task.chunk_index, rows=len(table), first_id=task.start_id,
                   last_id=task.stop_id - 1, sha256=sha256, successes=int(successes),
                   statuses=statuses)

    def matches(self, task: ChunkTask) -> bool:
        """Whether this entry covers exactly the task's sample ids."""
        return (self.rows, self.first_id, self.last_id) == (task.count, task.start_id, task.stop_id - 1)


@dataclass(frozen=True, slots=True)
class SizeTally:
    """Rows, successes and unusual endings of one size category."""

    rows: int = 0
    successes: int = 0
    timeouts: int = 0
    diverged: int = 0
    skipped: int = 0
    overlap: int = 0

    @classmethod
    def of_records(cls, records: Sequence[ChunkRecord]) -> SizeTally:
        return cls(rows=sum(r.rows for r in records), successes=sum(r.successes for r in records),
                   timeouts=sum(r.statuses.get("timeout", 0) for r in records),
                   diverged=sum(r.statuses.get("diverged", 0) for r in records),
                   skipped=sum(r.statuses.get("skipped", 0) for r in records),
                   overlap=sum(r.statuses.get("overlap", 0) for r in records))

    def __add__(self, other: SizeTally) -> SizeTally:
        return SizeTally(*(a + b for a, b in zip(dataclasses.astuple(self), dataclasses.astuple(other))))


@dataclass(frozen=True, slots=True)
class StoreSummary:
    """What a store holds: per size the tally and the number of samples asked for."""

    run_dir: str
    config_hash: str
    seed: int
    chunk_size: int
    targets: Mapping[str, int]
    sizes: Mapping[str, SizeTally]

    @property
    def complete(self) -> bool:
        return all(self.sizes[s].rows >= n for s, n in self.targets.items())


# -- the store ----------------------------------------------------------------------------

def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _checked_bytes(path: Path, record) -> bytes:
    """A listed chunk's bytes, refused unless they match the manifest's sha256."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise StoreError(f"chunk file {path} is listed in the manifest but cannot be read "
                         f"({exc.strerror or exc})", path=path, hint=LABEL_AGAIN) from exc
    if _sha256(data) != record.sha256:
        raise StoreError(f"chunk file {path} does not match its checksum in the manifest",
                         path=path, hint=LABEL_AGAIN)
    return data


def _atomic_write(path: Path, data: bytes) -> None:
    try:
        atomic_write(path, data)
    except InputError as exc:
        raise StoreError(f"{path}: {exc.message}", path=path) from None


def _xy(table: pa.Table) -> tuple[np.ndarray, np.ndarray]:
    return (np.column_stack([table.column(p).to_numpy() for p in PARAMETERS]),
            table.column("label").to_numpy())


def _check_header(header: Mapping[str, Any]) -> None:
    """The manifest's header fields have the types the store relies on (``ValueError``)."""
    if not isinstance(header["config"], dict) or not isinstance(header["config_hash"], str):
        raise ValueError("'config' must be a mapping and 'config_hash' a string")
    seed = header["seed"]
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**63:
        raise ValueError(f"'seed' must be a whole number in [0, 2^63), got {seed!r}")
    if _count(header, "chunk_size") < 1:
        raise ValueError("'chunk_size' must be >= 1")
    targets = header["samples_per_size"]
    if not isinstance(targets, dict):
        raise ValueError("'samples_per_size' must be a mapping")
    for size in targets:
        if size not in SAMPLE_SETS:
            raise ValueError(f"'samples_per_size' names {size!r}, not one of {list(SAMPLE_SETS)}")
        _count(targets, size)


class SampleStore:
    """The labelled samples of one run directory (see the module docstring for the layout).

    Opening never writes: ``prepare`` creates or checks the manifest,
    ``chunk_complete`` and ``write_chunk`` are used while labelling (under
    ``lock``), and ``iter_chunks``/``read``/``iter_xy``/``xy``/``counts``/``summary`` read.
    """

    def __init__(self, run_dir: str | os.PathLike) -> None:
        self.run_dir = Path(run_dir)
        self.root = self.run_dir / "samples"
        self.manifest_path = self.root / MANIFEST
        self._header: dict[str, Any] | None = None
        self._chunks: dict[tuple[str, int], ChunkRecord] = {}
        self._reported: set[str] = set()
        self._load()

    # -- manifest -------------------------------------------------------------------------
    def _load(self) -> None:
        try:
            text = self.manifest_path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return
        except OSError as exc:
            raise StoreError(f"could not read {self.manifest_path}: {exc.strerror or exc}",
                             path=self.manifest_path) from exc
        try:
            data = json.loads(text, object_pairs_hook=_unique_keys)
            if not isinstance(data, dict):
                raise ValueError("not a JSON object")
            unknown = sorted(set(data) - set(MANIFEST_KEYS))
            if unknown:
                raise ValueError(f"unknown key {unknown[0]!r}")
            if data.get("format") != FORMAT:
                raise StoreError(f"{self.manifest_path} has format {data.get('format')!r}, "
                                 f"expected {FORMAT!r}", path=self.manifest_path)
            header = {key: data[key] for key in
                      ("format", "config_hash", "config", "seed", "chunk_size", "samples_per_size")}
            _check_header(header)
            if config_hash(header["config"]) != header["config_hash"]:
                raise ValueError("its 'config' does not match its 'config_hash' (edited by hand?)")
            chunks = [ChunkRecord.from_json(entry) for entry in data["chunks"]]
            if len({(r.size, r.index) for r in chunks}) != len(chunks):
                raise ValueError("a chunk is listed twice")
        except StoreError:
            raise
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise StoreError(f"{self.manifest_path} is unreadable ({type(exc).__name__}: {exc})",
                             path=self.manifest_path, hint="delete it and label again: finished "
                             "chunk files are re-verified and kept") from exc
        self._header = header
        self._chunks = {(r.size, r.index): r for r in chunks}

    def _save(self) -> None:
        assert self._header is not None
        records = sorted(self._chunks.values(), key=lambda r: (size_index(r.size), r.index))
        head = json.dumps(self._header, indent=1, ensure_ascii=False)
        body = ",\n  ".join(json.dumps(r.to_json(), separators=(",", ":")) for r in records)
        chunks = f'[\n  {body}\n ]' if records else "[]"
        text = f'{head[:-2]},\n "chunks": {chunks}\n}}\n'
        _atomic_write(self.manifest_path, text.encode("utf-8"))

    @property
    def exists(self) -> bool:
        """Whether the run directory holds a manifest."""
        return self._header is not None

    def _require(self) -> dict[str, Any]:
        if self._header is None:
            raise StoreError(f"run directory {self.run_dir} holds no labelled samples "
                             f"({self.manifest_path} is missing)", path=self.run_dir)
        return self._header

    @property
    def config(self) -> dict[str, Any]:
        return self._require()["config"]

    @property
    def config_hash(self) -> str:
        return self._require()["config_hash"]

    @property
    def seed(self) -> int:
        return self._require()["seed"]

    @property
    def chunk_size(self) -> int:
        return self._require()["chunk_size"]

    @property
    def samples_per_size(self) -> dict[str, int]:
        return dict(self._require()["samples_per_size"])

    # -- labelling ------------------------------------------------------------------------
    @contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the store exclusively: a second labelling process is refused, not interleaved."""
        self.root.mkdir(parents=True, exist_ok=True)
        try:
            fd = lock_file(self.root / ".lock", what="the store's lock", wait=False,
                           follow_links=True)
        except BlockingIOError:
            raise StoreError(f"run directory {self.run_dir} is being labelled by another process",
                             path=self.run_dir,
                             hint=f"wait for it to finish or {ANOTHER_RUN}") from None
        try:
            yield
        finally:
            unlock_file(fd)

    def prepare(self, config: Mapping[str, Any], *, seed: int, chunk_size: int,
                samples_per_size: Mapping[str, int]) -> None:
        """Create the manifest, or check that an existing one has the same configuration.

        ``seed`` and ``chunk_size`` join ``config`` in the hash; the samples
        per size do not, so a later call may ask for more (never fewer).
        Raises ``StoreError`` naming the changed keys when the hash differs.
        """
        config = plain(config)
        for key, value in (("seed", seed), ("chunk_size", chunk_size)):
            if config.setdefault(key, value) != value:
                raise SbaesValueError(f"The configuration's '{key}' ({config[key]!r}) differs from "
                                      f"the {key} argument ({value!r}).")
        if "samples_per_size" in config:
            raise SbaesValueError("The configuration must not contain 'samples_per_size': a run may "
                                  "grow, so the number of samples is kept out of the config hash.")
        unknown = sorted(set(samples_per_size) - set(SAMPLE_SETS))
        if unknown:
            raise SbaesValueError(f"The sizes must be among {list(SAMPLE_SETS)}. Got {unknown} instead.")
        targets = {s: int(samples_per_size[s]) for s in SAMPLE_SETS if s in samples_per_size}
        digest = config_hash(config)
        if self._header is not None:
            if self._header["config_hash"] != digest:
                changed = config_changes(self._header["config"], config) or ["<serialisation>"]
                if changed == ["seed"]:
                    raise StoreError(f"run directory {self.run_dir} was labelled with seed "
                                     f"{self._header['seed']}, not {seed}", path=self.run_dir,
                                     hint=f"pass --seed {self._header['seed']} to reuse or extend "
                                          f"it, or --run another directory for seed {seed}")
                shown = ", ".join(changed[:8]) + (f", and {len(changed) - 8} more" if len(changed) > 8 else "")
                raise StoreError(f"run directory {self.run_dir} was labelled with another configuration "
                                 f"(changed: {shown})", path=self.run_dir,
                                 hint=f"{ANOTHER_RUN}, or delete {self.root}")
            old = self._header["samples_per_size"]
            fewer = {s: (old[s], n) for s, n in targets.items() if n < old.get(s, 0)}
            if fewer:
                held = max(a for a, _ in fewer.values())
                detail = ", ".join(f"{s} {a}" for s, (a, _) in fewer.items())
                raise StoreError(f"run directory {self.run_dir} already holds more samples per size "
                                 f"({detail}) than the {min(b for _, b in fewer.values())} asked for",
                                 path=self.run_dir,
                                 hint=f"pass --samples {held} (or more) to use them, or --run "
                                      f"another directory")
            if targets == {s: old[s] for s in targets} and set(old) <= set(targets):
                self._remove_stale_temporaries()
                return
            targets = {**old, **targets}
        self.root.mkdir(parents=True, exist_ok=True)
        for size in targets:
            (self.root / size).mkdir(exist_ok=True)
        self._remove_stale_temporaries()
        self._header = {"format": FORMAT, "config_hash": digest, "config": config, "seed": seed,
                        "chunk_size": chunk_size,
                        "samples_per_size": {s: targets[s] for s in SAMPLE_SETS if s in targets}}
        self._save()

    def _remove_stale_temporaries(self) -> None:
        for pattern in (f"{TEMPORARY_PREFIX}*", f"*/{TEMPORARY_PREFIX}*"):
            for tmp in self.root.glob(pattern):
                tmp.unlink(missing_ok=True)

    def chunk_path(self, size: str, index: int) -> Path:
        return self.root / chunk_file(size, index)

    def _warn(self, path: Path, message: str) -> None:
        if str(path) not in self._reported:
            self._reported.add(str(path))
            log.warning("%s", message)

    def chunk_complete(self, task: ChunkTask) -> bool:
        """Whether the task's chunk is already done; adopts a valid unlisted file.

        A listed chunk whose file is missing or fails its checksum, and an
        unlisted file that does not validate, are reported (one warning line
        naming the file) and count as not done, to be recomputed.
        """
        self._require()
        path = self.chunk_path(task.size, task.chunk_index)
        record = self._chunks.get((task.size, task.chunk_index))
        if record is not None and record.matches(task):
            try:
                data = path.read_bytes()
            except FileNotFoundError:
                self._warn(path, f"chunk file {path} is listed in the manifest but missing; recomputing it")
                del self._chunks[(task.size, task.chunk_index)]
                return False
            except OSError as exc:
                raise StoreError(f"could not read {path}: {exc.strerror or exc}", path=path) from exc
            if _sha256(data) == record.sha256:
                return True
            self._warn(path, f"chunk file {path} is corrupt (checksum mismatch); recomputing it")
            del self._chunks[(task.size, task.chunk_index)]
            return False
        if record is not None:
            return False  # written for a smaller run whose last chunk was partial
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return False
        except OSError as exc:
            raise StoreError(f"could not read {path}: {exc.strerror or exc}", path=path) from exc
        try:
            table = pq.read_table(pa.BufferReader(data))
        except (pa.ArrowException, OSError) as exc:
            self._warn(path, f"chunk file {path} is unreadable ({exc}); recomputing it")
            return False
        try:
            table = validate_result(table, str(path), task)
        except StoreError as exc:
            self._warn(path, f"{exc}; recomputing it")
            return False
        self._chunks[(task.size, task.chunk_index)] = ChunkRecord.of_table(task, table, _sha256(data))
        self._save()
        return True

    def write_chunk(self, task: ChunkTask, table: pa.Table) -> ChunkRecord:
        """Validate a labeller's table against its task, write it atomically, record it."""
        self._require()
        path = self.chunk_path(task.size, task.chunk_index)
        table = validate_result(table, str(path), task)
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink, compression="zstd")
        data = sink.getvalue().to_pybytes()
        path.parent.mkdir(parents=True, exist_ok=True)
        _atomic_write(path, data)
        record = ChunkRecord.of_table(task, table, _sha256(data))
        self._chunks[(task.size, task.chunk_index)] = record
        self._save()
        self._reported.discard(str(path))
        return record

    # -- reading --------------------------------------------------------------------------
    def records(self, size: str | None = None) -> list[ChunkRecord]:
        """Manifest entries (of one size, or all) in (size, chunk index) order."""
        if size is not None:
            size_index(size)
        return sorted((r for r in self._chunks.values() if size is None or r.size == size),
                      key=lambda r: (size_index(r.size), r.index))

    def iter_chunks(self, size: str, columns: Sequence[str] | None = None) -> Iterator[pa.Table]:
        """Stream one size's chunks as tables, in chunk order, each checked against its sha256."""
        self._require()
        if columns is not None:
            columns = list(columns)
            unknown = [c for c in columns if c not in COLUMNS]
            if unknown:
                raise SbaesValueError(f"The columns must be among {list(COLUMNS)}. Got {unknown} instead.")
        for record in self.records(size):
            data = _checked_bytes(self.root / record.file, record)
            yield pq.read_table(pa.BufferReader(data), columns=columns)

    def iter_xy(self, size: str) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Stream one size's samples chunk by chunk as ``(X, y)``: ``X`` the releasing
        states (float64, one column per parameter in ``PARAMETERS`` order), ``y`` the
        labels (int8, +1 success, -1 failure)."""
        for table in self.iter_chunks(size, [*PARAMETERS, "label"]):
            yield _xy(table)

    def xy(self, size: str) -> tuple[np.ndarray, np.ndarray]:
        """All of one size's samples as one ``(X, y)`` (see :meth:`iter_xy`)."""
        return _xy(self.read(size, [*PARAMETERS, "label"]))

    def read_chunk(self, size: str, index: int, columns: Sequence[str] | None = None) -> pa.Table:
        """One listed chunk as a table, checked against its sha256."""
        record = self._chunks.get((size, index))
        path = self.chunk_path(size, index)
        if record is None:
            raise StoreError(f"chunk file {path} is not listed in the manifest", path=path,
                             hint="label again to compute it")
        data = _checked_bytes(path, record)
        return pq.read_table(pa.BufferReader(data), columns=None if columns is None else list(columns))

    def read(self, size: str, columns: Sequence[str] | None = None) -> pa.Table:
        """All chunks of one size as one table (sample ids ascending)."""
        tables = list(self.iter_chunks(size, columns))
        if not tables:
            schema = RESULT_SCHEMA if columns is None else \
                pa.schema([schema_for(True, True).field(c) for c in columns])
            return schema.empty_table()
        return pa.concat_tables(tables)

    def counts(self) -> dict[str, int]:
        """Rows stored per size."""
        return {s: sum(r.rows for r in self.records(s)) for s in self.samples_per_size}

    def tally(self, size: str) -> SizeTally:
        return SizeTally.of_records(self.records(size))

    def summary(self) -> StoreSummary:
        header = self._require()
        targets = dict(header["samples_per_size"])
        return StoreSummary(run_dir=str(self.run_dir), config_hash=header["config_hash"],
                            seed=header["seed"], chunk_size=header["chunk_size"], targets=targets,
                            sizes={s: self.tally(s) for s in targets})
