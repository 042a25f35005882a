"""Merging boxes for planners: fewer boxes, exactly the same set of integer states."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sbaes.planning.model import merge_boxes

DIMS = ("x", "y")


def _inside(boxes, points):
    return np.array([any(all(b[d][0] <= p[i] <= b[d][1] for i, d in enumerate(DIMS))
                         for b in boxes) for p in points])


@st.composite
def grid_boxes(draw):
    """Boxes on a coarse grid, so that many share faces."""
    n = draw(st.integers(1, 7))
    out = []
    for _ in range(n):
        box = {}
        for d in DIMS:
            lo = draw(st.integers(0, 4)) * 10
            box[d] = (lo, lo + draw(st.integers(1, 3)) * 10)
        out.append(box)
    return out


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(grid_boxes())
def test_merging_keeps_the_set_and_never_adds_boxes(boxes):
    merged = merge_boxes(boxes, DIMS)
    assert len(merged) <= len(boxes)
    points = list(itertools.product(range(-1, 72), repeat=2))
    np.testing.assert_array_equal(_inside(merged, points), _inside(boxes, points))


def test_a_strip_cut_in_cells_becomes_one_box():
    cells = [{"x": (i * 10, i * 10 + 10), "y": (0, 50)} for i in range(6)]
    assert merge_boxes(cells, DIMS) == ({"x": (0, 60), "y": (0, 50)},)


def test_boxes_that_only_touch_at_a_corner_stay_apart():
    boxes = [{"x": (0, 10), "y": (0, 10)}, {"x": (10, 20), "y": (10, 20)}]
    assert merge_boxes(boxes, DIMS) == tuple(boxes)
