"""Typed access to a loaded YAML document, with errors that name file, line and key."""
from __future__ import annotations

import math
from typing import Any

from sbaes.io.yamlfile import Located

_MISSING = object()


class Fields:
    """Reads typed values out of one YAML document by dotted key path."""

    def __init__(self, doc: Located) -> None:
        self.doc = doc

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        node: Any = self.doc.data
        for part in key.split("."):
            if isinstance(node, dict) and part in node:
                node = node[part]
            elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
                node = node[int(part)]
            else:
                if default is not _MISSING:
                    return default
                raise self.doc.error(key, "missing required key")
        return node

    def mapping(self, key: str, default: Any = _MISSING) -> dict:
        value = self.raw(key, default)
        if not isinstance(value, dict):
            raise self.doc.error(key, f"expected a mapping, got {_kind(value)}")
        return value

    def number(self, key: str, default: Any = _MISSING, *, minimum: float | None = None,
               positive: bool = False, maximum: float | None = None) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
            raise self.doc.error(key, f"expected a number, got {_kind(value)}")
        value = float(value)
        if positive and not value > 0:
            raise self.doc.error(key, f"expected a positive number, got {value:g}")
        if minimum is not None and value < minimum:
            raise self.doc.error(key, f"expected a number >= {minimum:g}, got {value:g}")
        if maximum is not None and value > maximum:
            raise self.doc.error(key, f"expected a number <= {maximum:g}, got {value:g}")
        return value

    def vector(self, key: str, length: int, default: Any = _MISSING, *,
               positive: bool = False) -> tuple[float, ...]:
        value = self.raw(key, default)
        if not isinstance(value, list) or len(value) != length:
            raise self.doc.error(key, f"expected a list of {length} numbers, got {_kind(value)}")
        return tuple(self.number(f"{key}.{i}", positive=positive) for i in range(length))

    def interval(self, key: str, default: Any = _MISSING) -> tuple[float, float]:
        lo, hi = self.vector(key, 2, default)
        if lo > hi:
            raise self.doc.error(key, f"empty interval: lower bound {lo:g} > upper bound {hi:g}")
        return lo, hi

    def text(self, key: str, default: Any = _MISSING, *, choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.doc.error(key, f"expected a string, got {_kind(value)}")
        if choices is not None and value not in choices:
            raise self.doc.error(key, f"expected one of {', '.join(choices)}, got {value!r}")
        return value

    def error(self, key: str, message: str):
        return self.doc.error(key, message)


def _kind(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if value is None:
        return "nothing"
    return repr(value)
