"""The planner-facing model and writers: a learned safe region as ASP facts and PDDL.

``export_release(release, run_dir)`` writes, from one quantised :class:`SafeRelease`,

- ``safe_region.lp``: integer facts for ``sbaes/logic/programs/safe_release.lp``;
- ``pddl/numeric_domain.pddl`` (union of boxes), ``pddl/numeric_box_domain.pddl``
  (largest box only), ``pddl/numeric_problem.pddl``;
- ``pddl/classical_domain.pddl``, ``pddl/classical_problem.pddl``, ``pddl/poses.json``
  and the PDDLStream declaration ``pddl/stream.pddl``.

Formats and use: docs/planning.md.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from sbaes.io.files import write_text
from sbaes.planning.asp import RULES, facts, get_asp, write_asp
from sbaes.planning.model import QuantisedRegion, SafeRelease, inward
from sbaes.planning.pddl import (
    Action,
    Domain,
    PDDLWriter,
    Problem,
    Steps,
    classical_domain,
    named_poses,
    numeric_domain,
    poses_document,
    release_problem,
    stream_declaration,
)


@dataclass(frozen=True, slots=True)
class ExportResult:
    release: SafeRelease
    paths: tuple[Path, ...]

    @property
    def passed(self) -> bool:
        return self.release.passed


def export_release(release: SafeRelease, run_dir: str | Path, *, poses_per_box: int = 1,
                   seed: int = 0) -> ExportResult:
    """Write every planner-facing file of one safe region into ``run_dir``."""
    run_dir = Path(run_dir)
    pddl = run_dir / "pddl"
    name = release.experiment or release.operator.name
    paths = [write_asp([release], run_dir / "safe_region.lp")]
    for form, file in (("union", "numeric_domain.pddl"), ("largest", "numeric_box_domain.pddl")):
        dom = numeric_domain(f"sbaes-{name}-numeric", [release], form=form)
        paths.append(PDDLWriter(dom).write_domain(pddl / file))
    problem = release_problem(release, "numeric", f"sbaes-{name}-numeric")
    paths.append(PDDLWriter(problem=problem).write_problem(pddl / "numeric_problem.pddl"))
    poses = named_poses([release], poses_per_box, seed)
    writer = PDDLWriter(classical_domain(f"sbaes-{name}-classical", [release]),
                        release_problem(release, "classical", f"sbaes-{name}-classical", poses))
    paths.append(writer.write_domain(pddl / "classical_domain.pddl"))
    paths.append(writer.write_problem(pddl / "classical_problem.pddl"))
    paths.append(write_text(pddl / "stream.pddl", stream_declaration([release])))
    paths.append(write_text(pddl / "poses.json",
                            json.dumps(poses_document(poses), indent=2) + "\n"))
    return ExportResult(release, tuple(paths))


__all__ = ["Action", "Domain", "ExportResult", "PDDLWriter", "Problem", "QuantisedRegion", "RULES",
           "SafeRelease", "Steps", "classical_domain", "export_release",
           "facts", "get_asp", "inward", "named_poses",
           "numeric_domain", "poses_document", "release_problem", "stream_declaration",
           "write_asp"]
