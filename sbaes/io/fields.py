"""Typed access to a loaded YAML document, with errors that name file, line and key.

``Fields`` remembers every key path it was asked for, present or not, so that
``check_unknown`` can refuse the keys nobody reads (a typo such as ``max_tiem``
would otherwise be ignored and the default used) with a did-you-mean drawn from
the keys asked for beside it.
"""
from __future__ import annotations

import difflib
import math
import re
from typing import Any

from sbaes.io.yamlfile import Located
from sbaes.model.constants import MAX_RELEASES

_MISSING = object()

# One grammar for every name that reaches a logic program, a PDDL file or a path:
# a clingo constant, a PDDL name and a file name at once.
IDENTIFIER = re.compile(r"[a-z][a-z0-9_]*")
MAX_IDENTIFIER = 64

# No quantity of the domain (SI units) comes near this; larger is a typo or an attack.
MAX_MAGNITUDE = 1e6


def is_count(value: Any) -> bool:
    """Whether ``value`` is a stored count of releases: an int (not a bool) in [0, MAX_RELEASES]."""
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= MAX_RELEASES


def identifier_problem(value: Any) -> str | None:
    """Why ``value`` is not a valid identifier, or None if it is one."""
    if not isinstance(value, str):
        return f"expected a name, got {_kind(value)}"
    if len(value) > MAX_IDENTIFIER:
        return f"a name has at most {MAX_IDENTIFIER} characters, got {len(value)}"
    if not IDENTIFIER.fullmatch(value):
        return (f"a name must be lower-case letters, digits and '_' and start with a letter, "
                f"got {value!r}")
    return None


class Fields:
    """Reads typed values out of one YAML document by dotted key path."""

    def __init__(self, doc: Located) -> None:
        self.doc = doc
        self._asked: set[str] = set()

    def _ask(self, key: str) -> None:
        while key and key not in self._asked:
            self._asked.add(key)
            key = key.rpartition(".")[0]

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self._ask(key)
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
               positive: bool = False, maximum: float | None = None,
               infinite: bool = False) -> float:
        """A finite number (``infinite``: also ``.inf``) within the bounds given, and never
        beyond ``MAX_MAGNITUDE``."""
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.doc.error(key, f"expected a number, got {_kind(value)}")
        if isinstance(value, int) and abs(value) > MAX_MAGNITUDE:
            raise self.doc.error(key, f"expected a number of magnitude <= {MAX_MAGNITUDE:g}, "
                                      f"got one with {len(str(abs(value)))} digits")
        value = float(value)
        if math.isnan(value):
            raise self.doc.error(key, "expected a number, got nan")
        if math.isinf(value) and not (infinite and value > 0):
            raise self.doc.error(key, f"expected a finite number, got {value}")
        if positive and not value > 0:
            raise self.doc.error(key, f"expected a positive number, got {value:g}")
        if minimum is not None and value < minimum:
            raise self.doc.error(key, f"expected a number >= {minimum:g}, got {value:g}")
        if maximum is not None and value > maximum:
            raise self.doc.error(key, f"expected a number <= {maximum:g}, got {value:g}")
        if math.isfinite(value) and abs(value) > MAX_MAGNITUDE:
            raise self.doc.error(key, f"expected a number of magnitude <= {MAX_MAGNITUDE:g}, "
                                      f"got {value:g}")
        return value

    def integer(self, key: str, default: Any = _MISSING, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        """A whole number: ``0.5`` or ``10.0`` is refused, not truncated."""
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.doc.error(key, f"expected a whole number, got {_kind(value)}")
        if minimum is not None and value < minimum:
            raise self.doc.error(key, f"expected a whole number >= {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise self.doc.error(key, f"expected a whole number <= {maximum}, "
                                      f"got {_short(value)}")
        return value

    def vector(self, key: str, length: int, default: Any = _MISSING, *,
               positive: bool = False, minimum: float | None = None,
               maximum: float | None = None) -> tuple[float, ...]:
        value = self.raw(key, default)
        if not isinstance(value, list) or len(value) != length:
            raise self.doc.error(key, f"expected a list of {length} numbers, got {_kind(value)}")
        if value is default:
            return tuple(float(v) for v in value)
        return tuple(self.number(f"{key}.{i}", positive=positive, minimum=minimum,
                                 maximum=maximum) for i in range(length))

    def interval(self, key: str, default: Any = _MISSING, *, minimum: float | None = None,
                 maximum: float | None = None) -> tuple[float, float]:
        lo, hi = self.vector(key, 2, default, minimum=minimum, maximum=maximum)
        if lo > hi:
            raise self.doc.error(key, f"empty interval: lower bound {lo:g} > upper bound {hi:g}")
        return lo, hi

    def text(self, key: str, default: Any = _MISSING, *, choices: tuple[str, ...] | None = None,
             max_length: int = 4096) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.doc.error(key, f"expected a string, got {_kind(value)}")
        if choices is not None and value not in choices:
            raise self.doc.error(key, f"expected one of {', '.join(choices)}, got {_short(value)}"
                                      + _did_you_mean(value, choices))
        if len(value) > max_length:
            raise self.doc.error(key, f"expected at most {max_length} characters, got {len(value)}")
        return value

    def identifier(self, key: str, default: Any = _MISSING) -> str:
        """A name that may reach a logic program, a PDDL file or a path (``IDENTIFIER``)."""
        value = self.raw(key, default)
        problem = identifier_problem(value)
        if problem:
            raise self.doc.error(key, problem)
        return value

    def check_unknown(self) -> None:
        """Refuse the first key (in file order) that no reader asked for."""
        unknown: list[tuple[int, str, str]] = []
        stack: list[tuple[Any, str]] = [(self.doc.data, "")]
        while stack:
            node, prefix = stack.pop()
            if isinstance(node, dict):
                items = [(str(k), v) for k, v in node.items()]
            elif isinstance(node, list):
                items = [(str(i), v) for i, v in enumerate(node)]
            else:
                continue
            for name, value in items:
                path = f"{prefix}.{name}" if prefix else name
                if path in self._asked:
                    stack.append((value, path))
                else:
                    unknown.append((self.doc.line(path) or 0, path, prefix))
        if not unknown:
            return
        _, path, parent = min(unknown)
        depth = parent.count(".") + 1 if parent else 0
        known = sorted({k.split(".")[depth] for k in self._asked
                        if k.count(".") == depth and (not parent or k.startswith(parent + "."))})
        name = path.rpartition(".")[2]
        hint = _did_you_mean(name, known)
        if not hint and known:
            hint = f"; expected one of {', '.join(known)}"
        raise self.doc.error(path, f"unknown key {_short(name)}{hint}")

    def error(self, key: str, message: str):
        return self.doc.error(key, message)


def _did_you_mean(value: str, choices) -> str:
    close = difflib.get_close_matches(str(value), list(choices), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:40] + f"... ({len(text)} characters)"


def _kind(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if value is None:
        return "nothing"
    return _short(value)
