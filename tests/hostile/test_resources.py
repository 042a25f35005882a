"""Family 2: what input can cost is bounded (aliases, size, nesting, physical ranges)."""
from __future__ import annotations

import time

import pytest

from tests.hostile._edit import append, edit, refused


def _sim(p):
    return p / "simulations" / "die_on_table.yaml"


def test_alias_bomb_is_refused_before_it_expands(project_copy):
    lines = ['a0: &a0 ["x","x","x","x","x","x","x","x","x"]']
    lines += [f"a{k}: &a{k} [" + ",".join([f"*a{k - 1}"] * 9) + "]" for k in range(1, 12)]
    first_alias = len(_sim(project_copy).read_text().splitlines()) + 2
    append(_sim(project_copy), "\n".join(lines) + "\n")
    start = time.perf_counter()
    err = refused(project_copy, match=r"aliases \(\*a0\) are not supported")
    assert time.perf_counter() - start < 1.0
    assert err.line == first_alias


@pytest.mark.parametrize("text", ["r: &r [*r]\n", "m: &m {k: *m}\n"])
def test_recursive_alias_is_refused(project_copy, text):
    append(_sim(project_copy), text)
    refused(project_copy, match="aliases")


@pytest.mark.parametrize("opening, closing", [("[", "]"), ("{a: ", "}")])
def test_deep_nesting_is_refused_without_recursion_error(project_copy, opening, closing):
    append(_sim(project_copy), "deep: " + opening * 5000 + "1" + closing * 5000 + "\n")
    refused(project_copy, match="nested deeper than 32 levels")


def test_large_yaml_is_refused_unread(project_copy):
    append(_sim(project_copy), "# " + "x" * (2 << 20) + "\n")
    refused(project_copy, match="larger than 1024 KiB")


def test_binary_yaml_is_refused(project_copy):
    _sim(project_copy).write_bytes(b"experiment: x\n\x00\xff\xfe")
    refused(project_copy, match="binary")


def test_non_utf8_yaml_names_the_line(project_copy):
    append(_sim(project_copy), "note: caf\xe9\n".encode("latin-1").decode("latin-1"))
    _sim(project_copy).write_bytes(_sim(project_copy).read_bytes().replace(b"caf\xc3\xa9", b"caf\xe9"))
    err = refused(project_copy, match="not UTF-8")
    assert err.line == len(_sim(project_copy).read_bytes().splitlines())


@pytest.mark.parametrize("old, new, message", [
    ("{up_to_extent: .inf, step: 0.001}", "{up_to_extent: .inf, step: 1.0e-9}", r"physics.time_steps.\d.step: expected a number >= 1e-05"),
    ("{up_to_extent: .inf, step: 0.001}", "{up_to_extent: .inf, step: 0.5}", r"physics.time_steps.\d.step: expected a number <= 0.01"),
    ("window: 0.05", "window: 5.0", r"physics.rest.window: the rest window .* must be shorter"),
    ("window: 0.05", "window: 1.0e+9", r"physics.rest.window: expected a number <= 120"),
    ("window: 0.05", "window: 0.0001", r"physics.rest.window: .* shorter than one time step"),
    ("max_time: 3.0", "max_time: 1.0e+9", r"physics.max_time: expected a number <= 120"),
    ("{up_to_extent: .inf, step: 0.001}", "{up_to_extent: .inf, step: 0.00001}", r"physics.max_time: 3 s at a 1e-05 s step .* steps per"),
    ("solver_iterations: 10 ", "solver_iterations: 1000000000 ", r"whole number <= 10000"),
    ("speed: 0.005", "speed: 1.0e-30", r"physics.rest.speed: expected a number >= 0.0001"),
    ("gravity: [0.0, 0.0, -9.81]", "gravity: [0.0, 0.0, -1.0e+30]", r"physics.gravity.2"),
])
def test_implausible_physics_is_refused(project_copy, old, new, message):
    edit(project_copy / "domain" / "physics.yaml", old, new)
    err = refused(project_copy, match=message)
    assert err.path.endswith("physics.yaml") and err.line is not None


@pytest.mark.parametrize("old, new, message", [
    ("max_time: 3.0", "max_time: 1.0e+9", r"max_time: expected a number <= 120"),
    ("max_time: 3.0", "max_time: 0.01", r"max_time: expected more than the rest window"),
    ("z: 0.755", "z: 1.0e+30", r"release.z: expected a number <= 100"),
    ("z: 0.755", "z: 1" + "0" * 400, r"release.z: expected a number of magnitude <= 1e\+06, got one with 401 digits"),
    ("z: 0.755", "z: .inf", r"release.z: expected a finite number"),
    ("z: 0.755", "z: .nan", r"release.z: expected a number, got nan"),
])
def test_implausible_experiment_values_are_refused(project_copy, old, new, message):
    edit(_sim(project_copy), old, new)
    refused(project_copy, match=message)


@pytest.mark.parametrize("old, new, message", [
    ("density: 1190", "density: 1.0e+30", r"objects.die.density: expected a number <= 30000"),
    ("density: 1190", "density: .inf", r"objects.die.density: expected a finite number"),
    ("size: [0.01, 0.01, 0.01]", "size: [1.0e+30, 0.01, 0.01]", r"objects.die.size.0"),
])
def test_implausible_objects_are_refused(project_copy, old, new, message):
    edit(project_copy / "domain" / "objects.yaml", old, new)
    refused(project_copy, match=message)


def test_large_operator_file_is_refused(project_copy):
    append(project_copy / "operators" / "release_on.pddl", ";" + "x" * 100_000 + "\n")
    refused(project_copy, match="operator file larger than 64 KiB")


def test_deep_operator_file_is_refused(project_copy):
    edit(project_copy / "operators" / "release_on.pddl", "(at_rest ?o)",
         "(at_rest ?o)" + "(" * 5000 + ")" * 5000)
    err = refused(project_copy, match="nested deeper than 16 levels")
    assert err.line == 6


def test_binary_operator_file_is_refused(project_copy):
    (project_copy / "operators" / "release_on.pddl").write_bytes(b"\x00\xff\xfe" * 100)
    refused(project_copy, match="operator file is binary")
