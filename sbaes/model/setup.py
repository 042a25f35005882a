"""One experiment with everything it needs: its world and its operator."""
from __future__ import annotations

from dataclasses import dataclass

from sbaes.model.experiment import Experiment
from sbaes.model.operator import Operator
from sbaes.model.world import World


@dataclass(frozen=True, slots=True)
class Setup:
    """Everything one experiment needs: itself, its world and its operator."""

    experiment: Experiment
    world: World
    operator: Operator
