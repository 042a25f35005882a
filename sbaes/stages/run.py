"""A run: one experiment's run directory, and what the steps derive from it.

Every verb opens one :class:`Run` and hands it to one stage.  The run owns the
directory's identity check (``run.json``: a directory made for another
experiment or configuration is refused) and works out, once, what every step
needs: the target's frame, the example's description, the limits, the
postcondition and the sample store.  No stage derives them again.
"""
from __future__ import annotations

import json
import os
from functools import cached_property
from pathlib import Path

from sbaes.errors import InputError, StoreError
from sbaes.io.experiments import load_setup
from sbaes.io.files import write_json
from sbaes.io.safe_region import SafeRegionDocument, load_safe_region
from sbaes.logic.limits import LIMITS_PROGRAM, Limits, limits_and_caps, reach_caps
from sbaes.logic.postconditions import Postcondition, required_end_atoms
from sbaes.model.constants import PARAMETERS, SIZES
from sbaes.model.frame import Frame, frame_of
from sbaes.model.setup import Setup
from sbaes.sampling.store import SampleStore
from sbaes.stages.describe import (Description, describe, read_description, refuse_failed_example,
                                   write_description)
from sbaes.stages.identity import RUN_FILE, claim_run
from sbaes.stages.models import keep_models
from sbaes.io.stamps import Stamps, file_digest, inputs_of

DESCRIPTION = "description.lp"
LIMITS = "limits.json"
REGION = "safe_region.json"


def default_directory(setup: Setup) -> Path:
    """Where a run lives unless ``--run DIR`` says otherwise: ``runs/<experiment>/``."""
    return Path("runs") / setup.experiment.name


