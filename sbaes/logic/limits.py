"""SBAES step 2: derive the limits of the releasing state with clingo rules.

Python only states the domain as facts and reads ``limit/4`` atoms back; the
rules live in ``programs/limits.lp``.
"""
from __future__ import annotations

import math
from pathlib import Path

from clingo import Function, Number, Symbol, parse_term

from sbaes.errors import InputError, LogicError
from sbaes.logic import PROGRAMS
from sbaes.logic.solver import solve
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.model.frame import Frame
from sbaes.model.setup import Setup
from sbaes.units import from_fact, to_fact

LIMITS_PROGRAM = PROGRAMS / "limits.lp"

Limits = dict[str, dict[str, tuple[float, float]]]


def _f(name: str, *args) -> Symbol:
    return Function(name, [a if isinstance(a, Symbol) else
                           Number(a) if isinstance(a, int) else Function(a) for a in args])


def domain_facts(setup: Setup, frame: Frame, end_atoms: tuple[str, ...] = ()) -> list[Symbol]:
    """The domain knowledge the limit rules reason over, as integer facts, with the
    releasing state in ``frame`` (the run's: ``Run.frame``)."""
    world, exp = setup.world, setup.experiment
    spec = world.objects[exp.object]
    facts = [_f("released", exp.object), _f("target", exp.target), _f("symmetry", spec.symmetry),
             _f("pi", to_fact(math.pi)), _f("half_pi", to_fact(math.pi / 2)),
             _f("upright_tolerance", to_fact(world.physics.upright_tolerance)),
             _f("edge_margin", to_fact(world.limits.edge_margin)),
             _f("container_margin", to_fact(world.limits.container_margin)),
             _f("container_clearance", to_fact(world.limits.container_clearance)),
             _f("clearance", *(to_fact(v) for v in world.robot.release_clearance))]
    if exp.reduce_symmetry:
        facts.append(Function("reduce_symmetry"))
    if exp.orientation_tolerance is not None:
        facts.append(_f("orientation_tolerance", to_fact(exp.orientation_tolerance)))
        for name, angle in zip(("roll", "pitch", "yaw"), exp.release.rpy):
            facts.append(_f("example_angle", name, to_fact(angle)))
    for axis, (lo, hi) in world.robot.workspace.items():
        facts.append(_f("workspace", axis, to_fact(lo), to_fact(hi)))
    for size, geometry in world.sizes(exp.object).items():
        facts += [_f("size", size), _f("bounding_radius", size, to_fact(geometry.half_diagonal)),
                  _f("inner_radius", size, to_fact(min(geometry.half_extents))),
                  _f("length", size, to_fact(geometry.length if geometry.shape == "cylinder"
                                             else geometry.largest_extent))]
    facts += _frame_facts(setup, frame)
    if exp.target in world.surfaces:
        surface = world.surfaces[exp.target]
        corners = surface_corners(surface)
        facts.append(_f("surface", exp.target))
        for i, axis in enumerate("xy"):
            facts.append(_f("footprint", exp.target, axis, to_fact(min(c[i] for c in corners)),
                            to_fact(max(c[i] for c in corners))))
        facts.append(_f("top_height", exp.target, to_fact(min(c[2] for c in corners)),
                        to_fact(max(c[2] for c in corners))))
    else:
        facts.append(_f("container", exp.target))
        for axis, (lo, hi) in zip("xyz", world.containers[exp.target].cavity):
            facts.append(_f("cavity", exp.target, axis, to_fact(lo), to_fact(hi)))
    for atom in end_atoms:
        facts.append(Function("end", [parse_term(atom)]))
    return facts


def _frame_facts(setup: Setup, frame: Frame) -> list[Symbol]:
    """Which frame the limits are derived in, its origin, and tangents for the fit of a tilt."""
    exp = setup.experiment
    facts = [_f("frame", frame.name)]
    facts += [_f("origin", axis, to_fact(v)) for axis, v in zip("xyz", frame.origin)]
    if exp.target in setup.world.containers or setup.world.objects[exp.object].symmetry == "cylinder":
        # ASP has no trigonometry: the tangent of every tilt up to the upright tolerance.
        top = to_fact(setup.world.physics.upright_tolerance)
        facts += [_f("tan", a, to_fact(math.tan(from_fact(a)))) for a in range(top + 1)]
    return facts


def surface_corners(surface) -> list[tuple[float, float, float]]:
    """World coordinates of the four corners of a surface's top face."""
    r = surface.rotation
    hx, hy = surface.size[0] / 2, surface.size[1] / 2
    return [tuple(float(v) for v in surface.top_centre + r[:, 0] * sx * hx + r[:, 1] * sy * hy)
            for sx in (-1, 1) for sy in (-1, 1)]


def _caps(symbols) -> list[tuple[str, str, str]]:
    return sorted((s.arguments[0].name, s.arguments[1].name, s.arguments[2].name)
                  for s in symbols if s.name == "reach_cap" and len(s.arguments) == 3)


def reach_caps(setup: Setup, frame: Frame, end_atoms: tuple[str, ...] = (),
               program: Path = LIMITS_PROGRAM) -> list[tuple[str, str, str]]:
    """``(size, parameter, "low" | "high")`` for each position limit that the robot's
    workspace cuts short of what the target allows."""
    return _caps(solve([program], domain_facts(setup, frame, end_atoms)))


def derive_limits(setup: Setup, frame: Frame, end_atoms: tuple[str, ...] = (),
                  program: Path = LIMITS_PROGRAM) -> Limits:
    """Per size category, the interval of each releasing-state parameter (SI).

    Refuses first (``InputError``) a postcondition no end state can meet."""
    return limits_and_caps(setup, frame, end_atoms, program)[0]


def limits_and_caps(setup: Setup, frame: Frame, end_atoms: tuple[str, ...] = (),
                    program: Path = LIMITS_PROGRAM) -> tuple[Limits, list[tuple[str, str, str]]]:
    """:func:`derive_limits` and :func:`reach_caps` from one solve of the program."""
    from sbaes.logic.postconditions import refuse_unsatisfiable
    refuse_unsatisfiable(setup, end_atoms)
    found: dict[str, dict[str, list[tuple[float, float]]]] = {}
    symbols = solve([program], domain_facts(setup, frame, end_atoms))
    for sym in symbols:
        if sym.name != "limit" or len(sym.arguments) != 4:
            continue
        size, param, lo, hi = sym.arguments
        found.setdefault(size.name, {}).setdefault(param.name, []).append(
            (from_fact(lo.number), from_fact(hi.number)))
    limits: Limits = {}
    for size in SIZES:
        per = found.get(size, {})
        limits[size] = {}
        for param in PARAMETERS:
            values = per.get(param, [])
            if len(values) != 1:
                what = "no" if not values else f"{len(values)} conflicting"
                raise LogicError(f"{program}: {what} limit/4 atoms for {size} {param} "
                                 f"in experiment {setup.experiment.name}")
            lo, hi = values[0]
            if lo > hi:
                raise InputError(f"empty limits for {size} {param}: [{lo:g}, {hi:g}]; the target "
                                 f"{setup.experiment.target!r} lies outside the robot's workspace "
                                 "or release clearance", path=setup.experiment.source, key=param)
            limits[size][param] = (lo, hi)
    return limits, _caps(symbols)
