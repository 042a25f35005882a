"""Load an example simulation (``simulations/<name>.yaml``) with its world and operator."""
from __future__ import annotations

from pathlib import Path

from sbaes.errors import InputError
from sbaes.io.fields import Fields
from sbaes.io.operators import load_operators
from sbaes.io.uncertainty import experiment_uncertainty
from sbaes.io.world import MAX_ANGLE, MAX_COORDINATE, MAX_STEPS, MAX_TIME, load_world
from sbaes.io.yamlfile import load_yaml
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.model.experiment import Clutter, Experiment, Release
from sbaes.model.frame import FRAMES
from sbaes.model.operator import Operator
from sbaes.model.setup import Setup
from sbaes.model.world import World

PROJECT_ROOT = Path(__file__).resolve().parents[2]


def resolve_simulation(name_or_path: str | Path) -> Path:
    """A path to a simulation file, or a bare name looked up in ``simulations/``."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.parent != Path("."):
        if not candidate.is_file():
            raise InputError("simulation file not found", path=candidate)
        return candidate
    for folder in (Path.cwd() / "simulations", PROJECT_ROOT / "simulations"):
        for suffix in (".yaml", ".yml"):
            path = folder / f"{candidate}{suffix}"
            if path.is_file():
                return path
    folders = list(dict.fromkeys(f for f in (Path.cwd() / "simulations", PROJECT_ROOT / "simulations")
                                 if f.is_dir()))
    known = sorted({p.stem for f in folders for p in f.glob("*.y*ml")})
    if not known:
        # An installed package holds no example worlds: they live in the project's folders.
        raise InputError(f"unknown simulation {str(name_or_path)!r}: there is no simulations/ "
                         f"folder here ({Path.cwd()}); run sbaes from a clone of the project "
                         f"(it holds simulations/, domain/ and operators/) or give the path of "
                         f"a simulation file")
    raise InputError(f"unknown simulation {str(name_or_path)!r}; known: {', '.join(known)}")


def load_setup(name_or_path: str | Path) -> Setup:
    path = resolve_simulation(name_or_path)
    f = Fields(load_yaml(path))
    if not isinstance(f.doc.data, dict):
        raise InputError("expected a mapping at the top level", path=path, line=1)
    base = path.resolve().parent
    folders = {}
    for key in ("domain", "operators"):
        folder = (base / f.text(key, f"../{key}")).resolve()
        if not folder.is_dir():
            raise InputError(f"the {key} folder {folder} is not found; put the simulation in a "
                             f"simulations/ folder beside {key}/, or name the folder with "
                             f"'{key}: PATH' (relative to the simulation file)", path=path, key=key)
        folders[key] = folder
    world = load_world(folders["domain"])
    operators = load_operators(folders["operators"])
    experiment = _experiment(f, path, world, operators)
    f.check_unknown()
    return Setup(experiment=experiment, world=world, operator=operators[experiment.operator])


def _experiment(f: Fields, path: Path, world: World, operators: dict[str, Operator]) -> Experiment:
    # The name becomes the run directory (runs/<name>) and a constant in the exported
    # logic and PDDL files: one grammar keeps it a single safe path component too.
    name = f.identifier("experiment")
    op_name = f.identifier("operator")
    if op_name not in operators:
        raise f.error("operator", f"unknown operator {op_name!r}; known: {', '.join(operators)}")
    obj = f.identifier("object")
    if obj not in world.objects:
        raise f.error("object", f"unknown object {obj!r}; known: {', '.join(world.objects)}")
    scene_raw = f.raw("scene")
    if not isinstance(scene_raw, list) or not scene_raw:
        raise f.error("scene", "expected a non-empty list of surfaces and containers")
    scene = []
    for i, item in enumerate(scene_raw):
        body = f.identifier(f"scene.{i}")
        if body not in world.surfaces and body not in world.containers:
            raise f.error(f"scene.{i}", f"unknown surface or container {body!r}")
        if body in scene:
            raise f.error(f"scene.{i}", f"{body!r} is in the scene twice: two copies of one "
                                        "body would overlap")
        if body in world.containers and world.containers[body].stands_on is not None \
                and world.containers[body].stands_on not in scene_raw:
            raise f.error(f"scene.{i}", f"container {body!r} stands on "
                                        f"{world.containers[body].stands_on!r}, which is not in the scene")
        scene.append(body)
    target = f.identifier("target")
    if target not in scene:
        raise f.error("target", f"target {target!r} is not in the scene {scene}")
    operator = operators[op_name]
    target_type = operator.parameters[-1][1] if operator.parameters else ""
    is_container = target in world.containers
    if target_type in ("surface", "container") and (target_type == "container") != is_container:
        raise f.error("target", f"operator {op_name} expects a {target_type}, "
                                f"but {target!r} is a {'container' if is_container else 'surface'}")
    release = f.mapping("release")
    unknown = [k for k in release if k not in PARAMETERS]
    if unknown:
        raise f.error(f"release.{unknown[0]}", f"unknown parameter; expected {', '.join(PARAMETERS)}")
    values = {k: f.number(f"release.{k}", minimum=-limit, maximum=limit)
              for k, limit in zip(PARAMETERS, (MAX_COORDINATE,) * 3 + (MAX_ANGLE,) * 3)
              if k in release}
    for k in ("x", "y", "z"):
        if k not in values:
            raise f.error(f"release.{k}", "missing required key")
    clutter = _clutter(f, world, scene, obj)
    return Experiment(name=name, operator=op_name, object=obj, target=target, scene=tuple(scene),
                      size=f.text("size", "middle", choices=SIZES),
                      release=Release.from_mapping(values),
                      max_time=_max_time(f, world),
                      reduce_symmetry=_flag(f, "reduce_symmetry"),
                      orientation_tolerance=(f.number("orientation_tolerance", positive=True,
                                                      maximum=3.1416)
                                             if f.raw("orientation_tolerance", None) is not None
                                             else None),
                      clutter=clutter, keep_others=_flag(f, "keep_others", True),
                      frame=f.text("frame", "target", choices=FRAMES),
                      description=f.text("description", "", max_length=2000), source=str(path),
                      uncertainty=experiment_uncertainty(f, world.uncertainty))


def _max_time(f: Fields, world: World) -> float:
    physics = world.physics
    max_time = f.number("max_time", physics.max_time, positive=True, maximum=MAX_TIME)
    if max_time <= physics.rest_window:
        raise f.error("max_time", f"expected more than the rest window "
                                  f"({physics.rest_window:g} s), got {max_time:g} s")
    smallest = min(step for _, step in physics.time_steps)
    if max_time / smallest > MAX_STEPS:
        raise f.error("max_time", f"{max_time:g} s at a {smallest:g} s step is "
                                  f"{max_time / smallest:.3g} steps per release; at most {MAX_STEPS:g}")
    return max_time


def _clutter(f: Fields, world: World, scene: list[str], released: str) -> tuple[Clutter, ...]:
    raw = f.raw("clutter", [])
    if not isinstance(raw, list):
        raise f.error("clutter", "expected a list of {object, surface or container, position}")
    out, names = [], {released, "floor", *scene}
    for i in range(len(raw)):
        key = f"clutter.{i}"
        f.mapping(key)
        obj = f.identifier(f"{key}.object")
        if obj not in world.objects:
            raise f.error(f"{key}.object", f"unknown object {obj!r}; known: {', '.join(world.objects)}")
        if f.raw(f"{key}.container", None) is not None:
            on = f.identifier(f"{key}.container")
            if on not in world.containers or on not in scene:
                raise f.error(f"{key}.container", f"expected a container of the scene {scene}, got {on!r}")
        else:
            on = f.identifier(f"{key}.surface")
            if on not in world.surfaces or on not in scene:
                raise f.error(f"{key}.surface", f"expected a surface of the scene {scene}, got {on!r}")
            if world.surfaces[on].tilted:
                raise f.error(f"{key}.surface", f"clutter must stand on a level surface; {on!r} is tilted")
        name = f.identifier(f"{key}.name", obj)
        if name in names:
            raise f.error(f"{key}.name", f"expected a new name, got {name!r} (already used)")
        names.add(name)
        position = f.vector(f"{key}.position", 2, minimum=-MAX_COORDINATE, maximum=MAX_COORDINATE)
        angles = {}
        if on in world.containers:
            (x1, x2), (y1, y2), _ = world.containers[on].cavity
            if not (x1 < position[0] < x2 and y1 < position[1] < y2):
                raise f.error(f"{key}.position", f"expected a point inside {on}'s opening, "
                                                 f"x in ({x1:g}, {x2:g}), y in ({y1:g}, {y2:g})")
            # Put in tilted, then settled once (sbaes.sim.clutter).
            angles = {a: f.number(f"{key}.{a}", 0.0, minimum=-MAX_ANGLE, maximum=MAX_ANGLE)
                      for a in ("roll", "pitch")}
        out.append(Clutter(name=name, object=obj, on=on, position=position,
                           yaw=f.number(f"{key}.yaw", 0.0, minimum=-MAX_ANGLE, maximum=MAX_ANGLE),
                           **angles))
    return tuple(out)


def _flag(f: Fields, key: str, default: bool = False) -> bool:
    value = f.raw(key, default)
    if not isinstance(value, bool):
        raise f.error(key, f"expected true or false, got {value!r}")
    return value
