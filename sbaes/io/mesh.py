"""Read a ``shape: mesh`` object: its model file, its collision pieces and its mass properties.

The model (``sbaes.io.model_files``) is an OBJ or STL collision mesh, or a URDF of
one rigid link (no joints) whose ``<collision>`` elements (``<mesh>`` with its
``scale``, or ``<box>``, each at its ``<origin>``) make the collision geometry, in
the link's frame.  The URDF's ``<inertial>`` and ``<contact>`` are not used: the
mass properties come from the mesh and the domain's density (or mass), the
materials from the domain YAML, as for every object.

Mass, centre of mass and inertia are trimesh's of the whole collision mesh, which
must be watertight for them (a mesh that is not: give ``mass:``, and the convex
pieces stand in for its volume).  What the simulator collides is convex pieces
(``collision``): ``parts`` (default), the convex hull of every connected part of
the mesh, which is what pybullet makes of an OBJ with several objects; ``hull``,
one convex hull of everything; ``vhacd``, every concave part decomposed by
pybullet's V-HACD (once per content: cached by its sha256).  A cup modelled as one
concave part becomes a solid under ``parts`` and ``hull``: decompose it, or model
its collision as convex parts (as pybullet_data's ``objects/mug_col.obj`` does).  The pieces are written as one OBJ (an object per
piece) named by its sha256 under the cache folder (``$SBAES_CACHE``, else
``~/.cache/sbaes``), and every run keeps a copy of it with the model's files.
"""
from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numpy as np

from sbaes.errors import InputError
from sbaes.io.fields import Fields
from sbaes.io.files import atomic_write
from sbaes.io.model_files import Model, parse_urdf, resolve_model
from sbaes.model.mesh import MeshGeometry, MeshShape, products_share

COLLISIONS = ("parts", "hull", "vhacd")
CONVEX_SHARE = 0.99         # a part filling this share of its hull counts as convex
MAX_PRODUCTS = 0.05        # products of inertia beyond this share of a moment: refused
MIN_VOLUME = 1e-12         # m^3 (a cubic 0.1 mm): less is a flat or empty mesh
_SUPPORT_DIRECTIONS = 64   # directions the declared symmetry is checked along
SYMMETRY_TOLERANCE = 0.02  # of the largest extent


def cache_dir() -> Path:
    return Path(os.environ.get("SBAES_CACHE") or Path.home() / ".cache" / "sbaes")


def read_mesh_object(f: Fields, key: str, domain_dir: Path) -> tuple[MeshGeometry, float, Model]:
    """The object's geometry at its actual size, its density and its model."""
    import trimesh  # only a mesh object needs it

    yaml = f.doc.path
    model = resolve_model(f.raw(f"{key}.file"), domain_dir, path=yaml, key=f"{key}.file")

    def fail(message: str, sub: str = "file") -> InputError:
        return InputError(f"{model.value}: {message}", path=yaml, key=f"{key}.{sub}")

    meshes = _collision_meshes(model, fail, trimesh)
    mesh = trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
    if not np.all(np.isfinite(mesh.vertices)):
        raise fail("vertices that are not finite numbers")
    if np.min(mesh.extents) <= 0:
        raise fail("a flat mesh (zero extent along an axis): no volume")
    collision = f.text(f"{key}.collision", "parts", choices=COLLISIONS)
    scale = f.number(f"{key}.scale", 1.0, positive=True, maximum=1e6)
    has_mass = f.raw(f"{key}.mass", None) is not None
    if has_mass == (f.raw(f"{key}.density", None) is not None):
        raise f.error(key, "give exactly one of density (kg/m^3) and mass (kg)")
    try:
        pieces = _pieces(meshes, collision, trimesh)
    except Exception as exc:   # qhull and V-HACD refuse degenerate parts in many ways
        raise fail(f"no convex pieces can be made of it ({type(exc).__name__}: {exc})") from None
    if mesh.is_watertight and mesh.is_volume:
        body, mass_from = mesh, "mesh"
    elif has_mass:
        body, mass_from = trimesh.util.concatenate(pieces), "hull"
    else:
        what = "not watertight" if not mesh.is_watertight else "inside out (faces inward)"
        raise fail(f"{what}: it has no volume to compute a mass from; close the mesh (or "
                   "turn its faces outward), or give mass: (the convex collision pieces "
                   "then stand in for its volume)")
    volume = float(body.volume)
    if not volume > MIN_VOLUME:
        raise fail(f"a volume of {volume:.3g} m^3: a flat, empty or inside-out mesh")
    com = np.asarray(body.center_mass, dtype=np.float64)
    inertia = np.asarray(body.moment_inertia, dtype=np.float64) / float(body.density)
    if products_share(inertia) > MAX_PRODUCTS:
        raise fail(f"its inertia has products of {100 * products_share(inertia):.0f}% of its "
                   "largest moment in the file's axes; sbaes simulates a diagonal inertia, so "
                   "rotate the mesh into its principal axes first")
    hull = np.vstack([p.vertices for p in pieces])
    hull = trimesh.convex.convex_hull(hull).vertices - com
    text = _obj_text(pieces, com)
    digest = hashlib.sha256(text.encode()).hexdigest()
    path = cache_dir() / "collision" / f"{digest}.obj"
    if not path.is_file():
        atomic_write(path, text)
    shape = MeshShape(model=model.to_dict(), digest=model.digest, collision=collision,
                      collision_sha256=digest, pieces=len(pieces), volume=volume,
                      centre_of_mass=tuple(float(v) for v in com),
                      inertia=tuple(tuple(float(v) for v in row) for row in inertia),
                      mass_from=mass_from, collision_file=str(path), source=model,
                      hull=np.ascontiguousarray(hull, dtype=np.float64))
    geometry = MeshGeometry.of(shape, scale)
    if has_mass:
        density = f.number(f"{key}.mass", positive=True, maximum=1e4) / geometry.volume
        if not 1.0 <= density <= 30000.0:
            raise f.error(f"{key}.mass", f"gives a density of {density:.4g} kg/m^3 over the "
                                         f"mesh's {geometry.volume:.4g} m^3; expected 1 to "
                                         "30000: check the mass, the scale and the units")
    else:
        density = f.number(f"{key}.density", minimum=1.0, maximum=30000.0)
    return geometry, density, model


