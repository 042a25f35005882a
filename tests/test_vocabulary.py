"""The clingo vocabulary over hand-built states: exactly the expected atoms."""
from __future__ import annotations

import math

import pytest

from sbaes.errors import InputError, SbaesValueError
from sbaes.logic.vocabulary import check_operator
from sbaes.model.operator import Literal, Operator, Span
from sbaes.model.state import BodyState, Contact, SimState
from sbaes.stages.describe import sentences

TABLE_AABB = ((-0.3, -0.3, 0.70), (0.3, 0.3, 0.74))
REST = (0.0,) * 5


def _state(*, die_z=0.745, contacts=(), support=("table", 0.0), tilt=0.0, speeds=REST,
           held=False, die_xy=(0.0, 0.0), with_box=False):
    x, y = die_xy
    bodies = [BodyState("floor", "floor", (0, 0, 0), (0, 0, 0, 1), ((-9, -9, 0), (9, 9, 0))),
              BodyState("table", "surface", (0, 0, 0.72), (0, 0, 0, 1), TABLE_AABB),
              BodyState("die", "object", (x, y, die_z), (0, 0, 0, 1),
                        ((x - .005, y - .005, die_z - .005), (x + .005, y + .005, die_z + .005)))]
    cavities = {}
    if with_box:
        bodies.append(BodyState("box", "container", (0, 0, 0), (0, 0, 0, 1),
                                ((-0.03, -0.03, 0.74), (0.03, 0.03, 0.888))))
        cavities["box"] = ((-0.025, 0.025), (-0.025, 0.025), (0.744, 0.884))
    return SimState(time=1.0, object="die", bodies=tuple(bodies), contacts=tuple(contacts),
                    support=support, tilt=tilt, window_speeds=speeds, held=held, cavities=cavities)


def _atoms(physics, state):
    return set(sentences({"s": state}, physics)["s"])


def test_die_resting_flat_on_table(setups):
    physics = setups["die_on_table"].world.physics
    state = _state(contacts=[Contact("table", 1.0, 0.0)])
    assert _atoms(physics, state) == {"touching(die,table)", "on(die,table)", "at_rest(die)",
                                      "upright(die)"}


def test_moving_die_touching_table_is_not_at_rest(setups):
    physics = setups["die_on_table"].world.physics
    state = _state(contacts=[Contact("table", 1.0, 0.0)], speeds=(0.0, 0.0, 0.2, 0.0, 0.0))
    atoms = _atoms(physics, state)
    assert "on(die,table)" in atoms
    assert "at_rest(die)" not in atoms


def test_speed_exactly_at_threshold_is_rest_and_just_above_is_not(setups):
    physics = setups["die_on_table"].world.physics
    at = _state(contacts=[Contact("table", 1.0, 0.0)], speeds=(physics.rest_speed,) * 5)
    above = _state(contacts=[Contact("table", 1.0, 0.0)], speeds=(physics.rest_speed + 0.002,) * 5)
    assert "at_rest(die)" in _atoms(physics, at)
    assert "at_rest(die)" not in _atoms(physics, above)


def test_held_die_is_above_and_held_not_at_rest(setups):
    physics = setups["die_on_table"].world.physics
    state = _state(die_z=0.8, support=("table", 0.055), speeds=(), held=True)
    assert _atoms(physics, state) == {"held(die)", "above(die,table)", "upright(die)"}


def test_die_against_a_wall_touches_but_is_not_on_it(setups):
    physics = setups["die_on_table"].world.physics
    state = _state(contacts=[Contact("table", 0.05, 0.0)], tilt=0.3)
    atoms = _atoms(physics, state)
    assert "touching(die,table)" in atoms
    assert "on(die,table)" not in atoms


def test_die_on_floor(setups):
    physics = setups["die_on_table"].world.physics
    state = _state(die_z=0.005, die_xy=(0.5, 0.0), contacts=[Contact("floor", 1.0, 0.0)],
                   support=("floor", 0.0))
    atoms = _atoms(physics, state)
    assert "on_floor(die)" in atoms
    assert not any(a.startswith("on(") or a.startswith("above(") for a in atoms)


def test_inside_and_beside_the_box(setups):
    physics = setups["pencil_into_box"].world.physics
    inside = _state(die_z=0.76, with_box=True, contacts=[Contact("box", 1.0, 0.0)],
                    support=("box", 0.0))
    beside = _state(die_z=0.745, die_xy=(0.1, 0.0), with_box=True,
                    contacts=[Contact("table", 1.0, 0.0)])
    above_rim = _state(die_z=0.95, with_box=True, support=("box", 0.2), speeds=(), held=True)
    assert "inside(die,box)" in _atoms(physics, inside)
    assert "inside(die,box)" not in _atoms(physics, beside)
    assert "inside(die,box)" not in _atoms(physics, above_rim)
    assert "above(die,box)" in _atoms(physics, above_rim)


@pytest.mark.parametrize("tilt,upright,lying", [(0.0, True, False), (0.5, True, False),
                                                (0.6, False, False), (math.pi / 2, False, True)])
def test_upright_and_lying_by_tilt(setups, tilt, upright, lying):
    physics = setups["pencil_into_box"].world.physics
    atoms = _atoms(physics, _state(tilt=tilt, contacts=[Contact("table", 1.0, 0.0)]))
    assert ("upright(die)" in atoms) is upright
    assert ("lying(die)" in atoms) is lying


def test_many_states_in_one_solve_do_not_mix(setups):
    physics = setups["die_on_table"].world.physics
    states = {"a": _state(contacts=[Contact("table", 1.0, 0.0)]),
              "b": _state(die_z=0.005, die_xy=(0.5, 0), contacts=[Contact("floor", 1.0, 0.0)],
                          support=("floor", 0.0))}
    found = sentences(states, physics)
    assert "on(die,table)" in found["a"] and "on_floor(die)" not in found["a"]
    assert "on_floor(die)" in found["b"] and "on(die,table)" not in found["b"]


def _operator(effect, spans=()):
    return Operator(name="put", parameters=(("?o", "object"), ("?s", "surface")), release=(),
                    precondition=(Literal("held", ("?o",)),),
                    effect=tuple(Literal(p, a) for p, a in effect), source="put.pddl", spans=spans)


def test_an_operator_built_in_code_is_checked_without_a_line():
    check_operator(_operator([("on", ("?o", "?s")), ("at_rest", ("?o",))]))
    with pytest.raises(InputError, match=r"^put\.pddl: unknown predicate 'levitating'") as info:
        check_operator(_operator([("on", ("?o", "?s")), ("levitating", ("?o",))]))
    assert info.value.line is None
    with pytest.raises(InputError, match=r"^put\.pddl: on takes 2 argument\(s\), got 1$"):
        check_operator(_operator([("on", ("?o",))]))


def test_an_operator_needs_one_span_per_literal_or_none():
    with pytest.raises(SbaesValueError, match="2 literals but 1 spans"):
        _operator([("at_rest", ("?o",))], spans=(Span(1, 1, 1, 2),))
