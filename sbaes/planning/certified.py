"""The learned safe region for planners written in Python (PDDLStream, unified-planning, an executive).

    from sbaes.planning.certified import CertifiedRegion
    region = CertifiedRegion.load("runs/die_on_table/safe_region.json")
    region.contains(pose, 0.01)          # pose: world x y z roll pitch yaw of the centre; size: m
    region.lower_bound(pose, 0.01)       # the region's validated average, lower bound (0 outside)
    region.draw(0.01, 5, seed=1)         # five certified releases (world poses) for that size

A size is the object's largest extent in metres (or a category name: small,
middle, large).  The region ``all`` of the document holds for every graspable
size between small and large, so a size outside that range is never contained.

The lower bound is what validation measured, not a pointwise model: the 95 %
Wilson lower bound of fresh releases simulated inside the region (under the
document's uncertainty model, if it has one).  At a category size it is that
category's own validation of the intersection; between categories, the
smallest over the categories and held-out sizes validated.

Poses are in the world frame.  A document whose releasing states are in the
target's frame (its checked ``frame``, which ``scene.release.frame`` must repeat) is
converted with ``sbaes.model.frame`` at the object's size; in the world frame
parameters and world poses coincide.
"""
from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.io.safe_region import SafeRegionDocument, load_safe_region
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.model.frame import Frame
from sbaes.model.mesh import MeshGeometry, MeshShape
from sbaes.model.uncertainty import Uncertainty
from sbaes.model.world import Geometry

_SIZE_TOLERANCE = 1e-9   # m: a size given as the category's extent rounds to it
MAX_DRAW = 1_000_000     # poses per draw(); releases() yields one at a time without end


def _pose_array(pose: Any) -> np.ndarray:
    """One pose (mapping or 6 numbers) or many ((n, 6)) as an (n, 6) float array."""
    if isinstance(pose, Mapping):
        missing = [p for p in PARAMETERS if p not in pose]
        if missing:
            raise SbaesValueError(f"a pose needs {list(PARAMETERS)}; missing {missing}")
        pose = [pose[p] for p in PARAMETERS]
    try:
        arr = np.asarray(pose, dtype=np.float64)
    except (TypeError, ValueError):
        raise SbaesValueError(f"a pose is six numbers x y z roll pitch yaw; got {pose!r}") from None
    arr = arr.reshape(1, -1) if arr.ndim == 1 else arr
    if arr.ndim != 2 or arr.shape[1] != len(PARAMETERS) or not np.isfinite(arr).all():
        raise SbaesValueError(f"a pose is six finite numbers x y z roll pitch yaw; got shape {arr.shape}")
    return arr


