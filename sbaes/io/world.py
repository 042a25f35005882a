"""Load ``domain/*.yaml`` into one validated, immutable ``World``."""
from __future__ import annotations

from pathlib import Path

from sbaes.errors import InputError
from sbaes.io.fields import Fields, identifier_problem
from sbaes.io.scene_bodies import urdf_container, urdf_surface
from sbaes.io.uncertainty import read_uncertainty
from sbaes.io.yamlfile import load_yaml
from sbaes.model.world import (
    SHAPES,
    SYMMETRIES,
    Container,
    Geometry,
    LimitSettings,
    Material,
    ObjectSpec,
    Physics,
    Robot,
    Surface,
    World,
)

# Plausible ranges (SI): far outside them a value is a typo, and some would make a
# simulation run for hours (a 1e-9 s step) or never settle (a 1e9 s rest window).
MIN_STEP, MAX_STEP = 1e-5, 1e-2          # s, integration step
MAX_TIME = 120.0                          # s, simulated time of one release
MAX_STEPS = 100_000                       # integration steps of one release
MAX_LENGTH = 20.0                         # m, any extent of a body
MAX_COORDINATE = 100.0                    # m, any position
MAX_ANGLE = 4 * 3.141592653589793         # rad
MAX_FRICTION = 10.0
_SECTIONS = ("physics", "floor", "surfaces", "containers", "objects", "robot", "limits",
             "uncertainty")


def load_world(domain_dir: str | Path) -> World:
    """Read every YAML file in ``domain_dir``; each top-level section may appear once."""
    domain_dir = Path(domain_dir)
    if not domain_dir.is_dir():
        raise InputError("domain folder not found", path=domain_dir)
    sections: dict[str, tuple[Fields, str]] = {}
    for path in sorted(domain_dir.glob("*.yaml")):
        fields = Fields(load_yaml(path))
        data = fields.doc.data
        if data is None:
            continue
        if not isinstance(data, dict):
            raise InputError("expected a mapping of sections at the top level", path=path, line=1)
        for section in data:
            if section not in _SECTIONS:
                raise fields.error(str(section), f"unknown section; expected one of {', '.join(_SECTIONS)}")
            if section in sections:
                other = sections[section][0].doc.path
                raise fields.error(section, f"section already defined in {other}")
            sections[section] = (fields, section)
    for section in ("physics", "surfaces", "objects", "robot"):
        if section not in sections:
            raise InputError(f"no YAML file defines the '{section}' section", path=domain_dir)

    physics = _physics(sections["physics"][0])
    floor = _material(sections["floor"][0], "floor") if "floor" in sections \
        else Material(0.6, 0.2)
    surfaces = _named(sections["surfaces"][0], "surfaces",
                      lambda f, k, n: _surface(f, k, n, domain_dir))
    containers = _named(sections["containers"][0], "containers",
                        lambda f, k, n: _container(f, k, n, surfaces, domain_dir)) \
        if "containers" in sections else {}
    objects = _named(sections["objects"][0], "objects",
                     lambda f, k, n: _object(f, k, n, domain_dir))
    robot = _robot(sections["robot"][0], objects)
    clash = set(surfaces) & set(containers)
    if clash:
        raise InputError(f"name used for both a surface and a container: {sorted(clash)}", path=domain_dir)
    limits = LimitSettings()
    if "limits" in sections:
        f = sections["limits"][0]
        f.mapping("limits")
        limits = LimitSettings(
            edge_margin=f.number("limits.edge_margin", minimum=0.0, maximum=MAX_LENGTH),
            container_margin=f.number("limits.container_margin", minimum=0.0, maximum=MAX_LENGTH),
            container_clearance=f.number("limits.container_clearance", minimum=0.0,
                                         maximum=MAX_LENGTH))
    uncertainty = read_uncertainty(sections["uncertainty"][0], "uncertainty") \
        if "uncertainty" in sections else None
    for fields in {id(g): g for g, _ in sections.values()}.values():
        fields.check_unknown()
    world = World(surfaces=surfaces, containers=containers, objects=objects, robot=robot,
                  physics=physics, floor=floor, limits=limits, source=str(domain_dir),
                  uncertainty=uncertainty)
    _refuse_uncovered_sizes(world, sections["physics"][0])
    return world


def _refuse_uncovered_sizes(world: World, fields: Fields) -> None:
    """Every size an object can be released at has its tier of time steps: a table that
    stops short is refused, not extended with its last step."""
    top = world.physics.time_steps[-1][0]
    for name in world.objects:
        largest = max(g.largest_extent for g in world.sizes(name).values())
        if largest > top:
            raise fields.error("physics.time_steps", f"the last tier ends at up_to_extent "
                                                     f"{top:g} m, but the largest graspable {name} "
                                                     f"is {largest:g} m; end the table with "
                                                     "up_to_extent: .inf")


