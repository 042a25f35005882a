"""Planning operators of releasing actions, as read from ``operators/*.pddl``."""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from sbaes.errors import SbaesValueError


@dataclass(frozen=True, slots=True)
class Literal:
    """A (possibly negated) atom over operator variables, e.g. ``(not (held ?o))``."""

    predicate: str
    args: tuple[str, ...]
    positive: bool = True

    def ground(self, binding: dict[str, str]) -> "Literal":
        return Literal(self.predicate, tuple(binding.get(a, a) for a in self.args), self.positive)

    @property
    def atom(self) -> str:
        """The literal's atom without its sign, e.g. ``held(die)``."""
        return f"{self.predicate}({','.join(a.lstrip('?') for a in self.args)})" if self.args \
            else self.predicate

    def holds_in(self, atoms) -> bool:
        """Whether the literal is true in a state given as its set of ground atoms."""
        return (self.atom in atoms) == self.positive

    def __str__(self) -> str:
        return self.atom if self.positive else f"not {self.atom}"


@dataclass(frozen=True, slots=True)
class Span:
    """Where a literal stands in its operator file (1-based): its '(' and its predicate name."""

    line: int
    column: int
    predicate_line: int
    predicate_column: int


@dataclass(frozen=True, slots=True)
class Operator:
    """A releasing operator: typed parameters, the continuous releasing state,
    preconditions and effects."""

    name: str
    parameters: tuple[tuple[str, str], ...]      # (?var, type)
    release: tuple[str, ...]                     # continuous releasing-state parameters
    precondition: tuple[Literal, ...]
    effect: tuple[Literal, ...]
    source: str = ""
    # Where each literal of ``precondition`` then ``effect`` stands in ``source`` (empty for an
    # operator built in code): for errors found after reading, such as a predicate the
    # vocabulary does not derive.  Not part of what the operator means: left out of
    # comparisons and of every document and hash (``sbaes.io.canonical.plain``).
    spans: tuple[Span, ...] = field(default=(), compare=False, repr=False,
                                    metadata={"plain": False})

    def __post_init__(self) -> None:
        literals = len(self.precondition) + len(self.effect)
        if self.spans and len(self.spans) != literals:
            raise SbaesValueError(f"operator {self.name} has {literals} literals but "
                                  f"{len(self.spans)} spans")

    def located(self) -> Iterator[tuple[Literal, Span | None]]:
        """Every literal with its span (None: unknown), the effects first (the order the
        reader parses them, so the first problem found is the one it would meet first)."""
        spans = self.spans or (None,) * (len(self.precondition) + len(self.effect))
        n = len(self.precondition)
        yield from zip(self.effect, spans[n:])
        yield from zip(self.precondition, spans[:n])

    def bind(self, *args: str) -> dict[str, str]:
        """Map the operator's variables to constants, in parameter order."""
        if len(args) != len(self.parameters):
            raise ValueError(f"{self.name} takes {len(self.parameters)} arguments, got {len(args)}")
        return {var: arg for (var, _), arg in zip(self.parameters, args)}

    def unmet(self, args: tuple[str, ...], start, end) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """The precondition literals a state ``start`` breaks and the effect literals a
        state ``end`` breaks (states as sets of ground atoms), for the operator applied
        to ``args``."""
        binding = self.bind(*args)
        before = tuple(str(g) for g in (p.ground(binding) for p in self.precondition)
                       if not g.holds_in(set(start)))
        after = tuple(str(g) for g in (e.ground(binding) for e in self.effect)
                      if not g.holds_in(set(end)))
        return before, after
