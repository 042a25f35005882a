"""The predicates of the qualitative vocabulary (``programs/vocabulary.lp``) and their arity.

Read from the program itself, so an operator file is checked against exactly the
predicates the labeller can evaluate.
"""
from __future__ import annotations

import re
from functools import lru_cache

from sbaes.logic import PROGRAMS

VOCABULARY = PROGRAMS / "vocabulary.lp"
_HEAD = re.compile(r"^holds\(\s*S\s*,\s*([a-z_][a-z0-9_]*)(?:\(([^)]*)\))?\s*\)\s*:-", re.M)


@lru_cache(maxsize=1)
def predicates() -> dict[str, int]:
    """``{name: arity}`` of every property ``holds(S, P)`` the vocabulary derives."""
    found: dict[str, int] = {}
    for name, args in _HEAD.findall(VOCABULARY.read_text(encoding="utf-8")):
        found[name] = len([a for a in args.split(",") if a.strip()]) if args else 0
    return found