def _named(fields: Fields, section: str, build):
    entries = fields.mapping(section)
    if not entries:
        raise fields.error(section, "expected at least one entry")
    for name in entries:
        # Names become constants of the logic programs.
        problem = identifier_problem(name) or ("'floor' is reserved" if name == "floor" else None)
        if problem:
            raise fields.error(f"{section}.{name}", problem)
    return {name: build(fields, f"{section}.{name}", name) for name in entries}


def _material(f: Fields, key: str) -> Material:
    return Material(lateral_friction=f.number(f"{key}.lateral_friction", minimum=0.0,
                                              maximum=MAX_FRICTION),
                    restitution=f.number(f"{key}.restitution", minimum=0.0, maximum=1.0),
                    rolling_friction=f.number(f"{key}.rolling_friction", 0.0, minimum=0.0,
                                              maximum=1.0),
                    spinning_friction=f.number(f"{key}.spinning_friction", 0.0, minimum=0.0,
                                               maximum=1.0))


def _surface(f: Fields, key: str, name: str, domain_dir: Path) -> Surface:
    f.mapping(key)
    if f.raw(f"{key}.urdf", None) is not None:
        return urdf_surface(f, key, name, _material(f, key), domain_dir)
    return Surface(name=name, top_centre=_position(f, f"{key}.top_centre", 3),
                   size=f.vector(f"{key}.size", 2, positive=True, maximum=MAX_LENGTH),
                   thickness=f.number(f"{key}.thickness", positive=True, maximum=MAX_LENGTH),
                   tilt_rpy=f.vector(f"{key}.tilt_rpy", 3, [0.0, 0.0, 0.0], minimum=-MAX_ANGLE,
                                     maximum=MAX_ANGLE),
                   material=_material(f, key))


def _container(f: Fields, key: str, name: str, surfaces: dict[str, Surface],
               domain_dir: Path) -> Container:
    f.mapping(key)
    if f.raw(f"{key}.urdf", None) is not None:
        return urdf_container(f, key, name, _material(f, key), domain_dir, surfaces)
    stands_on = f.identifier(f"{key}.stands_on")
    if stands_on not in surfaces:
        raise f.error(f"{key}.stands_on", f"unknown surface {stands_on!r}; known: {', '.join(surfaces)}")
    surface = surfaces[stands_on]
    if surface.tilted:
        raise f.error(f"{key}.stands_on", f"a container must stand on a level surface; {stands_on!r} is tilted")
    position = _position(f, f"{key}.position", 2)
    return Container(name=name, inner=f.vector(f"{key}.inner", 3, positive=True,
                                               maximum=MAX_LENGTH),
                     wall=f.number(f"{key}.wall", positive=True, maximum=MAX_LENGTH),
                     stands_on=stands_on,
                     position=position, material=_material(f, key),
                     base_z=surface.height_at(*position))


def _object(f: Fields, key: str, name: str, domain_dir: Path) -> ObjectSpec:
    f.mapping(key)
    shape = f.text(f"{key}.shape", choices=SHAPES)
    if shape == "mesh":
        return _mesh_object(f, key, name, domain_dir)
    if shape == "box":
        size = f.vector(f"{key}.size", 3, positive=True, maximum=MAX_LENGTH)
        geometry = Geometry("box", tuple(s / 2 for s in size))
    else:
        radius = f.number(f"{key}.radius", positive=True, maximum=MAX_LENGTH)
        length = f.number(f"{key}.length", positive=True, maximum=MAX_LENGTH)
        geometry = Geometry("cylinder", (radius, radius, length / 2))
    symmetry = f.text(f"{key}.symmetry", "none", choices=SYMMETRIES)
    if symmetry == "cube" and (shape != "box" or len(set(geometry.half_extents)) != 1):
        raise f.error(f"{key}.symmetry", "symmetry 'cube' needs a box with three equal sides")
    if symmetry == "cylinder" and shape != "cylinder":
        raise f.error(f"{key}.symmetry", "symmetry 'cylinder' needs shape 'cylinder'")
    return ObjectSpec(name=name, geometry=geometry, symmetry=symmetry,
                      density=f.number(f"{key}.density", minimum=1.0, maximum=30000.0),
                      material=_material(f, key))


def _mesh_object(f: Fields, key: str, name: str, domain_dir: Path) -> ObjectSpec:
    from sbaes.io.mesh import check_symmetry, read_mesh_object
    geometry, density, _ = read_mesh_object(f, key, domain_dir)
    if geometry.largest_extent > MAX_LENGTH:
        raise f.error(f"{key}.scale", f"the mesh is {geometry.largest_extent:g} m across: are its "
                                      "units millimetres? give scale: 0.001")
    symmetry = f.text(f"{key}.symmetry", "none", choices=SYMMETRIES)
    problem = check_symmetry(geometry, symmetry)
    if problem:
        raise f.error(f"{key}.symmetry", problem)
    return ObjectSpec(name=name, geometry=geometry, symmetry=symmetry, density=density,
                      material=_material(f, key))


