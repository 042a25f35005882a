"""Shape categories: a region learned on one object, validated on another of the same shape.

The paper's future work: "a crisp can and a big ketchup bottle will probably have
similar safe regions".  A target-frame region is size-free, so it can be held
against any object of the same shape and symmetry (or, across the mesh boundary, a
mesh object and any other): fresh releases drawn
uniformly inside the learned intersection are simulated with the other object
at its own size categories (its actual size and the robot's smallest and largest
graspable ones), and their success rate is the transfer's, with its Wilson
interval.  Nothing of the run is changed.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from sbaes.errors import InputError
from sbaes.learn.validation import ValidationResult
from sbaes.model.constants import SIZES
from sbaes.sampling.executors import make_executor
from sbaes.labeller import LabelConfig
from sbaes.stages.run import Run
from sbaes.stages.validate import validate

TRANSFER_SEED_OFFSET = 20_000   # validation streams of a transfer never repeat the run's own


@dataclass(frozen=True, slots=True)
class Transfer:
    experiment: str
    learned_on: str
    object: str
    frame: str
    threshold: float
    extents: dict[str, float]                 # the other object's largest extent per size
    by_size: dict[str, ValidationResult]
    pooled: ValidationResult

    @property
    def holds(self) -> bool:
        return all(r.passed for r in self.by_size.values())

    def to_json(self) -> dict:
        return {"experiment": self.experiment, "learned_on": self.learned_on,
                "object": self.object, "frame": self.frame, "threshold": self.threshold,
                "extents": self.extents, "holds": self.holds, "pooled": self.pooled.to_dict(),
                "by_size": {k: r.to_dict() for k, r in self.by_size.items()}}


def _renamed(atoms, old: str, new: str) -> tuple[str, ...]:
    pattern = re.compile(rf"(?<![a-z0-9_]){re.escape(old)}(?![a-z0-9_])")
    return tuple(pattern.sub(new, a) for a in atoms)


def transfer(run: Run, other: str, *, n: int, seed: int = 0,
             workers: int = 1, executor: str = "local", address: str | None = None) -> Transfer:
    """Validate the run's intersection on ``other`` at its three size categories."""
    from sbaes.learn.validation import from_counts

    exp, world = run.experiment, run.world
    if other not in world.objects:
        raise InputError(f"unknown object {other!r}; known: {', '.join(world.objects)}",
                         path=world.source or None, key="objects")
    mine, theirs = world.objects[exp.object], world.objects[other]
    # A mesh has no shape category of its own: whether a region carries over to one (a
    # mug standing like a can) is what the transfer measures.
    meshes = "mesh" in (mine.geometry.shape, theirs.geometry.shape)
    if (mine.geometry.shape, mine.symmetry) != (theirs.geometry.shape, theirs.symmetry) \
            and not meshes:
        raise InputError(f"{other} is a {theirs.geometry.shape} ({theirs.symmetry} symmetry), "
                         f"not of the shape category of {exp.object} "
                         f"({mine.geometry.shape}, {mine.symmetry} symmetry)", key="object")
    document = run.region()
    region = document.all
    if region.is_empty():
        raise InputError("the learned intersection is empty: nothing to transfer",
                         path=run.path("safe_region.json"), key="regions.all")
    end = _renamed(run.end_atoms, exp.object, other)
    config = LabelConfig(simulation=str(Path(exp.source).resolve()), end_atoms=end, object=other,
                         frame=run.frame)
    with make_executor(executor, workers, address) as pool:
        by_size = validate(region, list(SIZES), config, n=n, threshold=document.threshold,
                           seed=seed + TRANSFER_SEED_OFFSET, executor=pool,
                           desc=f"validating on {other}")
    wins = sum(r.successes for r in by_size.values())
    total = sum(r.n for r in by_size.values())
    return Transfer(exp.name, exp.object, other, document.frame.name, document.threshold,
                    {s: g.largest_extent for s, g in world.sizes(other).items()},
                    by_size, from_counts(wins, total, document.threshold))


def transfer_text(t: Transfer) -> str:
    lines = [f"{t.experiment}: the region learned on {t.learned_on} ({t.frame} frame), "
             f"validated on {t.object}"]
    for size, r in t.by_size.items():
        lo, hi = r.wilson95
        lines.append(f"  {size:<6} ({t.extents[size] * 100:.1f} cm): {r.successes}/{r.n} = "
                     f"{r.success_rate:.3f} (Wilson 95% [{lo:.3f}, {hi:.3f}]) "
                     f"{'passed' if r.passed else 'FAILED'}")
    lo, hi = t.pooled.wilson95
    lines.append(f"  all sizes: {t.pooled.success_rate:.3f} [{lo:.3f}, {hi:.3f}]; transfer "
                 + ("holds" if t.holds else f"does NOT hold at threshold {t.threshold:g}"))
    return "\n".join(lines)
