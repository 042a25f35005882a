"""PDDL of safe releases: a small domain/problem model, one writer, two forms.

*Numeric* (PDDL 2.1 fluents): the held object's releasing state is six fluents
``(rx ?o) (ry ?o) (rz ?o) (rroll ?o) (rpitch ?o) (ryaw ?o)``; ``shift-up-D`` and
``shift-down-D`` move it by the step ``(step-D)`` inside ``[(min-D), (max-D)]``,
and the release operator requires the limits and the region (the union of its
boxes as a disjunction, or only its largest box as a conjunction).

*Classical* (STRIPS + typing): named release poses inside the region, certified
by ``(safe-release ?o ?s ?p)`` facts of the problem; the operator takes the pose
as a parameter and requires the fact (PDDLStream's certified-fact pattern).

Negative numbers never appear as literals in a precondition or effect (some
parsers refuse ``-0.25`` there): they are written ``(- 0 0.25)``.
"""
from __future__ import annotations

import io
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO, Union

from sbaes.errors import SbaesValueError
from sbaes.io.files import write_text
from sbaes.model.operator import Literal
from sbaes.planning.model import QuantisedRegion, SafeRelease, comment_text
from sbaes.units import SCALE, from_fact, to_fact

Sexp = Union[str, tuple["Sexp", ...]]

FLUENTS = {"x": "rx", "y": "ry", "z": "rz", "roll": "rroll", "pitch": "rpitch", "yaw": "ryaw"}
# Operator files call the released thing "object", which is PDDL's root type.
TYPE_RENAME = {"object": "graspable"}
ROOT = "object"


# ------------------------------------------------------------------ model

@dataclass(frozen=True, slots=True)
class Action:
    name: str
    parameters: tuple[tuple[str, str], ...]   # (?var, type)
    precondition: tuple[Sexp, ...]
    effect: tuple[Sexp, ...]
    comment: str = ""


@dataclass(frozen=True, slots=True)
class Domain:
    name: str
    requirements: tuple[str, ...]
    types: tuple[tuple[str, str], ...]                    # (type, parent)
    predicates: tuple[tuple[str, tuple[tuple[str, str], ...]], ...]
    functions: tuple[tuple[str, tuple[tuple[str, str], ...]], ...]
    actions: tuple[Action, ...]
    comments: tuple[str, ...] = ()

    def action(self, name: str) -> Action:
        return next(a for a in self.actions if a.name == name)


@dataclass(frozen=True, slots=True)
class Problem:
    name: str
    domain: str
    objects: tuple[tuple[str, str], ...]                  # (name, type)
    init: tuple[Sexp, ...]
    goal: tuple[Sexp, ...]
    comments: tuple[str, ...] = ()


# ------------------------------------------------------------------ numbers

def number(value: int) -> Sexp:
    """An integer fact value (mm / mrad) as an SI PDDL number; negatives as (- 0 v)."""
    text = _decimal(abs(value))
    return ("-", "0", text) if value < 0 else text


def init_number(value: int) -> str:
    """In :init the grammar wants a literal number; a leading '-' is read there by
    the parsers we test (unified-planning, ENHSP)."""
    return ("-" if value < 0 else "") + _decimal(abs(value))


_DIGITS = len(str(SCALE)) - 1  # decimals of one integer fact unit in SI


def _decimal(value: int) -> str:
    """A non-negative integer fact value (mm / mrad) as an exact SI decimal."""
    whole, frac = divmod(value, SCALE)
    return f"{whole}.{frac:0{_DIGITS}d}".rstrip("0").rstrip(".") if frac else str(whole)


# ------------------------------------------------------------------ writer

def _sexp(node: Sexp) -> str:
    return node if isinstance(node, str) else "(" + " ".join(_sexp(n) for n in node) + ")"


def _typed(pairs: Iterable[tuple[str, str]]) -> str:
    return " ".join(f"{v} - {t}" for v, t in pairs)


def _conj(parts: Sequence[Sexp], indent: str) -> str:
    if not parts:
        return "()"
    if len(parts) == 1:
        return _sexp(parts[0])
    inner = f"\n{indent}     ".join(_pretty(p, indent + "     ") for p in parts)
    return f"(and {inner})"


