"""The sampler: uniform states inside limits, a random stream per chunk, the chunk layout."""
from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support.sampling import LIMITS

from sbaes.errors import SbaesValueError
from sbaes.model.constants import PARAMETERS
from sbaes.sampling import (
    ChunkTask,
    chunk_layout,
    chunk_rng,
    normalize_limits,
    sample_uniform,
)


def test_sample_uniform_shape_dtype_and_bounds():
    states = sample_uniform(LIMITS, 5000, np.random.default_rng(0))
    assert states.shape == (5000, 6) and states.dtype == np.float64
    for i, name in enumerate(PARAMETERS):
        lo, hi = LIMITS[name]
        assert states[:, i].min() >= lo and states[:, i].max() <= hi
        assert states[:, i].max() - states[:, i].min() > 0.95 * (hi - lo)


def test_degenerate_interval_gives_the_constant():
    limits = dict(LIMITS, yaw=(0.25, 0.25))
    states = sample_uniform(limits, 100, np.random.default_rng(1))
    assert np.all(states[:, PARAMETERS.index("yaw")] == 0.25)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(-10, 10), st.floats(0, 5)), min_size=6, max_size=6),
       st.integers(0, 50), st.integers(0, 2**32))
def test_samples_stay_inside_any_limits(intervals, n, seed):
    limits = {name: (lo, lo + width) for name, (lo, width) in zip(PARAMETERS, intervals)}
    states = sample_uniform(limits, n, np.random.default_rng(seed))
    lo = np.array([limits[p][0] for p in PARAMETERS])
    hi = np.array([limits[p][1] for p in PARAMETERS])
    assert states.shape == (n, 6)
    assert np.all(states >= lo) and np.all(states <= hi)


def test_a_shorter_draw_is_a_prefix_of_a_longer_one():
    short = sample_uniform(LIMITS, 100, chunk_rng(3, 1, 4))
    long = sample_uniform(LIMITS, 300, chunk_rng(3, 1, 4))
    assert np.array_equal(short, long[:100])


def test_chunk_rng_is_the_spawned_stream():
    spawned = np.random.SeedSequence(11).spawn(3)[2].spawn(6)[5]
    expected = np.random.default_rng(spawned).random(8)
    assert np.array_equal(chunk_rng(11, 2, 5).random(8), expected)
    assert not np.array_equal(chunk_rng(11, 2, 4).random(8), expected)
    assert not np.array_equal(chunk_rng(11, 1, 5).random(8), expected)


def test_chunk_layout_covers_ids_and_grows_by_appending():
    assert chunk_layout(1000, 300) == [(0, 0, 300), (1, 300, 300), (2, 600, 300), (3, 900, 100)]
    assert chunk_layout(0, 300) == []
    assert chunk_layout(2000, 300)[:3] == chunk_layout(1000, 300)[:3]
    with pytest.raises(SbaesValueError, match="chunk_size"):
        chunk_layout(10, 0)


@pytest.mark.parametrize("limits, match", [
    (dict(LIMITS, x=(0.4, -0.4)), r"limit of 'x' must have lo <= hi\. Got \(0\.4, -0\.4\)"),
    ({k: v for k, v in LIMITS.items() if k != "yaw"}, r"missing parameters \['yaw'\]"),
    (dict(LIMITS, w=(0, 1)), r"unknown parameters \['w'\]"),
    (dict(LIMITS, z=(0.7, float("inf"))), r"limit of 'z' must be finite"),
    (dict(LIMITS, roll=(1,)), r"limit of 'roll' must be a pair"),
])
def test_pathological_limits_are_refused(limits, match):
    with pytest.raises(SbaesValueError, match=match):
        sample_uniform(limits, 10, np.random.default_rng(0))


def test_chunk_task_draws_its_own_states_and_pickles():
    task = ChunkTask(run_id="r", experiment="die_on_table", size="middle", size_index=1, chunk_index=2,
                     start_id=600, count=300, seed=7, limits=LIMITS, config={"any": "payload"})
    assert task.limits == normalize_limits(LIMITS)
    copy = pickle.loads(pickle.dumps(task))
    assert copy == task
    assert np.array_equal(copy.states(), sample_uniform(LIMITS, 300, chunk_rng(7, 1, 2)))
    assert np.array_equal(task.sample_ids(), np.arange(600, 900))
    hash(task)


def test_chunk_task_checks_its_fields():
    fields = dict(run_id="r", experiment="e", size="middle", size_index=1, chunk_index=0,
                  start_id=0, count=10, seed=0, limits=LIMITS)
    with pytest.raises(SbaesValueError, match="size_index of size 'middle' must be 1"):
        ChunkTask(**dict(fields, size_index=0))
    with pytest.raises(SbaesValueError, match="size must be one of"):
        ChunkTask(**dict(fields, size="huge"))
    with pytest.raises(SbaesValueError, match="count"):
        ChunkTask(**dict(fields, count=0))
    with pytest.raises(SbaesValueError, match="lo <= hi"):
        ChunkTask(**dict(fields, limits=dict(LIMITS, y=(1, 0))))
