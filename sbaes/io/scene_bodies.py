"""Static scene bodies loaded from URDF files: ``urdf:`` entries of ``surfaces`` and ``containers``.

pybullet collides with the file's own shapes; the logic needs the geometry it
reasons over as boxes: a surface's support face (``top:``) for ``on`` and the
limits, a container's inner volume (``cavity:``) for ``inside``, the limits and
the releasing frame.  Both are boxes ``{centre, size}`` in the file's frame and
units, placed and scaled with the body.  When the file is a simple table or tray,
its collision elements all boxes of one rigid link, they are derived:

* ``top``: the axis-aligned box of largest footprint, if its top face is the
  highest point of the file (a table top over its legs, a plate);
* ``cavity``: the floor is the axis-aligned box of largest footprint; every other
  box is a wall on the side (+x, -x, +y, -y) its centre lies towards; the cavity
  reaches from the floor's top to the lowest wall's highest corner, and in x and y
  to the nearest corner of the walls on each side.  Each wall lies wholly beyond
  its side's bound, so the cavity is an inscribed box: a centre of mass inside it is
  inside the tray (walls that lean outwards leave room above it that does not count).

Anything else (meshes, cylinders, a missing side) must declare its box.  A
declared or derived box must lie within the body's collision bounding box.  The
file is resolved, hashed and kept by ``sbaes.io.model_files``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sbaes.errors import InputError
from sbaes.io.fields import Fields
from sbaes.io.model_files import parse_urdf, resolve_model
from sbaes.model.world import BodyFile, Material, Surface, UrdfContainer, UrdfSurface

MAX_SCALE = 100.0
MAX_COORDINATE = 100.0
MAX_ANGLE = 4 * math.pi
TOLERANCE = 1e-3        # m (file units): how far a declared box may reach past the body's shapes
_QUARTER = math.pi / 2

Box = tuple[np.ndarray, np.ndarray]     # centre, half extents (file frame, axis-aligned)


class _Shape:
    """One collision element of the URDF: its kind, its box if it is one, its corners."""

    def __init__(self, kind: str, centre: np.ndarray, rotation: np.ndarray,
                 half: np.ndarray | None, corners: np.ndarray) -> None:
        self.kind, self.centre, self.rotation, self.half, self.corners = \
            kind, centre, rotation, half, corners

    @property
    def aligned(self) -> bool:
        return self.kind == "box" and np.allclose(self.rotation, np.eye(3), atol=1e-9)


def _rpy_matrix(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _numbers(text: str | None, n: int, default: tuple, fail, what: str) -> np.ndarray:
    if text is None:
        return np.asarray(default, dtype=float)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        raise fail(f"{what}: expected {n} numbers, got {text!r}") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise fail(f"{what}: expected {n} finite numbers, got {text!r}")
    return np.asarray(values)


def _box_corners(centre: np.ndarray, rotation: np.ndarray, half: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return centre + (signs * half) @ rotation.T


def _mesh_corners(model, base: str, element, fail) -> np.ndarray:
    """The corners of the bounding box of a mesh collision element (in its own frame)."""
    import trimesh     # a core dependency: the collision mesh's vertices
    name = element.get("filename")
    relative = str(Path(base) / name) if base not in ("", ".") else name
    try:
        source = model.source_of(str(Path(relative).as_posix()))
    except KeyError:
        source = None
    if source is None:
        raise fail(f"mesh {name!r}: not among the model's checked files")
    scale = _numbers(element.get("scale"), 3, (1, 1, 1), fail, f"mesh {name!r} scale")
    try:
        mesh = trimesh.load(source, force="mesh")
        lo, hi = np.asarray(mesh.bounds, dtype=float)
    except Exception:                              # noqa: BLE001  any unreadable mesh
        raise fail(f"mesh {name!r}: not a readable mesh") from None
    return _box_corners((lo + hi) / 2 * scale, np.eye(3), np.abs((hi - lo) / 2 * scale))


def collision_shapes(model, fail) -> list[_Shape]:
    """The collision elements of the model's single link, in the file's frame."""
    root = parse_urdf(model)
    links, joints = root.findall("link"), root.findall("joint")
    if len(links) != 1 or joints:
        raise fail(f"{model.value!r} has {len(links)} links and {len(joints)} joints; a scene "
                   "body is one rigid link (several collision shapes are fine)")
    base = str(Path(model.main.relative).parent.as_posix())
    shapes = []
    for i, collision in enumerate(links[0].findall("collision")):
        what = f"collision {i + 1} of {model.value!r}"
        origin = collision.find("origin")
        xyz = _numbers(None if origin is None else origin.get("xyz"), 3, (0, 0, 0), fail, what)
        rpy = _numbers(None if origin is None else origin.get("rpy"), 3, (0, 0, 0), fail, what)
        rotation = _rpy_matrix(rpy)
        geometry = collision.find("geometry")
        element = None if geometry is None or len(geometry) != 1 else geometry[0]
        if element is None:
            raise fail(f"{what}: expected one shape in <geometry>")
        if element.tag == "box":
            half = _numbers(element.get("size"), 3, (), fail, f"{what} box size") / 2
            if np.any(half <= 0):
                raise fail(f"{what}: a box with a side of size <= 0")
            shapes.append(_Shape("box", xyz, rotation, half, _box_corners(xyz, rotation, half)))
            continue
        if element.tag == "cylinder":
            r = _numbers(element.get("radius"), 1, (), fail, f"{what} radius")[0]
            length = _numbers(element.get("length"), 1, (), fail, f"{what} length")[0]
            local = np.array([r, r, length / 2])
        elif element.tag == "sphere":
            local = np.full(3, _numbers(element.get("radius"), 1, (), fail, f"{what} radius")[0])
        elif element.tag == "mesh":
            local = None
        else:
            raise fail(f"{what}: unknown shape <{element.tag}>")
        if local is None:
            corners = _mesh_corners(model, base, element, fail) @ rotation.T + xyz
        else:
            corners = _box_corners(xyz, rotation, np.abs(local))
        shapes.append(_Shape(element.tag, xyz, rotation, None, corners))
    if not shapes:
        raise fail(f"{model.value!r} has no collision shapes: nothing could touch it")
    return shapes


def _floor(shapes: list[_Shape]) -> _Shape | None:
    if not all(s.kind == "box" for s in shapes):
        return None
    aligned = [s for s in shapes if s.aligned]
    return max(aligned, key=lambda s: s.half[0] * s.half[1], default=None)


def derive_top(shapes: list[_Shape]) -> Box | None:
    """The support face of a simple table or plate, None if the file is none."""
    top = _floor(shapes)
    if top is None:
        return None
    highest = max(float(s.corners[:, 2].max()) for s in shapes)
    if top.centre[2] + top.half[2] < highest - 1e-9:
        return None
    return top.centre, top.half


def derive_cavity(shapes: list[_Shape]) -> Box | None:
    """The inscribed inner box of a simple tray or open box, None if the file is none."""
    floor = _floor(shapes)
    if floor is None:
        return None
    walls = [s for s in shapes if s is not floor]
    floor_top = float(floor.centre[2] + floor.half[2])
    bounds = {}
    for axis in (0, 1):
        for sign in (-1, 1):
            side = [w for w in walls
                    if abs(w.centre[axis] - floor.centre[axis]) >= abs(w.centre[1 - axis] - floor.centre[1 - axis])
                    and sign * (w.centre[axis] - floor.centre[axis]) > 0]
            if not side:
                return None
            # the nearest point any wall on that side reaches towards the centre
            bounds[axis, sign] = (min(float(w.corners[:, axis].min()) for w in side) if sign > 0
                                  else max(float(w.corners[:, axis].max()) for w in side))
    rim = min(float(w.corners[:, 2].max()) for w in walls)
    lo = np.array([bounds[0, -1], bounds[1, -1], floor_top])
    hi = np.array([bounds[0, 1], bounds[1, 1], rim])
    if np.any(hi <= lo):
        return None
    return (lo + hi) / 2, (hi - lo) / 2


def _declared(f: Fields, key: str) -> Box | None:
    if f.raw(key, None) is None:
        return None
    f.mapping(key)
    centre = f.vector(f"{key}.centre", 3, minimum=-MAX_COORDINATE, maximum=MAX_COORDINATE)
    size = f.vector(f"{key}.size", 3, positive=True, maximum=MAX_COORDINATE)
    return np.asarray(centre, dtype=float), np.asarray(size, dtype=float) / 2


def _within(box: Box, shapes: list[_Shape]) -> bool:
    corners = np.vstack([s.corners for s in shapes])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    centre, half = box
    return bool(np.all(centre - half >= lo - TOLERANCE) and np.all(centre + half <= hi + TOLERANCE))


def _placement(f: Fields, key: str, domain_dir: Path):
    """The resolved model, its collision shapes and its pose and scale."""
    path = f.doc.path
    model = resolve_model(f.raw(f"{key}.urdf"), domain_dir, path=path, key=f"{key}.urdf")
    if model.kind != "urdf":
        raise f.error(f"{key}.urdf", f"{model.value!r} is not a URDF (.urdf); a static body is "
                                     "loaded with loadURDF")
    shapes = collision_shapes(model, lambda message: InputError(message, path=path,
                                                                 key=f"{key}.urdf"))
    position = f.vector(f"{key}.position", 3, minimum=-MAX_COORDINATE, maximum=MAX_COORDINATE)
    rpy = f.vector(f"{key}.orientation_rpy", 3, [0.0, 0.0, 0.0], minimum=-MAX_ANGLE,
                   maximum=MAX_ANGLE)
    scale = f.number(f"{key}.scale", 1.0, positive=True, maximum=MAX_SCALE)
    return model, shapes, tuple(position), tuple(rpy), scale


def _box(f: Fields, key: str, which: str, shapes, derive) -> tuple[Box, str]:
    declared = _declared(f, f"{key}.{which}")
    if declared is None:
        derived = derive(shapes)
        if derived is None:
            raise f.error(f"{key}.{which}", f"cannot be derived from {f.raw(f'{key}.urdf')!r} (not "
                          f"a simple {'table' if which == 'top' else 'tray'} of boxes); declare "
                          f"it: {which}: {{centre: [x, y, z], size: [x, y, z]}} in the file's "
                          "frame and units")
        return derived, "derived"
    if not _within(declared, shapes):
        raise f.error(f"{key}.{which}", "lies outside the body: it reaches past the bounding box "
                                        "of the file's collision shapes")
    return declared, "declared"


def _file(model, position, rpy, scale, geometry: str) -> BodyFile:
    return BodyFile(source=model.value, digest=model.digest,
                    files=tuple((m.relative, m.sha256) for m in model.files),
                    run_path=model.run_path(), position=position, orientation_rpy=rpy,
                    scale=scale, geometry=geometry, path=str(model.main.source), model=model)


def urdf_surface(f: Fields, key: str, name: str, material: Material,
                 domain_dir: Path) -> UrdfSurface:
    """A ``surfaces.<name>`` entry with ``urdf:``: its top face from ``top:`` or the file."""
    model, shapes, position, rpy, scale = _placement(f, key, domain_dir)
    (centre, half), how = _box(f, key, "top", shapes, derive_top)
    rotation = _rpy_matrix(rpy)
    top = np.asarray(position) + rotation @ ((centre + np.array([0, 0, half[2]])) * scale)
    return UrdfSurface(name=name, top_centre=tuple(float(v) for v in top),
                       size=(float(2 * half[0] * scale), float(2 * half[1] * scale)),
                       thickness=float(2 * half[2] * scale), tilt_rpy=rpy, material=material,
                       file=_file(model, position, rpy, scale, how))


def urdf_container(f: Fields, key: str, name: str, material: Material, domain_dir: Path,
                   surfaces: dict[str, Surface]) -> UrdfContainer:
    """A ``containers.<name>`` entry with ``urdf:``: its cavity from ``cavity:`` or the file.

    The cavity stays an axis-aligned box in the world: the body may turn about z by
    quarter turns only."""
    model, shapes, position, rpy, scale = _placement(f, key, domain_dir)
    turns = rpy[2] / _QUARTER
    if abs(rpy[0]) > 1e-9 or abs(rpy[1]) > 1e-9 or abs(turns - round(turns)) > 1e-9:
        raise f.error(f"{key}.orientation_rpy", "a container stands level and turns about z by "
                                                "quarter turns only (its cavity stays a box "
                                                f"along the world axes); got {list(rpy)}")
    stands_on = None
    if f.raw(f"{key}.stands_on", None) is not None:
        stands_on = f.identifier(f"{key}.stands_on")
        if stands_on not in surfaces:
            raise f.error(f"{key}.stands_on", f"unknown surface {stands_on!r}; known: "
                                              f"{', '.join(surfaces)}")
    (centre, half), how = _box(f, key, "cavity", shapes, derive_cavity)
    rotation = np.round(_rpy_matrix(rpy))          # a quarter turn: exact
    world_centre = np.asarray(position) + rotation @ (centre * scale)
    world_half = np.abs(rotation) @ (half * scale)
    return UrdfContainer(name=name, inner=tuple(float(v) for v in 2 * world_half), wall=0.0,
                         stands_on=stands_on,
                         position=(float(world_centre[0]), float(world_centre[1])),
                         material=material, base_z=float(world_centre[2] - world_half[2]),
                         file=_file(model, position, rpy, scale, how))


def geometry_lines(world, scene: tuple[str, ...]) -> list[str]:
    """One line per URDF body of ``scene``: the box the logic reads, and whether it was
    derived from the file or declared (what ``describe`` and ``limits`` print)."""
    out = []
    for name in scene:
        body = world.body(name)
        model = getattr(body, "file", None)
        if model is None:
            continue
        how = ("derived from the collision boxes of" if model.geometry == "derived"
               else "declared for")
        if name in world.containers:
            box = "  ".join(f"{a} [{lo:.4g}, {hi:.4g}]" for a, (lo, hi) in zip("xyz", body.cavity))
            out.append(f"{name}: cavity {box} (world, m), {how} {model.source}")
        else:
            x, y, z = body.top_centre
            out.append(f"{name}: top face {body.size[0]:.4g} x {body.size[1]:.4g} m centred at "
                       f"({x:.4g}, {y:.4g}, {z:.4g}), {how} {model.source}")
    return out
