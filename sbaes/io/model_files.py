"""User model files (URDF, OBJ, STL): where they may come from, what they are, where runs keep them.

The one owner of every model file sbaes reads.  A ``file:`` (or ``urdf:``) value of a
domain YAML names one of:

* a path relative to the domain folder: it must stay inside the folder (no ``..``
  escape, no symlink leaving it), be a regular file (no FIFO, device, directory) and
  at most :data:`MAX_MODEL_BYTES`;
* ``pybullet_data:<relative path>``: a model that ships with pybullet, inside
  ``pybullet_data.getDataPath()``, checked the same way.

Anything else (an absolute path, a URL, another scheme) is refused.  A URDF's own
mesh references (``<mesh filename=...>`` of its visual and collision elements) are
resolved relative to the URDF, checked the same way against the same root, and
belong to the model.  URDFs are parsed with the standard library's XML parser after
refusing any DOCTYPE or entity declaration, and only once they are known to be small.

API (three calls, every failure an :class:`~sbaes.errors.InputError` naming the
YAML file and key):

``resolve_model(value, domain_dir, path=yaml, key=key) -> Model``
    checks the file and, for a URDF, its mesh references; hashes every file.
``parse_urdf(model) -> xml.etree.ElementTree.Element``
    the URDF's root element (the checks of ``resolve_model`` already passed).
``copy_model(model, run_dir) -> str``
    copies every file of the model into ``run_dir/models/<digest[:16]>/`` keeping the
    layout relative to the model's root (so a URDF's mesh references still resolve),
    atomically, refusing links that leave the run; returns the run-relative path of
    the main file (what the scene block of safe_region.json records beside the digest).

``Model.digest`` is the model's content identity: the sha256 over the sorted
(relative path, sha256 of its bytes) of every file.  Configuration hashes take it,
so a changed mesh is a new configuration.
"""
from __future__ import annotations

import hashlib
import os
import stat
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from sbaes.errors import InputError
from sbaes.io.files import atomic_write

MAX_MODEL_BYTES = 50 * 2 ** 20          # a bigger mesh is a scan, not a collision model
PYBULLET_DATA = "pybullet_data:"
MODEL_SUFFIXES = (".urdf", ".obj", ".stl")
MESH_SUFFIXES = (".obj", ".stl", ".dae")  # what a URDF's <mesh> may name (.dae: visual only)
MODELS_DIR = "models"


@dataclass(frozen=True, slots=True)
class ModelFile:
    """One file of a model: its path relative to the model's root, where it is, its hash."""

    relative: str          # posix path inside the root (domain folder or pybullet_data)
    source: Path           # the checked absolute path
    sha256: str
    size: int


@dataclass(frozen=True, slots=True)
class Model:
    """A model as the domain names it: the main file first, then the files it references."""

    value: str                      # the ``file:`` value as written
    root: Path                      # the folder every file lies in
    files: tuple[ModelFile, ...]    # main file first, then references in document order
    digest: str

    @property
    def main(self) -> ModelFile:
        return self.files[0]

    @property
    def kind(self) -> str:
        """``urdf``, ``obj`` or ``stl``."""
        return PurePosixPath(self.main.relative).suffix.lower().lstrip(".")

    def source_of(self, relative: str) -> Path:
        """The checked absolute path of one of the model's files."""
        for f in self.files:
            if f.relative == relative:
                return f.source
        raise KeyError(relative)

    def run_path(self) -> str:
        """Where :func:`copy_model` puts the main file, relative to the run directory."""
        return f"{MODELS_DIR}/{self.digest[:16]}/{self.main.relative}"

    def to_dict(self) -> dict:
        """The model's identity for a scene block or a configuration hash."""
        return {"file": self.run_path(), "sha256": self.digest, "source": self.value,
                "files": {f.relative: f.sha256 for f in self.files}}


def resolve_model(value: object, domain_dir: str | Path, *, path: str | Path,
                  key: str) -> Model:
    """Check the model file ``value`` (and, for a URDF, its mesh references) and hash it."""
    def fail(message: str) -> InputError:
        return InputError(message, path=path, key=key)

    if not isinstance(value, str) or not value.strip():
        raise fail(f"expected a file path inside the domain folder or "
                   f"'{PYBULLET_DATA}<path>', got {value!r}")
    if value.startswith(PYBULLET_DATA):
        import pybullet_data
        root, relative = Path(pybullet_data.getDataPath()), value[len(PYBULLET_DATA):]
    else:
        if "://" in value or ":" in value.split("/")[0]:
            raise fail(f"{value!r}: only paths inside the domain folder or "
                       f"'{PYBULLET_DATA}<path>' are accepted, not URLs or other schemes")
        root, relative = Path(domain_dir), value
    main = _checked(root, relative, fail)
    if PurePosixPath(main.relative).suffix.lower() not in MODEL_SUFFIXES:
        raise fail(f"{value!r}: a model file is a URDF, OBJ or STL "
                   f"({', '.join(MODEL_SUFFIXES)})")
    files = [main]
    if main.relative.lower().endswith(".urdf"):
        base = PurePosixPath(main.relative).parent
        for ref in _mesh_references(_parse(main, fail), fail):
            file = _checked(root, str(base / ref), fail, what=f"mesh {ref!r} of {value!r}")
            if file.relative not in {f.relative for f in files}:
                files.append(file)
    digest = hashlib.sha256("".join(f"{f.relative}\0{f.sha256}\n" for f in
                                    sorted(files, key=lambda f: f.relative)).encode()).hexdigest()
    return Model(value, root, tuple(files), digest)


