"""YAML loading that remembers where every key came from, and bounds what a file can cost.

A world model is checked after it is loaded; to name the offending line we keep
the composed node tree and map each dotted key path to its line.

The files are written by users, so the loader refuses what could make loading
itself unbounded or ambiguous, before any Python value is built: files larger
than ``MAX_BYTES`` or holding NUL bytes, aliases (``*name``: a few lines of
nested aliases expand to gigabytes), nesting deeper than ``MAX_DEPTH``, and
duplicate keys (YAML keeps the last silently).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sbaes.errors import InputError
from sbaes.textfile import read_text

MAX_BYTES = 1 << 20      # 1 MiB: the largest domain file is a few kB
MAX_DEPTH = 32           # mappings and lists inside each other; the domain needs 5


@dataclass(slots=True)
class Located:
    """A loaded YAML document and the line of each key path in it."""

    path: Path
    data: Any
    lines: dict[str, int] = field(default_factory=dict)

    def line(self, key: str) -> int | None:
        """The line of ``key`` or of its nearest ancestor that has one."""
        while key:
            if key in self.lines:
                return self.lines[key]
            key = key.rpartition(".")[0]
        return None

    def error(self, key: str, message: str) -> InputError:
        return InputError(message, path=self.path, line=self.line(key), key=key)


class _Refused(Exception):
    def __init__(self, message: str, mark: yaml.Mark | None) -> None:
        super().__init__(message)
        self.message, self.mark = message, mark


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader that refuses aliases, deep nesting and duplicate keys while composing."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _Refused(f"aliases (*{event.anchor}) are not supported; write the value out",
                           event.start_mark)
        event = self.peek_event()
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            self._depth += 1
            if self._depth > MAX_DEPTH:
                raise _Refused(f"nested deeper than {MAX_DEPTH} levels", event.start_mark)
            try:
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1
        return super().compose_node(parent, index)

    def compose_mapping_node(self, anchor):
        node = super().compose_mapping_node(anchor)
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise _Refused("a key must be a plain name, not a list or mapping",
                               key_node.start_mark)
            key = key_node.value
            if key in seen:
                raise _Refused(f"duplicate key {key!r} (first on line {seen[key]})",
                               key_node.start_mark)
            seen[key] = key_node.start_mark.line + 1
        return node


def _index_lines(root: yaml.Node, out: dict[str, int]) -> None:
    # Iterative: the depth is bounded, but a long list should not cost a frame per item.
    stack: list[tuple[yaml.Node, str]] = [(root, "")]
    while stack:
        node, prefix = stack.pop()
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                key = f"{prefix}.{key_node.value}" if prefix else str(key_node.value)
                out[key] = key_node.start_mark.line + 1
                stack.append((value_node, key))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                key = f"{prefix}.{i}" if prefix else str(i)
                out[key] = item.start_mark.line + 1
                stack.append((item, key))


def load_yaml(path: str | Path) -> Located:
    """Load one YAML file; every problem becomes an ``InputError`` with line and column."""
    path = Path(path)
    text = read_text(path, "YAML file", MAX_BYTES)
    loader = _BoundedLoader(text)
    try:
        node = loader.get_single_node()
        data = None if node is None else loader.construct_document(node)
    except _Refused as exc:
        mark = exc.mark
        raise InputError(exc.message, path=path,
                         line=None if mark is None else mark.line + 1,
                         column=None if mark is None else mark.column + 1) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or "invalid YAML"
        raise InputError(f"malformed YAML: {problem}", path=path,
                         line=None if mark is None else mark.line + 1,
                         column=None if mark is None else mark.column + 1) from None
    except yaml.YAMLError as exc:
        raise InputError(f"malformed YAML: {exc}", path=path) from None
    except (ValueError, OverflowError) as exc:  # e.g. an out-of-range timestamp
        raise InputError(f"malformed YAML value ({exc})", path=path) from None
    finally:
        loader.dispose()
    lines: dict[str, int] = {}
    if node is not None:
        _index_lines(node, lines)
    return Located(path=path, data=data, lines=lines)
