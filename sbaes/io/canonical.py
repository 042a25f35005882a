"""Plain JSON values and the canonical JSON text: one rule for every document and every hash.

:func:`plain` turns what sbaes writes (dataclasses, tuples, numpy values, paths) into
JSON values; every document goes through it (``sbaes.io.files.json_text``), and so
does every configuration that identifies something: a sample store's (its manifest's
``config_hash``) and a run directory's (``run.json``).  :func:`canonical_json` is
the one text of such a configuration, :func:`config_hash` its sha256 and
:func:`config_changes` what differs between two of them.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sbaes.errors import SbaesValueError


def plain(value: Any) -> Any:
    """``value`` as plain JSON values, by one rule for every document sbaes writes.

    Mappings and dataclasses become objects (keys strings), tuples and arrays lists,
    numpy scalars numbers, paths strings; NaN (unknown) becomes ``null``; an infinite
    float becomes the string ``"inf"`` or ``"-inf"`` (JSON has no infinity, and
    ``null`` would lose it).  Anything else is returned as it is (and refused by
    ``json``).  A dataclass field marked ``metadata={"plain": False}`` (where a value
    was read from, not what it is: ``Operator.spans``) is left out, so it never enters
    a document or a hash.
    """
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.metadata.get("plain", True)}
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def canonical_json(config: Mapping[str, Any]) -> str:
    """The one JSON text of a configuration: :func:`plain` values, sorted keys, no
    whitespace, shortest floats."""
    values = plain(config)
    where = _not_json(values, "")
    if where is not None:
        raise SbaesValueError(f"Configuration values must be JSON-like (dict, list, str, number, "
                              f"bool, None). Got {where[1]} at '{where[0]}'.")
    return json.dumps(values, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      allow_nan=False)


def _not_json(value: Any, key: str) -> tuple[str, str] | None:
    """The key path and type of the first value in ``value`` (plain) that JSON cannot hold."""
    if isinstance(value, dict):
        items = ((f"{key}.{k}" if key else k, v) for k, v in value.items())
    elif isinstance(value, list):
        items = ((f"{key}[{i}]", v) for i, v in enumerate(value))
    elif value is None or isinstance(value, (bool, int, float, str)):
        return None
    else:
        return key or "<root>", type(value).__name__
    for path, item in items:
        found = _not_json(item, path)
        if found is not None:
            return found
    return None


def config_hash(config: Mapping[str, Any]) -> str:
    """sha256 of ``canonical_json(config)``: the identity of a configuration."""
    return hashlib.sha256(canonical_json(config).encode("utf-8")).hexdigest()


def config_changes(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Dotted paths of the leaves that differ between two plain configurations."""
    if isinstance(old, dict) and isinstance(new, dict):
        changed = []
        for key in sorted(set(old) | set(new)):
            path = f"{prefix}.{key}" if prefix else key
            if key not in old or key not in new:
                changed.append(path)
            else:
                changed.extend(config_changes(old[key], new[key], path))
        return changed
    return [] if old == new else [prefix or "<root>"]
