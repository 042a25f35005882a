"""The predicates of the qualitative vocabulary (``programs/vocabulary.lp``) and their arity.

Read from the program itself, so an operator is checked against exactly the
predicates the labeller can evaluate: every predicate of its precondition and
effect must be one the vocabulary derives, with its arity, so no effect can
silently never hold.
"""
from __future__ import annotations

import difflib
import re
from functools import lru_cache

from sbaes.errors import InputError
from sbaes.logic import PROGRAMS
from sbaes.model.operator import Operator

VOCABULARY = PROGRAMS / "vocabulary.lp"
_HEAD = re.compile(r"^holds\(\s*S\s*,\s*([a-z_][a-z0-9_]*)(?:\(([^)]*)\))?\s*\)\s*:-", re.M)


@lru_cache(maxsize=1)
def predicates() -> dict[str, int]:
    """``{name: arity}`` of every property ``holds(S, P)`` the vocabulary derives."""
    found: dict[str, int] = {}
    for name, args in _HEAD.findall(VOCABULARY.read_text(encoding="utf-8")):
        found[name] = len([a for a in args.split(",") if a.strip()]) if args else 0
    return found


def check_operator(operator: Operator) -> None:
    """Refuse (``InputError`` naming the operator file, line and column) a literal whose
    predicate the vocabulary does not derive, or that has another arity."""
    vocabulary = predicates()
    for literal, span in operator.located():
        predicate = literal.predicate
        if predicate not in vocabulary:
            close = difflib.get_close_matches(predicate, list(vocabulary), n=1, cutoff=0.6)
            hint = f"did you mean {close[0]!r}? " if close else ""
            where = (span.predicate_line, span.predicate_column) if span else (None, None)
            raise InputError(f"unknown predicate {predicate!r}: the vocabulary cannot tell "
                             f"whether it holds; {hint}known: {', '.join(sorted(vocabulary))}",
                             path=operator.source or None, line=where[0], column=where[1])
        if len(literal.args) != vocabulary[predicate]:
            where = (span.line, span.column) if span else (None, None)
            raise InputError(f"{predicate} takes {vocabulary[predicate]} argument(s), "
                             f"got {len(literal.args)}", path=operator.source or None,
                             line=where[0], column=where[1])