def parse_urdf(model: Model) -> ElementTree.Element:
    """The root element of the model's URDF (already checked by :func:`resolve_model`)."""
    return _parse(model.main, lambda m: InputError(m, path=model.main.source))


def copy_model(model: Model, run_dir: str | Path) -> str:
    """Copy every file of ``model`` into the run; the run-relative path of the main file.

    A file already there with the right content is left alone; one with other bytes is
    replaced (atomically).  A link inside ``models/`` that leaves the run is refused."""
    run_dir = Path(run_dir)
    root = os.path.realpath(run_dir)
    folder = run_dir / MODELS_DIR / model.digest[:16]
    for f in model.files:
        target = folder / f.relative
        real = os.path.realpath(target)
        if os.path.commonpath([root, real]) != root:
            raise InputError(f"{target} leads outside the run directory {run_dir}; remove the "
                             "link", path=target)
        data = _read(f.source, f.size, lambda m: InputError(m, path=f.source))
        if hashlib.sha256(data).hexdigest() != f.sha256:
            raise InputError("changed while sbaes was using it; run again", path=f.source)
        if target.is_file() and not target.is_symlink() and \
                hashlib.sha256(target.read_bytes()).hexdigest() == f.sha256:
            continue
        atomic_write(target, data)
    return model.run_path()


# -- checks ---------------------------------------------------------------------------
def _checked(root: Path, relative: str, fail, *, what: str | None = None) -> ModelFile:
    what = what or repr(relative)
    pure = PurePosixPath(relative.replace("\\", "/"))
    if pure.is_absolute() or relative.startswith("~") or (len(relative) > 1 and relative[1] == ":"):
        raise fail(f"{what}: an absolute path; give a path relative to the domain folder")
    parts = [p for p in pure.parts if p not in ("", ".")]
    if not parts or ".." in parts:
        raise fail(f"{what}: the path must stay inside its folder {root} (no '..')")
    real_root = os.path.realpath(root)
    full = os.path.join(real_root, *parts)
    real = os.path.realpath(full)
    if os.path.commonpath([real_root, real]) != real_root:
        raise fail(f"{what}: a link leading outside its folder {root}")
    try:
        info = os.stat(real)
    except OSError as exc:
        raise fail(f"{what}: cannot read ({exc.strerror or exc})") from None
    if not stat.S_ISREG(info.st_mode):
        raise fail(f"{what}: not a regular file")
    if info.st_size > MAX_MODEL_BYTES:
        raise fail(f"{what}: {info.st_size / 2 ** 20:.0f} MB, more than the "
                   f"{MAX_MODEL_BYTES / 2 ** 20:.0f} MB a model file may have; simplify the mesh")
    if info.st_size == 0:
        raise fail(f"{what}: an empty file")
    data = _read(Path(real), info.st_size, fail)
    return ModelFile("/".join(PurePosixPath(os.path.relpath(real, real_root)).parts),
                     Path(real), hashlib.sha256(data).hexdigest(), len(data))


def _read(path: Path, size: int, fail) -> bytes:
    try:
        # O_NONBLOCK: a FIFO swapped in after the check must not hang the read.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise fail(f"{path.name}: not a regular file")
            data = fh.read(MAX_MODEL_BYTES + 1)
    except OSError as exc:
        raise fail(f"{path.name}: cannot read ({exc.strerror or exc})") from None
    if len(data) > MAX_MODEL_BYTES or len(data) != size:
        raise fail(f"{path.name}: changed while being read")
    return data


def _parse(file: ModelFile, fail) -> ElementTree.Element:
    data = _read(file.source, file.size, fail)
    head = data.lower()
    if b"<!doctype" in head or b"<!entity" in head:
        raise fail(f"{file.relative}: a URDF with a DOCTYPE or entity declaration is refused")
    try:
        root = ElementTree.fromstring(data)
    except ElementTree.ParseError as exc:
        raise fail(f"{file.relative}: not well-formed XML ({exc})") from None
    if root.tag != "robot":
        raise fail(f"{file.relative}: not a URDF (the root element is <{root.tag}>, not <robot>)")
    return root


def _mesh_references(root: ElementTree.Element, fail) -> list[str]:
    refs = []
    for mesh in root.iter("mesh"):
        name = mesh.get("filename")
        if not name:
            raise fail("a <mesh> without a filename")
        if "://" in name or name.startswith("package:"):
            raise fail(f"mesh {name!r}: only paths relative to the URDF are accepted")
        if PurePosixPath(name).suffix.lower() not in MESH_SUFFIXES:
            raise fail(f"mesh {name!r}: a mesh file is one of {', '.join(MESH_SUFFIXES)}")
        refs.append(name)
    return refs