class Run:
    """One experiment's run directory and what its steps derive from it.

    ``writable=False`` opens a run for reading only (``predict``, ``diagnose``):
    nothing is recorded or written into it, what is missing is derived in memory, and
    a run made in another configuration of the experiment is accepted: holding
    today's world against the region learned in yesterday's is what a diagnosis is for."""

    def __init__(self, setup: Setup, directory: str | Path | None = None, *,
                 writable: bool = True, create: bool = True) -> None:
        self.setup = setup
        self.dir = Path(directory) if directory else default_directory(setup)
        self.writable = writable
        self._caps: list[tuple[str, str, str]] | None = None     # the reach caps, once solved
        if writable:
            refuse_links_leaving(self.dir)
        # ``create=False``: a step that only consumes what an earlier one made (export,
        # plot, transfer) records no identity, so a mistyped --run leaves nothing behind.
        claim_run(setup, self.dir, create=writable and create, same_configuration=writable)
        if writable and create:
            keep_models(setup, self.dir)

    @classmethod
    def open(cls, simulation: str | Path, directory: str | Path | None = None, *,
             writable: bool = True, create: bool = True) -> Run:
        """The run of a simulation file (or an experiment's name) in ``directory``."""
        return cls(load_setup(simulation), directory, writable=writable, create=create)

    def __repr__(self) -> str:
        return f"Run({self.name!r}, {str(self.dir)!r})"

    @property
    def name(self) -> str:
        return self.setup.experiment.name

    @property
    def experiment(self):
        return self.setup.experiment

    @property
    def world(self):
        return self.setup.world

    def path(self, name: str) -> Path:
        return self.dir / name

    @cached_property
    def frame(self) -> Frame:
        """The frame the releasing-state parameters are expressed in, at the target's pose."""
        exp = self.experiment
        return frame_of(self.world, exp.target, exp.frame)

    @cached_property
    def description(self) -> Description:
        """The example's description: read from ``description.lp``, else simulated (and
        written, if the run is writable).  A description edited since it was written
        is refused: its end atoms decide what counts as success."""
        path = self.path(DESCRIPTION)
        if not path.exists():
            made = describe(self.setup)
            if self.writable:
                self._write_description(made)
            return made
        stamps = Stamps(self.dir)
        recorded = stamps.output_digest("describe", DESCRIPTION)
        if recorded is not None and recorded != file_digest(path):
            raise InputError("was changed since sbaes wrote it (its digest in stamps.json "
                             "differs); run 'sbaes describe' to write it again", path=path)
        start, end = read_description(path)
        read = Description(self.name, start, end)
        refuse_failed_example(self.setup, read, path)
        if recorded is None and self.writable:
            stamps.record("describe", {}, [path])     # a run from before the digest: adopt it
        return read

    def describe(self) -> tuple[Description, Path]:
        """Simulate the example again and write its description (``sbaes describe``)."""
        made = describe(self.setup)
        path = self._write_description(made)
        self.__dict__["description"] = made
        self.__dict__.pop("limits", None)
        self.__dict__.pop("postcondition", None)
        return made, path

    def _write_description(self, description: Description) -> Path:
        path = write_description(description, self.dir)
        Stamps(self.dir).record("describe", {}, [path])
        return path

    @cached_property
    def limits(self) -> Limits:
        """The limits per size category (SI), read back from ``limits.json`` when the
        description and the run's identity it was derived from are unchanged."""
        end = self.description.end
        if not self.writable:
            limits, self._caps = limits_and_caps(self.setup, self.frame, end)
            return limits
        stamps = Stamps(self.dir)
        inputs = self._limits_inputs()
        if stamps.fresh("limits", inputs) is not None:
            kept = _read_limits(self.path(LIMITS))
            if kept is not None:
                return kept
        # One solve gives the reach caps too (`sbaes limits` prints both).
        limits, self._caps = limits_and_caps(self.setup, self.frame, end)
        path = write_json(self.path(LIMITS), {size: {p: list(v) for p, v in per.items()}
                                              for size, per in limits.items()})
        stamps.record("limits", inputs, [path])
        return limits

    def reach_caps(self) -> list[tuple[str, str, str]]:
        """Where the robot's reach, not the target, bounds a position limit (from the
        solve that derived the limits, if this run derived them)."""
        if self._caps is None:
            self._caps = reach_caps(self.setup, self.frame, self.description.end)
        return list(self._caps)

    def _limits_inputs(self) -> dict:
        # run.json holds the setup's identity (claim_run checked it is the current one).
        return inputs_of(self.dir, (DESCRIPTION, RUN_FILE),
                         {"program": file_digest(LIMITS_PROGRAM)})

    @property
    def end_atoms(self) -> tuple[str, ...]:
        """The atoms of the example's end that every release must reach too."""
        return required_end_atoms(self.experiment, self.description.end)

    @cached_property
    def postcondition(self) -> Postcondition:
        """The check a release's end state must pass: the operator's effects and the
        example's end."""
        return self.postcondition_for(self.description.end)

    def postcondition_for(self, end: tuple[str, ...]) -> Postcondition:
        """The postcondition of an example that ended in ``end``."""
        exp = self.experiment
        return Postcondition.compile(self.setup.operator, exp.object, exp.target,
                                     required_end_atoms(exp, end), self.world.physics)

    @property
    def store(self) -> SampleStore:
        """The run's sample store as it is now (read afresh: labelling grows it)."""
        return SampleStore(self.dir)

    def region(self) -> SafeRegionDocument:
        """The run's safe_region.json; refuses one of another experiment, operator, object,
        target or frame."""
        path = self.path(REGION)
        document = load_safe_region(path)
        exp = self.experiment
        for key, mine in (("experiment", self.name), ("operator", exp.operator),
                          ("object", exp.object), ("target", exp.target)):
            theirs = getattr(document, key)
            if theirs != mine:
                raise InputError(f"names {key} {theirs!r}, but the run's is {mine!r}: a region "
                                 "of another release; learn it again", path=path, key=key)
        # A target-frame region moves with its target, so only the frame's name must agree.
        if document.frame.name != self.experiment.frame:
            raise InputError(f"was learned in the {document.frame.name} frame, but "
                             f"{self.experiment.source} now uses the {self.experiment.frame} "
                             "frame; learn it again", path=path, key="frame")
        return document


def refuse_links_leaving(directory: Path) -> None:
    """Refuse (``StoreError``) a run directory holding a link anywhere in it, dangling or
    not, whose target (followed to its end) lies outside it: a step writing through it
    would write elsewhere."""
    if not directory.is_dir():
        return
    root = os.path.realpath(directory)
    for folder, dirs, files in os.walk(directory, followlinks=False):
        for name in (*dirs, *files):
            entry = os.path.join(folder, name)
            if not os.path.islink(entry):
                continue
            # realpath, not resolve(): a loop of links must be refused, not raise
            target = os.path.realpath(entry)
            if os.path.commonpath([root, target]) != root:
                raise StoreError(f"{entry} is a link to {os.readlink(entry)}, outside the run "
                                 f"directory {directory}; writing through it would write "
                                 "elsewhere: remove the link, or use another --run")


def _read_limits(path: Path) -> Limits | None:
    """``limits.json`` as written by :attr:`Run.limits`; None if it is not that."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        limits = {size: {p: (float(data[size][p][0]), float(data[size][p][1]))
                         for p in PARAMETERS} for size in SIZES}
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None
    return limits if list(data) == list(SIZES) else None