class CertifiedRegion:
    """A loaded safe_region.json, asked in world poses and concrete object sizes."""

    def __init__(self, document: SafeRegionDocument) -> None:
        self.document = document
        self.threshold = float(document.threshold)
        self.experiment, self.operator = document.experiment, document.operator
        self.object, self.target = document.object, document.target
        scene = document.scene or {}
        block = scene.get("uncertainty")
        self.uncertainty = Uncertainty.from_dict(block) if block else None
        self._middle = self._geometry(scene.get("object", {}), "middle")
        self.extents = {s: self._geometry(scene.get("object", {}), s).largest_extent
                        for s in SIZES}
        self._frame = self._frame_of(document)
        self._bounds = self._validation_bounds(document.validation)

    @classmethod
    def load(cls, path: str | Path) -> "CertifiedRegion":
        """Read and check a safe_region.json (a bad file: ``InputError`` naming file and key)."""
        return cls(load_safe_region(path))

    # -- the questions a planner asks ---------------------------------------------------
    @property
    def passed(self) -> bool:
        """Whether the document's validation reached the threshold."""
        return self.document.passed

    def size_of(self, size: float | str) -> float:
        """A size as the largest extent in metres (a category name is looked up)."""
        if isinstance(size, str):
            if size not in self.extents:
                raise SbaesValueError(f"a size is a largest extent in m or one of "
                                      f"{list(SIZES)}; got {size!r}")
            return self.extents[size]
        if isinstance(size, bool) or not isinstance(size, (int, float, np.floating)) \
                or not np.isfinite(size) or size <= 0:
            raise SbaesValueError(f"a size is a positive largest extent in m; got {size!r}")
        return float(size)

    def graspable(self, size: float | str) -> bool:
        """Whether the region speaks for an object of this size at all."""
        s = self.size_of(size)
        return self.extents["small"] - _SIZE_TOLERANCE <= s <= self.extents["large"] + _SIZE_TOLERANCE

    def contains(self, world_pose: Any, size: float | str) -> bool | np.ndarray:
        """Whether releasing the object of ``size`` at ``world_pose`` is certified safe.

        One pose gives a bool, an (n, 6) array an array of bools."""
        poses = _pose_array(world_pose)
        if not self.graspable(size):
            inside = np.zeros(len(poses), dtype=bool)
        else:
            params = self.to_parameters(poses, size)
            inside = self.document.all.contains(params, PARAMETERS) & self._within_limits(params)
        return bool(inside[0]) if np.ndim(world_pose) == 1 or isinstance(world_pose, Mapping) \
            else inside

    def lower_bound(self, world_pose: Any, size: float | str) -> float | np.ndarray:
        """The validated lower bound of the region's *average* success (0 outside the region):
        the same for every pose inside it, no rate at this pose (a box passes on average
        while a strip along its faces may fail more often; ``sbaes diagnose`` tells the
        run's own labels near one pose)."""
        inside = np.atleast_1d(self.contains(world_pose, size))
        bound = np.where(inside, self._bound_for(size) if self.graspable(size) else 0.0, 0.0)
        return float(bound[0]) if inside.shape == (1,) and (
            np.ndim(world_pose) == 1 or isinstance(world_pose, Mapping)) else bound

    def draw(self, size: float | str, n: int, seed: int | np.random.Generator = 0) -> np.ndarray:
        """``n`` certified releases (world poses, (n, 6)) for the object of ``size``,
        uniform in the region."""
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) \
                or not 0 <= n <= MAX_DRAW:
            raise SbaesValueError(f"n is a number of poses, an integer in [0, {MAX_DRAW:,}]; "
                                  f"got {n!r}")
        if not self.graspable(size):
            raise SbaesValueError(f"size {self.size_of(size):g} m is outside the graspable range "
                                  f"[{self.extents['small']:g}, {self.extents['large']:g}] m "
                                  f"the region was learned for")
        if self.document.all.is_empty():
            raise SbaesValueError("the safe region is empty: there is no certified release")
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        params = self.document.all.sample(int(n), rng, PARAMETERS)
        return self.to_world(params, size)

    def releases(self, size: float | str, seed: int = 0) -> Iterator[dict[str, float]]:
        """Certified releases for ``size``, one at a time, without end (seeded)."""
        rng = np.random.default_rng(seed)
        while True:
            yield dict(zip(PARAMETERS, (float(v) for v in self.draw(size, 1, rng)[0])))

    # -- PDDLStream's calling conventions ----------------------------------------------
    def stream_generator(self, size: float | str, seed: int = 0):
        """``sample-safe-release``: ``gen(o, s)`` yields lists of output tuples ``[(pose,)]``,
        as PDDLStream's ``from_gen_fn`` expects (stream.pddl: inputs ?o ?s, output ?p)."""
        def gen(obj: Any, target: Any) -> Iterator[list[tuple[tuple[float, ...]]]]:
            self._check_binding(obj, target)
            for pose in self.releases(size, seed):
                yield [(tuple(pose[p] for p in PARAMETERS),)]
        return gen

    def stream_test(self, size: float | str):
        """``test-safe-release``: ``test(o, s, p) -> bool`` (``from_test``); its
        ``p_success`` is the certified lower bound, as PDDLStream's ``StreamInfo`` takes it."""
        def test(obj: Any, target: Any, pose: Any) -> bool:
            self._check_binding(obj, target)
            return bool(self.contains(pose, size))
        test.p_success = float(self._bound_for(size)) if self.graspable(size) else 0.0
        return test

    # -- internals -------------------------------------------------------------------------
    def to_parameters(self, world_poses: np.ndarray, size: float | str) -> np.ndarray:
        """World poses -> the document's releasing-state parameters (the frame's seam)."""
        poses = _pose_array(world_poses)
        return poses if self._frame is None else self._frame.from_world(poses, self._geometry_at(size))

    def to_world(self, params: np.ndarray, size: float | str) -> np.ndarray:
        params = _pose_array(params)
        return params if self._frame is None else self._frame.to_world(params, self._geometry_at(size))

    def _within_limits(self, params: np.ndarray) -> np.ndarray:
        ok = np.ones(len(params), dtype=bool)
        for j, p in enumerate(PARAMETERS):
            lo, hi = self.document.limits[p]
            ok &= (params[:, j] >= lo) & (params[:, j] <= hi)
        return ok

    def _check_binding(self, obj: Any, target: Any) -> None:
        if str(obj) != self.object or str(target) != self.target:
            raise SbaesValueError(f"this region certifies releases of {self.object} onto or into "
                                  f"{self.target}; asked for {obj} and {target}")

    def _bound_for(self, size: float | str) -> float:
        s = self.size_of(size)
        for name, extent in self.extents.items():
            if abs(s - extent) <= _SIZE_TOLERANCE and name in self._bounds["by_size"]:
                return self._bounds["by_size"][name]
        return self._bounds["min"]

    def _geometry_at(self, size: float | str) -> Geometry:
        return self._middle.scaled(self.size_of(size) / self._middle.largest_extent)

    @staticmethod
    def _geometry(block: Mapping[str, Any], size: str) -> Geometry:
        try:
            g = block["sizes"][size]
            if block.get("shape") == "mesh":
                return MeshGeometry.of(_mesh_shape(block["model"]), float(g["scale"]))
            if "half_extents" in g:
                return Geometry("box", tuple(float(v) for v in g["half_extents"]))
            r = float(g["radius"])
            return Geometry("cylinder", (r, r, float(g["length"]) / 2))
        except (KeyError, TypeError, ValueError):
            raise SbaesValueError(f"safe_region.json: scene.object.sizes.{size} must give "
                                  f"half_extents, radius and length, or (a mesh) scale and "
                                  f"the model's hull") from None

    @staticmethod
    def _frame_of(document: SafeRegionDocument) -> Frame | None:
        # The document's checked frame (load_safe_region refuses a scene that says another);
        # format /1 documents speak world poses.
        return None if document.frame.is_world else document.frame

    @staticmethod
    def _validation_bounds(validation: Mapping[str, Any]) -> dict[str, Any]:
        entry = (validation or {}).get("all") or {}
        by_size = {}
        for name, v in (entry.get("by_size") or {}).items():
            if isinstance(v, Mapping) and v.get("wilson95") and v.get("n"):
                by_size[name] = float(v["wilson95"][0])
        pooled = entry.get("wilson95")
        floor = min(by_size.values()) if by_size else (float(pooled[0]) if pooled and
                                                       entry.get("n") else 0.0)
        return {"by_size": {k: v for k, v in by_size.items() if k in SIZES},
                "min": floor}


__all__ = ["CertifiedRegion"]


def _mesh_shape(model: Mapping[str, Any]) -> MeshShape:
    """The mesh of a scene block's object: what the frame needs (its hull) and its identity."""
    hull = np.asarray(model["hull"], dtype=np.float64)
    if hull.ndim != 2 or hull.shape[1] != 3 or len(hull) < 4 or not np.all(np.isfinite(hull)):
        raise ValueError("the hull must be a list of at least four points")
    collision = model["collision"]
    return MeshShape(digest=str(model["sha256"]), collision=str(collision["made"]),
                     collision_sha256=str(collision["sha256"]), pieces=int(collision["pieces"]),
                     volume=float(model["volume"]),
                     centre_of_mass=tuple(float(v) for v in model["centre_of_mass_in_file"]),
                     inertia=tuple(tuple(float(v) for v in r) for r in model["inertia_per_density"]),
                     mass_from=str(model["mass_from"]), model=dict(model), hull=hull)
