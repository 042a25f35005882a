"""Why a learned region is empty or fails its validation, and how many samples would help.

The HyperGrid rule (``grid.default_bins``) gives ``b = floor((m / 50) ** (1 / n))``
bins on each of ``n`` parameters for ``m`` samples per size, so ``b`` bins need
``50 * b ** n`` samples. With two bins a cell spans half of a limit: it mixes
safe and unsafe releases and rarely reaches the threshold.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True, slots=True)
class GridFacts:
    """The HyperGrid one size was learned on."""

    size: str
    samples: int
    dims: tuple[str, ...]        # the parameters the grid rule counts
    bins: int                    # bins on each of them
    per_bin: int                 # the rule's samples per cell
    best_rate: float             # the highest trusted success rate FIND-HIST saw
    min_count: int

    @classmethod
    def of(cls, size: str, learner: Any) -> GridFacts:
        """From a fitted ``FindHist``."""
        report = learner.weight_report_
        relevant = report.order()[:report.nonzero()] if learner.grid == "relevant" else ()
        dims = tuple(relevant) or tuple(learner.parameters if learner.grid == "paper"
                                        else report.order()[:1])
        return cls(size=size, samples=int(learner.n_samples_), dims=dims,
                   bins=int(max(learner.grid_.bins_of(dims))), per_bin=int(learner.samples_per_bin),
                   best_rate=float(learner.max_rate_), min_count=int(learner.min_count))

    def samples_for(self, bins: int) -> int:
        """Samples per size the rule needs for ``bins`` bins on each of ``dims``."""
        return self.per_bin * bins ** len(self.dims)

    def grid_text(self) -> str:
        return (f"{self.samples} samples per size give {self.bins} bins on each of "
                f"{', '.join(self.dims)} ({self.bins ** len(self.dims):,} cells of about "
                f"{self.samples // self.bins ** len(self.dims):,} samples)")


def _finer(facts: GridFacts) -> str:
    return ", ".join(f"{facts.samples_for(b)} for {b} bins" for b in range(facts.bins + 1, facts.bins + 4))


def _weakest(verdict: Mapping) -> tuple[str, float]:
    """The size with the lowest Wilson lower bound of a pooled validation entry, and that
    bound: a region fails at its weakest size even where the pooled bound passes."""
    by_size = verdict.get("by_size") or {"all": verdict}
    size = min(by_size, key=lambda k: by_size[k]["wilson95"][0])
    return size, by_size[size]["wilson95"][0]


def explain(regions: Mapping[str, Any], validation: Mapping[str, Mapping], facts: Mapping[str, GridFacts],
            threshold: float, sizes: Sequence[str]) -> list[str]:
    """Sentences saying why each empty or failing region is so, and what to do; [] when all passed.

    ``regions`` maps each size and ``all`` to its Region, ``validation`` to its pooled
    validation entry, ``facts`` each size to its grid.
    """
    lines = []
    for name in (*sizes, "all"):
        region, verdict = regions[name], validation[name]
        if verdict.get("passed"):
            continue
        if name != "all" and name not in facts:      # no HyperGrid (adaptive rounds)
            state = "is empty" if region.is_empty() else "failed validation"
            lines.append(f"{name} {state}: no cell was certified safe at the threshold "
                         f"{threshold:g} with the releases labelled; a larger budget (--samples) "
                         f"labels more releases in the open cells.")
        elif name != "all":
            f = facts[name]
            if region.is_empty():
                best = (f"the best trusted cell succeeded {f.best_rate:.2f}" if f.best_rate > 0
                        else f"no cell held the {f.min_count} samples needed to trust it")
                why = (f"{name} is empty: no cell reached the threshold {threshold:g} "
                       f"({best}); {f.grid_text()}")
            else:
                lo = _weakest(verdict)[1]
                why = (f"{name} failed validation: Wilson 95% lower bound {lo:.3f} < {threshold:g} "
                       f"on fresh releases; its cells are coarse: {f.grid_text()}")
            lines.append(f"{why}. More samples per size give finer cells: {_finer(f)}.")
        elif region.is_empty():
            nonempty = [s for s in sizes if not regions[s].is_empty()]
            if len(nonempty) == len(sizes):
                lines.append("all (the intersection) is empty: the regions of the sizes do not "
                             "overlap; more samples make each region finer and can make them meet.")
            else:
                empty = [s for s in sizes if regions[s].is_empty()]
                lines.append(f"all (the intersection) is empty because {', '.join(empty)} "
                             f"{'is' if len(empty) == 1 else 'are'} empty (see above).")
        else:
            size, lo = _weakest(verdict)
            lines.append(f"all (the intersection) failed validation: Wilson 95% lower bound {lo:.3f} "
                         f"< {threshold:g} at size {size} (every size, held-out and random ones "
                         f"included, must pass); more samples give finer cells.")
    return lines


def advice(facts: Mapping[str, GridFacts]) -> str:
    """One sentence: the ``--samples`` to ask for next (the smallest giving every size one more bin)."""
    if not facts:
        return "What to do: label more releases (a larger --samples), or lower --threshold."
    need = max(f.samples_for(f.bins + 1) for f in facts.values())
    more = max(f.samples_for(f.bins + 2) for f in facts.values())
    return (f"What to do: label more releases per size: at least --samples {need} for one more "
            f"bin on every relevant parameter, --samples {more} for two (more parameters may turn "
            f"relevant with more samples, and each needs more); a region worth a planner's trust "
            f"usually wants tens of thousands.")
