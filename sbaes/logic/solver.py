"""Ground and solve clingo programs with facts added from Python.

Programs stay in ``.lp`` files; Python only adds facts and reads atoms back.  Facts
go in as clingo symbols through the backend or, for big batches, as fact text
rendered by :func:`sbaes.logic.facts.to_text` from integers and names it checks
against the constant grammar, so no text can add a rule.  A logic file may not run
scripts: ``#script`` (and ``#include``, which could pull one in) is refused
with an error naming the file and line.
"""
from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Sequence

import clingo
from clingo import ast

from sbaes.errors import InputError, LogicError
from sbaes.textfile import read_text


MAX_PROGRAM_BYTES = 16 << 20  # description.lp is a few lines; the largest program a few kB


@lru_cache(maxsize=64)
def _checked(path: str, mtime: float) -> str:
    """Parse ``path`` once per modification time and refuse scripts."""
    problems: list[InputError] = []

    def visit(stm: ast.AST) -> None:
        if stm.ast_type in (ast.ASTType.Script,):
            loc = stm.location.begin
            problems.append(InputError("logic files may not run scripts (#script)",
                                       path=path, line=loc.line, column=loc.column))

    text = read_text(Path(path), "logic file", max_bytes=MAX_PROGRAM_BYTES)
    for number, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith("#include"):
            raise InputError("logic files may not #include others; list the file instead",
                             path=path, line=number, column=line.index("#") + 1)
    messages: list[str] = []
    try:
        ast.parse_files([path], visit, logger=lambda code, msg: messages.append(msg))
    except RuntimeError:
        raise LogicError(_first(messages) or f"{path}: syntax error") from None
    if problems:
        raise problems[0]
    return path


def check_program(path: str | Path) -> Path:
    """Validate one logic file (syntax, no scripts); return its path."""
    path = Path(path)
    if not path.is_file():
        raise InputError("logic file not found", path=path)
    return Path(_checked(str(path.resolve()), os.path.getmtime(path)))


def _first(messages: Sequence[str]) -> str:
    return " ".join(messages[0].split()) if messages else ""


def solve(programs: Iterable[str | Path], facts: Iterable = (),
          arguments: Sequence[str] = ()) -> list[clingo.Symbol]:
    """The shown atoms of the single answer set of ``programs`` plus ``facts``.

    ``facts`` are clingo symbols or fact tuples (``sbaes.logic.facts``); tuples
    go in as one block of fact text, which is much faster for big batches."""
    from sbaes.logic.facts import to_text

    symbols, tuples = [], []
    for fact in facts:
        (symbols if isinstance(fact, clingo.Symbol) else tuples).append(fact)
    messages: list[str] = []
    ctl = clingo.Control(["--warn=none", *arguments],
                         logger=lambda code, msg: messages.append(msg), message_limit=20)
    files = [check_program(p) for p in programs]
    try:
        for path in files:
            ctl.load(str(path))
        if tuples:
            ctl.add("base", [], to_text(tuples))
        with ctl.backend() as backend:
            for fact in symbols:
                backend.add_rule([backend.add_atom(fact)])
        ctl.ground([("base", [])])
    except RuntimeError:
        raise LogicError(_first(messages) or "clingo failed to ground the programs") from None
    shown: list[clingo.Symbol] = []
    result = ctl.solve(on_model=lambda model: shown.extend(model.symbols(shown=True)))
    if not result.satisfiable:
        names = ", ".join(p.name for p in files)
        raise LogicError(f"the programs {names} have no answer set for these facts")
    return shown


def satisfiable(programs: Iterable[str | Path], facts: Iterable = ()) -> bool:
    """Whether ``programs`` plus ``facts`` have an answer set (stops at the first one)."""
    try:
        solve(programs, facts, arguments=("--models=1",))
    except LogicError as exc:
        if "no answer set" in str(exc):
            return False
        raise
    return True
