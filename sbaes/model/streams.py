"""Every random stream's spawn-key word, in one place, so that no two draws ever share a stream.

A release's states are drawn from ``SeedSequence(seed, spawn_key=(size_index, chunk))``
(``sbaes.sampling.sampler``); every other draw puts one of these words into its
spawn key, at the head or, for the adaptive rounds, after the size index.  Each word
is far above any size index and any chunk index a run reaches, and no two are equal
(``tests/test_streams.py``), so a validation release never repeats a training one and
a perturbation never repeats a state.  Changing a value changes every sample drawn
from it: the values are part of the results.
"""
from __future__ import annotations

ROUND_STREAM = 5_000_000                  # the adaptive rounds' blocks: (size, ROUND_STREAM, round, ...)
STRIP_ROUND_STREAM = 5_100_000            # ... the confirmation's face strips: (size, STRIP_ROUND_STREAM, round, ...)
SIZE_STREAM = 6_000_000                   # the training releases' sizes (continuous-size run)
VALIDATION_SIZE_STREAM = 6_500_000        # the validation releases' sizes
VALIDATION_STREAM = 7_000_000             # the validation releases' states
STRIP_STREAM = 7_200_000                  # the boundary strips' releases' states
STRIP_PERTURBATION_STREAM = 7_300_000     # ... and their perturbations
VALIDATION_PERTURBATION_STREAM = 7_500_000   # the validation releases' perturbations
PERTURBATION_STREAM = 8_000_000           # the training releases' perturbations
EXECUTION_STREAM = 9_100_000              # bench/plans.py: perturbations of the plans' executions
CASE_STREAM = 9_200_000                   # bench/diagnosis.py: the releases it diagnoses
DIAGNOSIS_STREAM = 9_300_000              # diagnosis: perturbations of the jittered copies
WITNESS_STREAM = 9_400_000                # validate --engine: the witness's releases in a region

STREAMS = {name: value for name, value in globals().items() if name.endswith("_STREAM")}
