"""The model files a scene block names, read from the run directory and checked by hash.

A mesh object's collision OBJ (``object.model.collision``) and a URDF body's files
(``bodies[i].file`` and ``files``) are copies the run keeps under ``models/``; the
witness reads only those (never the domain folder), and only after their bytes hash
to what the block says: a model file changed after the run would otherwise be judged
in place of the one Bullet simulated.  Every refusal is one :class:`InputError`
naming the block's key.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import numpy as np

from sbaes.errors import InputError
from sbaes.io.model_files import MAX_MODEL_BYTES, MODELS_DIR, parse_urdf, resolve_model

MAX_PIECES = 256            # convex pieces of one collision file: a tampered file stays cheap
MAX_VERTICES = 200_000


@dataclass(frozen=True, slots=True)
class Solid:
    """One collision shape of a static URDF body, in the body's frame (scaled already).
    ``size``: a box's half extents, a cylinder's (radius, half length), a sphere's
    (radius,); a mesh's convex piece is ``vertices`` (MuJoCo takes its hull)."""

    kind: str                                   # box, cylinder, sphere or mesh
    position: tuple[float, float, float]
    rpy: tuple[float, float, float]             # the URDF origin's fixed-axis x-y-z angles
    size: tuple[float, ...] = ()
    vertices: np.ndarray | None = None


def _inside_run(run_dir: Path, relative: str, fail) -> Path:
    rel = PurePosixPath(relative)
    if rel.is_absolute() or ".." in rel.parts or not rel.parts or rel.parts[0] != MODELS_DIR:
        raise fail(f"{relative!r}: expected a path under {MODELS_DIR}/ of the run directory")
    path = run_dir / rel
    try:
        resolved = path.resolve(strict=True)
    except OSError:
        raise fail(f"{relative!r}: missing from the run directory {run_dir}") from None
    if not resolved.is_relative_to(run_dir.resolve()) or not resolved.is_file():
        raise fail(f"{relative!r}: not a regular file inside the run directory")
    if resolved.stat().st_size > MAX_MODEL_BYTES:
        raise fail(f"{relative!r}: larger than {MAX_MODEL_BYTES} bytes")
    return resolved


def checked_bytes(run_dir: Path, relative: str, sha256: str, fail) -> bytes:
    """The bytes of ``relative`` (under ``models/`` of the run) if they hash to ``sha256``."""
    data = _inside_run(run_dir, relative, fail).read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    if digest != sha256:
        raise fail(f"{relative!r} has sha256 {digest[:16]}..., the block says {str(sha256)[:16]}...: "
                   "the run's model file was changed after the run")
    return data


def obj_pieces(data: bytes, fail) -> tuple[np.ndarray, ...]:
    """The vertices of each object (``o``/``g``) of an OBJ file: one convex piece each, as
    pybullet makes one convex hull per object of an OBJ."""
    pieces: list[list[tuple[float, float, float]]] = [[]]
    count = 0
    for line in data.decode("utf-8", errors="replace").splitlines():
        head = line.split(maxsplit=1)[0] if line.strip() else ""
        if head in ("o", "g") and pieces[-1]:
            pieces.append([])
            if len(pieces) > MAX_PIECES:
                raise fail(f"more than {MAX_PIECES} objects in one collision file")
        elif head == "v":
            try:
                v = tuple(float(x) for x in line.split()[1:4])
            except ValueError:
                raise fail(f"an unreadable vertex line {line[:40]!r}") from None
            if len(v) != 3 or not all(math.isfinite(x) and abs(x) < 1e3 for x in v):
                raise fail(f"an unreadable vertex line {line[:40]!r}")
            pieces[-1].append(v)
            count += 1
            if count > MAX_VERTICES:
                raise fail(f"more than {MAX_VERTICES} vertices")
    out = tuple(np.asarray(p, dtype=float) for p in pieces if p)
    if not out or any(len(p) < 4 for p in out):
        raise fail("a collision piece with fewer than 4 vertices (no volume to collide)")
    return out