def _robot(f: Fields, objects: dict[str, ObjectSpec]) -> Robot:
    f.mapping("robot")
    graspable = {}
    for key in f.mapping("robot.graspable"):
        if key not in SHAPES and key not in objects:
            raise f.error(f"robot.graspable.{key}", f"neither a shape ({', '.join(SHAPES)}) nor "
                                                    f"an object ({', '.join(objects)})")
        lo, hi = f.interval(f"robot.graspable.{key}", maximum=MAX_LENGTH)
        if lo <= 0:
            raise f.error(f"robot.graspable.{key}", f"graspable extents must be positive, got {lo:g}")
        graspable[key] = (lo, hi)
    for name, spec in objects.items():
        shape = spec.geometry.shape
        key = name if name in graspable else shape
        if key not in graspable:
            raise f.error("robot.graspable", f"no graspable range for object {name!r} or its "
                                             f"shape {shape!r}")
        lo, hi = graspable[key]
        extent = spec.geometry.largest_extent
        if not lo <= extent <= hi:
            raise f.error(f"robot.graspable.{key}",
                          f"inconsistent sizes: object {name!r} has largest extent {extent:g} m, "
                          f"outside the graspable range [{lo:g}, {hi:g}]"
                          + ("" if key == name else f"; give it its own range: "
                             f"robot.graspable.{name}: [lo, hi]"))
    workspace = {axis: f.interval(f"robot.workspace.{axis}", minimum=-MAX_COORDINATE,
                                  maximum=MAX_COORDINATE) for axis in ("x", "y", "z")}
    return Robot(name=f.identifier("robot.name", "robot"), graspable=graspable,
                 release_clearance=f.interval("robot.release_clearance", minimum=0.0,
                                              maximum=MAX_LENGTH), workspace=workspace)


def _position(f: Fields, key: str, length: int, default=None) -> tuple[float, ...]:
    args = () if default is None else (default,)
    return f.vector(key, length, *args, minimum=-MAX_COORDINATE, maximum=MAX_COORDINATE)


def _physics(f: Fields) -> Physics:
    f.mapping("physics")
    steps = f.raw("physics.time_steps")
    if not isinstance(steps, list) or not steps:
        raise f.error("physics.time_steps", "expected a non-empty list of {up_to_extent, step}")
    rules = []
    for i in range(len(steps)):
        f.mapping(f"physics.time_steps.{i}")
        rules.append((f.number(f"physics.time_steps.{i}.up_to_extent", positive=True,
                               infinite=True),
                      f.number(f"physics.time_steps.{i}.step", minimum=MIN_STEP,
                               maximum=MAX_STEP)))
    if [r[0] for r in rules] != sorted(r[0] for r in rules):
        raise f.error("physics.time_steps", "entries must be in ascending up_to_extent")
    f.mapping("physics.rest")
    max_time = f.number("physics.max_time", positive=True, maximum=MAX_TIME)
    window = f.number("physics.rest.window", positive=True, maximum=MAX_TIME)
    if window >= max_time:
        raise f.error("physics.rest.window", f"the rest window ({window:g} s) must be shorter "
                                             f"than physics.max_time ({max_time:g} s)")
    smallest = min(step for _, step in rules)
    if window < smallest:
        raise f.error("physics.rest.window", f"the rest window ({window:g} s) is shorter than "
                                             f"one time step ({smallest:g} s)")
    if max_time / smallest > MAX_STEPS:
        raise f.error("physics.max_time", f"{max_time:g} s at a {smallest:g} s step is "
                                          f"{max_time / smallest:.3g} steps per release; "
                                          f"at most {MAX_STEPS:g}")
    return Physics(gravity=f.vector("physics.gravity", 3, minimum=-100.0, maximum=100.0),
                   solver_iterations=f.integer("physics.solver_iterations", minimum=1,
                                               maximum=10_000),
                   time_steps=tuple(rules),
                   collision_margin=f.number("physics.collision_margin", minimum=0.0,
                                             maximum=0.1),
                   contact_tolerance=f.number("physics.contact_tolerance", minimum=0.0,
                                              maximum=0.1),
                   rest_speed=f.number("physics.rest.speed", minimum=1e-4, maximum=10.0),
                   rest_window=window,
                   max_time=max_time,
                   upright_tolerance=f.number("physics.upright_tolerance", positive=True,
                                              maximum=1.5708),
                   support_normal=f.number("physics.support_normal", minimum=0.0, maximum=1.0),
                   stay_tolerance=f.number("physics.stay_tolerance", 0.005, positive=True,
                                           maximum=1.0))
