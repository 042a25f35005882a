"""A rigid object given by a mesh: what every part of sbaes needs of it, at unit scale.

The body frame of a mesh object is the model file's own frame (its reference
orientation) moved to the centre of mass, so that a pose of the object is the
pose of its centre of mass, as for the primitives.  ``MeshShape`` holds the model
at the file's scale (the scale 1 of :class:`MeshGeometry`): the convex hull's
vertices (the lowest point for any orientation, the extents and the farthest
point come from them), the volume, the centre of mass in the file's frame and
the inertia per unit density; the convex pieces the simulator collides are in
``collision_file`` (one OBJ object per piece, in the file's frame).  Loading and
checking the files is ``sbaes.io.mesh``'s; this module is pure numpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sbaes.model.world import Geometry

_BLOCK = 4096     # orientations per block of the lowest-point product (bounded memory)


@dataclass(frozen=True, slots=True)
class MeshShape:
    """A mesh model at the file's scale (SI: the file's units times its scale are metres)."""

    digest: str                     # the model's content (sbaes.io.model_files)
    collision: str                  # how the collision pieces were made (formats.md)
    collision_sha256: str           # content of the collision OBJ the simulator loads
    pieces: int                     # convex pieces of it
    volume: float                   # m^3
    centre_of_mass: tuple[float, float, float]   # in the file's frame, m
    inertia: tuple[tuple[float, ...], ...]       # about the centre of mass, per unit density
    mass_from: str                  # "mesh": the collision mesh; "hull": the convex pieces
    model: dict = field(default=None, compare=False)   # the files, their hashes, run path
    # Where things are on this machine and the hull's points: not what the model is.
    collision_file: str = field(default="", compare=False, metadata={"plain": False})
    hull: np.ndarray = field(default=None, compare=False, repr=False,
                             metadata={"plain": False})   # (m, 3), relative to the centre
    source: object = field(default=None, compare=False, repr=False,
                           metadata={"plain": False})     # the sbaes.io.model_files.Model

    @property
    def collision_run_path(self) -> str:
        """Where a run keeps the collision OBJ, relative to the run directory."""
        return f"models/{self.collision_sha256[:16]}/collision.obj"

    @property
    def half_extents(self) -> tuple[float, float, float]:
        """Half the sides of the hull's axis-aligned box in the body frame."""
        span = self.hull.max(axis=0) - self.hull.min(axis=0)
        return tuple(float(v) / 2 for v in span)

    @property
    def farthest(self) -> float:
        """Distance from the centre of mass to the farthest point of the hull."""
        return float(np.sqrt((self.hull ** 2).sum(axis=1).max()))

    def lowest(self, rows: np.ndarray) -> np.ndarray:
        """Height of the centre above the lowest point of the hull, per world-z row of a
        rotation (``rows`` (..., 3)): h = -min_v (row . v), exact for a convex hull."""
        rows = np.asarray(rows, dtype=np.float64)
        flat = rows.reshape(-1, 3)
        out = np.empty(len(flat))
        for start in range(0, len(flat), _BLOCK):
            out[start:start + _BLOCK] = -(flat[start:start + _BLOCK] @ self.hull.T).min(axis=1)
        return out.reshape(rows.shape[:-1])


@dataclass(frozen=True, slots=True)
class MeshGeometry(Geometry):
    """A mesh object at one size: the model scaled uniformly by ``scale``."""

    mesh: MeshShape = None
    scale: float = 1.0

    @classmethod
    def of(cls, mesh: MeshShape, scale: float) -> "MeshGeometry":
        return cls("mesh", tuple(h * scale for h in mesh.half_extents), mesh, float(scale))

    @property
    def half_diagonal(self) -> float:
        return self.mesh.farthest * self.scale

    @property
    def volume(self) -> float:
        return self.mesh.volume * self.scale ** 3

    @property
    def rest_height(self) -> float:
        return float(self.mesh.lowest(np.array([0.0, 0.0, 1.0]))) * self.scale

    def inertia_diagonal(self, density: float) -> tuple[float, float, float]:
        """The moments about the body axes at this size (products of inertia are left out:
        Bullet takes a diagonal in the body frame; ``sbaes.io.mesh`` bounds them)."""
        return tuple(density * self.mesh.inertia[i][i] * self.scale ** 5 for i in range(3))

    def scaled(self, factor: float) -> "MeshGeometry":
        return MeshGeometry.of(self.mesh, self.scale * factor)

    def centre_height(self, rows: np.ndarray) -> np.ndarray:
        return self.mesh.lowest(rows) * self.scale


def products_share(inertia) -> float:
    """The largest product of inertia as a share of the largest moment."""
    a = np.asarray(inertia, dtype=np.float64)
    off = np.abs(a - np.diag(np.diag(a))).max()
    return float(off / max(np.diag(a).max(), math.ulp(1.0)))
