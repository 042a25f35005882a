"""The ``scene`` block of a safe_region.json, read and checked as typed values for the witness.

The block is the witness's only input (``docs/witness.md``): every body, material,
size, rest rule and end condition comes from it, so a block that leaves something
out cannot be re-simulated and says so.  A block is user input: every name must be
an identifier (it becomes an MJCF name and a logic constant) and every number finite
and in range; anything else is refused with one :class:`InputError` naming the key.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sbaes.errors import InputError, SbaesValueError
from sbaes.io.fields import MAX_MAGNITUDE, identifier_problem
from sbaes.model.frame import Frame
from sbaes.model.mesh import MeshGeometry, MeshShape
from sbaes.model.world import Geometry, Material
from sbaes.witness.models import Solid, checked_bytes, obj_pieces, urdf_solids

SHAPES = ("plane", "box", "cylinder", "compound", "urdf", "mesh")
MAX_BODIES = 200            # a scene holds a handful; the cap keeps a tampered block cheap
MAX_PARTS = 64


@dataclass(frozen=True, slots=True)
class Part:
    """A box of a static body, in world coordinates."""

    half_extents: tuple[float, float, float]
    position: tuple[float, float, float]
    rpy: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Body:
    """One body of the scene but the released object.  ``kind`` is floor, surface,
    container or obstacle (a free clutter object); ``parts`` its boxes when static,
    ``geometry`` its shape when free."""

    name: str
    kind: str
    shape: str
    material: Material
    position: tuple[float, float, float]
    rpy: tuple[float, float, float]
    parts: tuple[Part, ...] = ()
    geometry: Geometry | None = None
    mass: float = 0.0
    cavity: tuple[tuple[float, float], ...] | None = None
    must_stay: bool = False
    solids: tuple[Solid, ...] = ()          # a URDF body's collision shapes, in its own frame

    @property
    def free(self) -> bool:
        return self.kind == "obstacle"


@dataclass(frozen=True, slots=True)
class Released:
    """The released object: its shape at every size of the block, and its material."""

    name: str
    shape: str
    symmetry: str
    sizes: Mapping[str, Geometry]
    mass: Mapping[str, float]
    material: Material
    # A mesh object: its convex pieces about the centre of mass at scale 1 (the run's
    # collision OBJ) and its moments of inertia per size, as the block gives them.
    pieces: tuple = ()
    inertia: Mapping[str, tuple[float, float, float]] | None = None

    def calibration_geometry(self, size: str) -> Geometry:
        """The shape of the calibration drop: the object's own, a mesh's hull box (a flat
        face down; docs/witness.md)."""
        g = self.sizes[size]
        return Geometry("box", tuple(g.half_extents)) if g.shape == "mesh" else g


@dataclass(frozen=True, slots=True)
class Settle:
    """The rest rule and end conditions of sbaes's engine, per size where they depend on it."""

    max_time: float
    rest_speed: float
    rest_window: float
    check_interval: float
    half_diagonal: Mapping[str, float]
    diverged_speed: float
    time_step: Mapping[str, float]          # Bullet's step per size (the witness derives its own)


@dataclass(frozen=True, slots=True)
class SceneSpec:
    """Everything the witness needs of one scene block."""

    gravity: tuple[float, float, float]
    bodies: tuple[Body, ...]
    object: Released
    settle: Settle
    frame: Frame
    skip_misses: bool
    free_fall_margin: float
    early_failure_target: str
    required: tuple[str, ...]
    forbidden: tuple[str, ...]
    thresholds: Mapping[str, float]
    solver_iterations: int                  # Bullet's, for the calibration drops
    object_margin: float                    # m, Bullet's collision margin of the object
    perturbed: bool                         # the block's runs drew an uncertainty model

    @property
    def sizes(self) -> tuple[str, ...]:
        return tuple(self.object.sizes)

    def body(self, name: str) -> Body:
        return next(b for b in self.bodies if b.name == name)


