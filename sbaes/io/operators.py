"""Reader for operator files: a PDDL subset in s-expressions.

    (define (operator release_on)
      :parameters (?o - object ?s - surface)
      :release (x y z roll pitch yaw)
      :precondition (and (held ?o) (above ?o ?s))
      :effect (and (on ?o ?s) (at_rest ?o) (not (held ?o))))

Every syntax error names the file, line and column.  An operator file is
untrusted: its size and nesting are bounded.  Each literal keeps its place in the
file (``Operator.spans``), so the check of its predicates against the vocabulary
(``sbaes.logic.vocabulary.check_operator``, above this reader) names the line too.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from sbaes.errors import InputError
from sbaes.model.constants import PARAMETERS
from sbaes.model.operator import Literal, Operator, Span
from sbaes.textfile import read_text

_TOKEN = re.compile(r"\s+|;[^\n]*|\(|\)|[^\s()]+")
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
MAX_BYTES = 64 * 1024   # an operator is a few lines
MAX_DEPTH = 16          # (define (and (not (p ...)))) needs 4
MAX_NAME = 64


@dataclass(slots=True)
class Sexp:
    """A parenthesised list or an atom, with its position in the file."""

    value: str | list["Sexp"]
    line: int
    column: int

    @property
    def is_list(self) -> bool:
        return isinstance(self.value, list)


def parse_sexp(text: str, path: str | Path) -> Sexp:
    """Parse exactly one s-expression from ``text``."""
    stack: list[Sexp] = []
    result: Sexp | None = None
    line, col = 1, 1
    pos = 0
    while pos < len(text):
        match = _TOKEN.match(text, pos)
        token = match.group(0)
        start_line, start_col = line, col
        newlines = token.count("\n")
        if newlines:
            line += newlines
            col = len(token) - token.rfind("\n")
        else:
            col += len(token)
        pos = match.end()
        if token.isspace() or token.startswith(";"):
            continue
        if result is not None and not stack:
            raise InputError(f"unexpected {token!r} after the end of the definition",
                             path=path, line=start_line, column=start_col)
        if token == "(":
            if len(stack) >= MAX_DEPTH:
                raise InputError(f"nested deeper than {MAX_DEPTH} levels", path=path,
                                 line=start_line, column=start_col)
            stack.append(Sexp([], start_line, start_col))
        elif token == ")":
            if not stack:
                raise InputError("unbalanced ')'", path=path, line=start_line, column=start_col)
            done = stack.pop()
            if stack:
                stack[-1].value.append(done)
            else:
                result = done
        else:
            atom = Sexp(token.lower(), start_line, start_col)
            if not stack:
                raise InputError(f"expected '(' but found {token!r}", path=path,
                                 line=start_line, column=start_col)
            stack[-1].value.append(atom)
    if stack:
        open_ = stack[-1]
        raise InputError("unbalanced '(': missing ')' before the end of the file", path=path,
                         line=open_.line, column=open_.column)
    if result is None:
        raise InputError("empty operator file", path=path, line=1, column=1)
    return result


def load_operator(path: str | Path) -> Operator:
    path = Path(path)
    text = read_text(path, "operator file", max_bytes=MAX_BYTES)
    return _operator(parse_sexp(text, path), path)


def load_operators(folder: str | Path) -> dict[str, Operator]:
    folder = Path(folder)
    operators: dict[str, Operator] = {}
    for path in sorted(folder.glob("*.pddl")):
        op = load_operator(path)
        if op.name in operators:
            raise InputError(f"operator {op.name!r} is already defined in {operators[op.name].source}",
                             path=path)
        operators[op.name] = op
    return operators


def _fail(node: Sexp, path: Path, message: str) -> InputError:
    return InputError(message, path=path, line=node.line, column=node.column)


def _name(node: Sexp, path: Path, what: str) -> str:
    if node.is_list or not _NAME.match(node.value) or len(node.value) > MAX_NAME:
        shown = "a list" if node.is_list else repr(node.value)
        raise _fail(node, path, f"expected {what} (lower-case letters, digits, '_'), got {shown}")
    return node.value


def _operator(root: Sexp, path: Path) -> Operator:
    items = root.value if root.is_list else []
    if len(items) < 2 or items[0].is_list or items[0].value != "define":
        raise _fail(root, path, "expected (define (operator NAME) ...)")
    head = items[1]
    if not head.is_list or len(head.value) != 2 or head.value[0].value != "operator":
        raise _fail(head, path, "expected (operator NAME) after define")
    name = _name(head.value[1], path, "an operator name")
    sections: dict[str, Sexp] = {}
    rest = items[2:]
    if len(rest) % 2:
        raise _fail(rest[-1], path, "a section keyword without a value")
    for key, value in zip(rest[::2], rest[1::2]):
        if key.is_list or not key.value.startswith(":"):
            raise _fail(key, path, "expected a section keyword such as :parameters")
        if key.value not in (":parameters", ":release", ":precondition", ":effect"):
            raise _fail(key, path, f"unknown section {key.value}; expected :parameters, :release, "
                                   ":precondition or :effect")
        if key.value in sections:
            raise _fail(key, path, f"section {key.value} given twice")
        sections[key.value] = value
    for required in (":parameters", ":precondition", ":effect"):
        if required not in sections:
            raise _fail(root, path, f"operator {name} has no {required} section")
    parameters = _parameters(sections[":parameters"], path)
    variables = {v for v, _ in parameters}
    release = PARAMETERS
    if ":release" in sections:
        node = sections[":release"]
        if not node.is_list:
            raise _fail(node, path, "expected a list of releasing-state parameters")
        release = tuple(_name(n, path, "a parameter name") for n in node.value)
        unknown = [p for p in release if p not in PARAMETERS]
        if unknown:
            raise _fail(node, path, f"unknown releasing-state parameter {unknown[0]!r}; "
                                    f"expected some of {' '.join(PARAMETERS)}")
        # Every release is sampled in all six parameters: a list that names fewer, or one
        # twice, would say otherwise.
        if sorted(release) != sorted(PARAMETERS):
            twice = sorted({p for p in release if release.count(p) > 1})
            what = f"names {' '.join(twice)} twice" if twice else \
                f"leaves out {' '.join(p for p in PARAMETERS if p not in release)}"
            raise _fail(node, path, f"the releasing state {what}; sbaes samples all six "
                                    f"parameters, so :release must name each once: "
                                    f"({' '.join(PARAMETERS)})")
    effect = _conjunction(sections[":effect"], path, variables)
    _refuse_contradictions(sections[":effect"], effect, path)
    precondition = _conjunction(sections[":precondition"], path, variables)
    return Operator(name=name, parameters=parameters, release=release,
                    precondition=tuple(lit for lit, _ in precondition),
                    effect=tuple(lit for lit, _ in effect), source=str(path),
                    spans=tuple(span for _, span in (*precondition, *effect)))


def _refuse_contradictions(node: Sexp, effect: tuple[tuple[Literal, Span], ...], path: Path) -> None:
    signs: dict[tuple[str, tuple[str, ...]], bool] = {}
    for literal, _ in effect:
        atom = (literal.predicate, literal.args)
        if signs.get(atom, literal.positive) != literal.positive:
            shown = f"({' '.join(atom[:1] + atom[1])})"
            raise _fail(node, path, f"contradictory effects: {shown} and (not {shown}); "
                                    "no release can bring both about")
        signs[atom] = literal.positive


def _parameters(node: Sexp, path: Path) -> tuple[tuple[str, str], ...]:
    if not node.is_list:
        raise _fail(node, path, "expected a parameter list such as (?o - object)")
    out, pending = [], []
    tokens = node.value
    i = 0
    while i < len(tokens):
        tok = tokens[i]
        if tok.is_list:
            raise _fail(tok, path, "expected ?variable or '-' in the parameter list")
        if tok.value == "-":
            if not pending or i + 1 >= len(tokens):
                raise _fail(tok, path, "'-' must stand between variables and their type")
            type_ = _name(tokens[i + 1], path, "a type name")
            out.extend((v, type_) for v in pending)
            pending = []
            i += 2
            continue
        if not tok.value.startswith("?") or not _NAME.match(tok.value[1:]):
            raise _fail(tok, path, f"expected a variable such as ?o, got {tok.value!r}")
        pending.append(tok.value)
        i += 1
    out.extend((v, "object") for v in pending)
    return tuple(out)


def _conjunction(node: Sexp, path: Path, variables: set[str]) -> tuple[tuple[Literal, Span], ...]:
    if not node.is_list or not node.value:
        raise _fail(node, path, "expected (and ...) or a single literal")
    first = node.value[0]
    if not first.is_list and first.value == "and":
        return tuple(_literal(n, path, variables) for n in node.value[1:])
    return (_literal(node, path, variables),)


def _literal(node: Sexp, path: Path, variables: set[str]) -> tuple[Literal, Span]:
    """The literal ``node`` and where it stands (for ``(not ...)``, the negated atom)."""
    if not node.is_list or not node.value:
        raise _fail(node, path, "expected a literal such as (on ?o ?s)")
    head = node.value[0]
    if not head.is_list and head.value == "not":
        if len(node.value) != 2:
            raise _fail(node, path, "(not ...) takes exactly one literal")
        inner, span = _literal(node.value[1], path, variables)
        return Literal(inner.predicate, inner.args, not inner.positive), span
    predicate = _name(head, path, "a predicate name")
    args = []
    for arg in node.value[1:]:
        if arg.is_list:
            raise _fail(arg, path, "expected a variable or constant as argument")
        if arg.value.startswith("?") and arg.value not in variables:
            raise _fail(arg, path, f"variable {arg.value} is not a parameter of the operator")
        args.append(arg.value)
    return Literal(predicate, tuple(args)), Span(node.line, node.column, head.line, head.column)