def _pretty(node: Sexp, indent: str) -> str:
    """A disjunction one disjunct per line; everything else on one line."""
    if isinstance(node, tuple) and node and node[0] == "or":
        inner = f"\n{indent}    ".join(_sexp(n) for n in node[1:])
        return f"(or {inner})"
    return _sexp(node)


class PDDLWriter:
    """Writes a :class:`Domain` and a :class:`Problem` (either may be ``None``)."""

    def __init__(self, domain: Domain | None = None, problem: Problem | None = None) -> None:
        self.domain = domain
        self.problem = problem

    # the core
    def _write_domain(self, out: TextIO) -> None:
        d = self._need(self.domain, "domain")
        for line in d.comments:
            out.write(f"; {comment_text(line)}\n")
        out.write(f"(define (domain {d.name})\n")
        out.write(f"  (:requirements {' '.join(d.requirements)})\n")
        if d.types:
            by_parent: dict[str, list[str]] = {}
            for t, parent in d.types:
                by_parent.setdefault(parent, []).append(t)
            out.write("  (:types " + " ".join(f"{' '.join(ts)} - {p}" for p, ts in by_parent.items())
                      + ")\n")
        out.write("  (:predicates\n")
        for name, args in d.predicates:
            out.write(f"    ({name}{' ' if args else ''}{_typed(args)})\n")
        out.write("  )\n")
        if d.functions:
            out.write("  (:functions\n")
            for name, args in d.functions:
                out.write(f"    ({name}{' ' if args else ''}{_typed(args)})\n")
            out.write("  )\n")
        for a in d.actions:
            out.write("\n")
            if a.comment:
                out.write(f"  ; {comment_text(a.comment)}\n")
            out.write(f"  (:action {a.name}\n")
            out.write(f"    :parameters ({_typed(a.parameters)})\n")
            out.write(f"    :precondition {_conj(a.precondition, '    ')}\n")
            out.write(f"    :effect {_conj(a.effect, '    ')})\n")
        out.write(")\n")

    def _write_problem(self, out: TextIO) -> None:
        p = self._need(self.problem, "problem")
        for line in p.comments:
            out.write(f"; {comment_text(line)}\n")
        out.write(f"(define (problem {p.name})\n  (:domain {p.domain})\n")
        out.write("  (:objects\n")
        for name, type_ in p.objects:
            out.write(f"    {name} - {type_}\n")
        out.write("  )\n  (:init\n")
        for fact in p.init:
            out.write(f"    {_sexp(fact)}\n")
        out.write(f"  )\n  (:goal {_conj(p.goal, '  ')})\n)\n")

    @staticmethod
    def _need(value, what):
        if value is None:
            raise SbaesValueError(f"This PDDLWriter was made without a {what}.")
        return value

    # thin wrappers
    def print_domain(self) -> None:
        self._write_domain(sys.stdout)

    def get_domain(self) -> str:
        buf = io.StringIO()
        self._write_domain(buf)
        return buf.getvalue()

    def write_domain(self, path: str | Path) -> Path:
        return write_text(Path(path), self.get_domain())

    def print_problem(self) -> None:
        self._write_problem(sys.stdout)

    def get_problem(self) -> str:
        buf = io.StringIO()
        self._write_problem(buf)
        return buf.getvalue()

    def write_problem(self, path: str | Path) -> Path:
        return write_text(Path(path), self.get_problem())


# ------------------------------------------------------------------ builders

def _type(t: str) -> str:
    return TYPE_RENAME.get(t, t)


def _literal(lit: Literal) -> Sexp:
    atom = (lit.predicate, *lit.args)
    return atom if lit.positive else ("not", atom)


def _ground(lit: Literal, release: SafeRelease) -> Sexp:
    return _literal(lit.ground({release.object_var: release.object,
                                release.target_var: release.target}))


def kind_predicate(name: str) -> str:
    """The static predicate that says "this is (a scaled copy of) the learned object/target"."""
    return f"is-{name}"


def _params(release: SafeRelease) -> tuple[tuple[str, str], ...]:
    return tuple((v, _type(t)) for v, t in release.operator.parameters)