class _Reader:
    """Typed reads of the block, each refusal naming ``scene.<key>``."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.run_dir = None if path is None else Path(path).parent

    def run_directory(self, key: str) -> Path:
        if self.run_dir is None:
            raise self.fail(key, "a model file is read from the run directory; none was given")
        return self.run_dir

    def fail(self, key: str, message: str) -> InputError:
        return InputError(message, path=self.path, key=f"scene.{key}")

    def mapping(self, value: Any, key: str) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(key, f"expected an object, got {type(value).__name__}")
        return value

    def get(self, raw: Mapping[str, Any], name: str, key: str) -> Any:
        if name not in raw:
            raise self.fail(f"{key}.{name}" if key else name,
                            "missing; the witness re-simulates from the scene block alone")
        return raw[name]

    def number(self, value: Any, key: str, lo: float = -MAX_MAGNITUDE,
               hi: float = MAX_MAGNITUDE) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(key, f"expected a finite number, got {str(value)[:40]!r}")
        if not lo <= value <= hi:
            raise self.fail(key, f"expected a number in [{lo:g}, {hi:g}], got {value:g}")
        return float(value)

    def vector(self, value: Any, key: str, n: int = 3, lo: float = -MAX_MAGNITUDE) -> tuple:
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.fail(key, f"expected a list of {n} numbers")
        return tuple(self.number(v, key, lo) for v in value)

    def name(self, value: Any, key: str) -> str:
        problem = identifier_problem(value)
        if problem:
            raise self.fail(key, problem)
        return value

    def material(self, raw: Mapping[str, Any], key: str) -> Material:
        return Material(
            lateral_friction=self.number(self.get(raw, "lateral_friction", key),
                                         f"{key}.lateral_friction", 0.0, 100.0),
            restitution=self.number(self.get(raw, "restitution", key), f"{key}.restitution", 0.0, 1.0),
            rolling_friction=self.number(raw.get("rolling_friction", 0.0), f"{key}.rolling_friction",
                                         0.0, 10.0),
            spinning_friction=self.number(raw.get("spinning_friction", 0.0),
                                          f"{key}.spinning_friction", 0.0, 10.0))

    def geometry(self, shape: str, raw: Mapping[str, Any], key: str) -> Geometry:
        if shape == "cylinder":
            r = self.number(self.get(raw, "radius", key), f"{key}.radius", 1e-5, 10.0)
            length = self.number(self.get(raw, "length", key), f"{key}.length", 1e-5, 10.0)
            return Geometry("cylinder", (r, r, length / 2))
        if shape == "box":
            return Geometry("box", self.vector(self.get(raw, "half_extents", key),
                                               f"{key}.half_extents", lo=1e-5))
        raise self.fail(f"{key}.shape", f"a free object of shape {shape!r} is not simulated by "
                                        "the witness yet (box and cylinder are)")


def _body(r: _Reader, raw: Any, key: str) -> Body:
    raw = r.mapping(raw, key)
    name = r.name(r.get(raw, "name", key), f"{key}.name")
    kind = r.get(raw, "kind", key)
    if kind not in BODY_KINDS:
        raise r.fail(f"{key}.kind", f"expected one of {', '.join(BODY_KINDS)}, got {str(kind)[:40]!r}")
    return BODY_KINDS[kind](r, raw, key, name)


def _floor(r: _Reader, raw, key, name) -> Body:
    if raw.get("shape") != "plane":
        raise r.fail(f"{key}.shape", "the floor is a plane")
    return Body(name, "floor", "plane", r.material(raw, key), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def _surface(r: _Reader, raw, key, name) -> Body:
    if raw.get("shape") == "urdf":
        return _urdf(r, raw, key, name, "surface")
    if raw.get("shape") != "box":
        raise r.fail(f"{key}.shape", "a surface is a box")
    half = r.vector(r.get(raw, "half_extents", key), f"{key}.half_extents", lo=1e-5)
    pos = r.vector(r.get(raw, "position", key), f"{key}.position")
    rpy = r.vector(r.get(raw, "orientation_rpy", key), f"{key}.orientation_rpy")
    return Body(name, "surface", "box", r.material(raw, key), pos, rpy,
                parts=(Part(half, pos, rpy),))


def _cavity(r: _Reader, raw, key) -> tuple:
    cavity = r.get(raw, "cavity", key)
    if not isinstance(cavity, list) or len(cavity) != 3:
        raise r.fail(f"{key}.cavity", "expected [[x1, x2], [y1, y2], [z1, z2]]")
    return tuple(r.vector(c, f"{key}.cavity", 2) for c in cavity)


def _urdf(r: _Reader, raw, key, name, kind: str) -> Body:
    """A static body loaded from the run's copy of its URDF: its collision shapes in the
    file's base frame, placed at the block's pose (``loadURDF(useFixedBase=True)``)."""
    pos = r.vector(r.get(raw, "position", key), f"{key}.position")
    rpy = r.vector(r.get(raw, "orientation_rpy", key), f"{key}.orientation_rpy")
    scale = r.number(raw.get("global_scaling", 1.0), f"{key}.global_scaling", 1e-4, 1e4)
    file, digest = r.get(raw, "file", key), r.get(raw, "sha256", key)
    if not isinstance(file, str) or not isinstance(digest, str):
        raise r.fail(f"{key}.file", "expected the run-relative file and its sha256")
    solids = urdf_solids(r.run_directory(f"{key}.file"), file, digest, r.get(raw, "files", key),
                         scale, lambda message: r.fail(f"{key}.file", message))
    return Body(name, kind, "urdf", r.material(raw, key), pos, rpy, solids=solids,
                cavity=_cavity(r, raw, key) if kind == "container" else None)


def _container(r: _Reader, raw, key, name) -> Body:
    if raw.get("shape") == "urdf":
        return _urdf(r, raw, key, name, "container")
    parts = r.get(raw, "parts", key)
    if not isinstance(parts, list) or not 1 <= len(parts) <= MAX_PARTS:
        raise r.fail(f"{key}.parts", f"expected a list of 1 to {MAX_PARTS} boxes")
    pos = r.vector(r.get(raw, "position", key), f"{key}.position")
    rpy = r.vector(r.get(raw, "orientation_rpy", key), f"{key}.orientation_rpy")
    if any(pos) or any(rpy):
        raise r.fail(f"{key}.position", "a container's parts are placed in world coordinates; "
                                        "its own pose is the origin")
    boxes = []
    for i, part in enumerate(parts):
        pkey = f"{key}.parts[{i}]"
        part = r.mapping(part, pkey)
        if part.get("shape") != "box":
            raise r.fail(f"{pkey}.shape", "a container part is a box")
        boxes.append(Part(r.vector(r.get(part, "half_extents", pkey), f"{pkey}.half_extents", lo=1e-5),
                          r.vector(r.get(part, "position", pkey), f"{pkey}.position"),
                          r.vector(part.get("orientation_rpy", [0, 0, 0]), f"{pkey}.orientation_rpy")))
    cav = _cavity(r, raw, key)
    return Body(name, "container", "compound", r.material(raw, key), pos, rpy, parts=tuple(boxes),
                cavity=cav)


def _obstacle(r: _Reader, raw, key, name) -> Body:
    shape = r.get(raw, "shape", key)
    geometry = r.geometry(shape, raw, key)
    mass = r.number(r.get(raw, "mass", key), f"{key}.mass", 1e-9, 1e4)
    return Body(name, "obstacle", shape, r.material(raw, key),
                r.vector(r.get(raw, "position", key), f"{key}.position"),
                r.vector(r.get(raw, "orientation_rpy", key), f"{key}.orientation_rpy"),
                geometry=geometry, mass=mass, must_stay=bool(raw.get("must_stay", False)))


# One reader per body kind (a URDF surface or container is read by its kind's reader);
# a new kind plugs in here and in ``sbaes.witness.mjcf.GEOMS``.
BODY_KINDS = {"floor": _floor, "surface": _surface, "container": _container,
              "obstacle": _obstacle}


def _released(r: _Reader, raw: Any) -> Released:
    raw = r.mapping(raw, "object")
    name = r.name(r.get(raw, "name", "object"), "object.name")
    shape = r.get(raw, "shape", "object")
    symmetry = r.get(raw, "symmetry", "object")
    if not isinstance(symmetry, str) or identifier_problem(symmetry):
        raise r.fail("object.symmetry", "expected a name")
    sizes_raw = r.mapping(r.get(raw, "sizes", "object"), "object.sizes")
    masses = r.mapping(r.get(raw, "mass", "object"), "object.mass")
    if not sizes_raw:
        raise r.fail("object.sizes", "expected at least one size")
    mesh = _mesh_model(r, raw) if shape == "mesh" else None
    sizes, mass, inertia = {}, {}, {}
    for size, geometry in sizes_raw.items():
        key = f"object.sizes.{size}"
        if not isinstance(size, str) or len(size) > 32:
            raise r.fail(key, "expected a size name of at most 32 characters")
        if mesh is None:
            sizes[size] = r.geometry(shape, r.mapping(geometry, key), key)
        else:
            scale = r.number(r.get(r.mapping(geometry, key), "scale", key), f"{key}.scale",
                             1e-4, 1e4)
            sizes[size] = MeshGeometry.of(mesh[0], scale)
            moments = r.mapping(r.get(raw, "inertia_diagonal", "object"), "object.inertia_diagonal")
            inertia[size] = r.vector(r.get(moments, size, "object.inertia_diagonal"),
                                     f"object.inertia_diagonal.{size}", lo=1e-30)
        if size not in masses:
            raise r.fail(f"object.mass.{size}", "missing")
        mass[size] = r.number(masses[size], f"object.mass.{size}", 1e-12, 1e4)
    return Released(name, shape, symmetry, sizes, mass, r.material(raw, "object"),
                    pieces=() if mesh is None else mesh[1], inertia=inertia or None)


def _mesh_model(r: _Reader, raw: Mapping) -> tuple[MeshShape, tuple]:
    """A mesh object's hull (the lowest point, extents, farthest point) and its convex
    pieces, read from the run's collision OBJ after its sha256 matched the block's."""
    model = r.mapping(r.get(raw, "model", "object"), "object.model")
    collision = r.mapping(r.get(model, "collision", "object.model"), "object.model.collision")
    file, digest = r.get(collision, "file", "object.model.collision"), \
        r.get(collision, "sha256", "object.model.collision")
    key = "object.model.collision.file"
    if not isinstance(file, str) or not isinstance(digest, str):
        raise r.fail(key, "expected the run-relative file and its sha256")
    data = checked_bytes(r.run_directory(key), file, digest, lambda m: r.fail(key, m))
    pieces = obj_pieces(data, lambda m: r.fail(key, f"{file}: {m}"))
    hull = r.get(model, "hull", "object.model")
    if not isinstance(hull, list) or not 4 <= len(hull) <= 100_000:
        raise r.fail("object.model.hull", "expected the hull's vertices")
    points = np.asarray([r.vector(v, "object.model.hull") for v in hull], dtype=float)
    shape = MeshShape(digest=str(model.get("sha256", "")), collision=str(collision.get("made", "")),
                      collision_sha256=digest, pieces=len(pieces),
                      volume=r.number(r.get(model, "volume", "object.model"),
                                      "object.model.volume", 1e-18, 1e3),
                      centre_of_mass=(0.0, 0.0, 0.0), inertia=((0.0,) * 3,) * 3,
                      mass_from=str(model.get("mass_from", "")), hull=points)
    return shape, pieces


def _per_size(r: _Reader, raw: Mapping, key: str, sizes, lo: float, hi: float) -> dict[str, float]:
    block = r.mapping(raw, key)
    out = {}
    for size in sizes:
        if size not in block:
            raise r.fail(f"{key}.{size}", "missing")
        out[size] = r.number(block[size], f"{key}.{size}", lo, hi)
    return out


def read_scene(block: Any, path: Path | None = None) -> SceneSpec:
    """The scene block as a :class:`SceneSpec`; :class:`InputError` naming the first bad key."""
    r = _Reader(path)
    block = r.mapping(block, "")
    gravity = r.vector(r.get(block, "gravity", ""), "gravity", lo=-1000.0)
    if any(abs(g) > 1000 for g in gravity):
        raise r.fail("gravity", "expected components within 1000 m/s^2")
    raw_bodies = r.get(block, "bodies", "")
    if not isinstance(raw_bodies, list) or not 1 <= len(raw_bodies) <= MAX_BODIES:
        raise r.fail("bodies", f"expected a list of 1 to {MAX_BODIES} bodies")
    bodies = tuple(_body(r, b, f"bodies[{i}]") for i, b in enumerate(raw_bodies))
    obj = _released(r, r.get(block, "object", ""))
    names = [b.name for b in bodies] + [obj.name]
    twice = next((n for n in names if names.count(n) > 1), None)
    if twice:
        raise r.fail("bodies", f"the name {twice!r} is given to two bodies")
    if sum(b.kind == "floor" for b in bodies) != 1:
        raise r.fail("bodies", "expected exactly one floor")
    settle = r.mapping(r.get(block, "settle", ""), "settle")
    sizes = tuple(obj.sizes)
    spec_settle = Settle(
        max_time=r.number(r.get(settle, "max_time", "settle"), "settle.max_time", 1e-3, 600.0),
        rest_speed=r.number(r.get(settle, "rest_speed", "settle"), "settle.rest_speed", 0.0, 10.0),
        rest_window=r.number(r.get(settle, "rest_window", "settle"), "settle.rest_window", 1e-4, 60.0),
        check_interval=r.number(r.get(settle, "check_interval", "settle"), "settle.check_interval",
                                1e-4, 10.0),
        half_diagonal=_per_size(r, r.get(settle, "half_diagonal", "settle"), "settle.half_diagonal",
                                sizes, 1e-6, 10.0),
        diverged_speed=r.number(r.get(settle, "diverged_speed", "settle"), "settle.diverged_speed",
                                1e-3, 1e4),
        time_step=_per_size(r, r.get(block, "time_step", ""), "time_step", sizes, 1e-6, 0.1))
    release = r.mapping(r.get(block, "release", ""), "release")
    try:
        frame = Frame.from_dict({k: v for k, v in
                                 r.mapping(r.get(release, "frame", "release"), "release.frame").items()
                                 if k in ("name", "origin", "height")})
    except SbaesValueError as exc:
        raise r.fail("release.frame", str(exc)) from None
    free_fall = r.mapping(r.get(release, "free_fall", "release"), "release.free_fall")
    early = r.mapping(r.get(release, "early_failure", "release"), "release.early_failure")
    target = r.name(r.get(early, "target", "release.early_failure"), "release.early_failure.target")
    if target not in names:
        raise r.fail("release.early_failure.target", f"names no body of the scene ({target!r})")
    success = r.mapping(r.get(block, "success", ""), "success")
    required = _atoms(r, r.get(success, "required", "success"), "success.required")
    forbidden = _atoms(r, r.get(success, "forbidden", "success"), "success.forbidden")
    predicates = r.mapping(r.get(block, "predicates", ""), "predicates")
    raw_thresholds = r.mapping(r.get(predicates, "thresholds", "predicates"), "predicates.thresholds")
    thresholds = {k: r.number(r.get(raw_thresholds, k, "predicates.thresholds"),
                              f"predicates.thresholds.{k}", 0.0, 100.0)
                  for k in ("contact_tolerance", "support_normal", "upright_tolerance",
                            "stay_tolerance", "rest_speed")}
    return SceneSpec(gravity=gravity, bodies=bodies, object=obj, settle=spec_settle, frame=frame,
                     skip_misses=bool(r.get(release, "skip_misses", "release")),
                     free_fall_margin=r.number(r.get(free_fall, "margin", "release.free_fall"),
                                               "release.free_fall.margin", 0.0, 1.0),
                     early_failure_target=target, required=required, forbidden=forbidden,
                     thresholds=thresholds,
                     solver_iterations=int(r.number(r.get(block, "solver_iterations", ""),
                                                    "solver_iterations", 1, 10_000)),
                     object_margin=r.number(block["object"].get("collision_margin", 0.0) or 0.0,
                                            "object.collision_margin", 0.0, 0.1),
                     perturbed=block.get("uncertainty") is not None)


def _atoms(r: _Reader, value: Any, key: str) -> tuple[str, ...]:
    """Ground atoms ``pred(a,b)`` of identifiers only: they become logic facts."""
    if not isinstance(value, list) or len(value) > 100:
        raise r.fail(key, "expected a list of at most 100 atoms")
    out = []
    for atom in value:
        if not isinstance(atom, str) or "(" not in atom or not atom.endswith(")"):
            raise r.fail(key, f"expected atoms such as on(die,table), got {str(atom)[:40]!r}")
        head, _, rest = atom[:-1].partition("(")
        for part in (head, *rest.split(",")):
            if identifier_problem(part):
                raise r.fail(key, f"{atom[:60]!r}: {identifier_problem(part)}")
        out.append(atom)
    return tuple(out)
