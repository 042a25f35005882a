"""The staged validation: early looks save releases without passing more bad regions."""
from __future__ import annotations

import numpy as np
import pytest

from sbaes.learn.validation import ALPHA, decided, from_looks, looks
from sbaes.logic.postconditions import required_end_atoms
from sbaes.model.region import Box, Region
from sbaes.sampling import LocalExecutor
from sbaes.labeller import LabelConfig
from sbaes.stages.validate import Request, validate, validate_many
from sbaes.stages import Run

# die_on_table's target frame: z is the die's clearance above the table's top.
LIMITS = {"x": (-0.4, 0.4), "y": (-0.4, 0.4), "z": (0.0, 0.3),
          "roll": (-3.14, 3.14), "pitch": (-3.14, 3.14), "yaw": (-3.14, 3.14)}


def test_the_looks_are_an_eighth_a_quarter_a_half_and_all():
    assert looks(2000) == [250, 500, 1000, 2000]
    assert looks(3) == [1, 2, 3]
    assert looks(1) == [1]


def _staged(p: float, planned: int, threshold: float, rng: np.random.Generator) -> bool:
    draws = rng.random(planned) < p
    for n in looks(planned):
        s = int(draws[:n].sum())
        if decided(s, n, planned, threshold):
            return from_looks(s, n, planned, threshold).passed
    raise AssertionError("the last look always decides")


@pytest.mark.slow
def test_a_region_at_the_threshold_passes_no_more_often_than_one_look_allows():
    rng = np.random.default_rng(0)
    passed = np.mean([_staged(0.9, 400, 0.9, rng) for _ in range(4000)])
    # One-sided 2.5 % in all; four looks each at 2.5 % would pass about twice as often.
    assert passed <= ALPHA + 0.008


def test_a_region_far_above_the_threshold_is_decided_at_the_first_look():
    assert decided(248, 250, 2000, 0.9) and from_looks(248, 250, 2000, 0.9).passed
    assert decided(150, 250, 2000, 0.9) and not from_looks(150, 250, 2000, 0.9).passed
    assert not decided(228, 250, 2000, 0.9)          # 0.912: not yet either way


@pytest.fixture(scope="module")
def config(setups, tmp_path_factory):
    setup = setups["die_on_table"]
    description = Run(setup, tmp_path_factory.mktemp("describe")).description
    return LabelConfig(str(setup.experiment.source), required_end_atoms(setup.experiment, description.end))


def test_a_die_region_in_the_table_centre_stops_early_and_one_past_the_edge_fails(config):
    centre = Region(("x", "y", "z"), [Box({"x": (-0.1, 0.1), "y": (-0.1, 0.1),
                                          "z": (0.005, 0.045)})], LIMITS)
    edge = Region(("x", "y", "z"), [Box({"x": (0.31, 0.4), "y": (-0.1, 0.1),
                                        "z": (0.005, 0.045)})], LIMITS)
    with LocalExecutor(1) as pool:
        inside = validate(centre, ["middle"], config, n=800, threshold=0.9, seed=1, executor=pool)
        past = validate(edge, ["middle"], config, n=800, threshold=0.9, seed=1, executor=pool)
    assert inside["middle"].passed and inside["middle"].n < 800
    assert not past["middle"].passed and past["middle"].n == 100
    assert inside["middle"].to_dict()["planned"] == 800


@pytest.mark.slow
def test_the_verdicts_are_the_same_for_one_worker_and_two(config):
    # Chunks follow the number of workers; every release keeps its state and its outcome.
    near_edge = Region(("x", "y", "z"), [Box({"x": (0.25, 0.31), "y": (-0.1, 0.1),
                                             "z": (0.045, 0.245)})], LIMITS)
    centre = Region(("x", "y", "z"), [Box({"x": (-0.1, 0.1), "y": (-0.1, 0.1),
                                          "z": (0.005, 0.045)})], LIMITS)
    requests = [Request(near_edge, ("middle", "large"), 3), Request(centre, ("small",), 4)]
    with LocalExecutor(1) as one, LocalExecutor(2) as two:
        a = validate_many(requests, config, n=120, threshold=0.9, executor=one)
        b = validate_many(requests, config, n=120, threshold=0.9, executor=two)
    assert a == b
    # 120 successes in 120 decide only at the last look: every look ran, chunked by workers.
    assert a[1]["small"].n == 120 and a[1]["small"].passed
    assert not a[0]["middle"].passed
