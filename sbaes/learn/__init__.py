"""Step 4 of the pipeline: learn safe regions from labelled releasing states.

WEIGHT-INDEXES (:mod:`.weights`), the HyperGrid (:mod:`.grid`), FIND-HIST
(:mod:`.findhist`), FIND-SAFE-STATE-SPACE (:mod:`.safe_space`, Algorithm 1),
fresh-sample validation statistics (:mod:`.validation`), the baselines N-Bins,
enclosing ellipsoid and KDE success probability, and the adaptive rounds
(:mod:`.adaptive`).  Works on arrays and
:class:`sbaes.model.Region` only: no simulator, no solver.
"""
from sbaes.learn.adaptive import AdaptiveLearner
from sbaes.learn.base import clone
from sbaes.learn.ellipsoid import EnclosingEllipsoid
from sbaes.learn.findhist import FindHist, find_hist
from sbaes.learn.grid import HyperGrid, default_bins
from sbaes.learn.kde import KDESuccess
from sbaes.learn.nbins import NBins
from sbaes.learn.safe_space import SafeSpace, find_safe_state_space
from sbaes.learn.validation import (
                                    ValidationResult,
                                    validate_predicate,
                                    validate_region,
                                    wilson,
)
from sbaes.learn.weights import (
                                    MomentAccumulator,
                                    WeightAccumulator,
                                    WeightIndexes,
                                    weight_indexes,
)

#: Every learner by name; all share fit(X, y, limits) -> self, predict, region_, best_state_.
#: The adaptive one is fitted on the releases its own rounds drew (``fit`` replays them).
LEARNERS = {
    "adaptive": AdaptiveLearner,
    "findhist": FindHist,
    "nbins": NBins,
    "ellipsoid": EnclosingEllipsoid,
    "kde": KDESuccess,
}

__all__ = [
    "LEARNERS", "clone", "AdaptiveLearner",
    "FindHist", "find_hist", "NBins", "EnclosingEllipsoid", "KDESuccess",
    "HyperGrid", "default_bins",
    "SafeSpace", "find_safe_state_space",
    "ValidationResult", "validate_region", "validate_predicate", "wilson",
    "MomentAccumulator", "WeightAccumulator", "WeightIndexes", "weight_indexes",
]
