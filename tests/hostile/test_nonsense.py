"""Family 6: nonsense is refused, not silently accepted (unknown and duplicate keys,
non-integers, effects the vocabulary cannot evaluate or no release can meet)."""
from __future__ import annotations

import pytest

from sbaes.errors import InputError
from sbaes.io.experiments import load_setup
from sbaes.logic.limits import derive_limits
from sbaes.logic.vocabulary import check_operator
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.stages import Run
from support.frames import experiment_frame
from tests.hostile._edit import edit, refused


@pytest.mark.parametrize("rel, old, new, message", [
    ("simulations/die_on_table.yaml", "max_time: 3.0", "max_tiem: 3.0",
     r"die_on_table.yaml:\d+: max_tiem: unknown key 'max_tiem'; did you mean 'max_time'\?"),
    ("simulations/die_on_table.yaml", "size: middle", "size: middle\nreduce_symetry: true",
     r"unknown key 'reduce_symetry'; did you mean 'reduce_symmetry'\?"),
    ("domain/objects.yaml", "    restitution: 0.5", "    restitution: 0.5\n    densty: 3",
     r"objects.die.densty: unknown key 'densty'; did you mean 'density'\?"),
    ("domain/physics.yaml", "  rest:", "  reset: 1\n  rest:", r"physics.reset: unknown key 'reset'"),
    ("domain/robot.yaml", "    z: [0.6, 1.3]", "    z: [0.6, 1.3]\n    w: [0, 1]",
     r"robot.workspace.w: unknown key 'w'; expected one of x, y, z"),
    ("domain/physics.yaml", "{up_to_extent: .inf, step: 0.001}", "{up_to_extent: .inf, step: 0.001, stpe: 1}",
     r"physics.time_steps.\d.stpe: unknown key 'stpe'; did you mean 'step'\?"),
])
def test_unknown_keys_are_refused_with_a_suggestion(project_copy, rel, old, new, message):
    edit(project_copy / rel, old, new)
    refused(project_copy, match=message)


@pytest.mark.parametrize("rel, old, new, message", [
    ("simulations/die_on_table.yaml", "target: table", "target: table\ntarget: box",
     r"die_on_table.yaml:7:1: duplicate key 'target' \(first on line 6\)"),
    ("simulations/die_on_table.yaml", "release: {x: 0.0,", "release: {x: 0.0, x: 0.1,",
     r"duplicate key 'x'"),
    ("domain/physics.yaml", "  max_time: 3.0", "  max_time: 3.0\n  max_time: 2.0",
     r"physics.yaml:\d+:3: duplicate key 'max_time'"),
])
def test_duplicate_keys_are_refused_with_both_lines(project_copy, rel, old, new, message):
    edit(project_copy / rel, old, new)
    refused(project_copy, match=message)


@pytest.mark.parametrize("value", ["0.5", "10.0", "true", "'10'"])
def test_integer_fields_must_be_integers(project_copy, value):
    edit(project_copy / "domain" / "physics.yaml", "solver_iterations: 10 ", f"solver_iterations: {value} ")
    refused(project_copy, match="physics.solver_iterations: expected a whole number")


@pytest.mark.parametrize("old, new, message", [
    ("(at_rest ?o)", "(lyin ?o)", r":6:28: unknown predicate 'lyin'.*did you mean 'lying'\?"),
    ("(at_rest ?o)", "(levitating ?o)", r"unknown predicate 'levitating'"),
    ("(held ?o)", "(helld ?o)", r":5:23: unknown predicate 'helld'"),
    ("(at_rest ?o)", "(at_rest ?o ?s)", r"at_rest takes 1 argument\(s\), got 2"),
    ("(at_rest ?o)", "(at_rest ?o) (not (at_rest ?o))", r"contradictory effects: \(at_rest \?o\)"),
])
def test_operator_effects_outside_the_vocabulary_are_refused(project_copy, old, new, message):
    edit(project_copy / "operators" / "release_on.pddl", old, new)
    with pytest.raises(InputError, match=message) as info:
        # The reader refuses contradictions; the vocabulary (logic) refuses the rest.
        check_operator(load_setup(project_copy / "simulations" / "die_on_table.yaml").operator)
    assert "\n" not in str(info.value)
    assert info.value.path.endswith("release_on.pddl")


END = ("at_rest(die)", "on(die,table)", "touching(die,table)", "upright(die)")


@pytest.mark.parametrize("old, new, culprits", [
    ("(at_rest ?o)", "(at_rest ?o) (lying ?o)", "lying(die), upright(die)"),
    ("(on ?o ?s)", "(inside ?o ?s)", "inside(die,table)"),
    ("(at_rest ?o) (not (held ?o))", "(held ?o)", "held(die), on(die,table)"),
])
def test_a_postcondition_that_can_never_hold_is_refused_at_limits_time(project_copy, old, new,
                                                                        culprits):
    edit(project_copy / "operators" / "release_on.pddl", old, new)
    setup = load_setup(project_copy / "simulations" / "die_on_table.yaml")
    with pytest.raises(InputError, match="can never hold") as info:
        derive_limits(setup, experiment_frame(setup), END)
    assert info.value.path.endswith("release_on.pddl")
    assert all(atom in str(info.value) for atom in culprits.split(", "))


def test_the_reference_postconditions_are_satisfiable_and_their_examples_meet_them(setups,
                                                                                   tmp_path):
    """The refusal above lets every reference experiment through: its example's end state
    meets the postcondition, and every size gets an interval of every parameter."""
    for name, setup in setups.items():
        run = Run(setup, tmp_path / name, writable=False)
        description = run.description
        limits = derive_limits(setup, experiment_frame(setup), description.end)
        required = run.postcondition
        assert set(required.required) <= set(description.end), name
        assert not set(required.forbidden) & set(description.end), name
        assert set(limits) == set(SIZES), name
        for size, per in limits.items():
            assert set(per) == set(PARAMETERS), (name, size)
            assert all(lo < hi for lo, hi in per.values()), (name, size, per)
