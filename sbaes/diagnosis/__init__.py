"""Why a release failed and where it should have been: ``predict`` and ``diagnose``.

:mod:`.core` re-simulates and estimates, :mod:`.repair` holds the release against
the exported region and moves it inside, :mod:`.results` are the answers,
:mod:`.text` prints them for people.
"""
from sbaes.diagnosis.core import diagnose, predict, simulate_outcome
from sbaes.diagnosis.repair import ExportedRegions, check_region
from sbaes.diagnosis.results import Diagnosis, Estimate, Outcome, Prediction, Suggestion
from sbaes.diagnosis.text import diagnosis_text, prediction_text

__all__ = ["Diagnosis", "Estimate", "ExportedRegions", "Outcome", "Prediction", "Suggestion",
           "check_region", "diagnose", "diagnosis_text", "predict", "prediction_text",
           "simulate_outcome"]