def _box(box: Mapping[str, tuple[int, int]], dims: Sequence[str], var: str) -> list[Sexp]:
    out: list[Sexp] = []
    for d in dims:
        lo, hi = box[d]
        out += [(">=", (FLUENTS[d], var), number(lo)), ("<=", (FLUENTS[d], var), number(hi))]
    return out


def region_condition(region: QuantisedRegion, var: str, form: str = "union") -> list[Sexp]:
    """The region as precondition parts over the fluents of ``var``.

    ``form`` "union": one disjunct per box; "largest": the conjunction of the
    largest single box inside the region.  An empty region gives an
    unsatisfiable condition (lo > hi on the first limit), so nothing is released.
    """
    if form not in ("union", "largest"):
        raise SbaesValueError(f"The 'form' parameter of region_condition must be 'union' or "
                              f"'largest'. Got {form!r} instead.")
    if region.is_empty():
        p = next(iter(region.limits))
        return [(">=", (FLUENTS[p], var), "1"), ("<=", (FLUENTS[p], var), "0")]
    if not region.dims:
        return []
    if form == "largest" or len(region.boxes) == 1:
        box = region.largest_box() if form == "largest" else region.boxes[0]
        return _box(box, region.dims, var)
    return [("or", *(("and", *_box(b, region.dims, var)) for b in region.boxes))]


def numeric_release_action(release: SafeRelease, form: str = "union",
                           extra_effect: Sequence[Sexp] = ()) -> Action:
    """The operator with the limits and the safe region as added preconditions."""
    o, s = release.object_var, release.target_var
    region = release.region
    limits = _box(region.limits, release.parameters, o)
    pre = ((kind_predicate(release.object), o), (kind_predicate(release.target), s),
           *(_literal(l) for l in release.operator.precondition), *limits,
           *region_condition(region, o, form))
    eff = (*(_literal(l) for l in release.operator.effect), *extra_effect)
    return Action(release.action, _params(release), pre, eff,
                  comment=f"{release.operator.name} of {release.object} on {release.target}: "
                          f"limits, then the safe region ({form})"
                          + ("; FAILED validation" if not release.passed else ""))


def shift_actions(parameters: Sequence[str]) -> list[Action]:
    """Moves of the held object's releasing state by one step, within [min, max]."""
    out = []
    for p in parameters:
        f, step = (FLUENTS[p], "?o"), (f"step-{p}",)
        out.append(Action(f"shift-up-{p}", (("?o", "graspable"),),
                          (("held", "?o"), ("<=", ("+", f, step), (f"max-{p}",))),
                          (("increase", f, step),)))
        out.append(Action(f"shift-down-{p}", (("?o", "graspable"),),
                          (("held", "?o"), (">=", ("-", f, step), (f"min-{p}",))),
                          (("decrease", f, step),)))
    return out


def classical_release_action(release: SafeRelease, extra_effect: Sequence[Sexp] = ()) -> Action:
    """The operator taking a named pose ``?p`` that must be certified safe."""
    o, s = release.object_var, release.target_var
    pre = (*(_literal(l) for l in release.operator.precondition), ("safe-release", o, s, "?p"))
    eff = (*(_literal(l) for l in release.operator.effect), ("released-at", o, "?p"),
           *extra_effect)
    return Action(release.action, (*_params(release), ("?p", "pose")), pre, eff,
                  comment=f"{release.operator.name} of {release.object} on {release.target} at a "
                          "pose certified by (safe-release ?o ?s ?p)"
                          + ("; FAILED validation" if not release.passed else ""))


def _atoms(node: Sexp) -> Iterable[tuple[str, ...]]:
    """Predicate atoms in a condition or effect (skipping connectives and numerics)."""
    if isinstance(node, str) or not node:
        return
    head = node[0]
    if head in ("and", "or", "not"):
        for n in node[1:]:
            yield from _atoms(n)
    elif head in (">=", "<=", ">", "<", "=", "increase", "decrease", "assign", "+", "-", "*", "/"):
        return
    else:
        yield node


