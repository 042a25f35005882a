"""The labeller: simulate releases in the engine and label their end states by the postcondition.

It sits above ``sim`` and ``logic`` (it runs both) and below ``stages``; the sample
store's orchestration (``sbaes.sampling``) calls :func:`label_chunk` for each chunk
without knowing what it does, so ``sampling`` never touches physics.
"""
from sbaes.labeller.worker import (
    LabelConfig,
    Labelled,
    extents_for,
    label_chunk,
    label_states,
    perturbations_for,
)

__all__ = ["LabelConfig", "Labelled", "extents_for", "label_chunk", "label_states",
           "perturbations_for"]
