"""The household example of docs/planning.md: a die onto the table, a pencil into the box.

The robot starts holding the die; it must release it safely on the table, then
pick the pencil up from the table and drop it safely into the box.  The hand
model is two actions around the exported release operators: ``pick`` and
``carry`` (bring the held object above a target, once per grasp: ``ready``).  In the numeric form
``carry`` puts the held object at the target's approach pose, which need not be
safe, so the planner has to shift it into the region before releasing.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from sbaes.errors import SbaesValueError
from sbaes.planning.model import SafeRelease
from sbaes.planning.pddl import (
    FLUENTS,
    Action,
    Domain,
    Problem,
    Sexp,
    Steps,
    classical_domain,
    init_number,
    kind_predicate,
    named_poses,
    numeric_domain,
    numeric_facts,
    numeric_settings,
    object_types,
)
from sbaes.units import to_fact

HAND_FREE: Sexp = ("handempty",)
# Surfaces and containers are both places the hand can carry an object above.
PLACES = {"surface": "place", "container": "place"}


@dataclass(frozen=True, slots=True)
class Household:
    """Which object is held at the start, which lies on which surface, and the goal releases."""

    held: SafeRelease                 # released first; the robot holds it at the start
    later: SafeRelease                # lies on ``rests_on`` until picked
    rests_on: str = "table"
    approach: Mapping[str, Mapping[str, float]] | None = None   # target -> pose (SI)
    start_pose: Mapping[str, float] | None = None               # the held object's pose (SI)
    steps: Steps = Steps()


def _hand_actions(numeric: bool, parameters: Sequence[str]) -> list[Action]:
    def to_approach(o: str, t: str) -> list[Sexp]:
        return [("assign", (FLUENTS[p], o), (f"approach-{p}", t)) for p in parameters]

    pick = Action("pick", (("?o", "graspable"), ("?s", "surface")),
                  (HAND_FREE, ("on", "?o", "?s")),
                  (("held", "?o"), ("ready", "?o"), ("not", HAND_FREE), ("not", ("on", "?o", "?s")),
                   *(to_approach("?o", "?s") if numeric else ())),
                  comment="pick an object up from a surface")
    carry = Action("carry", (("?o", "graspable"), ("?t", "place")),
                   (("held", "?o"), ("ready", "?o")),
                   (("above", "?o", "?t"), ("not", ("ready", "?o")),
                    *(to_approach("?o", "?t") if numeric else ())),
                   comment="bring the held object above a target"
                           + (" (to its approach pose)" if numeric else ""))
    return [pick, carry]


def household(h: Household, form: str) -> tuple[Domain, Problem]:
    """The example as (domain, problem) in the ``numeric`` or ``classical`` form."""
    if form not in ("numeric", "classical"):
        raise SbaesValueError(f"The 'form' parameter of household must be 'numeric' or "
                              f"'classical'. Got {form!r} instead.")
    releases = [h.held, h.later]
    params = h.held.parameters
    hand = _hand_actions(form == "numeric", params)
    freed = {r.action: (HAND_FREE,) for r in releases}
    name = f"sbaes-household-{form}"
    comments = ["household example: release the held die on the table, then pick the pencil "
                "and drop it into the box (sbaes/planning/household.py)"]
    if form == "numeric":
        approach_fns = [(f"approach-{p}", (("?t", "place"),)) for p in params]
        domain = numeric_domain(name, releases, actions=hand, extra_effects=freed,
                                functions=approach_fns, types=PLACES, comments=comments)
    else:
        domain = classical_domain(name, releases, actions=hand, extra_effects=freed,
                                  types=PLACES, comments=comments)
    objects = object_types(releases)
    if h.rests_on not in dict(objects):
        objects.append((h.rests_on, "surface"))
    init: list[Sexp] = [("held", h.held.object), ("ready", h.held.object),
                        ("on", h.later.object, h.rests_on)]
    goal: list[Sexp] = []
    for r in releases:
        goal += [(lit.predicate, *(r.object if a == r.object_var else r.target if a == r.target_var
                                   else a for a in lit.args))
                 for lit in r.operator.effect if lit.positive]
    if form == "numeric":
        for r in releases:
            init += [(kind_predicate(r.object), r.object), (kind_predicate(r.target), r.target)]
        start = {p: to_fact(v) for p, v in (h.start_pose or {}).items()}
        init += numeric_facts(h.held, {p: start.get(p, h.held.reference[p]) for p in params})
        # The object still lying somewhere has a pose too (it is overwritten by pick).
        init += numeric_facts(h.later, h.later.reference)
        targets = dict.fromkeys([r.target for r in releases] + [h.rests_on])
        for t in targets:
            pose = (h.approach or {}).get(t, {})
            ref = next((r.reference for r in releases if r.target == t), h.held.reference)
            init += [("=", (f"approach-{p}", t), init_number(to_fact(pose[p]) if p in pose
                                                             else ref[p])) for p in params]
        init += numeric_settings(releases, h.steps)
    else:
        poses = named_poses(releases)
        objects += [(n, "pose") for n in poses]
        init += [("safe-release", r.object, r.target, n) for n, (r, _) in poses.items()]
    problem = Problem(f"household-{form}", name, tuple(objects), tuple(init), tuple(goal),
                      tuple(comments))
    return domain, problem
