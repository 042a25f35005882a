"""Families 1 and 3: every name that reaches a logic or PDDL file or a path obeys one
grammar, checked at load time with the file and key named."""
from __future__ import annotations

import json
import string

import pytest
from hypothesis import given, settings, strategies as st

from sbaes.io.fields import IDENTIFIER, identifier_problem
from tests.hostile._edit import edit, refused

HOSTILE_NAMES = ["die\nsafe_box(release_on,die,table,x).", "a(b", "Die", "x;y", "a b", "1abc",
                 "die%x", '"q"', "die).\n:- a", "ab\u00e9", "../../../x", "/tmp/abs", "", ".",
                 "..", "a/b", "a" * 65, "a\u0000b"]


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_experiment_names_are_identifiers(project_copy, name):
    edit(project_copy / "simulations" / "die_on_table.yaml", "experiment: die_on_table",
         "experiment: " + json.dumps(name))
    err = refused(project_copy, match=r"die_on_table.yaml:2: experiment: ")
    assert err.key == "experiment"


@pytest.mark.parametrize("rel, old, new, key", [
    ("domain/robot.yaml", "name: care_o_bot_3", 'name: "x)(y"', "robot.name"),
    ("domain/objects.yaml", "  die:", '  "Die(1)":', "objects.Die(1)"),
    ("simulations/die_on_cluttered_table.yaml", "{object: crisp_can,",
     '{name: "a).", object: crisp_can,', "clutter.0.name"),
    ("domain/containers.yaml", "stands_on: table", 'stands_on: "t;able"', "containers.box.stands_on"),
])
def test_every_name_reaching_logic_is_an_identifier(project_copy, rel, old, new, key):
    edit(project_copy / rel, old, new)
    experiment = rel.split("/")[-1][:-5] if rel.startswith("simulations") else "die_on_table"
    if "containers" in rel:
        experiment = "pencil_into_box"
    err = refused(project_copy, experiment=experiment, match="name")
    assert err.key == key


@given(st.text(alphabet=string.printable + "\u00e9\u0000\u2028", max_size=80))
@settings(max_examples=300, deadline=None)
def test_identifier_grammar_accepts_exactly_safe_names(text):
    ok = identifier_problem(text) is None
    assert ok == (bool(IDENTIFIER.fullmatch(text)) and len(text) <= 64)
    if ok:
        # Safe as a clingo constant, a PDDL name and one path component.
        from clingo import parse_term
        assert str(parse_term(text)) == text
        assert "/" not in text and text not in (".", "..") and text[0].isalpha()


@given(st.one_of(st.integers(), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5),
                 st.booleans(), st.none()))
@settings(max_examples=300, deadline=None)
def test_number_parsing_never_crashes_and_never_passes_nonsense(value):
    import math
    from pathlib import Path
    from sbaes.errors import InputError
    from sbaes.io.fields import MAX_MAGNITUDE, Fields
    from sbaes.io.yamlfile import Located
    f = Fields(Located(Path("x.yaml"), {"v": value}))
    try:
        got = f.number("v")
    except InputError as exc:
        assert str(exc).startswith("x.yaml: v: expected")
        return
    assert isinstance(value, (int, float)) and not isinstance(value, bool)
    assert math.isfinite(got) and abs(got) <= MAX_MAGNITUDE and got == value
