"""``sbaes validate --engine mujoco``: a learned region judged by a second physics engine.

Fresh releases are drawn inside the region (its own boxes, ``Region.sample``, from the
stream ``(WITNESS_STREAM, k)``, ``k`` the size's position) at every size the document's
scene block holds, simulated in MuJoCo from the block alone (``sbaes.witness``) and
labelled by the block's own success rule.  Per size: the witness's success rate and
Wilson bound against the region's threshold.  A region that passed its validation in
Bullet but fails in the witness is *engine-fragile*: its safety may be an artefact of
one engine.  The verdict goes to ``witness.json`` and a section of ``report.md``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sbaes.io.files import write_json, write_text
from sbaes.io.safe_region import SafeRegionDocument, load_safe_region
from sbaes.learn.validation import ValidationResult, from_counts
from sbaes.model.constants import PARAMETERS
from sbaes.model.streams import WITNESS_STREAM
from sbaes.sampling.executors import LocalExecutor
from sbaes.witness.block import read_scene
from sbaes.witness.mapping import Options

FORMAT = "sbaes.witness/1"
ENGINES = ("mujoco",)
CHUNK = 100                  # releases per job: an engine costs a fraction of a second to build
SECTION = "## Witness:"      # report.md's witness section starts with this (replaced on rerun)


@dataclass(frozen=True, slots=True)
class _Job:
    block: dict
    size: str
    states: np.ndarray
    options: Options
    start: int = 0
    path: Path | None = None      # the safe_region.json: its run directory holds the models


def _simulate(job: _Job) -> np.ndarray:
    from sbaes.witness.engine import WitnessEngine
    engine = WitnessEngine(read_scene(job.block, job.path), job.size, job.options)
    return engine.run(job.states).labels


@dataclass(frozen=True, slots=True)
class WitnessResult:
    """The witness's verdict on one region of a document."""

    document: SafeRegionDocument
    region: str
    engine: str
    seed: int
    by_size: dict[str, ValidationResult]
    bullet: dict[str, bool | None]            # Bullet's verdict per size (None: not validated)
    bullet_passed: bool
    path: Path | None = None
    report_path: Path | None = None
    notes: tuple[str, ...] = ()
    options_json: dict = field(default_factory=dict)     # the mapping's knobs (Options)

    @property
    def passed(self) -> bool:
        return bool(self.by_size) and all(r.passed for r in self.by_size.values())

    @property
    def fragile_sizes(self) -> list[str]:
        """The sizes failing in the witness that did not fail in Bullet."""
        return [s for s, r in self.by_size.items() if self.bullet.get(s) is not False
                and not r.passed]

    @property
    def verdict(self) -> str:
        """``confirmed``, ``engine-fragile`` (passed in Bullet, fails in the witness) or
        ``failed`` (it did not pass in Bullet either)."""
        if not self.bullet_passed:
            return "failed"
        return "confirmed" if self.passed else "engine-fragile"

    @property
    def exit_code(self) -> int:
        return 0 if self.verdict == "confirmed" else 1

    def to_json(self) -> dict[str, Any]:
        return {"format": FORMAT, "engine": self.engine, "region": self.region, "seed": self.seed,
                "stream": WITNESS_STREAM, "verdict": self.verdict,
                "region_digest": _digest(self.document.path),
                "options": self.options_json, "notes": list(self.notes),
                "by_size": {s: {**r.to_dict(), "bullet_passed": self.bullet.get(s)}
                            for s, r in self.by_size.items()}}


def _digest(path: Path | None) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path is not None else None


def _bullet_verdicts(doc: SafeRegionDocument, region: str, sizes) -> dict[str, bool | None]:
    by_size = doc.validation.get(region, {}).get("by_size", {})
    if region != "all" and not by_size and region in doc.validation:
        return {region: bool(doc.validation[region].get("passed"))}
    return {s: (None if s not in by_size else bool(by_size[s].get("passed"))) for s in sizes}


