"""``sbaes run`` after labelling: learn, export and plot, each only if its inputs changed.

A step's inputs are the run files it reads and the options that change its result
(``sbaes.io.stamps``); a step whose inputs are unchanged and whose outputs are
intact keeps them, so a rerun of a complete run does nothing.  ``force`` makes
every step run again (the labelled samples are always kept).
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from sbaes.io.canonical import config_hash
from sbaes.io.safe_region import SafeRegionDocument
from sbaes.stages.export import export_step
from sbaes.stages.learn import LearnOptions, LearnResult, learn_step
from sbaes.stages.run import REGION, Run
from sbaes.io.stamps import Stamps, inputs_of

Plotter = Callable[..., list[Path]]


@dataclass(frozen=True, slots=True)
class StepOutcome:
    """What one step of the incremental run did."""

    name: str                          # learn, export or plot
    made: bool                         # False: inputs unchanged, outputs kept
    paths: tuple[Path, ...] = ()
    learned: LearnResult | None = None   # learn, when made
    document: SafeRegionDocument | None = None   # learn, when kept
    skipped: str = ""                  # why the step could not run (no plot extra)


def _step(stamps: Stamps, name: str, inputs, force: bool, make: Callable[[], Sequence[Path]]):
    """Run ``make`` unless the stamps say its outputs are up to date; (paths, made)."""
    kept = None if force else stamps.fresh(name, inputs)
    if kept is not None:
        return tuple(kept), False
    stamps.forget(name)
    paths = tuple(make())
    stamps.record(name, inputs, paths)
    return paths, True


def learn_export_plot(run: Run, options: LearnOptions, *, points: int, force: bool = False,
                      plot: Plotter | None = None, no_plot: str = "") -> Iterator[StepOutcome]:
    """Learn, export and plot the run, yielding each step's outcome as it completes.

    ``plot(run, points=N)`` draws the figures; None skips them (``no_plot`` says why)."""
    stamps = Stamps(run.dir)
    learned: list[LearnResult] = []

    def learn() -> list[Path]:
        learned.append(learn_step(run, options))
        return [learned[0].path, learned[0].report_path]

    learn_inputs = inputs_of(run.dir, ("samples/manifest.json", "limits.json", "description.lp"),
                             {"threshold": options.threshold, "certified": options.certified,
                              "grid": options.grid, "samples_per_bin": options.samples_per_bin,
                              "min_count": options.min_count, "seed": options.seed,
                              "validation_samples": options.validation_samples})
    paths, made = _step(stamps, "learn", learn_inputs, force, learn)
    yield StepOutcome("learn", made, paths, learned[0] if made else None,
                      None if made else run.region())

    setup = run.setup
    export_inputs = inputs_of(run.dir, (REGION,),
                              {"setup": config_hash({"operator": setup.operator,
                                                     "release": setup.experiment.release})})
    paths, made = _step(stamps, "export", export_inputs, force,
                        lambda: export_step(run).paths)
    yield StepOutcome("export", made, paths)

    if plot is None:
        yield StepOutcome("plot", False, skipped=no_plot)
        return
    plot_inputs = inputs_of(run.dir, (REGION, "samples/manifest.json"),
                            {"points": points, "setup": config_hash({"world": setup.world,
                                                                     "experiment": setup.experiment})})
    paths, made = _step(stamps, "plot", plot_inputs, force, lambda: plot(run, points=points))
    yield StepOutcome("plot", made, paths)