def check_symmetry(geometry: MeshGeometry, symmetry: str) -> str | None:
    """Why the mesh does not have the declared symmetry (None: it has it).

    The convex hull's support function is compared along fixed directions before
    and after each symmetry operation, within 2% of the largest extent."""
    if symmetry == "none":
        return None
    hull = geometry.mesh.hull
    rng = np.random.default_rng(0)
    d = rng.normal(size=(_SUPPORT_DIRECTIONS, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    support = (d @ hull.T).max(axis=1)
    tolerance = SYMMETRY_TOLERANCE * 2 * max(geometry.mesh.half_extents)
    if symmetry == "box":
        ops = [np.diag(v) for v in ((1, -1, -1), (-1, 1, -1), (-1, -1, 1))]
    elif symmetry == "cylinder":
        ops = [_rz(a) for a in np.linspace(0.0, 2 * math.pi, 13)[1:-1]]
    elif symmetry == "cube":
        quarter = _rz(math.pi / 2)
        ops = [quarter, quarter[[2, 0, 1]][:, [2, 0, 1]], quarter[[1, 2, 0]][:, [1, 2, 0]]]
    else:
        return f"symmetry {symmetry!r} is not available for a mesh"
    for op in ops:
        moved = (d @ (hull @ op.T).T).max(axis=1)
        worst = float(np.abs(moved - support).max())
        if worst > tolerance:
            what = {"box": "a half turn about each of its axes",
                    "cube": "a quarter turn about each of its axes",
                    "cylinder": "a turn about its local z axis"}[symmetry]
            return (f"the mesh does not look the same after {what} (its hull moves by "
                    f"{worst * 1000:.1f} mm); declare symmetry none")
    return None


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _collision_meshes(model: Model, fail, trimesh) -> list:
    if model.kind != "urdf":
        return [_load(model.main.source, model.main.relative, fail, trimesh)]
    root = parse_urdf(model)
    links, joints = root.findall("link"), root.findall("joint")
    if joints or len(links) != 1:
        raise fail(f"a URDF with {len(links)} links and {len(joints)} joints; an object is "
                   "one rigid link without joints")
    meshes = []
    base = os.path.dirname(model.main.source)
    for i, element in enumerate(links[0].findall("collision")):
        geometry = element.find("geometry")
        if geometry is None or len(geometry) != 1:
            raise fail(f"collision {i} needs one geometry")
        (shape,) = list(geometry)
        if shape.tag == "mesh":
            source = os.path.realpath(os.path.join(base, shape.get("filename", "")))
            found = [m for m in model.files if str(m.source) == source]
            if not found or not found[0].relative.lower().endswith((".obj", ".stl")):
                raise fail(f"collision {i}: a collision mesh is an OBJ or STL file")
            mesh = _load(found[0].source, found[0].relative, fail, trimesh)
            mesh.apply_scale(_floats(shape.get("scale", "1 1 1"), 3, fail, "mesh scale"))
        elif shape.tag == "box":
            mesh = trimesh.creation.box(extents=_floats(shape.get("size"), 3, fail, "box size"))
        else:
            raise fail(f"collision {i}: a <{shape.tag}> (sbaes takes <mesh> and <box>)")
        origin = element.find("origin")
        if origin is not None:
            xyz = _floats(origin.get("xyz", "0 0 0"), 3, fail, "origin xyz")
            rpy = _floats(origin.get("rpy", "0 0 0"), 3, fail, "origin rpy")
            transform = trimesh.transformations.euler_matrix(*rpy, axes="sxyz")
            transform[:3, 3] = xyz
            mesh.apply_transform(transform)
        meshes.append(mesh)
    if not meshes:
        raise fail("the URDF's link has no <collision>")
    return meshes


def _floats(text, n: int, fail, what: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in (text or "").split()])
    except ValueError:
        values = np.array([])
    if values.shape != (n,) or not np.all(np.isfinite(values)):
        raise fail(f"{what} {text!r}: expected {n} numbers")
    if what in ("mesh scale", "box size") and not np.all(values > 0):
        raise fail(f"{what} {text!r}: every value must be > 0")
    return values


def _load(source: Path, name: str, fail, trimesh):
    try:
        mesh = trimesh.load(str(source), force="mesh")
    except Exception as exc:   # trimesh raises many kinds on a bad file
        raise fail(f"{name}: not a readable mesh ({type(exc).__name__}: {exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise fail(f"{name}: no triangles in it")
    return mesh


def _pieces(meshes: list, collision: str, trimesh) -> list:
    """The convex pieces the simulator collides."""
    if collision == "hull":
        return [trimesh.convex.convex_hull(np.vstack([m.vertices for m in meshes]))]
    parts = [p for m in meshes for p in m.split(only_watertight=False)
             if len(p.vertices) >= 4 and np.min(p.extents) > 0]
    if collision == "vhacd":
        parts = [q for p in parts for q in
                 ([p] if _convex_enough(p) else _decomposed(p, trimesh))]
    return [p.convex_hull for p in parts] \
        or [trimesh.convex.convex_hull(np.vstack([m.vertices for m in meshes]))]


def _convex_enough(part) -> bool:
    return part.is_watertight and part.volume >= CONVEX_SHARE * part.convex_hull.volume


def _decomposed(part, trimesh) -> list:
    """pybullet's V-HACD of one concave part, computed once per content (cached)."""
    text = part.export(file_type="obj")
    digest = hashlib.sha256(text.encode()).hexdigest()
    folder = cache_dir() / "vhacd"
    out = folder / f"{digest}.obj"
    if not out.is_file():
        source = folder / f"{digest}.in.obj"
        atomic_write(source, text)
        partial = folder / f".tmp-{digest}.{os.getpid()}.obj"
        with _quiet():       # the import's banner and V-HACD's progress go to stdout
            import pybullet
            pybullet.vhacd(str(source), str(partial), os.devnull)
        os.replace(partial, out)
        source.unlink(missing_ok=True)
    pieces = trimesh.load(str(out), force="mesh").split(only_watertight=False)
    return [p for p in pieces if len(p.vertices) >= 4 and np.min(p.extents) > 0] or [part]


class _quiet:
    """Send file descriptors 1 and 2 to /dev/null for a while (a C library's prints too)."""

    def __enter__(self):
        import sys
        sys.stdout.flush()
        sys.stderr.flush()
        self._saved = {fd: os.dup(fd) for fd in (1, 2)}
        null = os.open(os.devnull, os.O_WRONLY)
        for fd in self._saved:
            os.dup2(null, fd)
        os.close(null)

    def __exit__(self, *exc):
        for fd, copy in self._saved.items():
            os.dup2(copy, fd)
            os.close(copy)


def _obj_text(pieces: list, com: np.ndarray) -> str:
    """The pieces as one OBJ, an object each (pybullet hulls each object of an OBJ), with
    the centre of mass at the origin: a collision frame offset would make Bullet wrap a
    single hull in a compound, which keeps its own margin."""
    lines, offset = ["# sbaes collision pieces"], 1
    for n, piece in enumerate(pieces):
        lines.append(f"o piece{n}")
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in (piece.vertices - com).tolist()]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in piece.faces.tolist()]
        offset += len(piece.vertices)
    return "\n".join(lines) + "\n"