def witness_validate(path: str | Path, *, engine: str = "mujoco", samples: int = 400,
                     seed: int = 0, region: str = "all", options: Options = Options(),
                     workers: int = 1, write: bool = True) -> WitnessResult:
    """Judge region ``region`` of the ``safe_region.json`` at ``path`` (a file or a run
    directory) with ``samples`` fresh releases per size in the witness engine."""
    path = Path(path)
    if path.is_dir():
        path = path / "safe_region.json"
    doc = load_safe_region(path)
    spec = read_scene(doc.scene, path)
    target = doc.regions[region]
    sizes = spec.sizes if region == "all" else (region,)
    notes = []
    if spec.perturbed:
        notes.append("the run drew an uncertainty model; the witness simulates the nominal world")
    jobs = []
    for k, size in enumerate(sizes):
        if target.is_empty():
            continue
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(WITNESS_STREAM, k)))
        states = target.sample(samples, rng, PARAMETERS)
        for start in range(0, samples, CHUNK):
            jobs.append(_Job(dict(doc.scene), size, states[start:start + CHUNK], options, start,
                             path))
    won = dict.fromkeys(sizes, 0)
    with LocalExecutor(workers) as executor:
        for job, labels in executor.map_unordered(_simulate, jobs):
            won[job.size] += int(np.sum(labels == 1))
    n = 0 if target.is_empty() else samples
    by_size = {s: from_counts(won[s], n, doc.threshold) for s in sizes}
    bullet = _bullet_verdicts(doc, region, sizes)
    result = WitnessResult(doc, region, engine, seed, by_size, bullet,
                           bool(doc.validation.get(region, {}).get("passed")),
                           notes=tuple(notes), options_json=options.identity())
    if not write:
        return result
    out = write_json(path.parent / "witness.json", result.to_json())
    report = path.parent / "report.md"
    report_path = None
    if report.exists():
        report_path = write_text(report, with_section(report.read_text(encoding="utf-8"),
                                                      section(result)))
    return dataclasses.replace(result, path=out, report_path=report_path)


def section(result: WitnessResult) -> str:
    """report.md's witness section."""
    verdict = {"confirmed": "**Witness: CONFIRMED**: the region also holds in MuJoCo at every size.",
               "engine-fragile": f"**Witness: ENGINE-FRAGILE**: the region passed in Bullet but "
                                 f"fails in MuJoCo at {', '.join(result.fragile_sizes) or 'some size'}"
                                 f"; its safety may be an artefact of one engine.",
               "failed": "**Witness**: the region failed its own validation in Bullet already."}
    lines = [f"{SECTION} {result.engine} (region `{result.region}`)", "",
             verdict[result.verdict], "",
             f"Fresh releases drawn inside the region (seed {result.seed}), simulated in "
             f"{result.engine} from the scene block alone and labelled by its success rule "
             "(docs/witness.md). The rate is an average over the region's boxes at each size, "
             "as Bullet's validation is.", "",
             "| size | n | witness success | Wilson 95% | threshold | witness | Bullet |",
             "|---|---|---|---|---|---|---|"]
    for size, r in result.by_size.items():
        b = result.bullet.get(size)
        rate = "n/a" if r.n == 0 else f"{r.success_rate:.3f}"
        lines.append(f"| {size} | {r.n} | {rate} | [{r.wilson95[0]:.3f}, {r.wilson95[1]:.3f}] "
                     f"| {r.threshold} | {'passed' if r.passed else 'FAILED'} | "
                     f"{'n/a' if b is None else 'passed' if b else 'FAILED'} |")
    lines += ["", *(f"Note: {note}." for note in result.notes)]
    return "\n".join(lines).rstrip() + "\n"


def with_section(text: str, new: str) -> str:
    """``text`` with its witness section (if any) replaced by ``new``, at the end."""
    kept = re.split(rf"(?m)^{re.escape(SECTION)}", text, maxsplit=1)[0].rstrip()
    return f"{kept}\n\n{new}"