def infer_predicates(actions: Sequence[Action]) -> tuple[tuple[str, tuple[tuple[str, str], ...]], ...]:
    """Predicate signatures from the actions' use; a position typed differently by two
    uses gets the root type."""
    sig: dict[str, list[str]] = {}
    for a in actions:
        types = dict(a.parameters)
        for node in (*a.precondition, *a.effect):
            for atom in _atoms(node):
                arg_types = [types.get(x, ROOT) for x in atom[1:]]
                if atom[0] not in sig:
                    sig[atom[0]] = arg_types
                else:
                    old = sig[atom[0]]
                    if len(old) != len(arg_types):
                        raise SbaesValueError(f"Predicate {atom[0]} is used with {len(old)} and "
                                              f"{len(arg_types)} arguments.")
                    sig[atom[0]] = [o if o == t else ROOT for o, t in zip(old, arg_types)]
    letters = "abcdefgh"
    return tuple((name, tuple((f"?{letters[i]}", t) for i, t in enumerate(ts)))
                 for name, ts in sig.items())


def _types(actions: Sequence[Action], extra: Iterable[str] = (),
           parents: Mapping[str, str] | None = None) -> tuple[tuple[str, str], ...]:
    """Every type the actions use, under the root unless ``parents`` says otherwise."""
    parents = parents or {}
    used = [t for a in actions for _, t in a.parameters] + list(extra)
    order = list(dict.fromkeys(list(parents.values()) + used))
    return tuple((t, parents.get(t, ROOT)) for t in order if t != ROOT)


def _check_names(releases: Sequence[SafeRelease]) -> None:
    names = [r.action for r in releases]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SbaesValueError(f"Two safe regions would both be action {dup[0]!r}; give each "
                              "SafeRelease its own 'action' name.")


def numeric_domain(name: str, releases: Sequence[SafeRelease], *, form: str = "union",
                   actions: Sequence[Action] = (), extra_effects: Mapping[str, Sequence[Sexp]] = {},
                   functions: Sequence[tuple[str, tuple[tuple[str, str], ...]]] = (),
                   types: Mapping[str, str] = {}, comments: Sequence[str] = ()) -> Domain:
    """Numeric domain: the release operators, the shift moves, and any ``actions``."""
    _check_names(releases)
    params = releases[0].parameters
    release_actions = [numeric_release_action(r, form, extra_effects.get(r.action, ()))
                       for r in releases]
    all_actions = (*actions, *release_actions, *shift_actions(params))
    fluents = [(FLUENTS[p], (("?o", "graspable"),)) for p in params]
    fluents += [(f"{k}-{p}", ()) for p in params for k in ("step", "min", "max")]
    reqs = (":strips", ":typing", ":numeric-fluents")
    if form == "union" and any(len(r.region.boxes) > 1 and r.region.dims for r in releases):
        reqs += (":disjunctive-preconditions",)
    return Domain(name, reqs, _types(all_actions, parents=types), infer_predicates(all_actions),
                  tuple(fluents) + tuple(functions), tuple(all_actions),
                  tuple(_comments(releases, comments)))


def classical_domain(name: str, releases: Sequence[SafeRelease], *, actions: Sequence[Action] = (),
                     extra_effects: Mapping[str, Sequence[Sexp]] = {},
                     types: Mapping[str, str] = {}, comments: Sequence[str] = ()) -> Domain:
    """Classical domain: the release operators over certified named poses, and ``actions``."""
    _check_names(releases)
    release_actions = [classical_release_action(r, extra_effects.get(r.action, ()))
                       for r in releases]
    all_actions = (*actions, *release_actions)
    return Domain(name, (":strips", ":typing"), _types(all_actions, ["pose"], types),
                  infer_predicates(all_actions), (), tuple(all_actions),
                  tuple(_comments(releases, comments)))


def _comments(releases: Sequence[SafeRelease], extra: Sequence[str]) -> list[str]:
    out = [line for r in releases for line in r.header()]
    out.append("Units: metres and radians (SI); numbers are exact mm / mrad; negatives as (- 0 v).")
    return out + list(extra)


# ------------------------------------------------------------------ problems

@dataclass(frozen=True, slots=True)
class Steps:
    """Step sizes (SI) of the numeric shift moves."""

    position: float = 0.05
    angle: float = 0.1

    def of(self, p: str) -> float:
        return self.position if p in ("x", "y", "z") else self.angle


def pose_name(release: SafeRelease, index: int) -> str:
    return f"{release.object}-{release.target}-p{index}"


