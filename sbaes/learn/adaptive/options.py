"""How the adaptive rounds are sized and their cells decided.

The threshold is not among them: it is the learner's (``AdaptiveLearner.threshold``,
as ``FindHist.threshold``), handed to the refinement with these options.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

from sbaes.errors import SbaesValueError


@dataclass(frozen=True, slots=True)
class AdaptiveOptions:
    """The rounds' settings (all part of the store's identity)."""

    confidence: float = 0.95          # family-wise, of the confirmation round
    initial_fraction: float = 0.25    # of the budget: the uniform round
    round_fraction: float = 0.1       # of the budget: each refinement round at most
    confirm_fraction: float = 0.2     # of the budget: kept for the confirmation round
    min_samples: int = 30             # a cell is judged (and each half of a split kept) with this many
    cell_samples: int = 60            # fresh releases per open cell per round
    max_cell_samples: int = 400       # an unsplittable cell open after this many is exhausted
    min_width: float = 1 / 64         # share of a parameter's range below which no split
    splits: int = 8                   # candidate cuts at k / splits of a cell's width
    bins: int = 8                     # slices per parameter of the homogeneity check
    slice_z: float = 1.0              # Wilson bound of a slice: a weak hint of failure suffices to split
    unsafe_share: float = 0.25        # a splittable cell is unsafe if even this share of it cannot be safe
    min_safe_volume: float = 1 / 64   # ... or this share of the whole box, if smaller
    split_evidence: float = 9.0       # likelihood-ratio G a cut needs; a cell without one is resampled
    unsafe_margin: float = 0.1        # an uncut cell this far below the threshold is given up
    z: float = 2.5                    # Wilson bound of the in-round "safe" (stricter than 95 %: the
                                      # confirmation must pass too, and a close call rarely does)
    widen_alpha: float = 1e-4         # KS level at which an undecided band adds a parameter
    strip_fraction: float = 0.2       # of the budget: kept from the refinement for the face strips
    strip_samples: int = 20           # fresh releases per box face strip and size (half first:
                                      # a face all of them succeed on is cleared)
    strip_rounds: int = 6             # strip rounds at most (a look is a round; a cut box is looked at again)

    def __post_init__(self) -> None:
        def check(name: str, ok: bool, what: str) -> None:
            if not ok:
                raise SbaesValueError(f"The adaptive option '{name}' must be {what}. "
                                      f"Got {getattr(self, name)!r} instead.")
        for name in ("confidence", "initial_fraction", "round_fraction",
                     "confirm_fraction", "min_width", "unsafe_share", "unsafe_margin",
                     "min_safe_volume", "widen_alpha", "strip_fraction"):
            v = getattr(self, name)
            check(name, isinstance(v, (int, float)) and 0 < v < 1, "a number in (0, 1)")
        check("initial_fraction", self.initial_fraction + self.confirm_fraction + self.strip_fraction < 1,
              "such that initial_fraction + confirm_fraction + strip_fraction < 1")
        for name in ("min_samples", "cell_samples", "max_cell_samples", "bins", "splits", "strip_samples",
                     "strip_rounds"):
            v = getattr(self, name)
            check(name, isinstance(v, int) and not isinstance(v, bool) and v >= 1, "an int >= 1")
        for name in ("z", "slice_z", "split_evidence"):
            check(name, isinstance(getattr(self, name), (int, float)) and getattr(self, name) > 0,
                  "a positive number")

    def to_config(self) -> dict:
        return asdict(self)


def check_threshold(threshold: object, owner: str) -> float:
    """The threshold as a float in (0, 1), or the one message shape for a bad parameter."""
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not 0 < threshold < 1:
        raise SbaesValueError(f"The 'threshold' parameter of {owner} must be a float in (0, 1). "
                              f"Got {threshold!r} instead.")
    return threshold