def _numbers(text: str | None, n: int, default: tuple, fail, what: str) -> tuple[float, ...]:
    if text is None:
        return tuple(float(v) for v in default)
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        raise fail(f"{what}: expected {n} numbers, got {text[:40]!r}") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise fail(f"{what}: expected {n} finite numbers, got {text[:40]!r}")
    return values


def urdf_solids(run_dir: Path, relative: str, sha256: str, files: dict, scale: float,
                fail) -> tuple[Solid, ...]:
    """The collision shapes of the run's copy of a one-link URDF, scaled by ``scale``
    (pybullet's ``globalScaling``), after every file of it hashed as the block says."""
    if not isinstance(files, dict) or not files:
        raise fail("expected 'files': each file of the model and its sha256")
    main = _inside_run(run_dir, relative, fail)
    root = run_dir / MODELS_DIR / str(sha256)[:16]
    try:
        main_rel = str(PurePosixPath(main.relative_to(root.resolve())))
        model = resolve_model(main_rel, root, path=run_dir, key="")
    except (ValueError, InputError) as exc:
        raise fail(f"{relative!r}: {getattr(exc, 'message', exc)}") from None
    held = {f.relative: f.sha256 for f in model.files}
    changed = next((r for r, d in held.items() if files.get(r) != d), None)
    if changed is not None or model.digest != sha256:
        raise fail(f"{changed or relative!r}: its sha256 is not the block's: the run's model file "
                   "was changed after the run")
    link = parse_urdf(model).findall("link")
    if len(link) != 1:
        raise fail(f"{relative!r}: expected one link")
    base = PurePosixPath(main_rel).parent
    solids = []
    for i, collision in enumerate(link[0].findall("collision")):
        what = f"{relative} collision {i + 1}"
        origin = collision.find("origin")
        xyz = _numbers(None if origin is None else origin.get("xyz"), 3, (0, 0, 0), fail, what)
        rpy = _numbers(None if origin is None else origin.get("rpy"), 3, (0, 0, 0), fail, what)
        pos = tuple(scale * v for v in xyz)
        geometry = collision.find("geometry")
        element = None if geometry is None or len(geometry) != 1 else geometry[0]
        if element is None:
            raise fail(f"{what}: expected one shape in <geometry>")
        tag = element.tag
        if tag == "box":
            half = _numbers(element.get("size"), 3, (), fail, f"{what} size")
            solids.append(Solid("box", pos, rpy, tuple(scale * v / 2 for v in half)))
        elif tag == "cylinder":
            r = _numbers(element.get("radius"), 1, (), fail, f"{what} radius")[0]
            length = _numbers(element.get("length"), 1, (), fail, f"{what} length")[0]
            solids.append(Solid("cylinder", pos, rpy, (scale * r, scale * length / 2)))
        elif tag == "sphere":
            r = _numbers(element.get("radius"), 1, (), fail, f"{what} radius")[0]
            solids.append(Solid("sphere", pos, rpy, (scale * r,)))
        elif tag == "mesh":
            name = str(base / element.get("filename", ""))
            mesh_scale = np.asarray(_numbers(element.get("scale"), 3, (1, 1, 1), fail,
                                             f"{what} scale")) * scale
            if not name.lower().endswith(".obj") or name not in held:
                raise fail(f"{what}: the witness reads OBJ meshes of the model only, got {name!r}")
            data = model.source_of(name).read_bytes()
            for piece in obj_pieces(data, lambda m: fail(f"{name}: {m}")):
                solids.append(Solid("mesh", pos, rpy, vertices=piece * mesh_scale))
        else:
            raise fail(f"{what}: unknown shape <{tag}>")
        if any(v <= 0 for v in solids[-1].size):
            raise fail(f"{what}: a size <= 0")
    if not solids:
        raise fail(f"{relative!r} has no collision shapes")
    return tuple(solids)