def named_poses(releases: Sequence[SafeRelease], per_box: int = 1, seed: int = 0
                ) -> dict[str, tuple[SafeRelease, dict[str, int]]]:
    """Pose name -> (its release, integer pose) for every release."""
    out = {}
    for r in releases:
        for i, pose in enumerate(r.poses(per_box, seed), 1):
            out[pose_name(r, i)] = (r, pose)
    return out


def object_types(releases: Sequence[SafeRelease]) -> list[tuple[str, str]]:
    seen: dict[str, str] = {}
    for r in releases:
        seen.setdefault(r.object, "graspable")
        seen.setdefault(r.target, _type(r.target_type))
    return list(seen.items())


def numeric_facts(release: SafeRelease, pose: Mapping[str, int]) -> list[Sexp]:
    """Initial fluent values putting the held object at ``pose`` (integers)."""
    return [("=", (FLUENTS[p], release.object), init_number(pose[p])) for p in release.parameters]


def numeric_settings(releases: Sequence[SafeRelease], steps: Steps = Steps()) -> list[Sexp]:
    """Step sizes and the move bounds: the widest limits over all releases."""
    out: list[Sexp] = []
    for p in releases[0].parameters:
        lo = min(r.region.limits[p][0] for r in releases)
        hi = max(r.region.limits[p][1] for r in releases)
        step = to_fact(steps.of(p))
        out += [("=", (f"step-{p}",), init_number(step)), ("=", (f"min-{p}",), init_number(lo)),
                ("=", (f"max-{p}",), init_number(hi))]
    return out


def release_problem(release: SafeRelease, form: str, domain: str,
                    poses: Mapping[str, tuple[SafeRelease, Mapping[str, int]]] = {},
                    steps: Steps = Steps()) -> Problem:
    """The one-release problem: the object is held above the target (the operator's
    precondition holds) and the goal is the operator's positive effects.  Numeric: it
    starts at the reference pose; classical: the named poses are its objects."""
    init: list[Sexp] = [_ground(l, release) for l in release.operator.precondition if l.positive]
    goal = tuple(_ground(l, release) for l in release.operator.effect if l.positive)
    objects = object_types([release])
    if form == "numeric":
        init += [(kind_predicate(release.object), release.object),
                 (kind_predicate(release.target), release.target)]
        init += numeric_facts(release, release.reference) + numeric_settings([release], steps)
    else:
        objects += [(name, "pose") for name in poses]
        init += [("safe-release", r.object, r.target, name) for name, (r, _) in poses.items()]
    return Problem(f"{release.experiment}-{form}", domain, tuple(objects), tuple(init), goal,
                   tuple(release.header()))


# ------------------------------------------------------------------ stream + poses

def stream_declaration(releases: Sequence[SafeRelease]) -> str:
    """PDDLStream stream declarations certifying (safe-release ?o ?s ?p)."""
    lines = [f"; {line}" for r in releases for line in r.header()]
    lines.append("; The certified fact is the one the classical domain's release operators require.")
    lines.append("(define (stream sbaes-safe-release)")
    ops = list(dict.fromkeys((r.operator.name, _type(r.target_type)) for r in releases))
    for op, target_type in ops:
        name = "sample-safe-release" if len(ops) == 1 else f"sample-safe-{op.replace('_', '-')}"
        lines += [f"  (:stream {name}",
                  "    :inputs (?o ?s)",
                  f"    :domain (and (Graspable ?o) ({target_type.capitalize()} ?s))",
                  "    :outputs (?p)",
                  "    :certified (safe-release ?o ?s ?p))"]
    lines.append(")")
    return "\n".join(lines) + "\n"


def poses_document(poses: Mapping[str, tuple[SafeRelease, Mapping[str, int]]]) -> dict:
    """``poses.json``: pose name -> the six numbers (SI), and what certifies it."""
    return {
        "format": "sbaes.poses/1",
        "units": "metres and radians; exact multiples of 1 mm / 1 mrad",
        "poses": {name: {p: from_fact(v) for p, v in pose.items()} for name, (_, pose) in poses.items()},
        "certified": {name: {"operator": r.operator.name, "object": r.object, "target": r.target,
                             "validated": r.passed}
                      for name, (r, _) in poses.items()},
    }
